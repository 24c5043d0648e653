"""Benchmark: accuracy of hertzfix's Hertz law and curvature estimator against outside numbers.

1. Hertz point contact (docs/theory.md §6, Eq. 3, 5) against an independent numerical solution of
the
   same elastic half-space problem: the FFT boundary-element solver of ContactMechanics
   (``FreeFFTElasticHalfSpace``, non-periodic, Love's uniform-pressure pixels, solved with the
   Polonsky–Keer constrained conjugate gradients of ``ContactMechanics.Optimization``). The rigid
   indenter is the elliptic paraboloid gap h(x, y) = x²/(2 r1) + y²/(2 r2), pressed to approach δ
   (displacement-controlled). Force, contact-ellipse semi-axes (from the second moments of the
   contact area: for a filled ellipse <x²> = a²/4) and contact area are compared with hertzfix at
   two grid resolutions, to show the discretization error falling.
2. Principal curvatures of analytic meshes (sphere, capped cylinder, torus) against the closed
   forms: hertzfix's estimator (``sample_candidates``) at sampled surface points, and libigl's
   ``principal_curvature`` at the vertices for comparison; the log-log slope of the mean error
   against the mean edge length where the error is above round-off.

    python benchmarks/bench_accuracy.py [--quick] [--json]

``ContactMechanics`` is a dev-only dependency (``pip install -e .[dev]``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
import trimesh

from hertzfix.contact import point_contact
from hertzfix.geometry.curvature import igl_vertex_curvatures
from hertzfix.geometry.part import Part, sample_candidates

__all__ = ["hertz_section", "curvature_section", "run", "main"]

#: Effective modulus (steel on steel, ν = 0.3, E = 207 GPa), Pa. The half-space problem is linear
#: in E*, so the relative deviations do not depend on it.
E_STAR = 207e9 / (2.0 * (1.0 - 0.3**2))
#: Smaller relative radius r_rel2, m.
R2 = 0.01
RATIOS = (1.0, 10.0, 100.0)
#: Approaches, m (a/r_rel2 ≤ ~0.01: well inside Hertz's small-contact assumption; the numerical
#: problem is a paraboloid anyway, so only the discretization matters).
DELTAS_FULL = (0.5e-6, 1e-6, 2e-6, 4e-6)
DELTAS_QUICK = (1e-6, 4e-6)
#: Pixels per side of the (anisotropic) grid, coarse and fine. The box is 2·_BOX_MARGIN times the
#: contact ellipse at the largest δ in each direction, so at δ_max the semi-axes span
#: n / (2·_BOX_MARGIN) pixels (n / 5.6 at the smallest δ, which is δ_max / 4).
GRIDS_FULL = (32, 128)
GRIDS_QUICK = (16, 32)
#: Box half-width / estimated semi-axis at δ_max. The estimate is the 2/3 rule (independent of
#: hertzfix's Eq. 2 solution), which is within ~10 % of the exact axes up to r1/r2 = 100.
_BOX_MARGIN = 1.4
#: Solver tolerances, relative to δ (max penetration) and to the mean pixel force (max tensile
#: force): far below the discretization error, so the table shows discretization only.
_PENTOL_REL = 1e-9
_FORCETOL_REL = 1e-9


# ------------------------------------------------------------------------------------ 1. Hertz

def _solve_paraboloid(r1, r2, delta, n, half_x, half_y):
    """Numerical contact of the gap x²/(2 r1) + y²/(2 r2) at approach δ on an n x n grid.

    Returns force (N), semi-axes from the contact area's second moments (m), contact area (m²),
    iterations, and whether the contact touches the box edge.
    """
    from ContactMechanics import FreeFFTElasticHalfSpace
    from ContactMechanics.Optimization import constrained_conjugate_gradients
    from SurfaceTopography import Topography

    Lx, Ly = 2.0 * half_x, 2.0 * half_y
    x = (np.arange(n) + 0.5) * (Lx / n) - half_x            # pixel centres, symmetric about 0
    y = (np.arange(n) + 0.5) * (Ly / n) - half_y
    X, Y = np.meshgrid(x, y, indexing="ij")
    heights = -(X**2 / (2.0 * r1) + Y**2 / (2.0 * r2))      # rigid surface, apex at 0, up = +
    top = Topography(heights, physical_sizes=(Lx, Ly))
    sub = FreeFFTElasticHalfSpace((n, n), E_STAR, (Lx, Ly))
    dA = Lx * Ly / n**2
    # Start from a small uniform pressure on the geometric overlap: started from the overlap
    # displacements (the default) the first CG step has a zero residual, the next conjugate
    # direction is scaled by G/G_old ~ 1e30 and the iteration stalls (ContactMechanics 1.8.3).
    # Internal forces are negative in compression.
    f0 = np.zeros(sub.nb_subdomain_grid_pts)
    p_guess = E_STAR * math.sqrt(delta / math.sqrt(r1 * r2)) * 1e-3
    f0[:n, :n] = -np.where(heights + delta > 0.0, p_guess * dA, 0.0)
    f_mean = E_STAR * math.sqrt(delta / math.sqrt(r1 * r2)) * dA
    res = constrained_conjugate_gradients(
        sub, top, offset=delta, initial_forces=f0, pentol=_PENTOL_REL * delta,
        forcetol=_FORCETOL_REL * f_mean, maxiter=20000)
    if not res.success:
        raise RuntimeError(f"ContactMechanics did not converge (r1/r2={r1 / r2:g}, n={n}, "
                           f"delta={delta:g}): {res.message}")
    f = np.asarray(res.jac)[:n, :n]
    contact = f > 0.0
    a = 2.0 * math.sqrt(float(np.mean(X[contact] ** 2)))
    b = 2.0 * math.sqrt(float(np.mean(Y[contact] ** 2)))
    edge = bool(contact[0, :].any() or contact[-1, :].any() or contact[:, 0].any()
                or contact[:, -1].any())
    return float(f.sum()), a, b, float(contact.sum() * dA), int(res.nit), edge


def hertz_section(quick: bool) -> list[dict]:
    """Rows of (ratio, grid, δ) with numerical and hertzfix force, semi-axes and area."""
    deltas = DELTAS_QUICK if quick else DELTAS_FULL
    grids = GRIDS_QUICK if quick else GRIDS_FULL
    rows = []
    for ratio in RATIOS:
        r1, r2 = ratio * R2, R2
        pc = point_contact(r1, r2, E_STAR)
        c_max = math.sqrt(math.sqrt(r1 * r2) * max(deltas))
        half_x = _BOX_MARGIN * c_max * ratio ** (1.0 / 3.0)  # a ≈ c (r1/r2)^(1/3), 2/3 rule
        half_y = _BOX_MARGIN * c_max * ratio ** (-1.0 / 3.0)
        for n in grids:
            for delta in deltas:
                t0 = time.perf_counter()
                F, a, b, area, nit, edge = _solve_paraboloid(r1, r2, delta, n, half_x, half_y)
                seconds = time.perf_counter() - t0
                F_h = float(pc.force(delta))
                a_h, b_h = (float(v) for v in pc.semi_axes(delta))
                rows.append({
                    "ratio": ratio, "n": n, "delta": delta,
                    "px_per_b": b_h / (2.0 * half_y / n),
                    "F_num": F, "F_hertz": F_h, "F_dev_pct": 100.0 * (F / F_h - 1.0),
                    "a_num": a, "a_hertz": a_h, "a_dev_pct": 100.0 * (a / a_h - 1.0),
                    "b_num": b, "b_hertz": b_h, "b_dev_pct": 100.0 * (b / b_h - 1.0),
                    "area_dev_pct": 100.0 * (area / (math.pi * a_h * b_h) - 1.0),
                    "a_over_r2": a_h / r2, "iterations": nit, "touches_edge": edge,
                    "seconds": seconds,
                })
    return rows


# -------------------------------------------------------------------------------- 2. curvature

#: Radius of the sphere and cylinder and minor radius of the torus, m (the errors are reported
#: times this radius, so they are relative and unit-free).
R = 0.01
#: Torus major radius, m.
R_MAJOR = 0.03
#: Mean errors below this (relative) are round-off: no slope is fitted through them.
_ROUNDOFF = 1e-9


def _exact(kind, points, normals_out=None):
    """Closed-form (k1, k2), 1/m, + convex, at points on (or on a facet of) the analytic part."""
    n = len(points)
    if kind == "sphere":
        return np.full(n, 1.0 / R), np.full(n, 1.0 / R)
    if kind == "cylinder":
        return np.full(n, 1.0 / R), np.zeros(n)
    rho = np.hypot(points[:, 0], points[:, 1])
    cos_phi = np.clip((rho - R_MAJOR) / np.hypot(rho - R_MAJOR, points[:, 2]), -1.0, 1.0)
    k_major = cos_phi / (R_MAJOR + R * cos_phi)            # − on the inner (saddle) side
    return np.full(n, 1.0 / R), k_major                     # 1/R > k_major since R_MAJOR > 2R


def _meshes(quick: bool):
    """(kind, label, mesh) of the analytic parts at increasing resolution."""
    out = []
    for s in ((2, 3) if quick else (2, 3, 4, 5)):
        out.append(("sphere", f"subdiv {s}", trimesh.creation.icosphere(subdivisions=s, radius=R)))
    for s in ((16, 32) if quick else (16, 32, 64, 128)):
        out.append(("cylinder", f"{s} sections",
                    trimesh.creation.cylinder(radius=R, height=2.0 * R, sections=s)))
    for s in ((32, 64) if quick else (32, 64, 128)):
        out.append(("torus", f"{s}x{s // 2}",
                    trimesh.creation.torus(R_MAJOR, R, major_sections=s, minor_sections=s // 2)))
    return out


def _errors(k1, k2, e1, e2):
    err = np.concatenate([np.abs(k1 - e1), np.abs(k2 - e2)]) * R
    return float(np.mean(err)), float(np.max(err))


def _slope(h, err):
    """Log-log slope of err against h over the points above round-off (None if < 2)."""
    h, err = np.asarray(h), np.asarray(err)
    keep = err > _ROUNDOFF
    if keep.sum() < 2:
        return None
    return float(np.polyfit(np.log(h[keep]), np.log(err[keep]), 1)[0])


def curvature_section(quick: bool) -> tuple[list[dict], list[dict]]:
    """Rows per mesh (errors of hertzfix and igl) and one slope row per kind."""
    n_samples = 300 if quick else 2000
    rows = []
    for kind, label, mesh in _meshes(quick):
        part = Part(mesh=mesh, path=f"<{kind} {label}>", units="m", sha256="", repairs=())
        cands = sample_candidates(part, n_samples, seed=0)
        side = np.ones(len(cands), dtype=bool)
        cap_max = None
        if kind == "cylinder":
            cap = np.abs(cands.normals[:, 2]) > 0.5          # caps: normal along the axis
            side = ~cap
            cap_max = float(np.max(np.abs(np.concatenate([cands.k1[cap], cands.k2[cap]]))))
        e1, e2 = _exact(kind, cands.points[side])
        hz_mean, hz_max = _errors(cands.k1[side], cands.k2[side], e1, e2)
        ik1, ik2 = igl_vertex_curvatures(mesh)
        v = np.asarray(mesh.vertices)
        g1, g2 = _exact(kind, v)
        # cylinder: every vertex is on a rim (an edge, no true value); compared with the side's
        ig_mean, ig_max = _errors(ik1, ik2, g1, g2)
        rows.append({
            "kind": kind, "mesh": label, "faces": len(mesh.faces),
            "edge_length": float(mesh.edges_unique_length.mean()),
            "samples": int(side.sum()),
            "hertzfix_mean": hz_mean, "hertzfix_max": hz_max,
            "igl_mean": ig_mean, "igl_max": ig_max,
            "cap_max_abs_k": cap_max,
        })
    slopes = []
    for kind in ("sphere", "cylinder", "torus"):
        rs = [r for r in rows if r["kind"] == kind]
        h = [r["edge_length"] for r in rs]
        slopes.append({"kind": kind,
                       "hertzfix_slope": _slope(h, [r["hertzfix_mean"] for r in rs]),
                       "igl_slope": _slope(h, [r["igl_mean"] for r in rs])})
    return rows, slopes


# ------------------------------------------------------------------------------------- driver

def run(quick: bool = False) -> dict:
    """Both sections; a JSON-serializable dict with keys ``hertz``, ``curvature``,
    ``curvature_slopes`` and ``settings``."""
    t0 = time.perf_counter()
    hertz = hertz_section(quick)
    curv, slopes = curvature_section(quick)
    return {
        "hertz": hertz,
        "curvature": curv,
        "curvature_slopes": slopes,
        "settings": {"quick": quick, "E_star": E_STAR, "r_rel2": R2, "ratios": list(RATIOS),
                     "grids": list(GRIDS_QUICK if quick else GRIDS_FULL),
                     "box_margin": _BOX_MARGIN, "radius": R, "torus_major_radius": R_MAJOR,
                     "seconds": time.perf_counter() - t0},
    }


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def _print_tables(res: dict) -> None:
    print("1. Hertz (hertzfix, theory §6) vs ContactMechanics FFT-BEM, elliptic paraboloid, "
          f"E* = {E_STAR:.4g} Pa, r_rel2 = {R2} m")
    print(f"{'r1/r2':>6} {'n':>4} {'px/b':>5} {'delta um':>8} {'F_num N':>11} {'F_hertz N':>11} "
          f"{'dF %':>7} {'a_num mm':>9} {'a_hz mm':>9} {'da %':>6} {'b_num mm':>9} {'b_hz mm':>9} "
          f"{'db %':>6} {'dA %':>6} {'a/r2':>6} {'it':>4}")
    for r in res["hertz"]:
        flag = " EDGE" if r["touches_edge"] else ""
        print(f"{r['ratio']:6g} {r['n']:4d} {r['px_per_b']:5.1f} {r['delta'] * 1e6:8.2f} "
              f"{r['F_num']:11.5g} {r['F_hertz']:11.5g} {r['F_dev_pct']:+7.3f} "
              f"{r['a_num'] * 1e3:9.5f} {r['a_hertz'] * 1e3:9.5f} {r['a_dev_pct']:+6.2f} "
              f"{r['b_num'] * 1e3:9.5f} {r['b_hertz'] * 1e3:9.5f} {r['b_dev_pct']:+6.2f} "
              f"{r['area_dev_pct']:+6.2f} {r['a_over_r2']:6.4f} {r['iterations']:4d}{flag}")
    print()
    print(f"2. Curvature error |k - k_exact| * R (R = {R} m; torus: minor radius, major "
          f"{R_MAJOR} m); hertzfix at sampled points, igl at vertices")
    print(f"{'part':>8} {'mesh':>12} {'faces':>7} {'edge mm':>8} {'hz mean':>9} {'hz max':>9} "
          f"{'igl mean':>9} {'igl max':>9} {'cap |k|max':>10}")
    for r in res["curvature"]:
        print(f"{r['kind']:>8} {r['mesh']:>12} {r['faces']:7d} {r['edge_length'] * 1e3:8.4f} "
              f"{r['hertzfix_mean']:9.2e} {r['hertzfix_max']:9.2e} {r['igl_mean']:9.2e} "
              f"{r['igl_max']:9.2e} {_fmt(r['cap_max_abs_k'], '10.1e'):>10}")
    print("log-log slope of the mean error vs mean edge length (- where at round-off):")
    for s in res["curvature_slopes"]:
        print(f"{s['kind']:>8}  hertzfix {_fmt(s['hertzfix_slope'], '5.2f'):>5}   "
              f"igl {_fmt(s['igl_slope'], '5.2f'):>5}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grids and meshes (seconds)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    res = run(quick=args.quick)
    if args.json:
        json.dump(res, sys.stdout)
        print()
    else:
        _print_tables(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
