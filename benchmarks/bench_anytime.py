"""Benchmark: planner quality against wall time (anytime curves) on the example parts.

For each example part one Problem is built (same candidates and settings for every planner);
each planner ("swap", "greedy", "random") then searches it with the same seed and a wall-time
budget, and its trace gives the best quality found so far (screening model, lowest natural
frequency in Hz) against time. "swap" gets an unlimited number of restarts so that it uses the
whole budget; "greedy" is one deterministic pass (its curve is flat once it stops; when the
greedy log-det set admits no equilibrium preload it has no curve and its quality is null).

The ratio planner / random at equal time is read off the curves at a few checkpoints; the
ratio at equal numbers of evaluations (random sampling given exactly as many screened sets as
the planner used, independent of the machine's load) is ``ratio_at_equal_evaluations``.

The exhaustive optimum over the full candidate set is out of reach (C(1500, 7) ~ 1e18 sets), so
it is computed on a small subset: ``--subset`` candidates (default 20, C(20, 7) = 77,520 sets)
holding one planted feasible full-rank set among random others (as bench_planner.py does:
random subsets of a prismatic part rarely hold a feasible set). Each planner then searches that
subset with a short budget and is compared to the exact optimum there.

    python benchmarks/bench_anytime.py [--seconds 20] [--subset 20] [--json] [--quick]

``--large``: instead, the anytime curve of the whole ``hertzfix plan`` pipeline on the ~96k-face
bracket of bench_planner.py (l_bracket.stl subdivided): plan_part with the CLI's time reserves at
each of ``--limits`` (default 2, 3, 5, 10 s; restarts on all cores, ``--jobs``), its screened
search quality against a 10x multistart on the same candidates (10x the restarts, no time
limit), and the best-so-far curve of each run against the time since plan_part started; then
the command itself at each limit (a subprocess: its wall time from process start to exit, with
the imports and the pictures, its quality, and whether it warned that it ran over).

    python benchmarks/bench_anytime.py --large [--limits 2,3,5,10] [--jobs N] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hertzfix.geometry.part import load_part
from hertzfix.planners import build_problem, get_planner
from hertzfix.planners.base import Evaluator, Trace
from hertzfix.planners.evaluate import INFEASIBLE

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planner import NAMES, PARTS, settings, small_instances  # noqa: E402

PLANNERS = ("swap", "greedy", "random")
CHECKPOINTS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)


def best_so_far(trace: Trace) -> tuple[list[float], list[float]]:
    """Times (s) and best quality found so far across all of a trace's labels (restarts)."""
    ts, qs, top = [], [], -np.inf
    for t, _label, q in trace.events:
        if q > top:
            top = q
            ts.append(float(t))
            qs.append(float(q))
    return ts, qs


def value_at(ts, qs, t) -> float | None:
    """The best-so-far value at time t (None before the first feasible set)."""
    i = int(np.searchsorted(ts, t, side="right")) - 1
    return qs[i] if i >= 0 else None


def run_planner(problem, name, seed, seconds):
    if name == "swap":
        problem = replace(problem, settings=replace(problem.settings, restarts=10**6))
    trace = Trace()
    ev = Evaluator(problem, trace, deadline=seconds)
    plan = get_planner(name).plan(problem, ev, np.random.default_rng(seed))
    wall = trace.elapsed()
    ts, qs = best_so_far(trace)
    feasible = plan.indices is not None and plan.quality > INFEASIBLE
    return {"planner": name, "feasible": bool(feasible),
            "quality": float(plan.quality) if feasible else None, "seconds": wall,
            "evaluations": int(trace.evaluations), "times": ts, "best": qs}


def random_at_evaluations(problem, seed, evaluations) -> float | None:
    """Best quality random sampling finds in exactly ``evaluations`` screened sets (None: none
    feasible)."""
    ev = Evaluator(problem, Trace(), max_evaluations=max(int(evaluations), 1))
    plan = get_planner("random").plan(problem, ev, np.random.default_rng(seed))
    ok = plan.indices is not None and plan.quality > INFEASIBLE
    return float(plan.quality) if ok else None


def part_run(name, seconds, seed, candidates, subset, subset_seconds):
    t = time.perf_counter()
    problem = build_problem(load_part(PARTS / f"{name}.stl"),
                            settings(candidates=candidates, seed=seed))
    build_s = time.perf_counter() - t
    curves = {p: run_planner(problem, p, seed, seconds) for p in PLANNERS}
    marks = [c for c in CHECKPOINTS if c <= seconds] or [seconds]
    ratios = {}
    for p in ("swap", "greedy"):
        row = {}
        for c in marks:
            a = value_at(curves[p]["times"], curves[p]["best"], c)
            r = value_at(curves["random"]["times"], curves["random"]["best"], c)
            row[str(c)] = a / r if a is not None and r is not None and r > 0 else None
        ratios[p] = row
    equal = {}
    for p in ("swap", "greedy"):
        q, n = curves[p]["quality"], curves[p]["evaluations"]
        r = random_at_evaluations(problem, seed, n) if q is not None else None
        equal[p] = {"evaluations": n, "random_quality": r,
                    "ratio": q / r if q is not None and r is not None and r > 0 else None}
    ex = {"size": subset}
    small = small_instances(problem, subset, 1, seed=NAMES.index(name) + 1)
    if small:
        sp = small[0]
        ev = Evaluator(sp, Trace())
        t = time.perf_counter()
        opt = get_planner("exhaustive").plan(sp, ev, np.random.default_rng(seed))
        ex.update(optimum=float(opt.quality), seconds=time.perf_counter() - t,
                  sets=int(ev.trace.evaluations))
        for p in PLANNERS:
            r = run_planner(sp, p, seed, subset_seconds)
            ex[p] = r["quality"]
            ex[f"{p}_over_optimum"] = (r["quality"] / opt.quality
                                       if r["quality"] is not None and opt.quality > 0 else None)
    return {"part": name, "candidates": int(len(problem.terms)), "build_seconds": build_s,
            "curves": curves, "ratio_to_random": ratios, "ratio_at_equal_evaluations": equal,
            "exhaustive_subset": ex}


def fine_bracket(faces_target, folder):
    """l_bracket.stl subdivided to about ``faces_target`` faces, written to ``folder``."""
    import trimesh

    mesh = trimesh.load(PARTS / "l_bracket.stl")
    big = mesh.subdivide_to_size(2.8 * np.sqrt(95_838 / faces_target))  # 2.8 mm: 95,838 faces
    path = Path(folder) / "l_bracket_fine.stl"
    big.export(path)
    return path


def command_run(path, limit, seed, jobs, tmp):
    """``hertzfix plan PATH --time-limit LIMIT`` as a subprocess: its wall time (process start
    to exit: imports, preparation, search, final stages, pictures), the search quality, and
    whether it warned that it ran over the limit."""
    import subprocess

    out = Path(tmp) / f"cmd_{limit:g}"
    cmd = [str(Path(sys.executable).with_name("hertzfix")), "plan", str(path), "--out", str(out),
           "--time-limit", str(limit), "--seed", str(seed), "--quiet", "--force"]
    if jobs is not None:
        cmd += ["--jobs", str(jobs)]
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr.strip()}")
    data = json.loads((out / "plan.json").read_text())
    return {"wall_s": wall, "search_quality": data["quality"]["search_screened"],
            "final_quality": data["quality"]["value"],
            "warned_over_limit": "over --time-limit" in proc.stderr}


def large_anytime(faces, limits, factor=10, seed=0, jobs=None):
    """--large: see the module docstring."""
    import os
    import tempfile

    from hertzfix.app.cli import render_reserve
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.parallel import resolve_jobs

    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        path = fine_bracket(faces, tmp)
        for limit in limits:
            t0 = time.perf_counter()
            res = plan_part(path, settings(time_limit=limit, seed=seed, jobs=jobs), started=t0,
                            reserve=lambda p, slow: render_reserve(
                                len(p.mesh.faces), resolve_jobs(jobs, 4) > 1, slow))
            offset = res.timings["load"] + res.timings["candidates"]
            ts, qs = best_so_far(res.trace)
            runs.append({"time_limit": limit, "search_quality": res.search_quality,
                         "final_quality": res.quality, "timings": res.timings,
                         "cut_by_time_limit": res.cut_by_time_limit,
                         "restarts_run": len(res.restarts),
                         "times_since_start": [offset + t for t in ts], "best": qs})
        for r in runs:                # the same limits through the command (imports, pictures)
            r["command"] = command_run(path, r["time_limit"], seed, jobs, tmp)
        problem = res.problem
    s = problem.settings
    longer = replace(problem, settings=replace(s, restarts=factor * s.restarts, jobs=jobs))
    trace = Trace()
    t = time.perf_counter()
    from hertzfix.planners.parallel import plan_search

    ref = plan_search(longer, Evaluator(longer, trace), np.random.default_rng(seed + 1))
    ref_s = time.perf_counter() - t
    for r in runs:
        r["ratio"] = r["search_quality"] / ref.quality
        r["command"]["ratio"] = r["command"]["search_quality"] / ref.quality
    return {"faces": int(len(problem.part.mesh.faces)), "candidates": int(len(problem.terms)),
            "jobs": resolve_jobs(jobs, s.restarts), "factor": factor,
            "reference_quality": float(ref.quality), "reference_seconds": ref_s,
            "reference_restarts": len(ref.restarts), "runs": runs,
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def print_large(r):
    print(f"{r['faces']} faces, {r['candidates']} candidates, {r['jobs']} jobs; reference: "
          f"{r['factor']}x multistart ({r['reference_restarts']} restarts, "
          f"{r['reference_seconds']:.0f} s) {r['reference_quality']:.5g} Hz; load average "
          f"{r['load_average']}")
    print(f"  {'limit s':>7} {'wall s':>7} {'search s':>8} {'restarts':>8} {'search Hz':>10} "
          f"{'x reference':>11}")
    for x in r["runs"]:
        print(f"  {x['time_limit']:7.3g} {x['timings']['total']:7.2f} "
              f"{x['timings']['search']:8.2f} {x['restarts_run']:8d} "
              f"{x['search_quality']:10.5g} {x['ratio']:11.4f}")
    for x in r["runs"]:
        c = x["command"]
        print(f"  hertzfix plan --time-limit {x['time_limit']:g}: {c['wall_s']:.2f} s wall, "
              f"search {c['search_quality']:.5g} Hz ({c['ratio']:.4f} of the reference)"
              + ("; warned it ran over the limit" if c["warned_over_limit"] else ""))
    for x in r["runs"]:
        pts = ", ".join(f"{t:.2f} s {q:.5g}" for t, q in
                        zip(x["times_since_start"], x["best"], strict=True))
        print(f"  curve at --time-limit {x['time_limit']:g} (time since start, best Hz): {pts}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--large", action="store_true", help="the 96k-face bracket, whole pipeline")
    ap.add_argument("--limits", default="2,3,5,10", help="--large: time limits, s")
    ap.add_argument("--faces", type=int, default=100_000, help="--large: target faces")
    ap.add_argument("--jobs", type=int, default=None, help="--large: processes (all cores)")
    ap.add_argument("--seconds", type=float, default=20.0, help="budget per planner and part")
    ap.add_argument("--subset", type=int, default=20, help="candidates for the exhaustive run")
    ap.add_argument("--candidates", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--parts", default=",".join(NAMES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="1 s budgets, 300 candidates")
    a = ap.parse_args(argv)
    if a.large:
        limits = (2.0, 4.0) if a.quick else tuple(float(x) for x in a.limits.split(","))
        res = large_anytime(8_000 if a.quick else a.faces, limits, factor=2 if a.quick else 10,
                            seed=a.seed, jobs=a.jobs)
        print(json.dumps(res)) if a.json else print_large(res)
        return res
    if a.quick:
        a.seconds, a.subset, a.candidates = 1.0, 12, 300
    subset_seconds = min(2.0, a.seconds)
    rows = [part_run(n, a.seconds, a.seed, a.candidates, a.subset, subset_seconds)
            for n in a.parts.split(",")]
    res = {"seconds": a.seconds, "seed": a.seed, "subset_seconds": subset_seconds,
           "planners": list(PLANNERS), "parts": rows}
    if a.json:
        print(json.dumps(res))
        return res
    for r in rows:
        print(f"{r['part']}: {r['candidates']} candidates, {a.seconds:g} s per planner")
        for p in PLANNERS:
            c = r["curves"][p]
            q = f"{c['quality']:10.5g}" if c["feasible"] else "infeasible"
            print(f"  {p:<7} {q:>10} Hz after {c['seconds']:6.2f} s, "
                  f"{c['evaluations']} sets")
        for p, row in r["ratio_to_random"].items():
            cells = "  ".join(f"{k}s {v:.3f}" if v else f"{k}s -" for k, v in row.items())
            print(f"  {p}/random: {cells}")
        for p, e in r["ratio_at_equal_evaluations"].items():
            ratio = f"{e['ratio']:.3f}" if e["ratio"] else "-"
            print(f"  {p}/random at {e['evaluations']} sets each: {ratio}")
        ex = r["exhaustive_subset"]
        if "optimum" in ex:
            print(f"  exhaustive on {ex['size']} candidates: {ex['optimum']:.5g} Hz; "
                  + ", ".join(f"{p} {ex[p + '_over_optimum'] or float('nan'):.4f}"
                              for p in PLANNERS))
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
