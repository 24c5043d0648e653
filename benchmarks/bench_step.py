"""Benchmark: STEP parts with exact B-rep geometry against their STL twins.

For every STEP file in the real-parts folder (``../shared/realparts/step`` next to the
repository, or ``$HERTZFIX_REALPARTS/step``): the time to load it (read, tessellate, classify
edges) and to sample candidates with exact geometry, then ``plan_part`` with the default
settings — planned (lowest natural frequency, Hz) or refused (the reason). For the parts with
an STL twin, the mesh path is planned with the same settings, and the mesh path's curvature
estimate is compared with the exact one at the mesh's candidate points (each projected onto the
nearest B-rep face): the median and 95th percentile of |k_mesh − k_exact| / |k_exact| on curved
faces, the share of points on planar faces where the mesh gives a nonzero curvature, and the
median normal error.

    python benchmarks/bench_step.py [--time-limit 20] [--only NAME] [--no-plan] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: STEP file -> (STL twin, the twin's --units). The camerabase STL is x1000 (60000 units for a
#: 60 mm part): read in mm it is the same 60 m part as the STEP file's declared metres.
TWINS = {
    "pulley_freecad.step": ("pulley_freecad_pair.stl", "mm"),
    "flange_solidworks.step": ("flange_solidworks_pair.stl", "mm"),
    "screw_solidworks.step": ("screw_solidworks_pair.stl", "mm"),
    "wristmount_fusion.step": ("wristmount_fusion_pair.stl", "mm"),
    "retainer_ring_solidworks_inch.step": ("retainer_ring_solidworks_pair.stl", "mm"),
    "camerabase_metre_units.step": ("camerabase_x1000_pair.stl", "mm"),
}


def realparts_dir() -> Path | None:
    env = os.environ.get("HERTZFIX_REALPARTS")
    path = Path(env) if env else ROOT.parent / "shared" / "realparts"
    return path if (path / "step").is_dir() else None


def settings(time_limit: float):
    from hertzfix.materials import parse_material
    from hertzfix.planners import PlanSettings

    return PlanSettings(contacts=7, tip_radius=5e-3, tip_material=parse_material("bearing-steel"),
                        part_material=parse_material("aluminium-6061"), candidates=1500,
                        restarts=4, seed=0, time_limit=time_limit)


def plan_outcome(part, s) -> dict:
    """Plan and summarize: Hz and contact surfaces, or the refusal's message."""
    from hertzfix.errors import HertzfixError
    from hertzfix.planners.api import plan_part

    t = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = plan_part(part, s)
    except HertzfixError as exc:
        return {"planned": False, "reason": str(exc), "plan_s": time.perf_counter() - t}
    c = r.problem.candidates
    rows = r.contact_rows
    surf = None if c.surface is None else sorted(str(x) for x in c.surface[rows])
    curved = int(np.sum(np.maximum(np.abs(c.k1[rows]), np.abs(c.k2[rows])) > 0))
    return {"planned": True, "frequency_hz": r.quality, "plan_s": time.perf_counter() - t,
            "contact_surfaces": surf, "contacts_on_curved": curved,
            "search_s": r.timings.get("search")}


def curvature_comparison(step_part, mesh_part, n=1500) -> dict:
    """Mesh-path curvature (and normals) at the mesh's candidates against the exact values."""
    import trimesh

    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.geometry.part import sample_candidates

    lo_s, hi_s = step_part.mesh.bounds
    lo_m, hi_m = mesh_part.mesh.bounds
    size = float(np.linalg.norm(hi_s - lo_s))
    mc = sample_candidates(mesh_part, n=n, seed=0)
    registered = False
    if np.abs(lo_s - lo_m).max() > 1e-3 * size or np.abs(hi_s - hi_m).max() > 1e-3 * size:
        # the exporters used different frames: register the STL onto the STEP tessellation
        # (principal axes, then ICP; trimesh.registration), rigid, no scaling
        T, cost = trimesh.registration.mesh_other(mesh_part.mesh, step_part.mesh, samples=800,
                                                  scale=False, icp_first=10, icp_final=50,
                                                  reflection=False, seed=0)
        if not cost < 1e-3 * size:
            return {"aligned": False, "registration_rms_m": float(cost)}
        R = T[:3, :3]
        mc = type(mc)(**{**mc.__dict__, "points": mc.points @ R.T + T[:3, 3],
                         "normals": mc.normals @ R.T})
        registered = True
    _, dist, tri = closest_points(step_part.mesh, mc.points)
    g = step_part.geometry
    ex = g.evaluate(mc.points, g.triangle_face[tri])
    ok = (ex.edge_distance > 0) & np.isfinite(ex.k1) & (np.abs(
        np.einsum("ij,ij->i", ex.normals, mc.normals)) > 0.9)
    kx = np.stack([ex.k1, ex.k2], 1)[ok]
    km = np.stack([mc.k1, mc.k2], 1)[ok]
    curved = np.abs(kx[:, 0]) > 0
    kref = np.maximum(np.abs(kx).max(axis=1), 1e-300)
    rel = (np.abs(km - kx).max(axis=1) / kref)[curved]
    flat = ~curved & (ex.surface[ok] == "plane")
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", ex.normals[ok], mc.normals[ok]),
                                       -1, 1)))
    return {"aligned": True, "registered": registered, "points": int(ok.sum()),
            "curved_points": int(curved.sum()),
            "curved_rel_error_median": float(np.median(rel)) if curved.any() else None,
            "curved_rel_error_p95": float(np.percentile(rel, 95)) if curved.any() else None,
            "planar_points_with_mesh_curvature": float(
                np.mean(np.abs(km[flat]).max(axis=1) > 0)) if flat.any() else None,
            "normal_error_deg_median": float(np.median(ang))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--only", default=None, help="only STEP files whose name contains this")
    ap.add_argument("--json", action="store_true", help="print the results as JSON only")
    ap.add_argument("--quick", action="store_true", help="two parts (flange, wrist mount), "
                    "10 s plans")
    ap.add_argument("--no-plan", action="store_true", help="only load, sample and compare "
                    "curvature (no planning)")
    args = ap.parse_args(argv)
    base = realparts_dir()
    skipped = None
    if base is None:
        skipped = ("the real parts folder is missing (../shared/realparts or "
                   "$HERTZFIX_REALPARTS); nothing to do")
    else:
        try:
            from hertzfix.geometry.step import require_ocp

            require_ocp()
        except Exception as exc:                  # noqa: BLE001 - report and stop
            skipped = str(exc)
    if skipped:
        print(json.dumps({"skipped": skipped, "results": []}) if args.json
              else f"bench_step: {skipped}")
        return 0
    from hertzfix.geometry.part import load_part
    from hertzfix.geometry.step import load_step

    s = settings(10.0 if args.quick else args.time_limit)
    results = []
    log = sys.stderr if args.json else sys.stdout
    for path in sorted((base / "step").glob("*.st*p")):
        if args.only and args.only not in path.name:
            continue
        if args.quick and path.name not in ("flange_solidworks.step", "wristmount_fusion.step"):
            continue
        rec = {"file": path.name}
        t = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                part = load_step(path)
            rec["warnings"] = [str(w.message) for w in caught]
        except Exception as exc:                  # noqa: BLE001 - a refusal is a result
            rec.update(load_s=time.perf_counter() - t, exact={"planned": False,
                                                              "reason": str(exc)})
            results.append(rec)
            print(json.dumps(rec), file=log, flush=True)
            continue
        rec["load_s"] = time.perf_counter() - t
        t = time.perf_counter()
        cands = part.geometry.sample(s.candidates, s.seed)
        rec["candidates_s"] = time.perf_counter() - t
        rec.update(faces=len(part.geometry.faces), candidates=len(cands),
                   triangles=int(len(part.mesh.faces)))
        if not args.no_plan:
            rec["exact"] = plan_outcome(part, s)
        twin = TWINS.get(path.name)
        if twin and (base / twin[0]).exists():
            mesh_part = load_part(base / twin[0], units=twin[1])
            rec["twin"] = twin[0]
            if not args.no_plan:
                rec["mesh"] = plan_outcome(mesh_part, s)
            rec["curvature"] = curvature_comparison(part, mesh_part)
        results.append(rec)
        print(json.dumps(rec), file=log, flush=True)
    if args.json:
        print(json.dumps({"time_limit_s": s.time_limit, "candidates": s.candidates,
                          "tip_radius_m": s.tip_radius, "results": results}, allow_nan=True))
        return 0
    print()
    print(f"{'file':<36} {'load s':>7} {'cand s':>7} {'exact Hz':>10} {'mesh Hz':>10} "
          f"{'k err med':>9} {'k err p95':>9} {'flat≠0':>7}")
    for r in results:
        def hz(o):
            return f"{o['frequency_hz']:10.4g}" if o and o.get("planned") else f"{'refused':>10}"
        cv = r.get("curvature") or {}
        med = cv.get("curved_rel_error_median")
        p95 = cv.get("curved_rel_error_p95")
        fl = cv.get("planar_points_with_mesh_curvature")
        print(f"{r['file']:<36} {r.get('load_s', float('nan')):7.2f} "
              f"{r.get('candidates_s', float('nan')):7.2f} {hz(r.get('exact'))} "
              f"{hz(r.get('mesh')) if 'mesh' in r else '-':>10} "
              f"{'-' if med is None else f'{med:.2%}':>9} {'-' if p95 is None else f'{p95:.2%}':>9}"
              f" {'-' if fl is None else f'{fl:.1%}':>7}")
    for r in results:
        for kind in ("exact", "mesh"):
            o = r.get(kind)
            if o and not o.get("planned"):
                print(f"  {r['file']} ({kind}): refused: {o['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
