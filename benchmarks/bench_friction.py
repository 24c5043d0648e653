"""Friction (issue 28 item 8): the closed forms hertzfix must meet, and the cost of friction in
the analysis.

Prints one table of checks, each against a closed form or an independent computation
(docs/theory.md §16–§20), then the time of ``analyze`` (K, its parts, λ_min and the reports) on
the same grasp with and without friction, median of alternating runs. The planner's batched K
has no frictional path yet (issue 28 item 6), so that path's ratio is not measured here.

    python benchmarks/bench_friction.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from hertzfix.contact import mindlin
from hertzfix.materials import get_material
from hertzfix.mechanics.formats import grasp_from_dict
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.loads import analyze_loads, loads_from_dict
from hertzfix.mechanics.preload import friction as pf

STEEL = get_material("bearing-steel")
AL = get_material("aluminium-6061")
N0, MU, H, C, R_TIP = 50.0, 0.3, 0.015, 0.01, 0.005


def _g(m):
    return m.E / (2 * (1 + m.nu))


def box(mu=MU, torsion=False):
    """A box held between four opposed spheres: faces z = ±C, tips at (±H, 0, ±C), N0 each."""
    contacts = []
    for x in (-H, H):
        for z, n in ((C, [0.0, 0.0, -1.0]), (-C, [0.0, 0.0, 1.0])):
            c = {"point": [x, 0.0, z], "normal": n,
                 "part_curvature": {"principal": [0.0, 0.0],
                                    "directions": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]},
                 "finger": {"shape": "sphere", "radius": R_TIP, "material": "bearing-steel"},
                 "force": N0}
            if mu:
                c["friction"] = mu
                c["torsion"] = torsion
            contacts.append(c)
    return grasp_from_dict({"format": "hertzfix.grasp/1", "origin": [0, 0, 0],
                            "part": {"material": "aluminium-6061"}, "contacts": contacts})


def _case(force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0)):
    return loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "c", "force": list(force), "point": [0.0, 0.0, 0.0], "torque": list(torque)}]})


def wedge():
    """Two contacts on x = −w (normal +x), two on a face tilted 20° opposite: μ_min = tan 10°."""
    d = np.array([math.cos(math.radians(10)), -math.sin(math.radians(10)), 0.0])
    n1 = np.array([1.0, 0.0, 0.0])
    n2 = np.array([-math.cos(math.radians(20)), math.sin(math.radians(20)), 0.0])
    P, N = [], []
    for z in (-0.01, 0.01):
        p1 = np.array([-0.02, 0.0, z])
        P += [p1, p1 + 0.04 * d]
        N += [n1, n2]
    return np.array(P), np.array(N)


def checks():
    """(name, value, expected, relative error) rows."""
    rows = []
    G1, G2 = _g(STEEL), _g(AL)
    a = 1.2e-4
    k = mindlin.tangential_stiffness(a, a, G1, STEEL.nu, G2, AL.nu)[0]
    exact = 8 * a / ((2 - STEEL.nu) / G1 + (2 - AL.nu) / G2)
    rows.append(("k_t circle, N/m (8a / Σ(2−ν)/G)", k, exact))
    for ratio in (1.0, 0.5, 0.2, 0.1):
        c = mindlin.cerruti_compliance(a, ratio * a, G2, AL.nu)
        q = mindlin.cerruti_compliance_quadrature(a, ratio * a, G2, AL.nu, n=20000)
        rows.append((f"Cerruti c_major, b/a = {ratio:g} (quadrature)", c[0], q[0]))
        rows.append((f"Cerruti c_minor, b/a = {ratio:g} (quadrature)", c[1], q[1]))
    g = box()
    an = analyze(g)
    slide = analyze_loads(g, an, _case(force=(1.0, 0.0, 0.0)))[0].slip_multiplier
    rows.append(("box slides under a tangential load, N (4μN)", slide, 4 * MU * N0))
    kx = float(an.contacts[0].tangential_stiffness[0])
    for frac in (0.5, 0.9):
        P = frac * 4 * MU * N0
        res = analyze_loads(g, an, _case(force=(P, 0.0, 0.0)))[0]
        rows.append((f"box displacement at {frac:g} of sliding, m (Cattaneo–Mindlin)",
                     float(res.displacement[0]), float(mindlin.slip_displacement(P / 4, MU, N0,
                                                                                  kx))))
    spin = analyze_loads(g, an, _case(torque=(0.0, 0.0, 1.0)))[0].slip_multiplier
    rows.append(("box slides under a torque about z, N·m (4μNh)", spin, 4 * MU * N0 * H))
    P, Nn = wedge()
    D = pf.tangent_basis(Nn)
    G = -np.hstack([Nn, np.cross(P, Nn)])
    mf = pf.min_friction(G, pf.tangential_wrenches(P, D), f_min=1.0, length=0.02)
    rows.append(("wedge μ_min (tan 10°)", mf.mu, math.tan(math.radians(10))))
    return [(n, float(v), float(e), abs(float(v) / float(e) - 1)) for n, v, e in rows]


def timing(repeats):
    """Median seconds of analyze() on the box, frictionless and with friction (+ torsion)."""
    grasps = {"frictionless": box(mu=0.0), "friction": box(), "friction + torsion":
              box(torsion=True)}
    times: dict = {k: [] for k in grasps}
    for _ in range(repeats):                       # alternating, so drift hits all alike
        for name, g in grasps.items():
            t = time.perf_counter()
            analyze(g)
            times[name].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {k: {"median_ms": 1e3 * v, "ratio_to_frictionless": v / med["frictionless"]}
            for k, v in med.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer timing repeats")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON only")
    args = ap.parse_args(argv)
    rows = checks()
    times = timing(20 if args.quick else 200)
    out = {"checks": [{"check": n, "value": v, "expected": e, "rel_error": r}
                      for n, v, e, r in rows],
           "analyze_time": times}
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    print(f"{'check':<60} {'hertzfix':>14} {'closed form':>14} {'rel. error':>10}")
    for n, v, e, r in rows:
        print(f"{n:<60} {v:14.8g} {e:14.8g} {r:10.2e}")
    print()
    print("analyze() on the four-sphere box (K, its parts, λ_min, reports), median of "
          f"{20 if args.quick else 200} alternating runs:")
    for k, v in times.items():
        print(f"  {k:<20} {v['median_ms']:8.3f} ms   {v['ratio_to_frictionless']:5.2f}x")
    return out


if __name__ == "__main__":
    main()
