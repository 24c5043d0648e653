"""Benchmark: what planning with the classic models costs, on the example parts.

Each example part is planned three times with the same candidates, seed, restarts and time
limit, changing only the search model (planners/problem.py MODELS):

- ``linear``: classic linear springs matched at the nominal preload (the usual practice),
- ``first-order``: Hertz stiffness without the curvature (second-order) terms,
- ``hertz``: full Hertz with curvature (hertzfix's default).

The search model only steers the search: the final preload and analysis of every plan use full
Hertz with curvature, so the finished plans' lowest natural frequencies compare fairly. The loss
of a model is 100 (1 - f_model / f_hertz) percent. A negative loss (a classic plan better than
the hertz plan) can happen: the search is a heuristic under a time limit, and the restart spread
of each plan (worst/best restart, in its own search model) is printed as a gauge of that noise.

    python benchmarks/bench_classic.py [--time-limit 20] [--restarts 4] [--seeds 1] [--json]
                                       [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from hertzfix.geometry.part import load_part
from hertzfix.planners.api import plan_part

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planner import NAMES, PARTS, settings  # noqa: E402

MODELS = ("linear", "first-order", "hertz")


def plan_row(part, model, seed, candidates, restarts, time_limit):
    r = plan_part(part, settings(model=model, seed=seed, candidates=candidates,
                                 restarts=restarts, time_limit=time_limit))
    finite = [q for q in r.restarts if np.isfinite(q) and q > 0]
    spread = min(finite) / max(finite) if finite else None
    return {"model": model, "seed": seed, "quality": float(r.quality),
            "search_quality": float(r.search_quality), "restart_spread": spread,
            "stable": bool(r.finished.analysis.stable),
            "seconds": float(r.timings["total"]), "cut_by_time_limit": bool(r.cut_by_time_limit)}


def part_rows(name, seeds, candidates, restarts, time_limit):
    part = load_part(PARTS / f"{name}.stl")
    out = []
    for seed in range(seeds):
        rows = {m: plan_row(part, m, seed, candidates, restarts, time_limit) for m in MODELS}
        ref = rows["hertz"]["quality"]
        for row in rows.values():
            row["loss_percent"] = 100.0 * (1.0 - row["quality"] / ref) if ref > 0 else None
        out.append({"part": name, "seed": seed, "hertz_hz": ref, "models": rows})
    return out


def summarize(rows):
    """Per part and model: the median loss over seeds."""
    out = {}
    for name in dict.fromkeys(r["part"] for r in rows):
        mine = [r for r in rows if r["part"] == name]
        out[name] = {m: float(np.median([r["models"][m]["loss_percent"] for r in mine]))
                     for m in MODELS}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--candidates", type=int, default=1500)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--parts", default=",".join(NAMES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="300 candidates, 1 restart, 3 s")
    a = ap.parse_args(argv)
    if a.quick:
        a.time_limit, a.restarts, a.candidates, a.seeds = 3.0, 1, 300, 1
    rows = [r for n in a.parts.split(",")
            for r in part_rows(n, a.seeds, a.candidates, a.restarts, a.time_limit)]
    res = {"config": {"time_limit": a.time_limit, "restarts": a.restarts,
                      "candidates": a.candidates, "seeds": a.seeds},
           "rows": rows, "median_loss_percent": summarize(rows)}
    if a.json:
        print(json.dumps(res))
        return res
    print(f"lowest natural frequency of the finished plan (full Hertz), {a.candidates} "
          f"candidates, {a.restarts} restarts, {a.time_limit:g} s")
    print(f"  {'part':<11} {'seed':>4} " + " ".join(f"{m + ' Hz':>15} {'loss %':>7}"
                                                   for m in MODELS))
    for r in rows:
        cells = " ".join(f"{r['models'][m]['quality']:15.5g} {r['models'][m]['loss_percent']:7.2f}"
                         for m in MODELS)
        print(f"  {r['part']:<11} {r['seed']:>4} {cells}")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
