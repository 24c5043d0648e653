"""Benchmark: K (first and second order) and λ_min of the scaled K̄ for many m-contact fixtures.

A search draws its fixtures from a fixed set of candidate contacts, so the benchmark does too:
``--candidates`` spherical-tip contacts with random geometry, and ``--n`` fixtures of m distinct
candidates each, at the candidates' Hertz forces. Measured side by side in one run (the machine
may be shared and noisy: ratios matter; medians of ``--repeats`` interleaved runs):

- fast: hertzfix.mechanics.batch.StiffnessFactors (per-candidate g gᵀ and Ψ, whitened by the
scaling of
  K̄, stacked once — not timed, as in a search — then K = C H, one sparse-times-dense product)
  and λ_min by numpy's batched eigvalsh;
- generic: hertzfix.mechanics.batch.fixture_stiffness from the fixtures' geometry (both orders, per
  fixture) and λ_min of scaled_stiffness(K) — the reference path;
- floor: numpy's batched eigvalsh of as many random symmetric 6x6 matrices (λ_min alone costs
  that much);
- loop: the generic path called per fixture in a Python loop (on ``--loop`` fixtures).

The fast and generic K of the same fixtures are compared (max relative difference, printed).

    python benchmarks/bench_stiffness.py [--m 7 | --m 3 4 ... 12] [--n 100000] [--repeats 5]
                                         [--candidates 1500] [--json] [--quick] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import statistics
import sys
import time

import numpy as np

from hertzfix.contact.table import tabulated_coefficients
from hertzfix.mechanics.batch import StiffnessFactors, contact_terms, fixture_stiffness
from hertzfix.mechanics.frames import scaling_matrix
from hertzfix.mechanics.stiffness import scaled_stiffness

LENGTH, K0 = 0.05, 1e9           # ℓ (m) and k0 (N/m) of the scaled K̄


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


def candidates(count, seed=0):
    """``count`` random candidate contacts (as random_fixtures) and their fast-path factors,
    whitened by T = S⁻¹ / sqrt(k0) so that K̃ = T K Tᵀ is the scaled K̄."""
    geom = tuple(a[:, 0] for a in random_fixtures(count, 1, seed))
    t = contact_terms(*geom)
    T = np.diag(1.0 / np.diag(scaling_matrix(LENGTH))) / np.sqrt(K0)
    factors = StiffnessFactors.from_terms(t.gradients @ T.T, T @ t.hessians @ T.T, t.c)
    return geom, t.force, factors


def fixture_sets(count, n, m, seed=1):
    """n sets of m distinct candidates (sorted rows)."""
    rng = np.random.default_rng(seed)
    return np.sort(np.argpartition(rng.random((n, count)), m, axis=1)[:, :m], axis=1)


def fast(factors, idx, force):
    return factors.lambda_min(idx, force)


def generic(geom, idx):
    K, K1, K2, _ = fixture_stiffness(*(a[idx] for a in geom))
    return K1, K2, np.linalg.eigvalsh(scaled_stiffness(K, LENGTH, K0))[..., 0]


def agreement(geom, force, factors, idx):
    """max |K̄_fast − K̄_generic| / max |K̄_generic| over the fixtures idx."""
    K, *_ = fixture_stiffness(*(a[idx] for a in geom))
    ref = scaled_stiffness(K, LENGTH, K0)
    got = factors.stiffness(idx, force[idx])
    return float(np.abs(got - ref).max() / np.abs(ref).max())


def run(n, m, repeats, loop_n, count=1500):
    tabulated_coefficients(np.array([2.0]))            # build the coefficient table once
    geom, force, factors = candidates(count)
    idx = fixture_sets(count, n, m)
    f = force[idx]
    sym = np.random.default_rng(1).normal(size=(n, 6, 6))
    sym = sym + np.swapaxes(sym, -1, -2)
    loop_n = min(loop_n, n)
    t_fast, t_gen, t_eig, t_loop = [], [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fast(factors, idx, f)
        t1 = time.perf_counter()
        np.linalg.eigvalsh(sym)
        t2 = time.perf_counter()
        generic(geom, idx)
        t3 = time.perf_counter()
        for i in range(loop_n):
            generic(geom, idx[i])
        t4 = time.perf_counter()
        t_fast.append((t1 - t0) / n * 1e6)
        t_eig.append((t2 - t1) / n * 1e6)
        t_gen.append((t3 - t2) / n * 1e6)
        t_loop.append((t4 - t3) / loop_n * 1e6)
    us, floor, gen, loop = (statistics.median(x) for x in (t_fast, t_eig, t_gen, t_loop))
    return {"n_fixtures": n, "contacts": m, "candidates": count, "repeats": repeats,
            "us_per_fixture": us, "eigvalsh_floor_us": floor, "generic_us_per_fixture": gen,
            "loop_us_per_fixture": loop, "ratio_to_floor": us / floor,
            "generic_ratio_to_floor": gen / floor, "speedup_over_loop": loop / us,
            "fast_vs_generic_rel": agreement(geom, force, factors, idx[:2000]),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def profile(n, m, count=1500):
    """Where the time of the fast and the generic path goes (cProfile, top entries)."""
    geom, force, factors = candidates(count)
    idx = fixture_sets(count, n, m)
    f = force[idx]
    out = io.StringIO()
    for name, call in (("fast", lambda: fast(factors, idx, f)),
                       ("generic", lambda: generic(geom, idx))):
        prof = cProfile.Profile()
        prof.runcall(call)
        out.write(f"--- {name} path, {n} fixtures x {m} contacts\n")
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(8)
    return out.getvalue()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--m", type=int, nargs="+", default=[7], help="contacts per fixture "
                    "(several values: one row each)")
    ap.add_argument("--candidates", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--loop", type=int, default=2000, help="fixtures timed in the Python loop")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="tiny run for smoke tests")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of both paths")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.repeats, a.loop = 2000, 1, 50
    if a.profile:
        print(profile(a.n, a.m[0], a.candidates))
    rows = [run(a.n, m, a.repeats, a.loop, a.candidates) for m in a.m]
    res = rows[0] if len(rows) == 1 else {"rows": rows}
    if a.json:
        print(json.dumps(res))
        return res
    la = rows[0]["load_average"]
    print(f"{a.n} fixtures from {a.candidates} candidates, median of {a.repeats} runs"
          + (f"; load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}" if la else ""))
    print(f"{'m':>3} {'fast K+λmin':>12} {'eigvalsh':>9} {'x floor':>8} {'generic':>9} "
          f"{'x floor':>8} {'loop':>8} {'fast/generic rel. diff':>23}   (µs per fixture)")
    for r in rows:
        print(f"{r['contacts']:3d} {r['us_per_fixture']:12.2f} {r['eigvalsh_floor_us']:9.2f} "
              f"{r['ratio_to_floor']:7.2f}x {r['generic_us_per_fixture']:9.2f} "
              f"{r['generic_ratio_to_floor']:7.2f}x {r['loop_us_per_fixture']:8.1f} "
              f"{r['fast_vs_generic_rel']:23.1e}")
    print("aim: fast <= 1.5x the eigvalsh floor")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
