"""Continuous refinement of chosen contacts on the surface (scipy.optimize, Powell).

The discrete search picks m of N sampled points; refinement then moves each contact within its
tangent plane by (u, v), projects it back onto the mesh (closest point), evaluates the part's
recognized surface there (``part.geometry.evaluate``: exact normal and curvatures on analytic
regions) and re-evaluates the screened quality. Moves that leave the contact's region, come
nearer than the edge margin to a sharp edge, let the contact ellipse reach a region boundary or
lose equilibrium are rejected (penalized). Powell's method needs no gradients — the quality is
a λ_min, not smooth where eigenvalues cross — and works within box bounds of one candidate
spacing. The result is checked for reach before it is accepted.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from hertzfix.errors import ConformingContact
from hertzfix.mesh.distance import closest_points
from hertzfix.reach import reachable

from .evaluate import INFEASIBLE, screen
from .problem import apply_model, candidate_terms, edge_violation

__all__ = ["refine_contacts"]


class _Deadline(Exception):
    pass


def _contact_set(problem, points, faces, regions):
    """ContactSet and Candidates for points (m, 3) on faces (m,) of regions (m,); None where
    a point lands where the part is more concave than the tip (no Hertz contact there: the same
    check build_problem applies to the candidates)."""
    cands = problem.geometry.evaluate(points, regions, project=False, face=faces)
    s = problem.settings
    k1, k2 = cands.k1, cands.k2
    if not np.all(np.isfinite(k1) & np.isfinite(k2)
                  & (1.0 / s.tip_radius + np.minimum(k1, k2) > 1e-9 / s.tip_radius)):
        return None
    k = np.stack([k1, k2], axis=1)
    d = np.stack([cands.d1, cands.d2], axis=1)
    terms = apply_model(candidate_terms(points, cands.normals, k, d, s.tip_radius, problem.E_star,
                                        problem.p_allow, problem.origin, problem.L_inv), s.model)
    return terms, cands


def refine_contacts(problem, indices, evaluator, max_evaluations=400):
    """Refine the contacts ``indices`` (m,) of the problem's candidates on the surface.

    Returns (ContactSet of the refined contacts or None if nothing improved, quality).
    The move of each contact is bounded by the candidates' mean spacing.
    """
    base = problem.terms.take(indices)
    cand = problem.candidates.select(indices)
    s = problem.settings
    q0 = float(screen(base, np.arange(len(base))[None], s.min_force_fraction, s.total_force,
                      problem.quality).score[0])
    if q0 <= INFEASIBLE:
        return None, q0
    mesh = problem.part.mesh
    spacing = float(np.sqrt(mesh.area / max(len(problem.candidates), 1)))
    t1 = cand.d1
    t2 = np.cross(-cand.normals, t1)
    regions = cand.region
    m = len(indices)
    best = {"q": q0, "x": np.zeros(2 * m), "terms": None}
    m_evals = [0]

    def evaluate(x):
        if evaluator.out_of_time() or m_evals[0] >= max_evaluations:
            raise _Deadline
        m_evals[0] += 1
        uv = x.reshape(m, 2) * spacing
        target = cand.points + uv[:, :1] * t1 + uv[:, 1:] * t2
        points, _, faces = closest_points(mesh, target)
        if np.any(problem.geometry.face_region[faces] != regions):
            return -INFEASIBLE            # left its region: rejected
        try:
            built = _contact_set(problem, points, faces, regions)
        except ConformingContact:          # within the core's tolerance of conforming
            built = None
        if built is None:
            return -INFEASIBLE            # moved onto a conforming (too concave) face
        terms, cands = built
        if np.any(edge_violation(cands, terms.a_max, s.edge_margin)):
            return -INFEASIBLE
        r = screen(terms, np.arange(m)[None], s.min_force_fraction, s.total_force,
                   problem.quality)
        q = float(r.score[0])
        if q > best["q"]:
            best.update(q=q, x=x.copy(), terms=(terms, cands))
            evaluator.trace.record("refine", q)
        return -q

    try:
        minimize(evaluate, np.zeros(2 * m), method="Powell", bounds=[(-1.0, 1.0)] * (2 * m),
                 options={"xtol": 1e-3, "ftol": 1e-9, "maxfev": max_evaluations})
    except _Deadline:
        pass
    evaluator.trace.evaluations += m_evals[0]
    if best["terms"] is None:
        return None, q0
    terms, cands = best["terms"]
    if not np.all(reachable(problem.part, cands, s.tip_radius, problem.approach_length)):
        return None, q0
    return terms, best["q"]


