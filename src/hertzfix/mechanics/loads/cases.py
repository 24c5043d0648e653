"""One load case solved at multiplier 1 with its events, every case of a grasp, and the
analysis JSON's ``loads`` list (docs/theory.md §11, §19, docs/formats.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hertzfix.contact import flat as flat_law
from hertzfix.contact.limits import force_limits
from hertzfix.mechanics.grasp import Analysis, Grasp
from hertzfix.mechanics.grasp.analysis import flat_force_limits
from hertzfix.mechanics.loads.equilibrium import (
    Solution,
    linear_displacement,
    point_displacement,
    reference_pose,
    solve_equilibrium,
    twist_between,
)
from hertzfix.mechanics.loads.events import (
    EVENT_RTOL,
    PathRecord,
    _first_multiplier,
    find_multiplier,
)
from hertzfix.mechanics.loads.friction import frictional_stiffness
from hertzfix.mechanics.loads.overlap import ContactModel, contact_model
from hertzfix.mechanics.loads.reader import LoadCase, Loads, _point_loads, case_wrench
from hertzfix.mechanics.stiffness import (
    is_positive_definite,
    overlap_gradient,
    rocking_stiffness_matrix,
    scaled_stiffness,
    stiffness_matrix,
)

__all__ = [
    "CaseResult",
    "analyze_case",
    "analyze_loads",
    "contact_force_limits",
    "loads_to_dict",
    "loads_stiffness",
]


@dataclass(frozen=True)
class CaseResult:
    """The result of one load case (interfaces D / the analysis JSON's ``loads`` entry)."""

    name: str
    wrench: np.ndarray
    displacement: np.ndarray | None
    points: dict
    linear_displacement: np.ndarray
    linear_points: dict
    forces: np.ndarray | None
    lifted_off: list
    lift_off_multiplier: float | None
    stress_multiplier: float | None
    stress_ratios: np.ndarray | None
    holds: bool
    converged: bool
    residual: float
    iterations: int
    #: K holds the part (positive definite); False: the part is free to move along the
    #: analysis' free_motions, and any load with a component along them has no equilibrium
    held: bool = True
    #: with friction (docs/theory.md §19): the multiplier at which the part slides (no
    #: equilibrium) and at which the first contact is in full slip (None: frictionless, or not
    #: reached below MULTIPLIER_MAX); the contacts in full slip at 1× (0-based); the tangential
    #: forces (m, 3) N on the part at 1× (zeros for a frictionless grasp; None: no equilibrium)
    slip_multiplier: float | None = None
    first_slip_multiplier: float | None = None
    slipping: list = field(default_factory=list)
    tangential_forces: np.ndarray | None = None
    friction: bool = False
    #: flat pads whose rim has unloaded at 1× (rocking moment >= f a0 / 3, docs/theory.md §21)
    edge_lifted: list = field(default_factory=list)


def analyze_case(model: ContactModel, K, case: LoadCase, points: dict, ref: Solution,
                 f_limit=None, stable=True) -> CaseResult:
    """Solve one case at multiplier 1 and find its lift-off and stress multipliers (and with
    friction its slip multipliers, docs/theory.md §19).

    p_max grows monotonically with f at fixed geometry (Eq. 3–4), so "some f_i reaches its force
    limit" is the stress event (:func:`find_multiplier`). A case holds when no contact lifts
    off, every force is within its limit, and (with friction) no contact is in full slip at 1×.

    Parameters
    ----------
    model : ContactModel
    K : (6, 6) float
        The stiffness at the preload (with friction: :func:`loads_stiffness`).
    case : LoadCase
    points : dict
        name -> (3,) m points whose displacements are reported.
    ref : Solution
        The unloaded pose.
    f_limit : (m,) float, N, optional
        Stress-limited forces (without: no stress multiplier or ratios).
    stable : bool
        K is positive definite (else the linear model has no answer and its fields are None).

    Returns
    -------
    CaseResult
    """
    g = model.grasp
    F, p = _point_loads(case, g)
    T = case.torque
    w = case_wrench(case, g)
    names = list(points)
    X = np.array([points[k] for k in names]).reshape(-1, 3)

    def solve(lam, start):
        return solve_equilibrium(model, lam * F, p, lam * T, start=start)

    one = solve(1.0, ref)
    if not one.converged:                 # continuation from below for a hard case
        prev = ref
        for lam in (0.25, 0.5, 0.75, 1.0):
            prev = solve(lam, prev)
            if not prev.converged:
                break
        one = prev if prev.converged else one
    def solve_tight(lam, start):
        return solve_equilibrium(model, lam * F, p, lam * T, start=start, rtol=EVENT_RTOL)

    stress_mult = slip_mult = first_slip = None
    frictional = model.friction is not None
    d_limit = None if f_limit is None else model.law.overlap(f_limit)
    if not stable:
        # K does not hold the part: it escapes along a free or unstable motion under any
        # fraction of a load (the solves above may still balance a load that does no work on
        # them, but that equilibrium is not a held part) — lift-off at 0, no stress event
        lift_mult = 0.0
        if frictional:
            slip_mult = first_slip = 0.0
    else:
        first = _first_multiplier(model, K, w, stable)
        # with friction, one path shared by the four event searches (docs/theory.md §21, the
        # event search's shared path): a step one search made is not solved again, and the
        # first-slip search starts at the last recorded equilibrium before its event; lift,
        # stress and slip follow their own paths from 0 (slip: its event is "no equilibrium",
        # which only its own failures decide). Frictionless: two searches, each its own path
        path = PathRecord(solve_tight) if frictional else None
        lift_mult = find_multiplier(model, solve_tight, ref, "lift", first=first, record=path)
        if d_limit is not None:
            stress_mult = find_multiplier(model, solve_tight, ref, "stress", d_limit,
                                          first=first, record=path, resume=False)
        if frictional:
            slip_mult = find_multiplier(model, solve_tight, ref, "slip", first=first,
                                        record=path)
            first_slip = find_multiplier(model, solve_tight, ref, "first_slip", first=first,
                                         record=path, resume=True)
    q_lin, u_lin = linear_displacement(K, w, g.origin, X, stable)
    if u_lin is None:
        u_lin = [None] * len(names)
    if one.converged:
        disp = twist_between(one, ref)
        u = point_displacement(one, ref, g.origin, X)
        lifted = [int(i) for i in np.flatnonzero(one.delta <= 0)]
        edge = _edge_lifted(model, one, lifted)
        f_eq = equivalent_forces(model, one)
        ratios = None if f_limit is None else _stress_ratios(model, f_eq, f_limit)
        within = f_limit is None or bool(np.all(f_eq <= f_limit))
        slipping = [] if one.slip_margins is None else \
            [int(i) for i in np.flatnonzero(one.slip_margins <= 0)]
        holds = not lifted and not edge and within and bool(stable) and not slipping
        forces = one.forces
        tangential = np.zeros((g.m, 3)) if one.tangential is None else one.tangential
    else:
        disp, u, lifted, ratios, holds, forces = None, None, [], None, False, None
        slipping, tangential, edge = [], None, []
    return CaseResult(
        name=case.name, wrench=w, displacement=disp,
        points={k: (None if u is None else u[j]) for j, k in enumerate(names)},
        linear_displacement=q_lin, linear_points={k: u_lin[j] for j, k in enumerate(names)},
        forces=forces, lifted_off=lifted, lift_off_multiplier=lift_mult,
        stress_multiplier=stress_mult, stress_ratios=ratios, holds=bool(holds),
        converged=one.converged, residual=one.residual, iterations=one.iterations,
        held=bool(stable), slip_multiplier=slip_mult, first_slip_multiplier=first_slip,
        slipping=slipping, tangential_forces=tangential, friction=frictional,
        edge_lifted=edge)


def _edge_lifted(model: ContactModel, sol: Solution, lifted) -> list:
    """The flat pads (not already lifted off) whose rocking moment has reached f a0 / 3
    (Eq. 21.6): their rim has unloaded."""
    if sol.rocking is None or model.a0 is None:
        return []
    i = np.flatnonzero(np.isfinite(model.a0))
    bad = i[sol.rocking[i] >= sol.forces[i] * model.a0[i] / 3]
    return [int(j) for j in bad if int(j) not in lifted]


def equivalent_forces(model: ContactModel, sol: Solution):
    """The forces the stress checks use (docs/theory.md §21, Eq. 21.18): a flat pad carrying a
    rocking moment M is checked at f + 3|M|/a0, the centred force whose rim pressure equals the
    loaded side's (21.5); every other contact at its force.

    Parameters
    ----------
    model : ContactModel
    sol : Solution

    Returns
    -------
    (m,) float, N
    """
    f = np.array(sol.forces, dtype=float)
    if sol.rocking is not None and model.a0 is not None:
        i = np.flatnonzero(np.isfinite(model.a0))
        f[i] = f[i] + 3.0 * sol.rocking[i] / model.a0[i]
    return f


def _stress_ratios(model: ContactModel, forces, f_limit):
    """Each contact's peak pressure over its limit at these forces: Hertz (f/f_lim)^(1/3)
    (Eq. 4 at fixed geometry); a flat pad's rounded-rim p_max(f)/p_max(f_lim) (Eq. 21.9)."""
    ratios = np.cbrt(forces / f_limit)
    g = model.grasp
    E_star = g.effective_moduli()
    for i in np.flatnonzero(g.flat):
        fg = g.fingers[i]
        if fg.edge_radius is None or not np.isfinite(f_limit[i]):
            continue
        p_lim = flat_law.rounded_max_pressure(f_limit[i], fg.radius, fg.edge_radius,
                                              E_star[i])[0]
        p = flat_law.rounded_max_pressure(forces[i], fg.radius, fg.edge_radius, E_star[i])[0] \
            if forces[i] > 0 else 0.0
        ratios[i] = p / p_lim
    return ratios


def contact_force_limits(grasp: Grasp, criterion: str = "tresca", safety_factor: float = 1.5):
    """Each contact's force limit, the ONE place the load analysis gets its force limits.

    First yield of either body divided by the safety factor, or Hertz validity (a <= 0.1 r) where
    that is lower (docs/theory.md §6b), via :func:`hertzfix.contact.limits.force_limits`.

    Parameters
    ----------
    grasp : Grasp
    criterion : {"tresca", "von-mises"}
    safety_factor : float

    Returns
    -------
    (m,) float, N, or None
        None when a body's yield strength is unknown.
    """
    if np.any(grasp.flat):
        # flat pads: the rounded rim's rule (Eq. 21.10; a sharp rim has none: no stress
        # checks); the other contacts as below
        out = flat_force_limits(grasp, criterion, safety_factor)
        rest = np.flatnonzero(~grasp.flat)
        if len(rest):
            sub = contact_force_limits(grasp.subset(rest), criterion, safety_factor)
            if sub is None:
                return None
            out[rest] = sub
        return out if np.all(np.isfinite(out)) else None
    f_max, *_, lim = force_limits(grasp, criterion, safety_factor, need_stress=False)
    if not np.all(np.isfinite(lim.force_limit)):
        return None
    return np.asarray(f_max, dtype=float)


def analyze_loads(grasp: Grasp, analysis: Analysis, loads: Loads, f_limit=None):
    """Every case of ``loads`` on the preloaded grasp (docs/theory.md §11).

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp``.
    loads : Loads
    f_limit : (m,) float, N, optional
        Each contact's stress-limited force (without it the stress multiplier and ratios are
        None).

    Returns
    -------
    list of CaseResult
    """
    model = contact_model(grasp, analysis)
    ref = reference_pose(model)
    K, stable = analysis.K, analysis.stable
    if model.friction is not None:
        K, stable = loads_stiffness(model, analysis)
    return [analyze_case(model, K, c, loads.points, ref, f_limit, stable)
            for c in loads.cases]


def loads_stiffness(model: ContactModel, analysis: Analysis):
    """The stiffness at the preload that the load analysis uses, and whether it holds the part.

    Frictionless: the analysis' K and ``stable``. With friction: the frictionless K of the
    preload (Σ k ∇δ ∇δᵀ + f Ψ, Eq. 10, k the normal springs with the clamps' roles, and the
    flat pads' rocking springs, §21) plus the frictional terms of docs/theory.md §19
    (:func:`hertzfix.mechanics.loads.friction.frictional_stiffness`), positive definite when its
    scaled K̄ is (§8).

    Parameters
    ----------
    model : ContactModel
    analysis : Analysis

    Returns
    -------
    K : (6, 6) float
    stable : bool
    """
    if model.friction is None:
        return analysis.K, analysis.stable
    g = model.grasp
    grads = overlap_gradient(g.points - g.origin, g.normals)
    K0 = stiffness_matrix(model.normal_springs(model.delta0), model.law.force(model.delta0),
                          grads, model.psi0)[0]
    if model.has_flat:
        K0 = K0 + rocking_stiffness_matrix(model.k_rock, g.normals)
    K = frictional_stiffness(model.friction, K0)
    stable = bool(is_positive_definite(scaled_stiffness(K, analysis.length, analysis.k0)))
    return K, stable


def _lst(x):
    return None if x is None else np.asarray(x, float).tolist()


def loads_to_dict(results) -> list:
    """The analysis JSON's ``loads`` list (docs/formats.md).

    Parameters
    ----------
    results : list of CaseResult

    Returns
    -------
    list of dict
    """
    return [{
        "name": r.name, "wrench": _lst(r.wrench), "displacement": _lst(r.displacement),
        "points": {k: _lst(v) for k, v in r.points.items()},
        "linear_displacement": _lst(r.linear_displacement),
        "linear_points": {k: _lst(v) for k, v in r.linear_points.items()},
        "forces": _lst(r.forces), "lifted_off": list(r.lifted_off),
        "lift_off_multiplier": r.lift_off_multiplier, "stress_multiplier": r.stress_multiplier,
        "holds": r.holds, "held": r.held, "stress_ratios": _lst(r.stress_ratios),
        "converged": r.converged, "residual_relative": r.residual, "iterations": r.iterations,
        "slip_multiplier": r.slip_multiplier, "first_slip_multiplier": r.first_slip_multiplier,
        "slipping": list(r.slipping), "tangential_forces": _lst(r.tangential_forces),
        "edge_lifted_off": list(r.edge_lifted),
    } for r in results]
