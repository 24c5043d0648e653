"""Benchmark: planner quality against wall time (anytime curves) on the example parts.

For each example part one Problem is built (same candidates and settings for every planner);
each planner ("swap", "greedy", "random") then searches it with the same seed and a wall-time
budget, and its trace gives the best quality found so far (screening model, lowest natural
frequency in Hz) against time. "swap" gets an unlimited number of restarts so that it uses the
whole budget; "greedy" is one deterministic pass (its curve is flat once it stops; when the
greedy log-det set admits no equilibrium preload it has no curve and its quality is null).

The ratio planner / random at equal time is read off the curves at a few checkpoints.

The exhaustive optimum over the full candidate set is out of reach (C(1500, 7) ~ 1e18 sets), so
it is computed on a small subset: ``--subset`` candidates (default 20, C(20, 7) = 77,520 sets)
holding one planted feasible full-rank set among random others (as bench_planner.py does:
random subsets of a prismatic part rarely hold a feasible set). Each planner then searches that
subset with a short budget and is compared to the exact optimum there.

    python benchmarks/bench_anytime.py [--seconds 20] [--subset 20] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hertzfix.part import load_part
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
            "curves": curves, "ratio_to_random": ratios, "exhaustive_subset": ex}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="budget per planner and part")
    ap.add_argument("--subset", type=int, default=20, help="candidates for the exhaustive run")
    ap.add_argument("--candidates", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--parts", default=",".join(NAMES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="1 s budgets, 300 candidates")
    a = ap.parse_args(argv)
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
        ex = r["exhaustive_subset"]
        if "optimum" in ex:
            print(f"  exhaustive on {ex['size']} candidates: {ex['optimum']:.5g} Hz; "
                  + ", ".join(f"{p} {ex[p + '_over_optimum'] or float('nan'):.4f}"
                              for p in PLANNERS))
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
