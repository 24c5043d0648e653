"""Planner benchmark: a large part end to end, the exhaustive optimum on small sets, and the
planner against random search.

    python benchmarks/bench_planner.py            # the full run (~10 min on 2 cores)
    python benchmarks/bench_planner.py --json     # the same as JSON
    python benchmarks/bench_planner.py --quick    # a smoke test (seconds)

(a) large part: l_bracket.stl subdivided to about 100,000 faces (trimesh ``subdivide_to_size``,
    written to a temp dir), a 7-contact plan by ``plan_part`` with a 30 s time limit: wall time
    per stage, and the search's quality against a 10x longer multistart (10x the restarts and
    10x the search time, on the same candidates; both in the screening model).
(b) exhaustive: candidate subsets of 16 (C(16, 7) = 11,440 sets) on the three example parts,
    each planting one random feasible full-rank 7-set among random others (random subsets of a
    prismatic part rarely hold one); the fraction of instances where "swap" reaches the
    exhaustive optimum (relative 1e-9).
(c) versus random: "swap" and "random" with the same search time on each example part's full
    candidate set; the ratio of their qualities, median over seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

from hertzfix.geometry.part import load_part
from hertzfix.materials import parse_material
from hertzfix.planners import PlanSettings, build_problem, get_planner
from hertzfix.planners.api import plan_part
from hertzfix.planners.base import Evaluator, Trace
from hertzfix.planners.evaluate import _null_space

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"
NAMES = ("l_bracket", "shaft_flat", "housing")


def settings(**kw) -> PlanSettings:
    base = dict(contacts=7, tip_radius=5e-3, tip_material=parse_material("steel"),
                part_material=parse_material("aluminium-6061"))
    base.update(kw)
    return PlanSettings(**base)


def search(problem, planner, seed=0, deadline=None):
    ev = Evaluator(problem, Trace(), deadline=deadline)
    t = time.perf_counter()
    plan = get_planner(planner).plan(problem, ev, np.random.default_rng(seed))
    return plan, time.perf_counter() - t


def large_part(faces_target, time_limit, factor, seed=0):
    """(a): see the module docstring."""
    mesh = trimesh.load(PARTS / "l_bracket.stl")
    size = 2.8 * np.sqrt(95_838 / faces_target)     # 2.8 mm gives 95,838 faces
    big = mesh.subdivide_to_size(size)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "l_bracket_fine.stl"
        big.export(path)
        t = time.perf_counter()
        result = plan_part(path, settings(time_limit=time_limit, seed=seed))
        wall = time.perf_counter() - t
    p = result.problem
    s = p.settings
    longer = replace(p, settings=replace(s, restarts=factor * s.restarts))
    ref, ref_seconds = search(longer, "swap", seed=seed + 1,
                              deadline=factor * result.timings["search"])
    return {"faces": int(len(p.part.mesh.faces)), "candidates": int(len(p.terms)),
            "wall": wall, "timings": result.timings,
            "search_quality": result.search_quality, "final_quality": result.quality,
            "reference_quality": ref.quality, "reference_seconds": ref_seconds,
            "reference_restarts": len(ref.restarts), "factor": factor,
            "ratio": result.search_quality / ref.quality,
            "cut_by_time_limit": result.cut_by_time_limit}


def small_instances(problem, size, count, seed):
    """Candidate subsets with a planted feasible full-rank set (see the module docstring)."""
    rng = np.random.default_rng(seed)
    ev = Evaluator(problem)
    n = len(problem.terms)
    out = []
    for _ in range(50 * count):
        sets = np.sort(np.argpartition(rng.random((2048, n)), 7, axis=1)[:, :7], axis=1)
        good = np.flatnonzero(_null_space(problem.terms.G[sets])[1] & (ev(sets) > 0))
        if len(good) == 0:
            continue
        planted = sets[rng.choice(good)]
        others = rng.choice(np.setdiff1d(np.arange(n), planted), size - 7, replace=False)
        idx = np.sort(np.concatenate([planted, others]))
        out.append(replace(problem, terms=problem.terms.take(idx),
                           candidates=problem.candidates.select(idx)))
        if len(out) == count:
            break
    return out


def exhaustive(count, size):
    """(b): see the module docstring."""
    rows = []
    for name in NAMES:
        problem = build_problem(load_part(PARTS / f"{name}.stl"), settings(candidates=150))
        for k, small in enumerate(small_instances(problem, size, count, seed=k_seed(name))):
            best, t_ex = search(small, "exhaustive")
            plan, t_sw = search(small, "swap", seed=k)
            rows.append({"part": name, "instance": k, "exhaustive": best.quality,
                         "swap": plan.quality, "exhaustive_seconds": t_ex, "swap_seconds": t_sw,
                         "found": bool(abs(plan.quality - best.quality)
                                       <= 1e-9 * abs(best.quality))})
    found = float(np.mean([r["found"] for r in rows])) if rows else 0.0
    return {"instances": rows, "size": size, "found_fraction": found}


def k_seed(name):
    return NAMES.index(name) + 1


def versus_random(seconds, seeds):
    """(c): see the module docstring."""
    rows = []
    for name in NAMES:
        problem = build_problem(load_part(PARTS / f"{name}.stl"), settings())
        ratios, qs, qr = [], [], []
        for seed in range(seeds):
            swap, t = search(problem, "swap", seed=seed, deadline=seconds)
            rand, _ = search(problem, "random", seed=seed, deadline=max(t, 0.1))
            qs.append(swap.quality)
            qr.append(rand.quality)
            ratios.append(swap.quality / rand.quality if rand.quality > 0 else float("inf"))
        rows.append({"part": name, "candidates": int(len(problem.terms)), "seconds": seconds,
                     "swap": float(np.median(qs)), "random": float(np.median(qr)),
                     "ratio": float(np.median(ratios)), "seeds": seeds})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small smoke run")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    args = ap.parse_args(argv)
    if args.quick:
        cfg = dict(faces=8_000, time_limit=4.0, factor=2, count=1, size=12, seconds=0.5, seeds=1)
    else:
        cfg = dict(faces=100_000, time_limit=30.0, factor=10, count=20, size=16, seconds=10.0,
                   seeds=3)
    out = {"config": cfg,
           "large_part": large_part(cfg["faces"], cfg["time_limit"], cfg["factor"]),
           "exhaustive": exhaustive(cfg["count"], cfg["size"]),
           "versus_random": versus_random(cfg["seconds"], cfg["seeds"])}
    if args.json:
        print(json.dumps(out, indent=2, default=float))
        return 0
    a = out["large_part"]
    print(f"(a) large part: {a['faces']} faces, {a['candidates']} candidates, time limit "
          f"{cfg['time_limit']:.0f} s")
    print(f"    {'stage':<22} {'seconds':>8}")
    for k, v in a["timings"].items():
        print(f"    {k:<22} {v:8.2f}")
    print(f"    {'wall (plan_part)':<22} {a['wall']:8.2f}")
    print(f"    search quality {a['search_quality']:.5g} Hz, final {a['final_quality']:.5g} Hz; "
          f"{a['factor']}x longer multistart ({a['reference_restarts']} restarts, "
          f"{a['reference_seconds']:.0f} s): {a['reference_quality']:.5g} Hz; "
          f"ratio {a['ratio']:.4f}")
    e = out["exhaustive"]
    print(f"\n(b) exhaustive optimum on {len(e['instances'])} subsets of {e['size']} candidates: "
          f"found in {100 * e['found_fraction']:.1f}%")
    print(f"    {'part':<11} {'found':>7} {'median swap s':>14} {'median exh. s':>14}")
    for name in NAMES:
        rows = [r for r in e["instances"] if r["part"] == name]
        if rows:
            print(f"    {name:<11} {sum(r['found'] for r in rows):>3}/{len(rows):<3} "
                  f"{np.median([r['swap_seconds'] for r in rows]):14.3f} "
                  f"{np.median([r['exhaustive_seconds'] for r in rows]):14.3f}")
    print(f"\n(c) swap against random search, {cfg['seconds']:.3g} s each, median of "
          f"{cfg['seeds']} seeds")
    print(f"    {'part':<11} {'candidates':>10} {'swap Hz':>10} {'random Hz':>10} {'ratio':>7}")
    for r in out["versus_random"]:
        print(f"    {r['part']:<11} {r['candidates']:>10} {r['swap']:10.5g} {r['random']:10.5g} "
              f"{r['ratio']:7.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
