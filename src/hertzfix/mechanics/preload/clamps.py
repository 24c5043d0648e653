"""The least clamp forces that hold every load case with a margin (docs/theory.md §22).

A fixture's contacts are locators (position-controlled) and clamps (force-controlled, or locked
after clamping: docs/theory.md §21). Given the load cases' wrenches w_k (N, N·m about the
grasp's origin, :func:`hertzfix.mechanics.loads.case_wrench`) and a margin M ≥ 1, the program
finds the clamp forces c (N, one per clamp, shared by every case) of least total Σ c such that
each case scaled by M is statically admissible at the undisplaced part (the statics linearized
at the preload, Eq. 22.2–22.6):

- equilibrium: Σ_i (N_ki (n_i; r_i × n_i) + Σ_j T_kij g_ij) + M w_k = 0 for every case k and for
  the preload itself (k = 0, w_0 = 0);
- every clamp pushes with its set force in every case, N_ki = c_i: exact for an ideal clamp
  (force-controlled, no actuator spring); for a locked clamp or one with an actuator spring an
  approximation that only the nonlinear check corrects (left free under load, ≥ floor, as a
  locator, the rigid statics would let the clamp and the locators squeeze the part without
  bound — no compatibility — and find any friction force it needs);
- no sliding: ‖T_ki‖ ≤ μ_i N_ki (second-order cones); no lifting off: N_ki ≥ floor (N);
- every contact under its stress force limit, N_ki ≤ F_lim,i (docs/theory.md §6b); every clamp
  under its maximum force, floor ≤ c_i ≤ c_max,i.

It is a second-order cone program (cvxpy + Clarabel, scaled as the preload programs, §8); a
second one keeps the least total and picks the clamp forces of least ‖c‖² (the least total
alone leaves a symmetric vise's split between its clamps free), and a third the preload of least
tangential force.

The rigid statics lets every friction cone fill at once, which elastic contacts do not do. With
``springs`` (:class:`ContactSprings` of the analysis at the preload, Eq. 22.10) the statics is the
linearized *elastic* one (Eq. 22.10–22.12): each case's contact forces are the preload's plus
those of one small twist z_k of the part through the contacts' no-slip springs (normal f′, an
ideal clamp's 0, tangential Mindlin K_t, a flat pad's rocking), z_k a variable of the program
and the forces linear in it, so the cones stay second-order cones.
:func:`clamp_forces_for_loads` solves it with the springs at the rigid answer's preload and
again at each new preload until the forces settle (Hertz springs ∝ N^{1/3}).
:func:`verify_clamp_forces` runs the nonlinear load analysis (docs/theory.md §11, §19) with the
chosen forces.

Arrays: rows over the m contacts (points (m, 3) m, normals (m, 3) unit into the part); wrenches
(6,) translation first.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hertzfix.errors import InvalidInput, PlanningError
from hertzfix.mechanics.frames import length_scale
from hertzfix.mechanics.preload.friction import tangent_basis, tangential_wrenches
from hertzfix.mechanics.preload.solver import clarabel_solve, import_cvxpy
from hertzfix.mechanics.stiffness import overlap_gradient

__all__ = ["ClampForces", "ContactSprings", "contact_springs", "elastic_stiffness",
           "minimal_clamp_forces", "clamp_forces_for_loads", "SPRING_RTOL", "MAX_SPRING_ROUNDS",
           "PRELOAD_FRICTION_USE",
           "verify_clamp_forces", "case_checks", "clamp_forces_to_dict", "contact_wrench_bases",
           "HoldingForces", "holding_clamp_forces", "shortfall", "DUAL_TOL", "TOTAL_RTOL",
           "VERIFY_RTOL", "LIFT_OFF_FLOOR", "SCALE_OVERSHOOT", "MAX_SCALE_ROUNDS"]

#: A constraint binds a case when its dual (the sensitivity of Σ c, N per N, to the constraint's
#: bound, in the program's scaled units) exceeds this.
DUAL_TOL = 1e-6
#: The second stage keeps Σ c within this relative slack of the least total.
TOTAL_RTOL = 1e-9
#: The least normal force (N) of a locator under every case and of a clamp: the statics' "no
#: lift-off" with a small reserve (an unloaded Hertz contact has no stiffness), as the preload
#: programs' f_min.
LIFT_OFF_FLOOR = 1.0
#: Each scaling of :func:`holding_clamp_forces` overshoots the shortfall by this fraction (the
#: multipliers grow a little slower than the preload: Hertz stiffness ∝ N^(1/3)).
SCALE_OVERSHOOT = 0.02
#: The most scalings :func:`holding_clamp_forces` tries.
MAX_SCALE_ROUNDS = 8
#: The nonlinear check passes where every multiplier reaches (1 − VERIFY_RTOL) M.
VERIFY_RTOL = 1e-4
#: The elastic statics' springs are recomputed at each new preload until no clamp force changes
#: by more than this fraction of the largest (docs/theory.md Eq. 22.13) ...
SPRING_RTOL = 1e-4
#: ... or this many times.
MAX_SPRING_ROUNDS = 12
#: In the elastic statics the preload's tangential forces stay within this fraction of their
#: cones, ‖T_0i‖ ≤ u μ_i N_0i (docs/theory.md Eq. 22.12): a case's forces are T_0 + ΔT, and a
#: preload on its cone's edge, leaning against the coming load, would count on a tangential
#: preload no clamping sets on purpose (and start in full slip); 0.5 as the preload programs'
#: --friction-use (§18).
PRELOAD_FRICTION_USE = 0.5


@dataclass(frozen=True)
class ClampForces:
    """The least clamp forces of :func:`minimal_clamp_forces`.

    clamps : (k,) int, the clamp contacts (0-based); forces : (k,) N, each clamp's force to set;
    total : N, Σ forces (the minimized objective); objective : "sum"; margin : M; floor : N;
    preload : (m,) N, every contact's normal force at the preload (the clamps' = forces);
    preload_tangential : (m, 3) N on the part; case_names : the cases; case_forces : per case
    (m,) N normal forces at M × the case; case_tangential : per case (m, 3) N; binding : per
    case a list of {"constraint": "slip" | "lift_off" | "stress" | "rocking", "contact": i},
    the constraints whose duals are positive (they set the clamp forces); at_max : (k,) bool,
    clamps at their maximum force; residual : the largest relative equilibrium residual;
    status : the solver's; statics : "rigid" (Eq. 22.2–22.6) or "elastic" (with Eq.
    22.10–22.12); spring_rounds : the elastic programs solved (0: rigid); rigid_forces : (k,) N,
    the rigid statics' forces (None: not computed); twists : per case (6,) the twist (m, rad)
    of the elastic statics at M × the case (None: rigid).
    """

    clamps: np.ndarray
    forces: np.ndarray
    total: float
    margin: float
    floor: float
    preload: np.ndarray
    preload_tangential: np.ndarray
    case_names: tuple
    case_forces: tuple
    case_tangential: tuple
    binding: tuple
    at_max: np.ndarray
    residual: float
    status: str
    objective: str = "sum"
    verification: list = field(default_factory=list)
    statics: str = "rigid"
    spring_rounds: int = 0
    rigid_forces: np.ndarray | None = None
    twists: tuple | None = None


@dataclass(frozen=True)
class ContactSprings:
    """The contacts' linear springs at a preload (docs/theory.md Eq. 22.10), as in K (§17, §21).

    normal : (m,) N/m, the normal spring in K (f′; 0 for an ideal clamp; f′ k_a/(f′ + k_a) with
    an actuator); tangential : (m, 3, 3) N/m, Σ_j k_ij d_ij d_ijᵀ (Mindlin's no-slip springs,
    0 when frictionless); moment : (m, 3, 3) N·m/rad, the springs on the part's rotation (a flat
    pad's rocking k_r (I − n nᵀ), a line contact's tilt, torsion k_θ n nᵀ); pad_radius : (m,) m,
    a flat pad's a0 (NaN for other contacts: no rocking limit).
    """

    normal: np.ndarray
    tangential: np.ndarray
    moment: np.ndarray
    pad_radius: np.ndarray


def contact_springs(analysis, normals) -> ContactSprings:
    """The springs of every contact from an analysis at the preload (docs/theory.md Eq. 22.10).

    Parameters
    ----------
    analysis : hertzfix.mechanics.grasp.Analysis
        Of the grasp preloaded as the program's preload.
    normals : (m, 3) float, unit into the part

    Returns
    -------
    ContactSprings
    """
    n = np.asarray(normals, dtype=float)
    m = n.shape[0]
    kn = np.array([c.stiffness for c in analysis.contacts], dtype=float)
    Kt, Km = np.zeros((m, 3, 3)), np.zeros((m, 3, 3))
    a0 = np.full(m, np.nan)
    for i, c in enumerate(analysis.contacts):
        d = np.asarray(c.tangential_directions, dtype=float)
        k = np.asarray(c.tangential_stiffness, dtype=float)
        Kt[i] = np.einsum("j,ja,jb->ab", k, d, d)
        nn = np.outer(n[i], n[i])
        if c.rocking_stiffness is not None:          # a flat pad (Eq. 21.13)
            Km[i] += c.rocking_stiffness * (np.eye(3) - nn)
            a0[i] = c.semi_axes[0]
        if c.torsional_stiffness is not None:
            Km[i] += c.torsional_stiffness * nn
        if c.line is not None:                       # the line load's tilt, f′ ℓ²/12
            h = np.cross(np.asarray(c.line["direction"], dtype=float), n[i])
            Km[i] += c.contact_stiffness * c.line["contact_length"] ** 2 / 12.0 * np.outer(h, h)
    return ContactSprings(normal=kn, tangential=Kt, moment=Km, pad_radius=a0)


def _motion_maps(points, origin):
    """(m, 3, 6): u_i = B_i q = t + θ × r_i, the displacement of the part's point x_i."""
    r = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float)
    B = np.zeros((r.shape[0], 3, 6))
    B[:, :, :3] = np.eye(3)
    B[:, 0, 4], B[:, 0, 5] = r[:, 2], -r[:, 1]
    B[:, 1, 3], B[:, 1, 5] = -r[:, 2], r[:, 0]
    B[:, 2, 3], B[:, 2, 4] = r[:, 1], -r[:, 0]
    return B


def elastic_stiffness(springs: ContactSprings, points, normals, origin):
    """The first-order stiffness of the springs, K1 = Σ_i [k_n,i w_i w_iᵀ + B_iᵀ K_t,i B_i +
    diag(0, K_m,i)] (docs/theory.md Eq. 22.11), w_i = (n_i; r_i × n_i), B_i q = t + θ × r_i:
    the analysis' K_first_order.

    Parameters
    ----------
    springs : ContactSprings
    points : (m, 3) float, m
    normals : (m, 3) float, unit into the part
    origin : (3,) float, m

    Returns
    -------
    (6, 6) float, N/m, N/rad, N·m/rad (translation first)
    """
    Wn, _, _ = contact_wrench_bases(points, normals, origin)
    B = _motion_maps(points, origin)
    K = (Wn * springs.normal) @ Wn.T + np.einsum("iak,iab,ibl->kl", B, springs.tangential, B)
    K[3:, 3:] += springs.moment.sum(axis=0)
    return K


def contact_wrench_bases(points, normals, origin):
    """The wrench bases of the contact forces about ``origin`` (Eq. 22.2).

    Parameters
    ----------
    points : (m, 3) float, m
    normals : (m, 3) float, unit, into the part
    origin : (3,) float, m

    Returns
    -------
    Wn : (6, m) float
        Column i: the wrench (n_i; r_i × n_i) of a unit normal force (N per N, N·m per N).
    Wt : (m, 2, 6) float
        The wrenches (d_ij; r_i × d_ij) of unit tangential forces along the tangents d_ij.
    D : (m, 2, 3) float
        The unit tangents d_ij ⟂ n_i.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    o = np.asarray(origin, dtype=float)
    G = overlap_gradient(p - o, n)
    D = tangent_basis(n)
    return -G.T, tangential_wrenches(p, D, o), D


def _check_inputs(mu, is_clamp, constant, wrenches, margin, floor, f_limit, max_force, m):
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,)).copy()
    if not np.all(np.isfinite(mu) & (mu >= 0)):
        raise InvalidInput(f"friction μ must be finite numbers >= 0, got {mu.tolist()}")
    is_clamp = np.asarray(is_clamp, dtype=bool).reshape(m)
    constant = np.asarray(constant, dtype=bool).reshape(m) & is_clamp
    if not np.any(is_clamp):
        raise InvalidInput("clamp forces: the grasp has no clamp (give a contact \"role\": "
                           "\"clamp\")")
    W = np.asarray(wrenches, dtype=float).reshape(-1, 6)
    if not np.all(np.isfinite(W)):
        raise InvalidInput("clamp forces: the load wrenches must be finite")
    if not (np.isfinite(margin) and margin > 0):
        raise InvalidInput(f"load margin must be a number > 0, got {margin}")
    if not (np.isfinite(floor) and floor >= 0):
        raise InvalidInput(f"clamp forces: floor must be a number >= 0 N, got {floor}")
    lim = np.full(m, np.inf) if f_limit is None else \
        np.broadcast_to(np.asarray(f_limit, dtype=float), (m,)).copy()
    cmax = np.full(m, np.inf) if max_force is None else \
        np.broadcast_to(np.asarray(max_force, dtype=float), (m,)).copy()
    for name, v in (("stress force limit", lim), ("clamp maximum force", cmax)):
        bad = np.flatnonzero(~(v > floor) | np.isnan(v))
        if bad.size:
            raise InvalidInput(f"contact {int(bad[0])}: its {name} must be a number > the floor "
                               f"{floor:g} N, got {v[bad[0]]:g}")
    return mu, is_clamp, constant, W, lim, cmax


class _Springs:
    """The elastic statics' linear maps, scaled (Eq. 22.10–22.12): for the scaled twist z (the
    twist q = (t, θ) is (z_t, z_θ/ℓ) F/k_ref), ΔN/F = −dN z, ΔT/F = −dT z (the program's tangent
    basis), the contacts' moments' wrench rows /F = −Mw z_θ and a flat pad's moment /F =
    −Mi z_θ / ℓ."""

    def __init__(self, springs: ContactSprings, Wn_s, D, B, fr, ell):
        k = [np.max(springs.normal), np.max(np.abs(springs.tangential)),
             np.max(np.abs(springs.moment)) / ell ** 2]
        kref = max(max(k), 1e-300)
        self.kref = kref
        self.dN = (springs.normal / kref)[:, None] * Wn_s.T                      # (m, 6)
        Bs = B.copy()
        Bs[:, :, 3:] /= ell
        self.dT = np.einsum("ija,iab,ibk->ijk", D[fr], springs.tangential[fr], Bs[fr]) / kref
        self.Mi = springs.moment / kref / ell                                    # (m, 3, 3)
        self.Mw = self.Mi.sum(axis=0) / ell
        self.pads = np.flatnonzero(np.isfinite(springs.pad_radius))
        self.a0 = springs.pad_radius
        self.normal = springs.normal


class _Program:
    """The SOCP of Eq. 22.2–22.6 over a subset of the cases, optionally without the limits;
    with ``springs`` the elastic statics of Eq. 22.10–22.12.

    Units: forces over ``F`` (N), torque rows over ``ell`` (m)."""

    def __init__(self, Wn, Wt, mu, is_clamp, constant, W, margin, floor, lim, cmax, F, ell,
                 use_limits=True, use_max=True, springs=None, D=None, B=None):
        cp = import_cvxpy()
        m = Wn.shape[1]
        S = np.concatenate([np.ones(3), np.full(3, 1.0 / ell)])
        self.Wn = Wn * S[:, None]
        fr = np.flatnonzero(mu > 0)
        self.fr = fr
        Wt_s = Wt[fr] * S
        el = None if springs is None else _Springs(springs, self.Wn, D, B, fr, ell)
        self.elastic = el
        self.z, self.rocks = [], []
        cl = np.flatnonzero(is_clamp)
        self.cl = cl
        self.c = cp.Variable(len(cl))
        self.N, self.T = [], []
        self.cones, self.lifts, self.stress = [], [], []
        cons = [self.c >= floor / F]
        self.cmax = None
        if use_max and np.any(np.isfinite(cmax[cl])):
            j = np.flatnonzero(np.isfinite(cmax[cl]))
            self.cmax = (j, self.c[j] <= cmax[cl][j] / F)
            cons.append(self.cmax[1])
        loads = [np.zeros(6)] + [margin * w for w in W]       # k = 0: the preload
        self.eq = []
        for k, w in enumerate(loads):
            z = rock = None
            if el is None or k == 0:
                N = cp.Variable(m)
                T = cp.Variable((len(fr), 2)) if len(fr) else None
            else:           # the preload's forces plus those of the twist z (Eq. 22.10)
                z = cp.Variable(6)
                N = self.N[0] - el.dN @ z
                T = None if self.T[0] is None else cp.vstack(
                    [self.T[0][:, j] - el.dT[:, j, :] @ z for j in range(2)]).T
            wrench = self.Wn @ N + w * S / F
            if T is not None:
                wrench = wrench + sum(Wt_s[:, j, :].T @ T[:, j] for j in range(2))
            if z is not None:
                wrench = wrench - cp.hstack([np.zeros(3), el.Mw @ z[3:]])
                if el.pads.size:    # a pad's rocking moment within a0 N / 3 (Eq. 22.12)
                    P = el.pads
                    Mt = cp.vstack([(np.eye(3) - np.outer(Wn[:3, i], Wn[:3, i])) @ el.Mi[i]
                                    @ z[3:] for i in P]).T
                    rock = cp.SOC(cp.multiply(el.a0[P] / 3.0, N[P]), Mt, axis=0)
                    cons.append(rock)
            self.z.append(z)
            self.rocks.append(rock)
            eq = wrench == 0
            cons.append(eq)
            self.eq.append(eq)
            if el is None:
                fixed = cl if k == 0 else np.flatnonzero(constant)
            else:           # under load every contact follows its springs
                fixed = cl if k == 0 else np.zeros(0, dtype=int)
            free = np.setdiff1d(np.arange(m), fixed)
            if el is not None and k > 0:       # an ideal clamp (no spring) keeps its force c
                free = free[el.normal[free] > 0]
            idx = np.searchsorted(cl, fixed)
            if fixed.size:
                cons.append(N[fixed] == self.c[idx])
            lift = N[free] >= floor / F if free.size else None
            if lift is not None:
                cons.append(lift)
            self.lifts.append((free, lift))
            cone = None
            if T is not None:
                use = PRELOAD_FRICTION_USE if el is not None and k == 0 else 1.0
                cone = cp.SOC(cp.multiply(use * mu[fr], N[fr]), T, axis=1)
                cons.append(cone)
            self.cones.append(cone)
            st = None
            if use_limits and np.any(np.isfinite(lim)):
                j = np.flatnonzero(np.isfinite(lim))
                st = (j, N[j] <= lim[j] / F)
                cons.append(st[1])
            self.stress.append(st)
            self.N.append(N)
            self.T.append(T)
        self.cons = cons
        self.total = cp.sum(self.c)
        self.cp = cp

    def solve_least_total(self, what):
        cp = self.cp
        prob = cp.Problem(cp.Minimize(self.total), self.cons)
        return prob, clarabel_solve(prob, what)

    def solve_split(self, total, what):
        """Stage 2: Σ c within TOTAL_RTOL of ``total``, least ‖c‖²."""
        cp = self.cp
        cons = self.cons + [self.total <= total * (1 + TOTAL_RTOL) + TOTAL_RTOL]
        prob = cp.Problem(cp.Minimize(cp.sum_squares(self.c)), cons)
        return prob, clarabel_solve(prob, what)

    def solve_preload(self, c, what):
        """Stage 3: the clamps held at ``c`` (to TOTAL_RTOL: exactly, round-off can make the
        elastic statics infeasible), the preload (k = 0) of least Σ ‖T‖² (and, to make it
        unique, least Σ N² of the locators, weighted 1e-6)."""
        cp = self.cp
        tol = TOTAL_RTOL * np.abs(c) + TOTAL_RTOL
        cons = self.cons + [self.c <= c + tol, self.c >= c - tol]
        obj = 1e-6 * cp.sum_squares(self.N[0])
        if self.T[0] is not None:
            obj = obj + cp.sum_squares(self.T[0])
        prob = cp.Problem(cp.Minimize(obj), cons)
        return prob, clarabel_solve(prob, what)


def _feasible(status):
    return status in ("optimal", "optimal_inaccurate")


def minimal_clamp_forces(points, normals, origin, mu, is_clamp, constant, wrenches,
                         case_names=None, margin=1.0, floor=LIFT_OFF_FLOOR, f_limit=None,
                         max_force=None, length=None, springs=None) -> ClampForces:
    """The least clamp forces that hold every case scaled by the margin (Eq. 22.2–22.6; with
    ``springs`` the elastic statics, Eq. 22.10–22.12).

    Parameters
    ----------
    points : (m, 3) float, m
    normals : (m, 3) float, unit into the part
    origin : (3,) float, m, the wrenches' reference point
    mu : (m,) float, Coulomb μ ≥ 0
    is_clamp : (m,) bool, the clamps (every other contact is a locator)
    constant : (m,) bool, the clamps whose force stays at its set value under load (every
        clamp in :func:`clamp_forces_for_loads`); any other clamp is set to c_i in the preload
        only and is free (≥ floor) under load
    wrenches : (n, 6) float, N, N·m, the cases' loads on the part about ``origin``
    case_names : n str, optional
    margin : float, M > 0 (every case is held at M × its load)
    floor : float, N ≥ 0, the least normal force of a locator (no lift-off) and of a clamp
    f_limit : (m,) float, N, optional, each contact's stress force limit (inf: none)
    max_force : (m,) float, N, optional, each clamp's maximum force (inf: none)
    length : float, m, optional, the torque scale (default: :func:`length_scale`)
    springs : ContactSprings, optional
        The contacts' springs at the preload (:func:`contact_springs`): each case's forces are
        then the preload's plus those of one twist of the part (Eq. 22.10), ``constant`` unused
        (a clamp follows its normal spring, 0 for an ideal one). None: the rigid statics.

    Returns
    -------
    ClampForces

    Raises
    ------
    PlanningError
        No clamp forces hold a case (one line naming the case and why: a load component no
        contact can react, a stress limit, a clamp's maximum), or the cases need clamp forces
        no single setting gives.
    """
    p = np.asarray(points, dtype=float)
    m = p.shape[0]
    mu, is_clamp, constant, W, lim, cmax = _check_inputs(mu, is_clamp, constant, wrenches,
                                                         float(margin), float(floor), f_limit,
                                                         max_force, m)
    names = tuple(case_names) if case_names is not None else \
        tuple(f"case {k}" for k in range(len(W)))
    if len(names) != len(W):
        raise InvalidInput(f"clamp forces: {len(names)} case names for {len(W)} wrenches")
    Wn, Wt, D = contact_wrench_bases(p, normals, origin)
    ell = length_scale(-Wn.T, length=length)
    loadsize = [np.linalg.norm(w[:3]) + np.linalg.norm(w[3:]) / ell for w in W]
    F = max(float(margin) * max(loadsize, default=0.0), float(floor), 1e-3)

    B = _motion_maps(p, origin)

    def program(cases, use_limits=True, use_max=True):
        return _Program(Wn, Wt, mu, is_clamp, constant, W[list(cases)], float(margin),
                        float(floor), lim, cmax, F, ell, use_limits, use_max, springs, D, B)

    full = program(range(len(W)))
    prob, status = full.solve_least_total("least clamp forces")
    if not _feasible(status):
        _refuse(program, names, W, float(margin), Wn, Wt, mu, is_clamp, constant, F, ell,
                cmax, lim, full.cl)
    total = float(prob.value)
    binding = _binding(full, names, m)
    c = np.asarray(full.c.value, dtype=float)
    _, status2 = full.solve_split(total, "least clamp forces (the split)")
    if _feasible(status2):
        c = np.asarray(full.c.value, dtype=float)
    _, status3 = full.solve_preload(c, "least clamp forces (the preload)")
    if _feasible(status3):
        c = np.asarray(full.c.value, dtype=float)
    else:                           # round-off at the optimum: the split's own preload
        full.solve_split(total, "least clamp forces (the split)")
        c = np.asarray(full.c.value, dtype=float)
    case_N = [np.asarray(N.value, dtype=float) * F for N in full.N]
    case_T = []
    for T in full.T:
        out = np.zeros((m, 3))
        if T is not None:
            t = np.asarray(T.value, dtype=float) * F
            out[full.fr] = np.einsum("ij,ijk->ik", t, D[full.fr])
        case_T.append(out)
    forces = c * F
    twists = None
    if full.elastic is not None:
        kr = full.elastic.kref
        twists = tuple(np.concatenate([z.value[:3], z.value[3:] / ell]) * F / kr
                       for z in full.z[1:])
    residual = 0.0
    S = np.concatenate([np.ones(3), np.full(3, 1.0 / ell)])
    for k, (N, T) in enumerate(zip(case_N, case_T, strict=True)):
        w = np.zeros(6) if k == 0 else float(margin) * W[k - 1]
        tw = np.concatenate([T.sum(axis=0), np.cross(p - np.asarray(origin, float), T)
                             .sum(axis=0)])
        if twists is not None and k > 0:          # the contacts' moments −K_m θ
            tw[3:] -= springs.moment.sum(axis=0) @ twists[k - 1][3:]
        r = (Wn @ N + tw + w) * S
        residual = max(residual, float(np.linalg.norm(r) / max(np.abs(N).sum(), 1e-300)))
    at_max = np.isfinite(cmax[full.cl]) & (forces >= cmax[full.cl] * (1 - 1e-7))
    return ClampForces(
        clamps=full.cl.copy(), forces=forces, total=float(forces.sum()), margin=float(margin),
        floor=float(floor), preload=case_N[0], preload_tangential=case_T[0], case_names=names,
        case_forces=tuple(case_N[1:]), case_tangential=tuple(case_T[1:]),
        binding=tuple(binding), at_max=at_max, residual=residual, status=status,
        statics="rigid" if springs is None else "elastic", twists=twists)


def _binding(prog, names, m):
    """Per case the constraints with a positive dual: they set Σ c (docs/theory.md §22)."""
    out = []
    for k in range(1, len(prog.N)):
        items = []
        cone = prog.cones[k]
        if cone is not None and cone.dual_value is not None:
            t = np.asarray(cone.dual_value[0], dtype=float).reshape(-1)
            items += [{"constraint": "slip", "contact": int(prog.fr[j])}
                      for j in np.flatnonzero(t > DUAL_TOL)]
        free, lift = prog.lifts[k]
        if lift is not None and lift.dual_value is not None:
            d = np.asarray(lift.dual_value, dtype=float).reshape(-1)
            items += [{"constraint": "lift_off", "contact": int(free[j])}
                      for j in np.flatnonzero(d > DUAL_TOL)]
        rock = prog.rocks[k] if prog.rocks else None
        if rock is not None and rock.dual_value is not None:
            t = np.asarray(rock.dual_value[0], dtype=float).reshape(-1)
            items += [{"constraint": "rocking", "contact": int(prog.elastic.pads[j])}
                      for j in np.flatnonzero(t > DUAL_TOL)]
        st = prog.stress[k]
        if st is not None and st[1].dual_value is not None:
            d = np.asarray(st[1].dual_value, dtype=float).reshape(-1)
            items += [{"constraint": "stress", "contact": int(st[0][j])}
                      for j in np.flatnonzero(d > DUAL_TOL)]
        out.append(sorted(items, key=lambda e: (e["contact"], e["constraint"])))
    return out


def _vec(v):
    return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


def _refuse(program, names, W, margin, Wn, Wt, mu, is_clamp, constant, F, ell, cmax, lim, cl):
    """Raise the one-line PlanningError naming the case that no clamp force holds, and why."""
    cp = import_cvxpy()
    for k, name in enumerate(names):
        one = program([k])
        _, status = one.solve_least_total("least clamp forces")
        if _feasible(status):
            continue
        where = f"case '{name}' at margin {margin:g}"
        free = program([k], use_limits=False, use_max=False)
        _, st = free.solve_least_total("least clamp forces")
        if not _feasible(st) and free.elastic is not None:
            raise PlanningError(
                f"{where}: no clamp force holds it in the elastic statics: the contacts' "
                "springs share it so that some contact leaves its friction cone, lifts off or "
                "its pad rocks onto its rim whatever the clamping (--clamp-statics rigid lets "
                "every cone fill at once)")
        if not _feasible(st):
            # the component of the load no contact force can react: least residual
            r = cp.Variable(6)
            eq = free.eq[1]
            cons = [c for c in free.cons if c is not eq]
            S = np.concatenate([np.ones(3), np.full(3, 1.0 / ell)])
            wrench = free.Wn @ free.N[1] + margin * W[k] * S / F
            if free.T[1] is not None:
                Wt_s = Wt[free.fr] * S
                wrench = wrench + sum(Wt_s[:, j, :].T @ free.T[1][:, j] for j in range(2))
            cons.append(wrench == r)
            prob = cp.Problem(cp.Minimize(cp.norm(r)), cons)
            clarabel_solve(prob, "least clamp forces (the unbalanced load)")
            res = np.asarray(r.value, dtype=float) * F / S if r.value is not None \
                else margin * W[k]
            res = np.where(np.abs(res) > 1e-9 * np.abs(res).max(), res, 0.0)   # round-off
            raise PlanningError(
                f"{where}: no clamp force holds it: a load component no contact can react "
                f"(friction cones, locators and clamps together leave {_vec(res[:3])} N, "
                f"{_vec(res[3:])} N·m of it unbalanced)")
        need = np.asarray(free.c.value, dtype=float) * F
        nomax = program([k], use_limits=True, use_max=False)
        _, st = nomax.solve_least_total("least clamp forces")
        if _feasible(st):
            c = np.asarray(nomax.c.value, dtype=float) * F
            j = int(np.argmax(c / cmax[cl]))
            raise PlanningError(
                f"{where}: no clamp force holds it within the clamps' maximum forces: it needs "
                f"{c[j]:.4g} N at the clamp of contact {int(cl[j])}, above its maximum "
                f"{cmax[cl][j]:.4g} N")
        N = np.asarray(free.N[1].value, dtype=float) * F
        j = int(np.argmax(N / lim))
        raise PlanningError(
            f"{where}: no clamp force holds it within the contacts' stress limits: the least "
            f"clamp forces {_vec(need)} N load contact {j} to {N[j]:.4g} N, above its stress "
            f"force limit {lim[j]:.4g} N (larger or flat pads, or more locators)")
    raise PlanningError(
        f"cases {', '.join(repr(n) for n in names)} at margin {margin:g}: each is held alone, "
        "but no one setting of the clamp forces holds them all (the clamps' maximum forces or "
        "the stress limits bound what one case needs from below and another from above)")


def clamp_forces_for_loads(grasp, loads, margin=1.0, floor=LIFT_OFF_FLOOR, f_limit=None,
                           max_force=None, length=None, statics="rigid",
                           max_rounds=MAX_SPRING_ROUNDS) -> ClampForces:
    """:func:`minimal_clamp_forces` of a grasp (its roles, μ) and a ``hertzfix.loads/1``.

    The rigid statics first (every clamp, ideal, locked or sprung, at its set force in every
    case: left free, a locked or sprung clamp would squeeze the part without bound); with
    ``statics="elastic"`` then the elastic statics (Eq. 22.10–22.13) with the springs of the
    analysis at the rigid answer's preload, and again at each new preload until no clamp force
    changes by more than SPRING_RTOL of the largest (at most ``max_rounds`` programs).

    Parameters
    ----------
    grasp : hertzfix.mechanics.grasp.Grasp
    loads : hertzfix.mechanics.loads.Loads
    margin, floor, f_limit, max_force, length
        As in :func:`minimal_clamp_forces`.
    statics : {"rigid", "elastic"}
        "rigid" by default here (its callers' figures unchanged); ``analyze --clamp-forces``
        uses "elastic" unless ``--clamp-statics rigid``.
    max_rounds : int ≥ 1

    Returns
    -------
    ClampForces
        ``rigid_forces`` the rigid statics' forces; ``spring_rounds`` the elastic programs.
    """
    from hertzfix.mechanics.grasp import analyze
    from hertzfix.mechanics.loads.reader import case_wrench

    if statics not in ("elastic", "rigid"):
        raise InvalidInput(f"clamp statics must be 'elastic' or 'rigid', got {statics!r}")
    W = np.array([case_wrench(c, grasp) for c in loads.cases]).reshape(-1, 6)
    args = (grasp.points, grasp.normals, grasp.origin, grasp.friction, grasp.clamps,
            grasp.clamps, W, [c.name for c in loads.cases], margin, floor, f_limit, max_force,
            length)
    rigid = minimal_clamp_forces(*args)
    rigid = replace(rigid, rigid_forces=rigid.forces)
    if statics == "rigid":
        return rigid
    r, rounds = rigid, 0
    while rounds < max(int(max_rounds), 1):
        g = grasp.with_forces(r.preload, r.preload_tangential)
        springs = contact_springs(analyze(g, length=length), grasp.normals)
        new = minimal_clamp_forces(*args, springs=springs)
        rounds += 1
        change = float(np.max(np.abs(new.forces - r.forces)) / np.max(new.forces))
        r = new
        if rounds > 1 and change <= SPRING_RTOL:
            break
    return replace(r, spring_rounds=rounds, rigid_forces=rigid.forces)


def verify_clamp_forces(grasp, result: ClampForces, loads, f_limit=None, length=None,
                        criterion="tresca", safety_factor=1.5):
    """The nonlinear load analysis with the chosen clamp forces (docs/theory.md §11, §19, §22).

    The grasp is preloaded with ``result.preload`` (and its tangential forces) and every case
    solved at 1×; it passes when it holds and its lift-off, stress and (with friction) slip
    multipliers reach (1 − VERIFY_RTOL) M.

    Parameters
    ----------
    grasp : Grasp
    result : ClampForces
    loads : Loads
    f_limit : (m,) float, N, optional
    length, criterion, safety_factor
        As in :func:`hertzfix.mechanics.grasp.analyze`.

    Returns
    -------
    grasp : Grasp
        Preloaded with the chosen forces.
    analysis : Analysis
    results : list of CaseResult
    checks : list of dict
        Per case: ``name``, ``holds``, ``lift_off_multiplier``, ``stress_multiplier``,
        ``slip_multiplier`` (None: not reached below the search's bound, or not applicable),
        ``least_multiplier`` and ``verified`` (bool).
    """
    from hertzfix.mechanics.grasp import analyze
    from hertzfix.mechanics.loads import analyze_loads

    g = grasp.with_forces(result.preload, result.preload_tangential)
    analysis = analyze(g, length=length, criterion=criterion, safety_factor=safety_factor)
    results = analyze_loads(g, analysis, loads, f_limit)
    return g, analysis, results, case_checks(results, result.margin)


def case_checks(results, margin) -> list:
    """Each case of the nonlinear load analysis checked against the margin (docs/theory.md §22).

    Parameters
    ----------
    results : list of hertzfix.mechanics.loads.CaseResult
        At 1× the cases, with the chosen clamp forces.
    margin : float, M

    Returns
    -------
    list of dict
        Per case: ``name``, ``holds``, ``lift_off_multiplier``, ``stress_multiplier``,
        ``slip_multiplier`` (None: not reached below the search's bound, or not applicable),
        ``least_multiplier`` (their least, None when none is reached) and ``verified``: it holds
        and the least multiplier reaches (1 − VERIFY_RTOL) M.
    """
    checks = []
    for r in results:
        mults = [x for x in (r.lift_off_multiplier, r.stress_multiplier, r.slip_multiplier)
                 if x is not None]
        least = min(mults) if mults else None
        ok = bool(r.holds) and (least is None or least >= margin * (1 - VERIFY_RTOL))
        checks.append({"name": r.name, "holds": bool(r.holds),
                       "lift_off_multiplier": r.lift_off_multiplier,
                       "stress_multiplier": r.stress_multiplier,
                       "slip_multiplier": r.slip_multiplier,
                       "first_slip_multiplier": r.first_slip_multiplier,
                       "least_multiplier": least, "verified": ok})
    return checks


def shortfall(check, margin) -> float:
    """The factor by which a case's preload falls short of the nonlinear check (Eq. 22.9).

    A case needs its least multiplier (lift-off, stress, the part sliding) at M and, to hold at
    1×, the least of lift-off, stress and the first contact's full slip at 1: the shortfall is
    max(M / least, 1 / least_hold), 1 or less when the case passes.

    Parameters
    ----------
    check : dict
        One entry of :func:`case_checks`.
    margin : float, M

    Returns
    -------
    float
        inf where a multiplier is 0 (the grasp does not hold the part).
    """
    def ratio(target, values):
        vals = [v for v in values if v is not None]
        if not vals:
            return 0.0
        least = min(vals)
        return np.inf if least <= 0 else target / least

    slide = ratio(margin, (check["lift_off_multiplier"], check["stress_multiplier"],
                           check["slip_multiplier"]))
    hold = ratio(1.0, (check["lift_off_multiplier"], check["stress_multiplier"],
                       check["first_slip_multiplier"]))
    if not check["holds"]:
        hold = max(hold, 1.0 + SCALE_OVERSHOOT)
    return float(max(slide, hold))


@dataclass(frozen=True)
class HoldingForces:
    """The program's clamp forces scaled until the nonlinear check passes (docs/theory.md §22).

    scale : float ≥ 1, the factor s on the program's forces and preload; forces : (k,) N, the
    clamp forces to set (s × the program's); preload : (m,) N; preload_tangential : (m, 3) N;
    rounds : nonlinear checks run; verified : every case passed the last one; checks : its
    :func:`case_checks`; note : why the scaling stopped short ("" when verified).
    """

    scale: float
    forces: np.ndarray
    preload: np.ndarray
    preload_tangential: np.ndarray
    rounds: int
    verified: bool
    checks: list
    note: str = ""


def holding_clamp_forces(grasp, result: ClampForces, loads, f_limit=None, max_force=None,
                         max_rounds=MAX_SCALE_ROUNDS, length=None, criterion="tresca",
                         safety_factor=1.5):
    """Scale the least clamp forces until the nonlinear load analysis holds every case (22.9).

    The rigid statics (22.2–22.6) lets every contact take what equilibrium needs; the contacts'
    compliance shares the load otherwise, so a case may slide, lift off or put a contact in full
    slip below the margin. The preload (statics: homogeneous in c) is scaled by
    s ← s · max_k shortfall_k · (1 + SCALE_OVERSHOOT) and checked again, at most
    ``max_rounds`` times, and never beyond a clamp's maximum or a contact's stress limit.

    Parameters
    ----------
    grasp : Grasp
    result : ClampForces
    loads : Loads
    f_limit : (m,) float, N, optional
    max_force : (m,) float, N, optional
    max_rounds : int
    length, criterion, safety_factor
        As in :func:`hertzfix.mechanics.grasp.analyze`.

    Returns
    -------
    holding : HoldingForces
    grasp : Grasp
        Preloaded with the holding forces.
    analysis : Analysis
    results : list of CaseResult
    """
    m = grasp.m
    lim = np.full(m, np.inf) if f_limit is None else np.asarray(f_limit, dtype=float)
    cmax = np.full(m, np.inf) if max_force is None else np.asarray(max_force, dtype=float)
    # the largest scale within the clamps' maxima and the preload's stress limits
    with np.errstate(divide="ignore"):
        caps = np.concatenate([cmax[result.clamps] / result.forces,
                               lim / np.maximum(result.preload, 1e-300)])
    s_max = float(np.min(caps)) if caps.size else np.inf
    s, note = 1.0, ""
    rounds = 0
    while True:
        current = replace(result, forces=s * result.forces, preload=s * result.preload,
                          preload_tangential=s * result.preload_tangential)
        g, analysis, results, checks = verify_clamp_forces(grasp, current, loads, f_limit,
                                                           length, criterion, safety_factor)
        rounds += 1
        if all(c["verified"] for c in checks):
            break
        need = max(shortfall(c, result.margin) for c in checks)
        if not np.isfinite(need):
            note = "the nonlinear analysis does not hold the part (K is not positive definite)"
            break
        if rounds > max_rounds:
            note = f"not verified after {max_rounds} scalings"
            break
        new = s * max(need, 1.0) * (1 + SCALE_OVERSHOOT)
        if new > s_max:
            if s >= s_max * (1 - 1e-9):
                note = (f"scaled {s:.4g}x, to a clamp's maximum force or a contact's stress "
                        "limit, and not verified")
                break
            new = s_max
        s = new
    holding = HoldingForces(scale=s, forces=s * result.forces, preload=s * result.preload,
                            preload_tangential=s * result.preload_tangential, rounds=rounds,
                            verified=not note, checks=checks, note=note)
    return holding, g, analysis, results


def clamp_forces_to_dict(result: ClampForces, checks=None, holding=None) -> dict:
    """The analysis JSON's ``clamp_forces`` block (docs/formats.md).

    Parameters
    ----------
    result : ClampForces
    checks : list of dict, optional
        :func:`case_checks` of the forces set (the holding ones when given).
    holding : HoldingForces, optional

    Returns
    -------
    dict
    """
    by_case = {name: b for name, b in zip(result.case_names, result.binding, strict=True)}
    checks = checks or []
    set_forces = result.forces if holding is None else holding.forces
    rigid = result.forces if result.rigid_forces is None else result.rigid_forces
    return {
        "objective": "least total clamping force (sum)", "margin": result.margin,
        "floor": result.floor, "total": float(np.sum(set_forces)),
        "linear_total": result.total, "statics": result.statics,
        "spring_rounds": result.spring_rounds, "rigid_total": float(np.sum(rigid)),
        "scale": 1.0 if holding is None else holding.scale,
        "verified": bool(checks) and all(c["verified"] for c in checks),
        "shortfall": max((shortfall(c, result.margin) for c in checks), default=None),
        "note": "" if holding is None else holding.note,
        "clamps": [{"contact": int(i), "force": float(f), "linear_force": float(f0),
                    "rigid_force": float(f1), "at_max": bool(a)}
                   for i, f, f0, f1, a in zip(result.clamps, set_forces, result.forces, rigid,
                                              result.at_max, strict=True)],
        "preload_forces": (result.preload if holding is None else holding.preload).tolist(),
        "cases": [{"name": name, "binding": by_case[name],
                   "forces": result.case_forces[k].tolist(),
                   "verified": next((c for c in checks if c["name"] == name), None)}
                  for k, name in enumerate(result.case_names)],
        "linear_residual": result.residual,
    }
