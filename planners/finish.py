"""Finish a plan: the stiffest preload for the chosen contacts, and the full analysis.

The search works with screened preloads (planners.evaluate). For the answer, the contacts'
forces come from the convex stiffest-preload program (hertzfix.mechanics.preload, Clarabel, with
Ψ(δ) iterated to its fixed point and a certified dual bound), and the grasp is re-evaluated by the
core's generic analysis (hertzfix.mechanics.grasp.analyze) — the same path ``hertzfix analyze
plan.json`` takes, so the plan file re-evaluates to the same K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hertzfix.errors import ConformingContact, InfeasiblePreload, PlanningError
from hertzfix.mechanics.batch import contact_terms
from hertzfix.mechanics.grasp import Analysis, Finger, Grasp, MassProperties, analyze
from hertzfix.mechanics.preload import PreloadResult, stiffest_preload

from .problem import ContactSet, candidate_terms

__all__ = ["Finished", "finish"]


@dataclass(frozen=True)
class Finished:
    """grasp (with the chosen forces), analysis, preload (program result), quality (objective's
    value from the analysis: Hz or λ_min of K̄)."""

    grasp: Grasp
    analysis: Analysis
    preload: PreloadResult
    quality: float
    #: the program that chose the forces (plan.json preload.program): "stiffest" (the conic
    #: stiffest-preload program), "stiffest-friction" (with friction cones, docs/theory.md §18)
    #: or "settled" (a frictionless set of <= 6 contacts settled into equilibrium, §23)
    program: str = "stiffest"
    #: the settled contacts (program "settled"): the ContactSet the grasp was built from
    contacts: ContactSet | None = None


def finish(problem, contacts: ContactSet, W=None, f_min=None) -> Finished:
    """Stiffest preload of ``contacts`` (bounds ``contacts.f_max``; ``f_min`` (m,) N or the
    settings' floor; weight ``W`` (6, 6) or the problem's) and the full analysis."""
    if contacts.frictional:
        return _finish_friction(problem, contacts, W, f_min)
    if len(contacts) <= 6:
        return _finish_settled(problem, contacts, f_min)
    s = problem.settings
    hessian_at = _hessians(problem, contacts)

    if f_min is None:
        f_min = s.min_force_fraction * float(contacts.f_max.min())
    res = stiffest_preload(contacts.G, contacts.c, problem.W if W is None else W,
                           f_max=contacts.f_max, f_min=f_min,
                           total=s.total_force, hessian=hessian_at, length=problem.length)
    grasp = _grasp(problem, contacts, res.forces)
    analysis, quality = _analyze(problem, grasp)
    return Finished(grasp, analysis, res, quality)


def tip_radii(problem, contacts: ContactSet) -> np.ndarray:
    """(m,) m: each contact's tip radius (``contacts.tip``; the settings' one if not given)."""
    if contacts.tip is None:
        return np.full(len(contacts), float(problem.settings.tip_radius))
    return np.asarray(contacts.tip, dtype=float)


def _hessians(problem, contacts: ContactSet):
    """Ψ of ``contacts`` as a function of their overlaps (m,) m -> (m, 6, 6) (Prop. 4.1), for
    the preload programs' fixed point."""
    tip = tip_radii(problem, contacts)
    Es = np.full(len(contacts), problem.E_star)

    def hessian_at(delta):
        return contact_terms(contacts.points, contacts.normals, contacts.k, contacts.directions,
                             tip, Es, delta, problem.origin).hessians

    return hessian_at


def _grasp(problem, contacts: ContactSet, forces, tangential=None) -> Grasp:
    """The plan's Grasp: spherical tips of each contact's radius (``contacts.tip``, m) at
    ``contacts`` with ``forces`` (m,) N (and, with friction, the tangential preloads
    ``tangential`` (m, 3) N on the part)."""
    s = problem.settings
    m = len(contacts)
    radii = tip_radii(problem, contacts)
    made = {r: Finger("sphere", s.tip_material, radius=r) for r in dict.fromkeys(radii.tolist())}
    fingers = tuple(made[r] for r in radii.tolist())
    fric = {}
    if contacts.frictional:
        fric = {"friction": np.asarray(contacts.mu, dtype=float),
                "torsion": np.full(m, bool(s.torsion)),
                "tangential_forces": np.asarray(tangential, dtype=float)}
    return Grasp(points=contacts.points, normals=contacts.normals,
                 part_curvatures=contacts.k, part_directions=contacts.directions,
                 fingers=fingers, part_material=s.part_material,
                 overlaps=np.full(m, np.nan), forces=np.asarray(forces, dtype=float),
                 origin=np.asarray(problem.origin, dtype=float),
                 mass_properties=MassProperties(problem.mass, np.asarray(problem.origin, float),
                                                np.asarray(problem.inertia, float)), **fric)


def _analyze(problem, grasp: Grasp):
    """(the core's analysis of ``grasp``, the objective's value from it)."""
    s = problem.settings
    analysis = analyze(grasp, length=problem.length, criterion=s.criterion,
                       safety_factor=s.safety_factor)
    if s.objective == "frequency":
        quality = float(analysis.natural_frequencies[0])
    elif s.objective == "epsilon":
        from hertzfix.mechanics.epsilon import grasp_epsilon

        quality = float(grasp_epsilon(grasp, analysis).eps) if analysis.stable else \
            float(analysis.natural_frequencies[0])       # not held: negative, as the screen
    else:
        quality = float(analysis.scaled_lambda_min)
    return analysis, quality


def _finish_friction(problem, contacts: ContactSet, W=None, f_min=None) -> Finished:
    """The stiffest preload with friction cones (docs/theory.md §18,
    mechanics.preload.friction.stiffest_preload_friction: normal and tangential forces, K with
    the no-slip springs), the tangential forces kept within ``friction_use`` of the cones (all
    of the cone if the search's set needs more), and the core's analysis."""
    from hertzfix.mechanics.preload.friction import stiffest_preload_friction

    s = problem.settings
    hessian_at = _hessians(problem, contacts)

    if f_min is None:
        f_min = s.min_force_fraction * float(contacts.f_max.min())
    args = (contacts.G, contacts.Gt, contacts.D2u, contacts.mu, contacts.c, contacts.kt_coef,
            problem.W if W is None else W)
    kw = {"f_max": contacts.f_max, "f_min": f_min, "total": s.total_force,
          "hessian": hessian_at, "torsion_coef": contacts.torsion_coef, "length": problem.length}
    try:
        res = stiffest_preload_friction(*args, **kw, cone_fraction=s.friction_use)
    except InfeasiblePreload:
        if s.friction_use >= 1.0:
            raise
        res = stiffest_preload_friction(*args, **kw, cone_fraction=1.0)
    grasp = _grasp(problem, contacts, res.forces, res.tangential_forces)
    analysis, quality = _analyze(problem, grasp)
    return Finished(grasp, analysis, res, quality, program="stiffest-friction")


#: Gauss–Newton steps of :func:`_finish_settled` that move the contacts into equilibrium.
SETTLE_STEPS = 40
#: Relative equilibrium residual ‖Σ f g‖ / (Σ f ‖g‖) (torques over the length ℓ) a settled plan
#: must reach.
SETTLE_TOL = 1e-10
#: Largest move of a contact per step and in all, in tip radii.
SETTLE_STEP_MAX = 0.2
SETTLE_TOTAL_MAX = 2.0


def _finish_settled(problem, contacts: ContactSet, f_min=None) -> Finished:
    """A frictionless set of m <= d contacts held through curvature (docs/theory.md §23).

    Such a set is in equilibrium only on a lower-dimensional family of layouts (three balls in
    three dimples: the normals coplanar and concurrent), which sampled candidates meet only
    approximately. The contacts are moved on the part's surfaces into that family: Gauss–Newton
    on r(x) = Σ f_i g_i(x) (torques over ℓ) with the smallest step (the pseudo-inverse of its
    Jacobian in the contacts' tangent offsets, by central differences of the recognized surface
    evaluated afresh at each point), f the least-residual preload direction of the layout, until
    r vanishes to SETTLE_TOL. The forces are then the largest multiple of that direction within
    every contact's stress limit, as the screen chose them (a layout already in equilibrium, as
    a finished plan re-solved by its verification, is kept as it is). Raises InfeasiblePreload
    when the layout has no positive preload or does not reach equilibrium within
    SETTLE_TOTAL_MAX tip radii."""
    from hertzfix.mechanics.preload.wrench import equilibrium_residual

    from .evaluate import curvature_equilibrium

    s = problem.settings
    m = len(contacts)
    ell = problem.length
    scale_rows = np.r_[np.ones(3), np.full(3, 1.0 / ell)]

    cur = None
    # a layout already in equilibrium (a finished plan re-solved by its verification) stays
    v = np.linalg.svd(contacts.G * scale_rows)[0][:, -1]
    v = v * np.sign(v.sum())
    if np.all(v > 0) and np.linalg.norm((v @ contacts.G) * scale_rows) \
            <= SETTLE_TOL * np.sum(np.abs(v)):
        cur = contacts
    for target in (() if cur is not None else ("limits", "least-residual")):
        try:
            cur = _settle(problem, contacts, target, scale_rows)
            break
        except InfeasiblePreload:
            if target == "least-residual":
                raise
    lo = s.min_force_fraction * float(cur.f_max.min()) if f_min is None else f_min
    forces, ok, _, _ = curvature_equilibrium(cur, np.arange(m)[None], cur.f_max[None],
                                             np.array([lo]), s.total_force)
    f = forces[0]
    res = equilibrium_residual(cur.G, f, ell) if ok[0] else float("inf")
    if not (ok[0] and res <= 1e-8):
        raise InfeasiblePreload(f"these {m} frictionless contacts admit no positive preload in "
                                f"equilibrium (relative residual {res:.2g}): curvature does "
                                "not hold the part here")
    grasp = _grasp(problem, cur, f)
    analysis, quality = _analyze(problem, grasp)
    lam = float(problem.lambda_of_quality(quality))
    pre = PreloadResult(forces=f, overlaps=np.array([c.overlap for c in analysis.contacts]),
                        t=lam, lambda_min=lam,
                        frequency=math.sqrt(max(lam, 0.0)) / (2 * math.pi),
                        K=np.asarray(analysis.K, dtype=float), status="settled",
                        dual_bound=float("nan"), gap=float("nan"),
                        at_max=f >= cur.f_max * (1 - 1e-9), at_min=f <= lo * (1 + 1e-9),
                        budget_active=bool(s.total_force is not None
                                           and f.sum() >= s.total_force * (1 - 1e-9)),
                        iterations=1, converged=True, residual=res, dual_psd=None,
                        dual_equilibrium=None, dual_budget=0.0, solve_time=0.0)
    return Finished(grasp, analysis, pre, quality, program="settled", contacts=cur)


def _settle(problem, contacts: ContactSet, target: str, scale_rows) -> ContactSet:
    """Gauss–Newton of :func:`_finish_settled`: the contacts moved on the surface until the
    preload direction v balances, v = every contact at its stress limit (``target`` "limits":
    the stiffest layout of the family where it exists, e.g. balls at the dimples' bottoms) or
    the layout's least-residual direction ("least-residual")."""
    m = len(contacts)
    tip = tip_radii(problem, contacts)
    R = float(tip.max())
    in_R = R / tip                   # a move in units of the largest tip: each in its own radii

    def direction(cs):
        if target == "limits":
            return cs.f_max / cs.f_max.max()
        v = np.linalg.svd(cs.G * scale_rows)[0][:, -1]     # G's left singular vector of σ_min
        return v * np.sign(v.sum())

    def residual(cs, v):
        return (v @ cs.G) * scale_rows

    try:
        return _gauss_newton(problem, contacts, direction, residual, tip, R, in_R)
    except ConformingContact as exc:      # moved where its tip does not fit: not this layout
        raise InfeasiblePreload(f"these {m} frictionless contacts reach no equilibrium where "
                                f"their tips fit ({exc})") from None


def _gauss_newton(problem, contacts, direction, residual, tip, R, in_R) -> ContactSet:
    """The iteration of :func:`_settle` (its arguments: the target direction and residual, the
    contacts' tip radii (m,) m, the largest R and R / tip)."""
    m = len(contacts)
    cur = contacts
    start = contacts.points
    for _ in range(SETTLE_STEPS):
        v = direction(cur)
        r = residual(cur, v)
        if np.linalg.norm(r) <= SETTLE_TOL * np.sum(np.abs(v)):
            _check_settled(problem, cur, tip)
            return cur
        J = np.empty((6, 2 * m))       # in the tangent offsets, central differences
        for c in range(m):
            h = 1e-6 * tip[c]
            for j in range(2):
                step = np.zeros((m, 3))
                step[c] = h * cur.directions[c, j]
                plus = _contacts_at(problem, cur.points + step, tip)
                minus = _contacts_at(problem, cur.points - step, tip)
                J[:, 2 * c + j] = (residual(plus, v) - residual(minus, v)) / (2 * h)
        du = -np.linalg.lstsq(J, r, rcond=1e-10)[0].reshape(m, 2)
        big = (np.linalg.norm(du, axis=1) * in_R).max()
        if big > SETTLE_STEP_MAX * R:
            du *= SETTLE_STEP_MAX * R / big
        cur = _contacts_at(problem, cur.points + np.einsum("ij,ijk->ik", du, cur.directions),
                           tip)
        if (np.linalg.norm(cur.points - start, axis=1) * in_R).max() > SETTLE_TOTAL_MAX * R:
            break
    raise InfeasiblePreload(f"these {m} frictionless contacts reach no equilibrium within "
                            f"{SETTLE_TOTAL_MAX:g} tip radii of where the search put them")


def _check_settled(problem, cur: ContactSet, tip) -> None:
    """InfeasiblePreload unless the settled contacts keep the search's own tests of a candidate:
    the edge margin (their ellipses at the stress limit) and the tip test (clearance, standoff,
    approach; geometry.reach.reachable, the verification's) — settling may carry a contact to a
    dimple's rim or into a corner, which the verification would refuse."""
    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.geometry.reach import reachable

    from .problem import edge_violation

    geo = problem.geometry
    _, _, face = closest_points(problem.part.mesh, cur.points)
    fresh = geo.evaluate(cur.points, geo.face_region[face], project=True, face=face)
    near = edge_violation(fresh, cur.a_max, problem.settings.edge_margin)
    reach = reachable(problem.part, fresh, tip, problem.approach_length)
    bad = np.flatnonzero(near | ~reach)
    if len(bad):
        raise InfeasiblePreload(f"settling carries contact {int(bad[0])} "
                                + ("within the edge margin of a sharp edge" if near[bad[0]]
                                   else "where the tip does not fit (clearance or approach)"))


def _contacts_at(problem, points, tip=None) -> ContactSet:
    """The contact terms of spherical tips (radius ``tip`` m, one or (m,); default the
    settings' tip_radius) at ``points`` on the part, its surface evaluated there afresh
    (projected onto the recognized surface; normals into the part)."""
    from hertzfix.geometry.mesh.distance import closest_points

    s = problem.settings
    geo = problem.geometry
    _, _, face = closest_points(problem.part.mesh, points)
    fresh = geo.evaluate(points, geo.face_region[face], project=True, face=face)
    if not np.all(np.isfinite(np.stack([fresh.k1, fresh.k2]))):
        raise PlanningError("a settled contact has no curvature estimate (unknown surface)")
    k = np.stack([fresh.k1, fresh.k2], axis=1)
    d = np.stack([fresh.d1, fresh.d2], axis=1)
    return candidate_terms(fresh.points, fresh.normals, k, d,
                           s.tip_radius if tip is None else tip, problem.E_star,
                           problem.p_allow, problem.origin, problem.L_inv)
