"""Benchmark: K (first and second order) and λ_min for many seven-contact fixtures in one call.

Measured side by side in one run (this machine is shared and noisy; ratios matter, medians of
--repeats runs are printed):
- the vectorized call (hertzfix.batch.fixture_stiffness + λ_min of the scaled K̄),
- numpy's batched eigvalsh of as many 6x6 matrices (the floor: λ_min alone costs that much),
- a plain per-fixture Python loop over the same function (on a subset, per fixture).

    python benchmarks/bench_stiffness.py [--n 100000] [--m 7] [--repeats 5] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from hertzfix.batch import fixture_stiffness
from hertzfix.hertz_table import tabulated_coefficients
from hertzfix.stiffness import scaled_stiffness


def random_fixtures(n, m, seed=0):
    """n fixtures of m spherical steel tips (r 3–12 mm) on faces with curvatures in ±1/(25 mm)
    at random points of a 100 mm part, overlaps 0.1–5 µm."""
    rng = np.random.default_rng(seed)
    nrm = rng.normal(size=(n, m, 3))
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    t = np.cross(nrm, rng.normal(size=(n, m, 3)))
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    d = np.stack([t, np.cross(nrm, t)], axis=-2)
    k = rng.uniform(-40.0, 40.0, size=(n, m, 2))
    p = rng.uniform(-0.05, 0.05, size=(n, m, 3))
    r = rng.uniform(0.003, 0.012, size=(n, m))
    E = np.full((n, m), 1.0 / (2 * (1 - 0.3**2) / 207e9))
    delta = rng.uniform(1e-7, 5e-6, size=(n, m))
    return p, nrm, k, d, r, E, delta


def vectorized(args, length=0.05, k0=1e9):
    K, K1, K2, _ = fixture_stiffness(*args)
    lam = np.linalg.eigvalsh(scaled_stiffness(K, length, k0))[..., 0]
    return K1, K2, lam


def run(n, m, repeats, loop_n):
    tabulated_coefficients(np.array([2.0]))            # build the coefficient table once
    args = random_fixtures(n, m)
    sym = np.random.default_rng(1).normal(size=(n, 6, 6))
    sym = sym + np.swapaxes(sym, -1, -2)
    sub = [a[:loop_n] for a in args]
    t_vec, t_eig, t_loop = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        vectorized(args)
        t1 = time.perf_counter()
        np.linalg.eigvalsh(sym)
        t2 = time.perf_counter()
        for i in range(loop_n):
            vectorized(tuple(a[i] for a in sub))
        t3 = time.perf_counter()
        t_vec.append((t1 - t0) / n * 1e6)
        t_eig.append((t2 - t1) / n * 1e6)
        t_loop.append((t3 - t2) / loop_n * 1e6)
    us, floor, loop = (statistics.median(x) for x in (t_vec, t_eig, t_loop))
    return {"n_fixtures": n, "contacts": m, "repeats": repeats, "us_per_fixture": us,
            "eigvalsh_floor_us": floor, "loop_us_per_fixture": loop,
            "ratio_to_floor": us / floor, "speedup_over_loop": loop / us}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--m", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--loop", type=int, default=2000, help="fixtures timed in the Python loop")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="tiny run for smoke tests")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.repeats, a.loop = 2000, 1, 50
    res = run(a.n, a.m, a.repeats, a.loop)
    if a.json:
        print(json.dumps(res))
    else:
        print(f"{res['n_fixtures']} fixtures x {res['contacts']} contacts, median of "
              f"{res['repeats']} runs")
        print(f"  vectorized K (both orders) + λ_min : {res['us_per_fixture']:8.2f} µs/fixture")
        print(f"  numpy eigvalsh floor (6x6)         : {res['eigvalsh_floor_us']:8.2f} µs/fixture"
              f"   ratio {res['ratio_to_floor']:.2f}x (aim <= 3x)")
        print(f"  per-fixture Python loop            : {res['loop_us_per_fixture']:8.2f} µs/fixture"
              f"   speed-up {res['speedup_over_loop']:.0f}x (aim >= 30x)")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
