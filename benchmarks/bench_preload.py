"""Re-solve times of the preload programs for new placements (issue: "Preloads", benchmark).

The nearest-equilibrium QP and the stiffest-preload conic program are built once per number of
contacts m and re-solved with new Parameter values for random feasible 3-D placements: steel
spherical tips (r = 5 mm) on a steel ellipsoid (semi-axes 50, 40, 30 mm) with inward surface
normals, Hertz coefficients of a sphere on a flat, stress limits of a few hundred newtons, random
small curvature-like Ψ and the ellipsoid's mass matrix as W. For m = 4 the part is a sphere
(radius 40 mm): four frictionless contacts can hold a part in equilibrium only if their normals
meet, and on a sphere they all pass through the centre.

Targets (m = 7): QP re-solve <= 5 ms, conic re-solve <= 20 ms (medians).

    python benchmarks/bench_preload.py [--n 100] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from hertzfix.mechanics.preload import NearestEquilibriumQP, StiffestPreloadProgram, check_feasible

STEEL_E_STAR = 207e9 / (2 * (1 - 0.3**2))  # Pa, steel on steel (docs/theory.md §9)
TIP_RADIUS = 5e-3  # m
DENSITY = 7850.0  # kg/m³


def _gradients(points, normals):
    """Rows ∇δ_i = −(n_i; ρ_i × n_i) (Eq. 9), origin at the part's centre."""
    return -np.hstack([normals, np.cross(points, normals)])


def random_placement(m, rng, axes=(0.05, 0.04, 0.03), min_margin=0.01):
    """Random contacts on an ellipsoid (or a sphere for m = 4) with an equilibrium in the bounds.

    Returns ``(G, c, f_max, Psi, M)``.
    """
    axes = np.full(3, 0.04) if m <= 4 else np.asarray(axes, dtype=float)
    f_max = rng.uniform(200.0, 500.0, m)
    while True:
        u = rng.normal(size=(m, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        p = u * axes
        n = -p / axes**2
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        G = _gradients(p, n)
        fe = check_feasible(G, 1.0)
        if fe.margin >= min_margin and check_feasible(G, 1.0, f_max=f_max).feasible:
            break
    r = float(np.mean(axes))
    c = (4.0 / 3.0) * STEEL_E_STAR * np.sqrt(TIP_RADIUS) * rng.uniform(0.8, 1.2, m)
    T = np.diag([1, 1, 1, r, r, r])
    B = rng.normal(size=(m, 6, 6)) * 0.1
    B = 0.5 * (B + np.swapaxes(B, 1, 2)) + np.diag([0, 0, 0, 0.5, 0.5, 0.5])
    Psi = T @ B @ T / r  # m⁻¹ on vv, 1 on vω, m on ωω, like curvature terms of radius ~r
    mass = DENSITY * 4.0 / 3.0 * np.pi * np.prod(axes)
    a, b, cc = axes
    inertia = mass / 5.0 * np.diag([b**2 + cc**2, a**2 + cc**2, a**2 + b**2])
    M = np.block([[mass * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), inertia]])
    return G, c, f_max, Psi, M


def run(ms=(4, 7, 12), n=100, seed=0):
    rng = np.random.default_rng(seed)
    out = {}
    for m in ms:
        placements = [random_placement(m, rng) for _ in range(n)]
        t0 = time.perf_counter()
        qp = NearestEquilibriumQP(m, 6, budget=False, bounded=True)
        qp_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        prog = StiffestPreloadProgram(m, 6, budget=False)
        conic_build = time.perf_counter() - t0
        # the first solve of each compiles the parametrized problem (cvxpy's DPP cache)
        G, c, f_max, Psi, M = placements[0]
        t0 = time.perf_counter()
        qp.solve(G, f_max, f_max=f_max, f_min=1.0)
        qp_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        prog.solve(G, c, M, f_max=f_max, f_min=1.0, hessian=Psi)
        conic_first = time.perf_counter() - t0
        tq, tc, gaps = [], [], []
        for G, c, f_max, Psi, M in placements:
            t0 = time.perf_counter()
            qp.solve(G, 0.5 * f_max, f_max=f_max, f_min=1.0)
            tq.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            res = prog.solve(G, c, M, f_max=f_max, f_min=1.0, hessian=Psi)
            tc.append(time.perf_counter() - t0)
            gaps.append(res.gap / max(abs(res.lambda_min), 1e-300))
        out[str(m)] = {
            "qp_build_s": qp_build, "qp_first_solve_s": qp_first,
            "qp_median_ms": 1e3 * float(np.median(tq)),
            "conic_build_s": conic_build, "conic_first_solve_s": conic_first,
            "conic_median_ms": 1e3 * float(np.median(tc)),
            "conic_max_rel_gap": float(np.max(gaps)),
            "n": n,
        }
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="placements per m (default 100)")
    ap.add_argument("--quick", action="store_true", help="tiny run (m = 4, 7; n = 3)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    ms, n = ((4, 7), 3) if args.quick else ((4, 7, 12), args.n)
    out = run(ms, n, args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{'m':>3} {'QP build s':>10} {'QP med ms':>10} {'conic build s':>13} "
              f"{'conic 1st s':>11} {'conic med ms':>12} {'max rel gap':>11}")
        for m, r in out.items():
            print(f"{m:>3} {r['qp_build_s']:>10.3f} {r['qp_median_ms']:>10.2f} "
                  f"{r['conic_build_s']:>13.3f} {r['conic_first_solve_s']:>11.3f} "
                  f"{r['conic_median_ms']:>12.2f} {r['conic_max_rel_gap']:>11.1e}")
        print("targets at m = 7: QP <= 5 ms, conic <= 20 ms")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
