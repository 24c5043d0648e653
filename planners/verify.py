"""Verify a finished plan, independently of the numbers that steered the search.

For every final contact (docs/theory.md §3, §6):

- ``geometry``: the contact point is projected onto the tessellation again, its region found from
  the facet it lands on, and the recognized surface evaluated afresh there; the normal and the
  curvatures must agree with those the plan used (NORMAL_TOL_DEG, CURVATURE_TOL_REL), and on a
  freeform region the local fit must pass within the facet's sagitta bound of the facet
  (docs/theory.md Eq. 12.8; else the geometry there is unknown).
- ``clearance``: the tip sphere touching the recognized surface at the point, and swept back
  along the approach, keeps at least −1 µm of clearance to the part (the exact distance to the
  tessellation corrected by the facets' chord error; hertzfix.geometry.reach.tip_clearance); and it
  touches the part: its centre is no farther from the tessellation than the tip radius plus
  the chord error of the facet under the contact, within 1 µm (hertzfix.geometry.reach.tip_standoff;
  else the surface the plan used is not where the facets are). Both are
  hertzfix.geometry.reach.tip_check, the test the search puts every candidate and refined move
  through (docs/theory.md §24): a contact the search offers passes it here.
- ``edge_margin``: the point keeps the edge margin from every sharp edge and the contact
  ellipse (at the final force) does not reach any region boundary.
- ``hertz_validity``: a / r <= 0.1 at the final force (a the ellipse's semi-major axis, r the
  smaller relative radius and the smallest radius of either body).
- ``preload_resolve``: the stiffest preload is solved again with the re-estimated geometry; the
  quality must agree within PRELOAD_TOL_REL and the part must be stably held.

A plan whose lowest natural frequency is NEARLY_UNHELD_RATIO or more below the next is flagged
``nearly_unheld``: some motion is held only by curvature or by nothing real.
"""

from __future__ import annotations

import numpy as np

from hertzfix.contact import HERTZ_VALID_RATIO
from hertzfix.files import finite_or_none
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.reach import (
    CLEARANCE_TOLERANCE,
    STANDOFF_TOLERANCE,
    surface_points,
    tip_check,
)

from .problem import ContactSet, candidate_terms, edge_violation, with_friction

__all__ = ["verify_plan", "describe_failures", "CHECKS", "NORMAL_TOL_DEG", "CURVATURE_TOL_REL",
           "PRELOAD_TOL_REL", "NEARLY_UNHELD_RATIO"]

CHECKS = ("geometry", "clearance", "edge_margin", "hertz_validity", "preload_resolve")
#: Largest change of a contact normal between the plan and the re-estimate, degrees: exact
#: surfaces agree to ~1e-10°; a local freeform fit moves by ~0.1° with its neighbourhood.
NORMAL_TOL_DEG = 1.0
#: Largest change of a principal curvature, relative to max(|κ|, 1/tip radius) (the scale of the
#: relative curvature that enters Hertz' law): 5 % moves the contact stiffness by ~2 %.
CURVATURE_TOL_REL = 0.05
#: Largest relative change of the quality when the preload is re-solved on the re-estimated
#: geometry (the solver's own accuracy is ~1e-6).
PRELOAD_TOL_REL = 0.02
#: f_1 / f_2 below which a plan is "nearly unheld" (a 100x lower frequency is a 10⁴x softer mode).
NEARLY_UNHELD_RATIO = 1e-2


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def verify_plan(problem, contacts: ContactSet, finished, finish_fn) -> dict:
    """Run the checks (module docstring) on a finished plan -> the plan.json ``verification``
    dict (interfaces section B), with ``failed_contacts``: the indices of failing contacts.

    ``finish_fn(problem, contacts) -> Finished`` solves the stiffest preload (planners.finish).
    """
    s = problem.settings
    part = problem.part
    geo = problem.geometry
    g, a = finished.grasp, finished.analysis
    m = g.m
    points = np.asarray(g.points, dtype=float)
    normals = np.asarray(g.normals, dtype=float)
    k_old = np.asarray(g.part_curvatures, dtype=float)
    # [issue 30] each contact's own tip: the radius of its finger in the plan (docs/theory.md §25)
    tip_r = np.array([float(f.radius) for f in g.fingers])
    _, _, face = closest_points(part.mesh, points)
    region = geo.face_region[face]
    known = getattr(geo, "evaluate_known", None)     # also: a freeform fit missing its facet
    if known is not None:
        fresh, unknown = known(points, region, project=True, face=face)
    else:
        fresh, unknown = geo.evaluate(points, region, project=True, face=face), np.zeros(m, bool)
    # geometry
    dn = _angle_deg(normals, fresh.normals)
    k_new = np.stack([fresh.k1, fresh.k2], axis=1)
    kscale = np.maximum(np.abs(k_old).max(axis=1), 1.0 / tip_r)
    dk = np.where(np.isfinite(k_new).all(axis=1),
                  np.abs(k_new - k_old).max(axis=1) / kscale, np.inf)
    geometry_ok = (dn <= NORMAL_TOL_DEG) & (dk <= CURVATURE_TOL_REL) & ~unknown
    # clearance: the tip on the recognized surface, at the contact and along the approach —
    # the search's own test (reach.tip_check, docs/theory.md §24), on the plan's points
    tip = tip_check(part, points, normals, tip_r, problem.approach_length,
                    surface=surface_points(part, points))
    clearance, standoff, approach_ok = tip.clearance, tip.standoff, tip.approach_clear
    clearance_ok = tip.ok
    # edge margin and Hertz validity at the final force
    a_final = np.array([c.semi_axes[0] for c in a.contacts])
    edge_ok = ~edge_violation(fresh, a_final, s.edge_margin)
    a_over_r = np.array([max(c.a_over_r_rel2, c.a_over_r_body) for c in a.contacts])
    valid_ok = a_over_r <= HERTZ_VALID_RATIO * (1 + 1e-9)     # forces at the limit: round-off
    # the stiffest preload again, on the re-estimated geometry
    resolve_ok = np.ones(m, dtype=bool)
    resolved = None
    reason = None
    if np.all(np.isfinite(k_new)):
        d_new = np.stack([fresh.d1, fresh.d2], axis=1)
        try:
            again = candidate_terms(points, fresh.normals, k_new, d_new, tip_r,
                                    problem.E_star, problem.p_allow, problem.origin,
                                    problem.L_inv)
            if contacts.frictional:        # [issue 28] the same friction model, re-estimated
                again = with_friction(again, s.friction, s.torsion, None,
                                      s.part_material, s.tip_material, problem.L_inv,
                                      s.friction_use)
            fin2 = finish_fn(problem, again)
            resolved = float(fin2.quality)
            rel = abs(resolved - finished.quality) / max(abs(finished.quality), 1e-300)
            if not fin2.analysis.stable or rel > PRELOAD_TOL_REL:
                resolve_ok[:] = False
                reason = (f"re-solved preload gives {resolved:.5g} (plan {finished.quality:.5g}, "
                          f"stable {'yes' if fin2.analysis.stable else 'no'})")
        except Exception as exc:                   # a core error: the check fails, with it
            resolve_ok[:] = False
            reason = f"re-solving the preload failed: {exc}"
    else:
        resolve_ok[:] = False
        reason = "no curvature at some contact"
    per = []
    for i in range(m):
        checks = (("geometry", geometry_ok[i]), ("clearance", clearance_ok[i]),
                  ("edge_margin", edge_ok[i]), ("hertz_validity", valid_ok[i]),
                  ("preload_resolve", resolve_ok[i]))
        failed = [name for name, ok in checks if not ok]
        per.append({"region": int(region[i]), "face": None, "mesh_face": int(face[i]),
                    "surface": str(fresh.surface[i]),
                    **({"tip_radius_m": float(tip_r[i])} if s.tip_radii else {}),
                    "clearance_m": float(clearance[i]),
                    "standoff_m": float(standoff[i]),
                    "approach_clear": bool(approach_ok[i]),
                    "normal_change_deg": float(dn[i]),
                    "curvature_change_rel": float(dk[i]),
                    # null: no sharp edge / no open boundary on the part (docs/formats.md)
                    "edge_distance_m": finite_or_none(fresh.edge_distance[i]),
                    "boundary_distance_m": finite_or_none(fresh.boundary_distance[i]),
                    "a_over_r": float(a_over_r[i]),
                    "passed": not failed, "failed": failed})
    freqs = a.natural_frequencies
    nearly = False
    ratio = None
    if freqs is not None and len(freqs) > 1 and freqs[1] > 0:
        ratio = float(freqs[0] / freqs[1])
        nearly = bool(ratio < NEARLY_UNHELD_RATIO) and not _held_by_springs(a, problem.W)
    finite = np.isfinite
    worst = {"clearance_m": float(clearance.min()),
             "standoff_m": float(standoff.max()),
             "normal_change_deg": float(dn.max()),
             "curvature_change_rel": float(dk.max()) if finite(dk).all() else None,
             "edge_distance_m": finite_or_none(np.min(fresh.edge_distance)),
             "a_over_r": float(a_over_r.max())}
    failed_idx = [i for i, c in enumerate(per) if not c["passed"]
                  and c["failed"] != ["preload_resolve"]]
    passed = all(c["passed"] for c in per) and not nearly
    return {"checks": list(CHECKS), "passed": bool(passed), "worst": worst,
            "tolerances": {"normal_change_deg": NORMAL_TOL_DEG,
                           "curvature_change_rel": CURVATURE_TOL_REL,
                           "clearance_m": -CLEARANCE_TOLERANCE,
                           "standoff_m": STANDOFF_TOLERANCE,
                           "edge_margin_m": s.edge_margin, "a_over_r": HERTZ_VALID_RATIO,
                           "preload_rel": PRELOAD_TOL_REL},
            "preload_resolved_quality": resolved, "preload_resolve_note": reason,
            "nearly_unheld": nearly, "lowest_to_next_frequency": ratio,
            "contacts": per, "failed_contacts": failed_idx,
            "near_limit": [i for i in range(m) if a_over_r[i] > 0.8 * HERTZ_VALID_RATIO]}


#: Share of the lowest mode's stiffness from the first-order springs (normal, and with friction
#: the tangential and torsional ones) above which a soft lowest mode is a real, measured
#: stiffness (two soft fingers: the spin about the line through them is held by their torsion
#: alone), not one "held only by curvature or by nothing real".
SPRING_SHARE = 0.5


def _held_by_springs(analysis, W) -> bool:
    """Whether the lowest mode of K x = λ W x gets at least SPRING_SHARE of its stiffness from
    K_first_order (the contacts' springs) rather than from the curvature terms."""
    from scipy.linalg import eigh

    K = np.asarray(analysis.K, float)
    try:
        lam, X = eigh(K, W)
    except (ValueError, np.linalg.LinAlgError):
        return False
    x = X[:, 0]
    total = float(x @ K @ x)
    return total > 0 and float(x @ np.asarray(analysis.K_first_order, float) @ x) \
        >= SPRING_SHARE * total


def describe_failures(ver: dict) -> str:
    """One line naming each failing contact and its failed checks."""
    parts = [f"contact {i}: {', '.join(c['failed'])}" for i, c in enumerate(ver["contacts"])
             if c["failed"]]
    if ver.get("nearly_unheld"):
        parts.append(f"nearly unheld (lowest/next frequency {ver['lowest_to_next_frequency']:.2g})")
    if ver.get("preload_resolve_note"):
        parts.append(ver["preload_resolve_note"])
    return "; ".join(parts)

