"""Continuous refinement of chosen contacts on the surface (scipy.optimize, Powell).

The discrete search picks m of N sampled points; refinement then moves each contact within its
tangent plane by (u, v), projects it back onto the mesh (closest point), re-estimates the part's
curvature there and re-evaluates the screened quality. Moves that leave the contact's smooth
region, bring the contact ellipse within EDGE_MARGIN·a of a sharp edge or lose equilibrium are
rejected (penalized). Powell's method needs no gradients — the quality is a λ_min, not smooth
where eigenvalues cross — and works within box bounds of one candidate spacing. The result is
checked for reach before it is accepted.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from hertzfix.curvature import edge_distance, principal_curvatures
from hertzfix.errors import ConformingContact
from hertzfix.part import Candidates, closest_points, reachable

from .evaluate import INFEASIBLE, screen
from .problem import EDGE_MARGIN, apply_model, candidate_terms

__all__ = ["refine_contacts"]


class _Deadline(Exception):
    pass


def _contact_set(problem, points, faces, normals_hint=None):
    """ContactSet (and Candidates for the reach check) for points (m, 3) on faces (m,); None
    where a point lands on a face more concave than the tip (no Hertz contact there: the same
    check build_problem applies to the candidates)."""
    mesh = problem.part.mesh
    out, k1, k2, d1, d2, flat = principal_curvatures(mesh, points, faces, problem.segmentation)
    s = problem.settings
    if not np.all(1.0 / s.tip_radius + np.minimum(k1, k2) > 1e-9 / s.tip_radius):
        return None
    normals = -out
    k = np.stack([k1, k2], axis=1)
    d = np.stack([d1, d2], axis=1)
    terms = apply_model(candidate_terms(points, normals, k, d, s.tip_radius, problem.E_star,
                                        problem.p_allow, problem.origin, problem.L_inv), s.model)
    edist = edge_distance(problem.segmentation, points)
    cands = Candidates(points=points, normals=normals, k1=k1, k2=k2, d1=d1, d2=d2, face=faces,
                       edge_distance=edist,
                       region=problem.segmentation.face_region[faces], flat=flat)
    return terms, cands


def _exact_contact_set(problem, cands):
    """[issue 13] ContactSet (and the Candidates) from an exact surface model's evaluation; None
    where a point is more concave than the tip (as :func:`_contact_set`)."""
    s = problem.settings
    if not np.all(1.0 / s.tip_radius + np.minimum(cands.k1, cands.k2) > 1e-9 / s.tip_radius):
        return None
    k = np.stack([cands.k1, cands.k2], axis=1)
    d = np.stack([cands.d1, cands.d2], axis=1)
    terms = apply_model(candidate_terms(cands.points, cands.normals, k, d, s.tip_radius,
                                        problem.E_star, problem.p_allow, problem.origin,
                                        problem.L_inv), s.model)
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
    geometry = getattr(problem.part, "geometry", None)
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
        try:
            if geometry is not None:      # [issue 13] exact surface: project onto the same face
                built = _exact_contact_set(problem, geometry.evaluate(target, regions))
            else:
                points, _, faces = closest_points(mesh, target)
                if np.any(problem.segmentation.face_region[faces] != regions):
                    return -INFEASIBLE    # left its smooth region: rejected
                built = _contact_set(problem, points, faces)
        except ConformingContact:          # within the core's tolerance of conforming
            built = None
        if built is None:
            return -INFEASIBLE            # moved onto a conforming (too concave) face
        terms, cands = built
        if np.any(cands.edge_distance < EDGE_MARGIN * terms.a_max):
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


