"""Benchmark: the whole ``hertzfix plan`` command as an anytime planner (issue 31).

Runs the command as a user does (the console script in a fresh process: imports, preparation,
search, finish, plan.json and the pictures) on two parts:

- ``demo``: examples/parts/l_bracket.stl (1k faces);
- ``fine``: the same bracket subdivided to about 94k faces (bench_anytime.fine_bracket).

For each part, first a ``--time-limit 60`` plan (the reference quality, measured in this run),
then, at each limit (default 2, 3, 5, 10 s), ``--repeats`` runs with a **cold** cache (an empty
``--cache-dir`` each time: the part is prepared and the entry written), each followed by one
with a **warm** cache (the folder that run has just filled: the preparation is read back), so
that the machine's noise falls on both alike. Repeat k runs with ``--seed k`` (cold and warm
alike): a short search's plan is one draw of its random restarts, so its quality is measured
over several seeds, not one seed's luck (the 60 s plan, seed 0, converges: its restarts all
end by themselves). Each run's wall time is measured from just before the process starts to
its exit; its quality is plan.json's ``quality.value`` relative to the 60 s
plan's. Printed per part, limit and cache: the cache hits, the median seconds spent reading
the entry or preparing the part and the median start of the search (s after the process
started), median and worst wall time, median and worst quality ratio, how many runs ended more
than 5 % past their limit, how many said the search converged, how many left files
to be written after the exit (``plan`` does with the pictures, and plan.html, when they are not
written as the limit comes) and when every file was there (polled every 10 ms after the exit).
The targets of issue 31 are checked at the end.

    python benchmarks/bench_cli_anytime.py [--limits 2,3,5,10] [--repeats 3] [--parts demo,fine]
        [--faces 94000] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "examples" / "parts" / "l_bracket.stl"
#: A run "past its limit" ends later than this share above it.
OVER = 1.05
#: The files every run writes besides plan.json (after its exit when they did not fit in the
#: limit: the pictures, and plan.html when the limit had passed before it).
LATE_FILES = {"plan.png", "convergence.png", "plan.html"}
#: ``hertzfix plan``'s exit status when it ends at its limit without a plan
#: (hertzfix.errors.OutOfTime: the part could not be prepared in time).
NO_PLAN_IN_TIME = 3
#: issue 31's targets: (part, limit, cache, wall at most s, quality ratio at least).
TARGETS = [("demo", 3.0, "cold", 3.0, 0.95), ("fine", 5.0, "cold", 5.0, 0.95),
           ("fine", 5.0, "warm", 5.0, 0.99)]


def fine_part(faces: int, folder: Path) -> Path:
    """l_bracket.stl subdivided to about ``faces`` faces (the bracket of bench_anytime)."""
    import numpy as np
    import trimesh

    mesh = trimesh.load(DEMO)
    big = mesh.subdivide_to_size(2.8 * np.sqrt(95_838 / faces))   # 2.8 mm: 95,838 faces
    path = folder / f"l_bracket_{len(big.faces) // 1000}k.stl"
    big.export(path)
    return path


def run_plan(part: Path, limit: float, cache: Path | None, work: Path, seed: int = 0) -> dict:
    """One ``hertzfix plan PART --time-limit LIMIT`` in a fresh process: wall s, quality, the
    cache's answer, whether the search converged and whether the command warned it ran over."""
    out = work / "out"
    cmd = [str(Path(sys.executable).with_name("hertzfix")), "plan", str(part), "--out", str(out),
           "--time-limit", f"{limit:g}", "--seed", str(seed), "--quiet", "--force"]
    cmd += ["--cache-dir", str(cache)] if cache is not None else ["--no-cache"]
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode == NO_PLAN_IN_TIME and "no plan within --time-limit" in proc.stderr:
        # ended at its limit without a plan: the part could not be prepared in time. Its
        # preparation goes on after the exit into the cache (when there is one): waited for,
        # as a user's next run would find it, and measured as the late files are
        stored = None
        if cache is not None:
            while not any(cache.glob("*.pickle")):
                if time.perf_counter() - t > wall + 60:
                    raise RuntimeError(f"{' '.join(cmd)}: no cache entry came within 60 s")
                time.sleep(0.01)
            stored = time.perf_counter() - t
        return {"wall_s": wall, "plan": False, "quality": None, "cache": None,
                "search_start_s": None, "read_or_prepare_s": None, "search_s": None,
                "converged": False, "evaluations": 0, "warned_over_limit": False,
                "files_after_exit": False, "files_s": None, "cache_stored_s": stored}
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr.strip()}")
    data = json.loads((out / "plan.json").read_text())
    # files that were not written when the limit came are written after the exit (by the
    # painter and the child the command left them to): their arrival is measured too, polled
    # every 10 ms
    late = not LATE_FILES <= {p.name for p in out.iterdir()}
    while not LATE_FILES <= {p.name for p in out.iterdir()}:
        if time.perf_counter() - t > wall + 60:
            raise RuntimeError(f"{' '.join(cmd)}: plan.png, convergence.png and plan.html did "
                               "not all come within 60 s")
        time.sleep(0.01)
    files_at = time.perf_counter() - t
    shutil.rmtree(out)
    tm = data["timings"]
    return {"wall_s": wall, "plan": True, "quality": data["quality"]["value"],
            "cache": tm.get("cache"),
            "search_start_s": tm.get("search_start_since_started", tm.get("search_start")),
            "read_or_prepare_s": tm["load"] + tm["candidates"],
            "search_s": tm["search"],
            "converged": bool(data["search"].get("converged", not data["search"]
                                                   ["cut_by_time_limit"])),
            "evaluations": data["search"]["evaluations"],
            "warned_over_limit": "over --time-limit" in proc.stderr,
            "files_after_exit": late, "files_s": files_at}


def measure(name: str, part: Path, limits, repeats: int, work: Path) -> dict:
    """The reference and the cold/warm runs of one part (module docstring)."""
    ref = run_plan(part, 60.0, None, work)
    print(f"  {name}: 60 s plan {ref['quality']:.6g} in {ref['wall_s']:.2f} s "
          f"(converged: {ref['converged']})", file=sys.stderr)
    rows = []
    for limit in limits:
        runs: dict[str, list] = {"cold": [], "warm": []}
        for k in range(repeats):
            # cold: an empty cache folder; warm: the folder that run has just filled (a hit
            # unless the code that prepares parts changed in between: it is in the key);
            # repeat k with --seed k, both alike
            cold = work / f"{name}-cache"
            shutil.rmtree(cold, ignore_errors=True)
            runs["cold"].append(run_plan(part, limit, cold, work, seed=k))
            runs["warm"].append(run_plan(part, limit, cold, work, seed=k))
        for kind, rs in runs.items():
            # a warm run misses when the code that prepares parts changed since the entry was
            # written (its fingerprint is in the key): counted, not hidden
            walls = [r["wall_s"] for r in rs]
            # a run without a plan (it ended at its limit: the part could not be prepared in
            # time) counts as ratio 0; the other columns are of the runs with a plan
            ratios = [r["quality"] / ref["quality"] if r["plan"] else 0.0 for r in rs]
            planned = [r for r in rs if r["plan"]]

            def med(field, runs=planned):
                values = [r.get(field) for r in runs if r.get(field) is not None]
                return statistics.median(values) if values else None
            row = {"part": name, "time_limit": limit, "cache": kind,
                   "median_wall_s": statistics.median(walls), "worst_wall_s": max(walls),
                   "median_ratio": statistics.median(ratios), "worst_ratio": min(ratios),
                   "over_5_percent": sum(w > OVER * limit for w in walls),
                   "converged": sum(r["converged"] for r in rs),
                   "no_plan": len(rs) - len(planned),
                   "hits": sum(r["cache"] == "hit" for r in rs),
                   "median_search_start_s": med("search_start_s"),
                   "median_read_or_prepare_s": med("read_or_prepare_s"),
                   "median_search_s": med("search_s"),
                   # from the search's end to the process's exit: refinement, preload,
                   # verification, plan.json, the pictures and plan.html
                   "median_after_search_s": statistics.median(
                       r["wall_s"] - r["search_start_s"] - r["search_s"] for r in planned)
                   if planned else None,
                   # runs with files written after the exit, and when every file was there
                   "files_after_exit": sum(r["files_after_exit"] for r in rs),
                   "median_files_s": med("files_s"),
                   # runs without a plan: when their part was in the cache, s after the start
                   "median_cache_stored_s": med("cache_stored_s", rs),
                   "runs": rs}
            rows.append(row)
            print(f"  {name} {limit:g} s {kind}: wall {row['median_wall_s']:.2f} s, ratio "
                  f"{row['median_ratio']:.3f}, no plan {row['no_plan']}/{len(rs)}",
                  file=sys.stderr)
    return {"reference": ref, "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limits", default="2,3,5,10")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--parts", default="demo,fine")
    ap.add_argument("--faces", type=int, default=94_000, help="size of the fine bracket")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="the demo part, limit 3, 1 run")
    a = ap.parse_args(argv)
    limits = [float(x) for x in a.limits.split(",")]
    names = a.parts.split(",")
    if a.quick:
        limits, a.repeats, names = [3.0], 1, ["demo"]
    # the machine is shared: its load (1, 5, 15 min) before and after the runs is reported
    res: dict = {"parts": {}, "repeats": a.repeats, "limits": limits,
                 "load_before": list(os.getloadavg()), "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in names:
            part = DEMO if name == "demo" else fine_part(a.faces, work)
            import trimesh

            faces = len(trimesh.load(part, force="mesh").faces)
            res["parts"][name] = {"file": part.name, "faces": faces,
                                  **measure(name, part, limits, a.repeats, work)}
    rows = [r for p in res["parts"].values() for r in p["rows"]]
    checks = []
    for part, limit, kind, wall, ratio in TARGETS:
        row = next((r for r in rows if (r["part"], r["time_limit"], r["cache"])
                    == (part, limit, kind)), None)
        if row is not None:
            checks.append({"target": f"{part} --time-limit {limit:g} {kind}: wall <= {wall:g} s"
                           f" at >= {ratio:g}", "met": row["median_wall_s"] <= wall
                           and row["median_ratio"] >= ratio,
                           "median_wall_s": row["median_wall_s"],
                           "median_ratio": row["median_ratio"]})
    over = sum(r["over_5_percent"] for r in rows)
    res.update(checks=checks, runs_over_5_percent=over,
               runs=sum(len(r["runs"]) for r in rows), load_after=list(os.getloadavg()))
    if a.json:
        print(json.dumps(res))
        return res
    print(f"hertzfix plan, the whole command; medians of {a.repeats} runs; quality relative to "
          "a --time-limit 60 plan of the same part in this run")
    for name, p in res["parts"].items():
        ref = p["reference"]
        print(f"{name}: {p['file']} ({p['faces']:,d} faces); 60 s plan {ref['quality']:.6g} in "
              f"{ref['wall_s']:.2f} s, converged: {'yes' if ref['converged'] else 'no'}")
        print(f"  {'limit s':>7} {'cache':>5} {'hits':>4} {'prep s':>6} {'search@':>7} "
              f"{'search':>6} {'after':>5} {'wall s':>7} {'worst':>6} {'ratio':>6} {'worst':>6} "
              f"{'>5%':>4} {'converged':>9} {'late':>4} {'all s':>6} {'no plan':>7} "
              f"{'cached s':>8}")

        def f(x, width, spec=".2f"):
            return f"{'-':>{width}}" if x is None else f"{x:{width}{spec}}"

        for r in p["rows"]:
            n = len(r["runs"])
            print(f"  {r['time_limit']:7g} {r['cache']:>5} {r['hits']:>2d}/{n} "
                  f"{f(r['median_read_or_prepare_s'], 6)} {f(r['median_search_start_s'], 7)} "
                  f"{f(r['median_search_s'], 6)} {f(r['median_after_search_s'], 5)} "
                  f"{r['median_wall_s']:7.2f} {r['worst_wall_s']:6.2f} {r['median_ratio']:6.3f} "
                  f"{r['worst_ratio']:6.3f} {r['over_5_percent']:4d} {r['converged']:>7d}/{n} "
                  f"{r['files_after_exit']:4d} {f(r['median_files_s'], 6)} "
                  f"{r['no_plan']:>5d}/{n} {f(r['median_cache_stored_s'], 8)}")
    print("(prep s: reading the cache entry or preparing the part; search@: the search's start, "
          "s after the process started; search: its seconds; after: from its end to the "
          "process's exit, medians; late: runs with files written after the exit (the "
          "pictures, plan.html) by the processes the command left them to; all s: when every "
          "file was there, s after the start, median; no plan: runs that ended at their "
          "limit without a plan, the part not prepared in time (ratio 0; the other columns "
          "are of the runs with a plan); cached s: when such a run's part was in the cache, "
          "stored by its preparation that went on after the exit, s after the start)")
    print(f"machine: {res['cpus']} cores; load average (1, 5, 15 min) before "
          f"{', '.join(f'{x:.2f}' for x in res['load_before'])}, after "
          f"{', '.join(f'{x:.2f}' for x in res['load_after'])}")
    for c in checks:
        print(f"{'MET    ' if c['met'] else 'NOT MET'} {c['target']}: {c['median_wall_s']:.2f} s"
              f", {c['median_ratio']:.3f}")
    print(f"runs more than 5 % past their limit: {over} of {res['runs']}")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
