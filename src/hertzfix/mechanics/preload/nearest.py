"""The nearest-equilibrium QP: the preload closest to a target that holds the part.

``min ‖f − f_target‖²`` s.t. ``Gᵀ f = 0``, ``f_min <= f <= f_max`` (, ``Σ f <= total``), with
cvxpy + Clarabel, built once per shape and re-solved with Parameters (docs/theory.md §2, §8).
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.mechanics.frames import (
    as_gradients,
    inverse_scale_diagonal,
    length_scale,
    n_translation,
)
from hertzfix.mechanics.preload.feasibility import raise_infeasible
from hertzfix.mechanics.preload.solver import clarabel_solve, compile_for_clarabel, import_cvxpy
from hertzfix.mechanics.preload.wrench import equilibrium_residual, force_bounds
from hertzfix.tol import tol

__all__ = ["NearestEquilibrium", "NearestEquilibriumQP", "nearest_equilibrium"]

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
        cp = import_cvxpy()   # only building the program needs it (not the LP check)

        n_translation(dim)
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
        # canonicalized now, where the QP is built, rather than at its first solve
        compile_for_clarabel(self.problem)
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
        G = as_gradients(G)
        if G.shape != (self.m, self.dim):
            raise InvalidInput(f"G must have shape {(self.m, self.dim)}, got {G.shape}")
        if self.bounded != (f_max is not None) or self.budget != (total is not None):
            raise InvalidInput("f_max/total do not match how this QP was built "
                               f"(bounded={self.bounded}, budget={self.budget})")
        lo, hi = force_bounds(self.m, f_min, f_max)
        tgt = np.broadcast_to(np.asarray(f_target, dtype=float), (self.m,))
        if not np.all(np.isfinite(tgt)):
            raise InvalidInput("f_target must be finite (N)")
        ell = length_scale(G, length=length)
        Gs = G * inverse_scale_diagonal(ell, self.dim)
        fref = float(max(np.max(hi) if self.bounded else 0.0, np.max(np.abs(tgt)), np.max(lo),
                         (total or 0.0) / self.m))
        self.G.value = Gs
        self.target.value = tgt / fref
        self.lo.value = lo / fref
        if self.hi is not None:
            self.hi.value = hi / fref
        if self.total is not None and total is not None:
            if total <= 0:
                raise InvalidInput(f"total must be positive (N), got {total}")
            self.total.value = total / fref
        status = clarabel_solve(self.problem, "nearest-equilibrium QP")
        if status in ("infeasible", "infeasible_inaccurate") or self.f.value is None:
            raise_infeasible(G, lo, f_max, total, ell, "nearest-equilibrium QP")
        if status == "optimal_inaccurate":
            warnings.warn("Clarabel returned an inaccurate solution of the nearest-equilibrium QP",
                          RuntimeWarning, stacklevel=2)
        f = np.clip(self.f.value * fref, lo, hi)
        atol = tol.active_rel * fref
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
    """Preload nearest to ``f_target`` that holds the part: the cheap screening QP (§2, §8).

    ``min ‖f − f_target‖²`` s.t. ``Gᵀ f = 0``, ``f_min <= f <= f_max``, ``Σ f <= total``; the
    problem for each ``(m, dim, budget, bounded)`` is built once and cached
    (:class:`NearestEquilibriumQP`).

    Parameters
    ----------
    G : (m, d) float
        Overlap gradients, d = 6 (or 3 in the plane).
    f_target : (m,) float, N
    f_max : float or (m,) float, N, optional
        Upper bounds (stress limits).
    f_min : float or (m,) float, N
        Lower bounds, > 0.
    total : float, N, optional
        Budget on Σ f.
    length : float, m, optional
        Length scale of the torque rows (default :func:`hertzfix.mechanics.frames.length_scale`).

    Returns
    -------
    NearestEquilibrium
        Its ``residual`` is below ``tol.equilibrium_rel`` for an optimal solve (else a warning).

    Raises
    ------
    InfeasiblePreload
        With the escape twist, or the reason the bounds or the budget exclude equilibrium.
    SolverFailed
        When Clarabel fails twice.
    """
    G = as_gradients(G)
    qp = _cached_qp(G.shape[0], G.shape[1], total is not None, f_max is not None)
    out = qp.solve(G, f_target, f_max=f_max, f_min=f_min, total=total, length=length)
    if out.residual > tol.equilibrium_rel:
        warnings.warn(f"nearest equilibrium residual {out.residual:.2e} exceeds "
                      f"tol.equilibrium_rel = {tol.equilibrium_rel:.0e}", RuntimeWarning,
                      stacklevel=2)
    return out
