"""Does a preload exist? The LP check with scipy's HiGHS, and the escape twist when it does not.

docs/theory.md §2 (Gordan/Stiemke alternative): either a strictly positive equilibrium
``Gᵀ f = 0, f > 0`` exists, or a twist ``ξ`` with ``G ξ <= 0`` lets the part escape.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from scipy.optimize import linprog

from hertzfix.errors import InfeasiblePreload, SolverFailed
from hertzfix.mechanics.frames import (
    as_gradients,
    inverse_scale_diagonal,
    length_scale,
    n_translation,
)
from hertzfix.mechanics.preload.wrench import force_bounds
from hertzfix.tol import tol

__all__ = ["Feasibility", "check_feasible", "raise_infeasible"]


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
    if xi is None or res.x[d] <= tol.margin_eps:
        res = _linprog(Gs.sum(axis=0), A_ub=Gs, b_ub=np.zeros(m), bounds=[(-1, 1)] * d)
        if res.status != 0 or res.fun >= -tol.margin_eps:
            return None
        xi = res.x
    xi = xi / np.linalg.norm(xi)  # ‖(v, ℓ ω)‖ = 1
    return xi * inverse_scale_diagonal(ell, d)  # physical (v, ω) = S⁻¹ ξ_scaled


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
    G = as_gradients(G)
    m, d = G.shape
    lo, hi = force_bounds(m, f_min, f_max)
    ell = length_scale(G, length=scale)
    Gs = G * inverse_scale_diagonal(ell, d)

    # homogeneous LP over (f, τ): max τ  s.t.  Gsᵀ f = 0, Σ f = m, f_i − τ >= 0
    A_eq = np.vstack([np.hstack([Gs.T, np.zeros((d, 1))]), np.r_[np.ones(m), 0.0]])
    b_eq = np.r_[np.zeros(d), float(m)]
    A_tau = np.hstack([-np.eye(m), np.ones((m, 1))])
    res = _linprog(np.r_[np.zeros(m), -1.0], A_ub=A_tau, b_ub=np.zeros(m), A_eq=A_eq, b_eq=b_eq,
                   bounds=[(0, None)] * m + [(None, 1.0)])
    margin = float(res.x[m]) if res.status == 0 else 0.0
    if margin <= tol.margin_eps:
        twist = _escape_twist(Gs, ell)
        if twist is None:
            msg = ("no preload with every contact loaded holds the part in equilibrium "
                   "(no escape twist found either; the contacts are degenerate)")
            return Feasibility(False, "no_equilibrium", msg, None, max(margin, 0.0), None, None,
                               ell)
        sep = G @ twist
        nt = n_translation(d)
        opening = np.flatnonzero(sep < -tol.margin_eps * np.max(np.abs(sep)))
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
    A_ub: np.ndarray | None = np.ones((1, m)) if total is not None else None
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
        if r.status == 0 and r.x[m] > 1 + tol.lp_slack:
            need_stress = True
            k = int(np.argmax(np.where(fin, r.x[:m] * fref / np.where(fin, hi, 1.0), 0)))
            reasons.append(f"equilibrium with every f_i >= f_min needs the forces at "
                           f"{r.x[m]:.4g} times their stress limit f_max (e.g. contact {k})")
    need_budget = False
    if total is not None:
        r = _linprog(np.ones(m), A_eq=Gs.T, b_eq=np.zeros(d),
                     bounds=[(a / fref, None) for a in lo])
        if r.status == 0 and r.fun * fref > total * (1 + tol.lp_slack):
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

def raise_infeasible(G, lo, hi, total, ell, what: str) -> NoReturn:
    """Raise InfeasiblePreload for a program the solver found infeasible.

    With the LP check's reason and escape twist, or — if the LP finds a preload after all —
    saying the bounds are nearly incompatible with equilibrium.

    Parameters
    ----------
    G : (m, d) float
    lo, hi : (m,) float, N
        The force bounds (hi may be None or inf).
    total : float, N, optional
    ell : float, m
        Length scale of the torque rows.
    what : str
        The program's name for the message.

    Raises
    ------
    InfeasiblePreload
        Always.
    """
    check_feasible(G, lo, hi, total, scale=ell).raise_if_infeasible()
    raise InfeasiblePreload(f"the {what} is infeasible although the LP check found a preload; "
                            "the bounds are nearly incompatible with equilibrium", None)
