"""Benchmark: every core — ``hertzfix plan --jobs N`` and ``hertzfix plan-batch --workers N``.

(a) plan: the same part, seed and number of restarts with ``--jobs 1`` and ``--jobs N`` (and a
    time limit far beyond the run, so that nothing is cut and both find the same plan), run
    one after the other as subprocesses of the CLI, alternating, ``--repeats`` times: the
    command's wall time, the search stage's time (plan.json timings), the speed-ups (medians),
    and whether the two plans are the same.
(b) plan-batch: ``--batch-parts`` copies of the example parts planned with ``--workers 1`` and
    ``--workers N`` (local processes, no Dask): wall time and speed-up.
(c) the quality reached at a fixed ``--time-limit`` (default 10 s) with ``--jobs 1`` and
    ``--jobs N``, 1000 restarts asked (the limit cuts them): restarts run, search and final
    quality (medians of ``--repeats``).

The load average is printed with the figures: on a shared machine the speed-up is capped by the
cores the other processes leave free, so the machine's own ceiling is measured first, beside
them: N copies of a fixed numpy workload at once in N processes against one after the other;
in (a) once more before each pair of runs. (a) also gives what that ceiling allows the whole
command (Amdahl): the interpreter's start and the imports (timed alone) run in one process
whatever --jobs, the rest at best at the ceiling.

    python benchmarks/bench_parallel.py [--part PATH] [--restarts 4] [--jobs 2] [--repeats 2]
                                        [--candidates 1500] [--batch-parts 4]
                                        [--batch-candidates 500] [--time-limit 10]
                                        [--skip-batch] [--skip-limit] [--json] [--quick]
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
PARTS = ROOT / "examples" / "parts"
HERTZFIX = Path(sys.executable).with_name("hertzfix")


def load():
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def cli(*args):
    t = time.perf_counter()
    proc = subprocess.run([str(HERTZFIX), *map(str, args)], capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"hertzfix {' '.join(map(str, args))}: exit {proc.returncode}: "
                           f"{proc.stderr.strip()}")
    return wall


def _ceiling_work(n):
    """A fixed numpy workload like the search's (batched 6x6 eigenvalues): seconds it took."""
    import numpy as np

    t = time.perf_counter()
    rng = np.random.default_rng(0)
    a = rng.random((64, 6, 6))
    a = a + np.swapaxes(a, 1, 2)
    for _ in range(n):
        np.linalg.eigvalsh(a)
    return time.perf_counter() - t


def ceiling(jobs, repeats, n=20000):
    """The machine's own speed-up on perfectly parallel work: ``jobs`` copies of a workload one
    after the other against at once in ``jobs`` processes (median of ``repeats``): what the
    cores the other processes leave free allow, measured beside the plans."""
    from concurrent.futures import ProcessPoolExecutor

    ratios = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(jobs):
            _ceiling_work(n)
        serial = time.perf_counter() - t
        t = time.perf_counter()
        with ProcessPoolExecutor(jobs) as pool:
            list(pool.map(_ceiling_work, [n] * jobs))
        ratios.append(serial / (time.perf_counter() - t))
    return {"jobs": jobs, "repeats": repeats, "speedups": ratios,
            "median": statistics.median(ratios)}


def serial_start(repeats):
    """Seconds a fresh interpreter takes to import the command and the planners (median of
    ``repeats`` subprocesses): the start of ``hertzfix plan``, before any second process
    exists, the same with any ``--jobs``."""
    code = "import hertzfix.app.cli, hertzfix.planners.api"
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        walls.append(time.perf_counter() - t)
    return statistics.median(walls)


def allowed_speedup(serial_wall, start, ceiling_x):
    """The whole command's speed-up that a machine ceiling allows (Amdahl): its first ``start``
    seconds run in one process, the rest of the serial wall ``serial_wall`` at ``ceiling_x``."""
    return serial_wall / (start + (serial_wall - start) / ceiling_x)


def plan_speedup(part, restarts, jobs, repeats, candidates, tmp, quick=False):
    """(a): see the module docstring. Each pair of runs follows a measurement of the machine's
    ceiling (:func:`ceiling`, once): the load on a shared machine moves within minutes."""
    common = ["--restarts", restarts, "--candidates", candidates, "--time-limit", 3600,
              "--quiet", "--force"]
    runs = {1: [], jobs: []}
    plans = {}
    pairs = []
    for _ in range(repeats):
        pair_ceiling = ceiling(jobs, 1, 2000 if quick else 20000)["median"]
        for n in (1, jobs):
            out = Path(tmp) / f"plan_jobs{n}"
            wall = cli("plan", part, "--out", out, "--jobs", n, *common)
            data = json.loads((out / "plan.json").read_text())
            runs[n].append({"wall_s": wall, "search_s": data["timings"]["search"],
                            "jobs": data["search"]["jobs"]})
            plans[n] = data
        pairs.append({"ceiling": pair_ceiling,
                      "speedup_wall": runs[1][-1]["wall_s"] / runs[jobs][-1]["wall_s"]})
    med = {n: {k: statistics.median(r[k] for r in runs[n]) for k in ("wall_s", "search_s")}
           for n in runs}
    start = serial_start(1 if quick else 5)
    pair_ceilings = statistics.median(p["ceiling"] for p in pairs)
    same = ([c["point"] for c in plans[1]["grasp"]["contacts"]]
            == [c["point"] for c in plans[jobs]["grasp"]["contacts"]]
            and plans[1]["search"]["spread"]["restarts"]
            == plans[jobs]["search"]["spread"]["restarts"])
    return {"part": str(part), "restarts": restarts, "candidates": candidates, "jobs": jobs,
            "repeats": repeats, "runs": {str(n): r for n, r in runs.items()},
            "median": {str(n): v for n, v in med.items()},
            "speedup_wall": med[1]["wall_s"] / med[jobs]["wall_s"],
            "speedup_search": med[1]["search_s"] / med[jobs]["search_s"],
            "pairs": pairs, "pair_ceiling_median": pair_ceilings, "start_s": start,
            "allowed_speedup_wall": allowed_speedup(med[1]["wall_s"], start, pair_ceilings),
            "same_plan": same, "search_quality": plans[1]["quality"]["search_screened"]}


def quality_at_limit(part, limit, jobs, candidates, tmp, repeats):
    """(c): see the module docstring."""
    runs = {1: [], jobs: []}
    for _ in range(repeats):
        for n in (1, jobs):
            out = Path(tmp) / f"limit_jobs{n}"
            wall = cli("plan", part, "--out", out, "--jobs", n, "--restarts", 1000,
                       "--candidates", candidates, "--time-limit", limit, "--quiet", "--force")
            data = json.loads((out / "plan.json").read_text())
            runs[n].append({"wall_s": wall, "search_quality": data["quality"]["search_screened"],
                            "final_quality": data["quality"]["value"],
                            "restarts_run": len(data["search"]["spread"]["restarts"])})
    med = {str(n): {k: statistics.median(r[k] for r in v)
                    for k in ("wall_s", "search_quality", "final_quality", "restarts_run")}
           for n, v in runs.items()}
    return {"part": str(part), "time_limit": limit, "candidates": candidates, "jobs": jobs,
            "repeats": repeats, "runs": {str(n): r for n, r in runs.items()}, "median": med}


def batch_speedup(copies, jobs, candidates, tmp):
    """(b): see the module docstring."""
    lib = Path(tmp) / "lib"
    lib.mkdir()
    for k in range(copies):
        name = ("l_bracket", "shaft_flat", "housing")[k % 3]
        shutil.copy(PARTS / f"{name}.stl", lib / f"{name}_{k}.stl")
    walls = {}
    for n in (1, jobs):
        walls[n] = cli("plan-batch", lib, "--out", Path(tmp) / f"batch{n}", "--workers", n,
                       "--candidates", candidates, "--restarts", 2, "--time-limit", 3600,
                       "--quiet")
    return {"parts": copies, "workers": jobs, "candidates": candidates,
            "wall_s": {str(n): w for n, w in walls.items()},
            "speedup": walls[1] / walls[jobs]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default=str(PARTS / "l_bracket.stl"))
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--candidates", type=int, default=1500)
    ap.add_argument("--batch-parts", type=int, default=4)
    ap.add_argument("--batch-candidates", type=int, default=500)
    ap.add_argument("--skip-batch", action="store_true", help="no (b)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="(c): the limit, s")
    ap.add_argument("--skip-limit", action="store_true", help="no (c)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="tiny run for smoke tests")
    a = ap.parse_args(argv)
    if a.quick:
        a.restarts, a.repeats, a.candidates, a.batch_parts, a.batch_candidates = 2, 1, 150, 2, 150
        a.time_limit = 4.0
    res = {"cpus": os.cpu_count(), "load_average_start": load()}
    with tempfile.TemporaryDirectory() as tmp:
        res["ceiling"] = ceiling(a.jobs, a.repeats, 2000 if a.quick else 20000)
        res["plan"] = plan_speedup(a.part, a.restarts, a.jobs, a.repeats, a.candidates, tmp,
                                   a.quick)
        if not a.skip_limit:
            res["limit"] = quality_at_limit(a.part, a.time_limit, a.jobs, a.candidates, tmp,
                                            a.repeats)
        if not a.skip_batch:
            res["batch"] = batch_speedup(a.batch_parts, a.jobs, a.batch_candidates, tmp)
    res["load_average_end"] = load()
    if a.json:
        print(json.dumps(res))
        return res
    p, b = res["plan"], res.get("batch")
    print(f"{res['cpus']} CPUs; load average at start {res['load_average_start']}, at end "
          f"{res['load_average_end']}")
    c = res["ceiling"]
    print(f"machine ceiling: {c['jobs']} copies of a batched-eigvalsh workload at once vs one "
          f"after the other: {c['median']:.2f}x (median of {c['repeats']}: "
          + ", ".join(f"{x:.2f}" for x in c["speedups"]) + ")")
    print(f"(a) hertzfix plan {Path(p['part']).name}, {p['restarts']} restarts, "
          f"{p['candidates']} candidates, median of {p['repeats']}:")
    for n, v in p["median"].items():
        print(f"    --jobs {n}: wall {v['wall_s']:7.2f} s, search {v['search_s']:7.2f} s")
    print(f"    speed-up: search {p['speedup_search']:.2f}x, whole command "
          f"{p['speedup_wall']:.2f}x; same plan: {'yes' if p['same_plan'] else 'NO'}")
    print("    pairs (whole command, and the machine's ceiling measured just before): "
          + ", ".join(f"{q['speedup_wall']:.2f}x/{q['ceiling']:.2f}x" for q in p["pairs"]))
    print(f"    what the ceiling allows: {p['allowed_speedup_wall']:.2f}x (the pairs' median "
          f"ceiling {p['pair_ceiling_median']:.2f}x; the command's first {p['start_s']:.2f} s, "
          "the interpreter and the imports, run in one process whatever --jobs)")
    lim = res.get("limit")
    if lim is not None:
        print(f"(c) hertzfix plan {Path(lim['part']).name} --time-limit {lim['time_limit']:g} "
              f"(1000 restarts asked, {lim['candidates']} candidates), median of "
              f"{lim['repeats']}:")
        for n, v in lim["median"].items():
            print(f"    --jobs {n}: wall {v['wall_s']:6.2f} s, {v['restarts_run']:g} restarts, "
                  f"search {v['search_quality']:.5g} Hz, final {v['final_quality']:.5g} Hz")
    if b is None:
        return res
    print(f"(b) hertzfix plan-batch, {b['parts']} parts: --workers 1 {b['wall_s']['1']:.1f} s, "
          f"--workers {b['workers']} {b['wall_s'][str(b['workers'])]:.1f} s, speed-up "
          f"{b['speedup']:.2f}x")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
