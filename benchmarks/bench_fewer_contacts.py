"""Fewer contacts (issues 28 and 30): what friction costs the search, what each objective gives,
and the lowest natural frequency against the number of contacts.

1. The batched K + λ_min of the search (mechanics.batch.StiffnessFactors) on the same contact
   sets and forces with and without friction's rows (docs/theory.md Eq. 17.4), and the whole
   screen (preload + K + λ_min; with friction Dykstra over the cones, §23): sets per second,
   median of alternating runs, and their ratio (issue 28's target: K + λ_min <= 2x).
2. Plan times with and without friction: the L-bracket with 7 contacts, μ = 0 and 0.3.
3. Plans made for each objective (frequency, epsilon) judged by both metrics: the lowest
   natural frequency and the Ferrari–Canny ε of the finished plan.
4. The lowest natural frequency against the number of contacts 3–8 on a part with concave
   features (examples/parts/dimple_disk.stl, 5.7 mm balls in its R6 dimples) and on one without
   (a 40 x 30 x 20 mm box, 5 mm tips), frictionless and with μ = 0.3; a refusal is printed with
   its reason (the free motion).

Every plan is verified by the planner before it is reported; a refused plan is a result too.

    python benchmarks/bench_fewer_contacts.py [--quick] [--time-limit S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from hertzfix.errors import HertzfixError
from hertzfix.geometry.part import load_part
from hertzfix.materials import get_material
from hertzfix.planners import PlanSettings, build_problem
from hertzfix.planners.api import plan_part
from hertzfix.planners.evaluate import screen

ROOT = Path(__file__).resolve().parents[1]
PARTS = ROOT / "examples" / "parts"
TIP = get_material("bearing-steel")
ALU = get_material("aluminium-6061")


def _settings(**kw) -> PlanSettings:
    base = dict(contacts=7, tip_radius=5e-3, tip_material=TIP, part_material=ALU)
    base.update(kw)
    return PlanSettings(**base)


def throughput(part, sets=4000, repeats=5, seed=0) -> list[dict]:
    """Sets per second of K + λ_min and of the whole screen, frictionless and with μ = 0.3, on
    the same random sets of 3 and 7 candidates at their stress-limited forces."""
    p0 = build_problem(part, _settings(candidates=600))
    p1 = build_problem(part, _settings(candidates=600, friction=0.3))
    rng = np.random.default_rng(seed)
    rows = []
    for m in (3, 7):
        idx = np.sort(np.stack([rng.choice(len(p0.terms), m, replace=False)
                                for _ in range(sets)]), axis=1)
        f = p0.terms.f_max[idx]
        T = np.zeros(idx.shape + (2,))
        f0, f1 = p0.terms.factors, p1.terms.factors
        k0, k1, s0, s1 = [], [], [], []
        for _ in range(repeats):              # alternating, so both see the same machine load
            t = time.perf_counter()
            f0.lambda_min(idx, f)
            k0.append(time.perf_counter() - t)
            t = time.perf_counter()
            f1.lambda_min(idx, f, tangential=T)
            k1.append(time.perf_counter() - t)
            t = time.perf_counter()
            r0 = screen(p0.terms, idx)
            s0.append(time.perf_counter() - t)
            t = time.perf_counter()
            r1 = screen(p1.terms, idx)
            s1.append(time.perf_counter() - t)
        med = statistics.median
        rows.append({"contacts": m, "sets": sets,
                     "K_lambda_per_s": sets / med(k0), "K_lambda_friction_per_s": sets / med(k1),
                     "K_lambda_ratio": med(k1) / med(k0),
                     "screen_per_s": sets / med(s0), "screen_friction_per_s": sets / med(s1),
                     "screen_ratio": med(s1) / med(s0),
                     "feasible": int(r0.feasible.sum()),
                     "feasible_friction": int(r1.feasible.sum())})
    return rows


def _plan(part, **kw) -> dict:
    t = time.perf_counter()
    try:
        res = plan_part(part, _settings(**kw))
    except HertzfixError as exc:
        return {"ok": False, "seconds": time.perf_counter() - t, "reason": str(exc)}
    a = res.finished.analysis
    return {"ok": True, "seconds": time.perf_counter() - t, "verified": res.verification["passed"],
            "frequency_hz": float(a.natural_frequencies[0]), "epsilon": float(res.epsilon.eps),
            "held_to": "first order" if a.stable_first_order else "second order",
            "program": res.finished.program, "converged": not res.cut_by_time_limit}


def _parts(tmp: Path) -> dict:
    box = tmp / "box.stl"
    trimesh.creation.box(extents=(40, 30, 20)).export(box)
    shaft = tmp / "shaft4.stl"
    trimesh.creation.cylinder(radius=2, height=20, sections=128).export(shaft)
    return {"l_bracket": load_part(PARTS / "l_bracket.stl"), "box": load_part(box),
            "shaft4": load_part(shaft), "dimple_disk": load_part(PARTS / "dimple_disk.stl")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke test)")
    ap.add_argument("--time-limit", type=float, default=None, help="per plan, s (default 15)")
    ap.add_argument("--json", action="store_true", help="also print the results as JSON")
    args = ap.parse_args(argv)
    limit = args.time_limit or (3.0 if args.quick else 15.0)
    out: dict = {"time_limit_s": limit}
    with tempfile.TemporaryDirectory() as tmp:
        parts = _parts(Path(tmp))
        print("1. batched K + λ_min and the screen, with and without friction (median of "
              "alternating runs)")
        out["throughput"] = throughput(parts["l_bracket"], sets=500 if args.quick else 4000,
                                       repeats=3 if args.quick else 5)
        print(f"{'m':>3} {'K+λ k/s':>9} {'fric.':>9} {'ratio':>6}   {'screen k/s':>10} "
              f"{'fric.':>8} {'ratio':>6}")
        for r in out["throughput"]:
            print(f"{r['contacts']:>3} {r['K_lambda_per_s'] / 1e3:9.1f} "
                  f"{r['K_lambda_friction_per_s'] / 1e3:9.1f} {r['K_lambda_ratio']:6.2f}   "
                  f"{r['screen_per_s'] / 1e3:10.1f} {r['screen_friction_per_s'] / 1e3:8.2f} "
                  f"{r['screen_ratio']:6.1f}")
        common = dict(time_limit=limit, candidates=300 if args.quick else 1500,
                      restarts=2 if args.quick else 4)
        print(f"\n2./3. plans with and without friction, for each objective ({limit:g} s each)")
        cases = [("l_bracket", 7, 5e-3, 0.0), ("l_bracket", 7, 5e-3, 0.3),
                 ("shaft4", 3, 2e-3, 0.0), ("shaft4", 3, 2e-3, 0.3)]
        out["plans"] = []
        print(f"{'part':<12}{'m':>3}{'μ':>5} {'objective':<10}{'s':>6} {'f1 Hz':>9} "
              f"{'ε':>8}  result")
        for name, m, tip, mu in cases:
            for objective in ("frequency", "epsilon"):
                if args.quick and objective == "epsilon" and name == "l_bracket":
                    continue
                r = _plan(parts[name], contacts=m, tip_radius=tip, friction=mu,
                          objective=objective, **common)
                r.update(part=name, contacts=m, friction=mu, objective=objective)
                out["plans"].append(r)
                res = ("verified" if r.get("verified") else "NOT verified") if r["ok"] else \
                    "refused: " + r["reason"][:90]
                f1 = f"{r['frequency_hz']:9.1f}" if r["ok"] else f"{'-':>9}"
                ep = f"{r['epsilon']:8.4f}" if r["ok"] else f"{'-':>8}"
                print(f"{name:<12}{m:>3}{mu:>5.2g} {objective:<10}{r['seconds']:6.1f} {f1} {ep}"
                      f"  {res}")
        print(f"\n4. lowest natural frequency against the number of contacts ({limit:g} s each)")
        out["contacts"] = []
        counts = (3, 7) if args.quick else (3, 4, 5, 6, 7, 8)
        print(f"{'part':<12}{'μ':>5} " + "".join(f"{m:>12}" for m in counts))
        for name, tip, mu in (("dimple_disk", 5.7e-3, 0.0), ("box", 5e-3, 0.0),
                              ("box", 5e-3, 0.3)):
            if args.quick and mu > 0:
                continue
            cells = []
            for m in counts:
                r = _plan(parts[name], contacts=m, tip_radius=tip, friction=mu, **common)
                r.update(part=name, contacts=m, friction=mu)
                out["contacts"].append(r)
                mark = "²" if r.get("held_to") == "second order" else " "
                cells.append(f"{r['frequency_hz']:10.1f}{mark} " if r["ok"] else f"{'refused':>12}")
            print(f"{name:<12}{mu:>5.2g} " + "".join(cells))
        print("  (² held only to second order: curvature holds what the normals leave free)")
        for r in out["contacts"]:
            if not r["ok"]:
                print(f"  {r['part']} m={r['contacts']} μ={r['friction']:g}: {r['reason'][:160]}")
    if args.json:
        json.dump(out, sys.stdout, indent=1, default=float)
        print()
    return out


if __name__ == "__main__":
    main()
