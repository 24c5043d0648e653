"""The fixture under load (issue 12): analysis time of 10 load cases, and planning with loads.

1. ``analyze --loads`` work (nonlinear equilibrium of every case, lift-off and stress
   multipliers, linear comparison, locating errors) for the example grasps — block_321 (12 flat
   contacts), shaft_vblock (8, cylinders and flats) — and a 7-contact plan of the L-bracket
   (mesh curvatures: tori), each with 10 seeded load cases (forces of 0.1–1.5 times the mean
   preload at random points of the part's box, random torques, one gravity case). Target:
   <= 0.5 s per grasp (median of repeats).
2. ``plan`` of the L-bracket (7 contacts) with the 3 cases of examples/loads/l_bracket_drilling
   against the same plan without loads (same seed, candidates and restarts, a time limit the
   search does not reach): wall time and quality. Target: with loads <= 2x without.

    python benchmarks/bench_loads.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.loads import (
    analyze_loads,
    contact_force_limits,
    load_loads_dict,
    loads_from_dict,
)
from hertzfix.mechanics.locating import locating_report

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"
TARGET_ANALYSIS_S = 0.5
TARGET_PLAN_RATIO = 2.0


def random_cases(grasp, n, rng):
    """n load cases for a grasp: n − 1 point forces (+ torques) and one gravity case.

    For a grasp that leaves a motion ξ free (wrench matrix of rank 5, the shaft in its
    frictionless V-block spins about its axis) the torque is corrected so that no case pushes
    along ξ: such a case has no equilibrium at all (the analysis reports it as not held, fast).
    """
    G = np.array([-np.concatenate([n, np.cross(p - grasp.origin, n)])
                  for p, n in zip(grasp.points, grasp.normals, strict=True)])
    _, sv, Vt = np.linalg.svd(G)
    free = Vt[-1] if sv[-1] < 1e-9 * sv[0] else None
    lo, hi = grasp.points.min(axis=0), grasp.points.max(axis=0)
    f0 = float(np.nanmean(grasp.forces)) if np.any(np.isfinite(grasp.forces)) else 10.0
    size = float(np.linalg.norm(hi - lo))
    cases = []
    for i in range(n - 1):
        d = rng.normal(size=3)
        F = d / np.linalg.norm(d) * f0 * rng.uniform(0.1, 1.5)
        p = rng.uniform(lo, hi)
        T = rng.normal(size=3) * 0.05 * f0 * size
        if free is not None and np.linalg.norm(free[3:]) > 1e-9:
            w = np.concatenate([F, np.cross(p - grasp.origin, F) + T])
            T = T - (free @ w) * free[3:] / (free[3:] @ free[3:])
        cases.append({"name": f"c{i}", "force": F.tolist(), "point": p.tolist(),
                      "torque": T.tolist()})
    cases.append({"name": "weight", "gravity": [0.0, 0.0, -9.81]})
    pts = {"p0": rng.uniform(lo, hi).tolist(), "p1": rng.uniform(lo, hi).tolist()}
    return loads_from_dict({"format": "hertzfix.loads/1", "points": pts, "cases": cases})


def bench_analysis(grasp, loads, repeats):
    a = analyze(grasp)
    f_lim = contact_force_limits(grasp)
    times, res = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        res = analyze_loads(grasp, a, loads, f_lim)
        locating_report(grasp, a, loads.points)
        times.append(time.perf_counter() - t)
    held = sum(r.holds for r in res)
    lin = [np.linalg.norm(r.points[k] - r.linear_points[k]) / np.linalg.norm(r.points[k])
           for r in res if r.converged for k in r.points
           if r.linear_points[k] is not None and np.linalg.norm(r.points[k]) > 0]
    return {"contacts": grasp.m, "cases": len(loads.cases), "median_s": float(np.median(times)),
            "min_s": float(np.min(times)), "held": int(held),
            "converged": int(sum(r.converged for r in res)),
            "max_residual": float(max(r.residual for r in res if r.converged)),
            "median_linear_vs_nonlinear": float(np.median(lin)) if lin else None}


def bracket_plan_grasp(candidates, restarts, seed=0):
    """A 7-contact plan of the L-bracket (no loads): its grasp and the plan's timings."""
    from hertzfix.materials import parse_material
    from hertzfix.planners import PlanSettings
    from hertzfix.planners.api import plan_part

    s = PlanSettings(contacts=7, tip_radius=0.01, tip_material=parse_material("steel"),
                     part_material=parse_material("aluminium-6061"), candidates=candidates,
                     restarts=restarts, seed=seed, time_limit=600.0)
    return s, plan_part(EX / "parts" / "l_bracket.stl", s, units="mm")


def bench_plan(candidates, restarts):
    from dataclasses import replace

    from hertzfix.planners.api import plan_part

    s, base = bracket_plan_grasp(candidates, restarts)
    loads = load_loads_dict(EX / "loads" / "l_bracket_drilling.json")
    t = time.perf_counter()
    with_loads = plan_part(EX / "parts" / "l_bracket.stl", replace(s, loads=loads), units="mm")
    t_loads = time.perf_counter() - t
    t_base = base.timings["total"]
    return base, {
        "without_loads_s": t_base, "with_loads_s": t_loads, "ratio": t_loads / t_base,
        "quality_without_hz": base.quality, "quality_with_hz": with_loads.quality,
        "cut_by_time_limit": bool(base.cut_by_time_limit or with_loads.cut_by_time_limit),
        "preload_rounds": len(with_loads.loads["rounds"]),
        "layout_repaired": "layout_repaired" in with_loads.loads,
        "min_margin": min(x for c in with_loads.loads["cases"]
                          for x in (c["lift_off_multiplier"], c["stress_multiplier"])
                          if x is not None),
        "candidates": candidates, "restarts": restarts}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 repeats, smaller plans")
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--no-plan", action="store_true", help="skip the planning comparison")
    args = ap.parse_args(argv)
    repeats = 2 if args.quick else 5
    rng = np.random.default_rng(12)
    import os

    out = {"analysis": {}, "targets": {"analysis_s": TARGET_ANALYSIS_S,
                                       "plan_ratio": TARGET_PLAN_RATIO},
           "load_average": list(os.getloadavg()), "cpus": os.cpu_count()}
    grasps = {"block_321": load_grasp(EX / "grasps" / "block_321.json"),
              "shaft_vblock": load_grasp(EX / "grasps" / "shaft_vblock.json")}
    plan_row = None
    if not args.no_plan:
        base, plan_row = bench_plan(150 if args.quick else 400, 1 if args.quick else 2)
        grasps["l_bracket_plan"] = base.finished.grasp
    for name, g in grasps.items():
        out["analysis"][name] = bench_analysis(g, random_cases(g, 10, rng), repeats)
    out["plan"] = plan_row
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    print("analyze --loads: 10 load cases (nonlinear solve, multipliers, linear model, locating)"
          f"; {out['cpus']} CPUs, load average {out['load_average'][0]:.2f}")
    print(f"  {'grasp':<16} {'contacts':>8} {'median s':>9} {'min s':>7} {'held':>5} "
          f"{'max resid':>10} {'|u−u_lin|/|u|':>14}")
    for name, r in out["analysis"].items():
        lin = "—" if r["median_linear_vs_nonlinear"] is None else \
            f"{r['median_linear_vs_nonlinear']:.2e}"
        print(f"  {name:<16} {r['contacts']:>8} {r['median_s']:>9.3f} {r['min_s']:>7.3f} "
              f"{r['held']:>3}/{r['cases']:<1} {r['max_residual']:>10.1e} {lin:>14}")
    print(f"  target: <= {TARGET_ANALYSIS_S} s per grasp")
    if plan_row:
        p = plan_row
        print(f"plan l_bracket, 7 contacts, {p['candidates']} candidates, {p['restarts']} "
              f"restarts: without loads {p['without_loads_s']:.2f} s "
              f"({p['quality_without_hz']:.5g} Hz), with 3 load cases {p['with_loads_s']:.2f} s "
              f"({p['quality_with_hz']:.5g} Hz): ratio {p['ratio']:.2f} (target <= "
              f"{TARGET_PLAN_RATIO}); preload rounds {p['preload_rounds']}, layout repaired: "
              f"{'yes' if p['layout_repaired'] else 'no'}, smallest margin "
              f"{p['min_margin']:.3g}×" + ("; CUT BY TIME LIMIT" if p["cut_by_time_limit"] else ""))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
