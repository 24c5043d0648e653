"""Frictionless equilibrium of a held part: grasp matrix, preload feasibility, nearest equilibrium.

Array conventions (docs/theory.md §1, §2): contact i has the overlap gradient
``g_i = ∇δ_i = −(n_i; ρ_i × n_i)`` (Eq. 9), translation first; ``G`` is ``(m, d)`` with these rows,
``d = 6`` in space and ``d = 3`` in the plane (``(v_x, v_y, ω_z)``, planar rows ``−(n; ρ × n)_z``).
Normal forces ``f`` are ``(m,)`` in N, every ``f_i > 0``; equilibrium is ``Gᵀ f = 0``.

Internally every program is scaled (docs/theory.md §8): torque rows are divided by a length ``ℓ``
(``G S⁻¹`` with ``S = diag(I, ℓ I)``) and forces by a reference force, so the solvers see O(1)
numbers whatever the units of the part.

The convex programs over preloads (stiffest preload, local methods) live in :mod:`hertzfix.preload`.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import InfeasiblePreload, InvalidInput, SolverFailed
from .tol import tol

__all__ = [
    "grasp_matrix",
    "equilibrium_residual",
    "length_scale",
    "Feasibility",
    "check_feasible",
    "NearestEquilibrium",
    "NearestEquilibriumQP",
    "nearest_equilibrium",
]

#: A force counts as "at its bound" when within this fraction of the reference force. Clarabel
#: returns interior-point solutions whose active bounds are met to ~1e-8 of the scale; 1e-6 leaves
#: two decades of margin and is still far below any physically meaningful force difference.
ACTIVE_REL = 1e-6
#: LP margin (min force / mean force) below which a strictly positive equilibrium is taken not to
#: exist. HiGHS solves these O(1)-scaled LPs to ~1e-9; a grasp needing force ratios beyond 1e8 is
#: useless in practice anyway.
MARGIN_EPS = 1e-8
#: Lever arms (m) below this are round-off (normals through the origin), see :func:`length_scale`.
MIN_ARM = 1e-9


def _n_translation(dim: int) -> int:
    """Number of translation coordinates of a twist of dimension ``dim`` (3 planar, 6 spatial)."""
    if dim == 6:
        return 3
    if dim == 3:
        return 2
    raise InvalidInput(f"twist dimension must be 3 (planar) or 6 (spatial), got {dim}")


def _as_gradients(G) -> np.ndarray:
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] < 1:
        raise InvalidInput(f"gradients must be an (m, 3) or (m, 6) array, got shape {G.shape}")
    _n_translation(G.shape[1])
    if not np.all(np.isfinite(G)):
        raise InvalidInput("gradients must be finite")
    return G


def length_scale(G, W=None, length=None) -> float:
    """Length ``ℓ`` (m) used to mix translations and rotations (docs/theory.md §8, ``S = diag(I, ℓ
    I)``).

    ``length`` if given; else the radius of gyration ``sqrt(tr W_ωω / tr W_vv)`` of the weight
    ``W`` (exactly ``ℓ`` for ``W = k0 S²``); else the RMS lever arm ``‖ρ_i × n_i‖`` of the torque
    rows of ``G``; else 1 m (all normals through the origin — RMS arm below ``MIN_ARM`` — and no
    weight given).
    """
    if length is not None:
        length = float(length)
        if not (np.isfinite(length) and length > 0):
            raise InvalidInput(f"length scale must be a positive number of metres, got {length}")
        return length
    G = np.asarray(G, dtype=float)
    nt = _n_translation(G.shape[1])
    if W is not None:
        W = np.asarray(W, dtype=float)
        tv, tw = np.trace(W[:nt, :nt]), np.trace(W[nt:, nt:])
        if tv > 0 and tw > 0:
            return float(np.sqrt((tw / (W.shape[0] - nt)) / (tv / nt)))
    arm = float(np.sqrt(np.mean(np.sum(G[:, nt:] ** 2, axis=1))))
    # Normals through the origin leave torque rows of round-off size (~1e-19 m): dividing by
    # such an "arm" would blow the noise up to O(1). A nanometre is below any real lever arm.
    return arm if arm > MIN_ARM else 1.0


def _scale_vector(dim: int, length: float) -> np.ndarray:
    """Diagonal of ``S⁻¹``: ones on translations, ``1/ℓ`` on rotations."""
    nt = _n_translation(dim)
    s = np.ones(dim)
    s[nt:] = 1.0 / length
    return s


def grasp_matrix(gradients) -> np.ndarray:
    """Grasp (wrench) matrix of frictionless contacts.

    The wrench of contact i on the part is ``f_i (n_i; ρ_i × n_i) = −f_i g_i`` (docs/theory.md §1:
    the
    finger pushes the part along +n_i), so the total contact wrench is ``W f = −Gᵀ f`` and
    equilibrium without external load is ``W f = 0``.

    Parameters
    ----------
    gradients : (m, d) float, rows ``g_i = ∇δ_i`` (translation part dimensionless, rotation part m)

    Returns
    -------
    W : (d, m) float, column i the unit wrench (N per N; torque rows in N·m per N) of contact i.
    """
    G = _as_gradients(gradients)
    return -G.T


def equilibrium_residual(G, f, length=None) -> float:
    """Relative equilibrium residual ``‖S⁻¹ Gᵀ f‖ / Σ f`` (dimensionless, cf. tol.equilibrium_rel).

    Torque rows are divided by the length scale :func:`length_scale` so that force and torque
    residuals are comparable.
    """
    G = _as_gradients(G)
    f = np.asarray(f, dtype=float)
    ell = length_scale(G, length=length)
    r = (G.T @ f) * _scale_vector(G.shape[1], ell)
    return float(np.linalg.norm(r) / max(np.sum(np.abs(f)), np.finfo(float).tiny))


def _bounds(m, f_min, f_max):
    lo = np.broadcast_to(np.asarray(f_min, dtype=float), (m,)).copy()
    if np.any(~np.isfinite(lo)) or np.any(lo <= 0):
        raise InvalidInput(f"f_min must be positive and finite (N), got {f_min}")
    if f_max is None:
        hi = np.full(m, np.inf)
    else:
        hi = np.broadcast_to(np.asarray(f_max, dtype=float), (m,)).copy()
        if np.any(np.isnan(hi)) or np.any(hi <= 0):
            raise InvalidInput(f"f_max must be positive (N), got {f_max}")
        bad = np.flatnonzero(hi < lo)
        if bad.size:
            i = int(bad[0])
            raise InvalidInput(
                f"contact {i}: f_max = {hi[i]:.6g} N is below f_min = {lo[i]:.6g} N"
            )
    return lo, hi


# --------------------------------------------------------------------------------------------
# Feasibility (LPs with scipy's HiGHS)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Feasibility:
    """Outcome of :func:`check_feasible`.

    Attributes
    ----------
    feasible : bool
    reason : str
        ``"feasible"``, ``"no_equilibrium"`` (no f > 0 with Gᵀ f = 0: the part can escape),
        ``"stress_limit"`` (equilibrium needs some f_i above f_max), ``"budget"`` (needs more than
        ``total``), or ``"bounds"`` (the bounds and the budget together).
    message : str
        Human-readable explanation.
    forces : (m,) float, N, or None
        A feasible preload (every bound met) when ``feasible``.
    margin : float
        Largest achievable ``min_i f_i / mean_i f_i`` over equilibria (0 when none exists).
    escape_twist : (d,) float or None
        Twist ``ξ = (v, ω)`` (m, rad per unit) with ``g_iᵀ ξ <= 0`` for every contact, normalized
        to ``‖(v, ℓ ω)‖ = 1``; moving the part along it decreases every overlap to first order.
    separation : (m,) float or None
        Overlap rates ``G ξ`` (m per unit twist), all ``<= 0``.
    length : float
        The length scale ``ℓ`` (m) used.
    """

    feasible: bool
    reason: str
    message: str
    forces: np.ndarray | None
    margin: float
    escape_twist: np.ndarray | None
    separation: np.ndarray | None
    length: float

    def raise_if_infeasible(self) -> None:
        """Raise :class:`InfeasiblePreload` (with the escape twist) unless feasible."""
        if not self.feasible:
            raise InfeasiblePreload(self.message, self.escape_twist)


def _linprog(c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, bounds=None):
    from scipy.optimize import linprog

    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status not in (0, 2):  # 0 optimal, 2 infeasible
        raise SolverFailed(f"HiGHS LP failed in the preload feasibility check: {res.message}")
    return res


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v, dtype=float)) + "]"


def _escape_twist(Gs: np.ndarray, ell: float):
    """Escape twist from the Gordan/Stiemke alternative of the equilibrium LP, scaled coordinates.

    First ``max s`` s.t. ``Gs ξ <= −s``, ``‖ξ‖∞ <= 1`` (every contact separates if ``s > 0``); if no
    twist separates all contacts, ``min Σ Gs ξ`` s.t. ``Gs ξ <= 0`` (some separate, none closes).
    """
    m, d = Gs.shape
    # variables (ξ, s); maximize s
    A = np.hstack([Gs, np.ones((m, 1))])
    res = _linprog(np.r_[np.zeros(d), -1.0], A_ub=A, b_ub=np.zeros(m),
                   bounds=[(-1, 1)] * d + [(0, 1)])
    xi = res.x[:d] if res.status == 0 else None
    if xi is None or res.x[d] <= MARGIN_EPS:
        res = _linprog(Gs.sum(axis=0), A_ub=Gs, b_ub=np.zeros(m), bounds=[(-1, 1)] * d)
        if res.status != 0 or res.fun >= -MARGIN_EPS:
            return None
        xi = res.x
    xi = xi / np.linalg.norm(xi)  # ‖(v, ℓ ω)‖ = 1
    return xi * _scale_vector(d, ell)  # physical (v, ω) = S⁻¹ ξ_scaled


def check_feasible(G, f_min=1.0, f_max=None, total=None, scale=None) -> Feasibility:
    """Does a preload with ``f_min <= f <= f_max``, ``Σ f <= total`` and ``Gᵀ f = 0`` exist?

    Without upper bounds the problem is homogeneous, so it is the existence of a strictly positive
    equilibrium (LP ``max τ`` s.t. ``Gᵀ f = 0, f >= τ, Σ f = m``). If none exists, Stiemke's
    alternative gives a twist ξ with ``g_iᵀ ξ <= 0`` for all i, not all zero: since
    ``δ_i(ξ) ≈ δ_i0 + g_iᵀ ξ``, moving the part along ξ decreases every overlap (it leaves the
    fingers). If one exists but not within the bounds, the reason names the stress limit or budget.

    Parameters
    ----------
    G : (m, d) float, overlap gradients (rows ``∇δ_i``)
    f_min : float or (m,) float, N, > 0
    f_max : float or (m,) float, N, optional (the Hertz stress limit)
    total : float, N, optional total clamping budget
    scale : float, m, optional length ``ℓ`` mixing translation and rotation (default
        :func:`length_scale`)

    Returns
    -------
    Feasibility
        Call ``.raise_if_infeasible()`` to turn an infeasible outcome into
        :class:`~hertzfix.errors.InfeasiblePreload`.
    """
    G = _as_gradients(G)
    m, d = G.shape
    lo, hi = _bounds(m, f_min, f_max)
    ell = length_scale(G, length=scale)
    Gs = G * _scale_vector(d, ell)

    # homogeneous LP over (f, τ): max τ  s.t.  Gsᵀ f = 0, Σ f = m, f_i − τ >= 0
    A_eq = np.vstack([np.hstack([Gs.T, np.zeros((d, 1))]), np.r_[np.ones(m), 0.0]])
    b_eq = np.r_[np.zeros(d), float(m)]
    A_ub = np.hstack([-np.eye(m), np.ones((m, 1))])
    res = _linprog(np.r_[np.zeros(m), -1.0], A_ub=A_ub, b_ub=np.zeros(m), A_eq=A_eq, b_eq=b_eq,
                   bounds=[(0, None)] * m + [(None, 1.0)])
    margin = float(res.x[m]) if res.status == 0 else 0.0
    if margin <= MARGIN_EPS:
        twist = _escape_twist(Gs, ell)
        if twist is None:
            msg = ("no preload with every contact loaded holds the part in equilibrium "
                   "(no escape twist found either; the contacts are degenerate)")
            return Feasibility(False, "no_equilibrium", msg, None, max(margin, 0.0), None, None,
                               ell)
        sep = G @ twist
        nt = _n_translation(d)
        opening = np.flatnonzero(sep < -MARGIN_EPS * np.max(np.abs(sep)))
        which = ("every contact separates" if opening.size == m else
                 f"contacts {opening.tolist()} separate, the others slide tangentially")
        msg = (f"no preload with every contact loaded holds the part in equilibrium: the part can "
               f"escape along translation {_fmt(twist[:nt])} with rotation {_fmt(twist[nt:])} rad "
               f"per unit (length scale {ell:.4g} m); {which}")
        return Feasibility(False, "no_equilibrium", msg, None, 0.0, twist, sep, ell)

    f_hom = res.x[:m]
    if f_max is None and total is None:
        f = f_hom * np.max(lo / f_hom)
        return Feasibility(True, "feasible", "feasible", f, margin, None, None, ell)

    # bounded LP in units of a reference force
    fref = float(np.max(np.where(np.isfinite(hi), hi, lo)))
    bnds = [(a / fref, (b / fref if np.isfinite(b) else None)) for a, b in zip(lo, hi, strict=True)]
    A_ub = np.ones((1, m)) if total is not None else None
    b_ub = [total / fref] if total is not None else None
    res = _linprog(np.zeros(m), A_ub=A_ub, b_ub=b_ub, A_eq=Gs.T, b_eq=np.zeros(d), bounds=bnds)
    if res.status == 0:
        return Feasibility(True, "feasible", "feasible", res.x * fref, margin, None, None, ell)

    # why not: the stress-limit factor needed, and the smallest total needed
    reasons = []
    need_stress = False
    if f_max is not None:
        # min r  s.t.  Gsᵀ f = 0, lo <= f, f_i <= r hi_i   (variables (f, r))
        fin = np.isfinite(hi)
        A = np.hstack([np.eye(m)[fin], -(hi[fin] / fref)[:, None]])
        r = _linprog(np.r_[np.zeros(m), 1.0], A_ub=A, b_ub=np.zeros(fin.sum()),
                     A_eq=np.hstack([Gs.T, np.zeros((d, 1))]), b_eq=np.zeros(d),
                     bounds=[(a / fref, None) for a in lo] + [(0, None)])
        if r.status == 0 and r.x[m] > 1 + 1e-9:
            need_stress = True
            k = int(np.argmax(np.where(fin, r.x[:m] * fref / np.where(fin, hi, 1.0), 0)))
            reasons.append(f"equilibrium with every f_i >= f_min needs the forces at "
                           f"{r.x[m]:.4g} times their stress limit f_max (e.g. contact {k})")
    need_budget = False
    if total is not None:
        r = _linprog(np.ones(m), A_eq=Gs.T, b_eq=np.zeros(d),
                     bounds=[(a / fref, None) for a in lo])
        if r.status == 0 and r.fun * fref > total * (1 + 1e-9):
            need_budget = True
            reasons.append(f"equilibrium with every f_i >= f_min needs a total force of at least "
                           f"{r.fun * fref:.6g} N, the budget is {total:.6g} N")
    if not reasons:
        reasons.append("the stress limits f_max and the total budget cannot be met together "
                       "with f_min and equilibrium")
    reason = ("stress_limit" if need_stress and not need_budget else
              "budget" if need_budget and not need_stress else "bounds")
    msg = "no admissible preload: " + "; ".join(reasons)
    return Feasibility(False, reason, msg, None, margin, None, None, ell)


# --------------------------------------------------------------------------------------------
# Nearest equilibrium QP (cvxpy + Clarabel, built once per shape, re-solved with Parameters)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NearestEquilibrium:
    """Outcome of :func:`nearest_equilibrium`.

    Attributes
    ----------
    forces : (m,) float, N
    distance : float, N, ``‖f − f_target‖``
    residual : float, relative equilibrium residual (see :func:`equilibrium_residual`)
    status : str, cvxpy status (``"optimal"`` or ``"optimal_inaccurate"``)
    at_max, at_min : (m,) bool, contacts at their stress limit / at f_min
    budget_active : bool, whether ``Σ f = total`` binds
    solve_time : float, s, wall time of the (re-)solve including parameter updates
    """

    forces: np.ndarray
    distance: float
    residual: float
    status: str
    at_max: np.ndarray
    at_min: np.ndarray
    budget_active: bool
    solve_time: float


#: Clarabel settings of the first attempt. The default gaps (1e-8) leave forces accurate to only
#: ~1e-6 of the scale on these small, O(1)-scaled problems; 1e-10 costs one or two iterations.
CLARABEL_SETTINGS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
#: Second attempt after a failure: more iterations, the default (looser) gaps, more equilibration.
CLARABEL_RETRY = dict(max_iter=1000, tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8,
                      equilibrate_max_iter=50)


def raise_infeasible(G, lo, hi, total, ell, what: str):
    """Raise InfeasiblePreload for a program the solver found infeasible: with the LP check's
    reason and escape twist, or — if the LP finds a preload after all — saying the bounds are
    nearly incompatible with equilibrium."""
    check_feasible(G, lo, hi, total, scale=ell).raise_if_infeasible()
    raise InfeasiblePreload(f"the {what} is infeasible although the LP check found a preload; "
                            "the bounds are nearly incompatible with equilibrium", None)


def _clarabel_solve(prob, what: str):
    """Solve with Clarabel; retry once with CLARABEL_RETRY (more iterations, more
    equilibration, the standard gaps) on a failure or an inaccurate ("almost solved") result.
    Returns the status; an inaccurate status that survives the retry is left to the caller to
    report (it keeps the better of the two solutions: the retry's)."""
    import cvxpy as cp

    attempts = [CLARABEL_SETTINGS, CLARABEL_RETRY]
    last = None
    for k, opts in enumerate(attempts):
        try:
            with warnings.catch_warnings():   # cvxpy's generic "may be inaccurate" warning:
                warnings.simplefilter("ignore", UserWarning)   # the callers report it with
                prob.solve(solver=cp.CLARABEL, **opts)         # the duality gap instead
        except cp.SolverError as exc:
            last = str(exc)
            continue
        if prob.status == cp.OPTIMAL_INACCURATE and k + 1 < len(attempts):
            last = "inaccurate"
            continue
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE,
                           cp.INFEASIBLE_INACCURATE):
            return prob.status
        last = f"status {prob.status}"
    raise SolverFailed(
        f"Clarabel failed on the {what} ({last}) twice, the second time with max_iter=1000; "
        "hint: check that forces and lengths are in SI units and the contacts are not "
        "degenerate, or scale the inputs (pass length=...)"
    )


class NearestEquilibriumQP:
    """``min ‖f − f_target‖²`` s.t. ``Gᵀ f = 0``, ``f_min <= f <= f_max`` (, ``Σ f <= total``).

    Built once for a shape ``(m, dim)`` and whether a budget / upper bounds are used, with
    ``cp.Parameter`` data (DPP: ``prob.is_dpp()`` is true), and re-solved by :meth:`solve` for
    new placements. Internally forces are divided by a reference force and torque rows by a
    length. One instance is not safe to share between threads (parameters are mutated).

    Parameters
    ----------
    m : int, number of contacts
    dim : int, 3 (planar) or 6 (spatial)
    budget : bool, include the total-force constraint
    bounded : bool, include the upper bounds ``f <= f_max``
    """

    def __init__(self, m: int, dim: int, budget: bool = False, bounded: bool = True):
        import cvxpy as cp

        _n_translation(dim)
        self.m, self.dim, self.budget, self.bounded = int(m), int(dim), bool(budget), bool(bounded)
        t0 = time.perf_counter()
        self.G = cp.Parameter((m, dim), name="G_scaled")
        self.target = cp.Parameter(m, name="f_target")
        self.lo = cp.Parameter(m, nonneg=True, name="f_min")
        self.f = cp.Variable(m, name="f")
        cons = [self.G.T @ self.f == 0, self.f >= self.lo]
        self.hi = self.total = None
        if bounded:
            self.hi = cp.Parameter(m, nonneg=True, name="f_max")
            cons.append(self.f <= self.hi)
        if budget:
            self.total = cp.Parameter(nonneg=True, name="total")
            cons.append(cp.sum(self.f) <= self.total)
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.f - self.target)), cons)
        assert self.problem.is_dpp()
        self._compiled = False
        self.build_time = time.perf_counter() - t0

    def solve(self, G, f_target, f_max=None, f_min=1.0, total=None, length=None,
              ) -> NearestEquilibrium:
        """Solve for one placement.

        Parameters
        ----------
        G : (m, dim) float, overlap gradients
        f_target : (m,) float, N, desired forces
        f_max : float or (m,) float, N (required if built with ``bounded=True``)
        f_min : float or (m,) float, N, > 0
        total : float, N (required if built with ``budget=True``)
        length : float, m, optional length scale for the torque rows

        Raises
        ------
        InfeasiblePreload
            With the escape twist, or the reason the bounds or budget exclude equilibrium.
        SolverFailed
            When Clarabel fails twice.
        """
        t0 = time.perf_counter()
        G = _as_gradients(G)
        if G.shape != (self.m, self.dim):
            raise InvalidInput(f"G must have shape {(self.m, self.dim)}, got {G.shape}")
        if self.bounded != (f_max is not None) or self.budget != (total is not None):
            raise InvalidInput("f_max/total do not match how this QP was built "
                               f"(bounded={self.bounded}, budget={self.budget})")
        lo, hi = _bounds(self.m, f_min, f_max)
        tgt = np.broadcast_to(np.asarray(f_target, dtype=float), (self.m,))
        if not np.all(np.isfinite(tgt)):
            raise InvalidInput("f_target must be finite (N)")
        ell = length_scale(G, length=length)
        Gs = G * _scale_vector(self.dim, ell)
        fref = float(max(np.max(hi) if self.bounded else 0.0, np.max(np.abs(tgt)), np.max(lo),
                         (total or 0.0) / self.m))
        self.G.value = Gs
        self.target.value = tgt / fref
        self.lo.value = lo / fref
        if self.bounded:
            self.hi.value = hi / fref
        if self.budget:
            if total <= 0:
                raise InvalidInput(f"total must be positive (N), got {total}")
            self.total.value = total / fref
        status = _clarabel_solve(self.problem, "nearest-equilibrium QP")
        if status in ("infeasible", "infeasible_inaccurate") or self.f.value is None:
            raise_infeasible(G, lo, f_max, total, ell, "nearest-equilibrium QP")
        if status == "optimal_inaccurate":
            warnings.warn("Clarabel returned an inaccurate solution of the nearest-equilibrium QP",
                          RuntimeWarning, stacklevel=2)
        f = np.clip(self.f.value * fref, lo, hi)
        atol = ACTIVE_REL * fref
        return NearestEquilibrium(
            forces=f,
            distance=float(np.linalg.norm(f - tgt)),
            residual=equilibrium_residual(G, f, length=ell),
            status=status,
            at_max=(hi - f <= atol) if self.bounded else np.zeros(self.m, bool),
            at_min=f - lo <= atol,
            budget_active=bool(self.budget and total - f.sum() <= atol * self.m),
            solve_time=time.perf_counter() - t0,
        )


@functools.lru_cache(maxsize=64)
def _cached_qp(m: int, dim: int, budget: bool, bounded: bool) -> NearestEquilibriumQP:
    return NearestEquilibriumQP(m, dim, budget=budget, bounded=bounded)


def nearest_equilibrium(G, f_target, f_max=None, f_min=1.0, total=None, length=None,
                        ) -> NearestEquilibrium:
    """Preload nearest to ``f_target`` that holds the part: the cheap screening QP.

    ``min ‖f − f_target‖²`` s.t. ``Gᵀ f = 0``, ``f_min <= f <= f_max``, ``Σ f <= total``; the
    problem for each ``(m, dim, budget, bounded)`` is built once and cached
    (:class:`NearestEquilibriumQP`). See :meth:`NearestEquilibriumQP.solve` for the arguments.
    The result's ``residual`` is below ``tol.equilibrium_rel`` for an optimal solve.
    """
    G = _as_gradients(G)
    qp = _cached_qp(G.shape[0], G.shape[1], total is not None, f_max is not None)
    out = qp.solve(G, f_target, f_max=f_max, f_min=f_min, total=total, length=length)
    if out.residual > tol.equilibrium_rel:
        warnings.warn(f"nearest equilibrium residual {out.residual:.2e} exceeds "
                      f"tol.equilibrium_rel = {tol.equilibrium_rel:.0e}", RuntimeWarning,
                      stacklevel=2)
    return out
