"""Preloads with Coulomb friction cones (docs/theory.md §18, the frictional model of §16–§17).

Pure functions of arrays (spatial grasps, d = 6, translation first). Contact i has

- ``G[i] = ∇δ_i = −(n_i; r_i × n_i)`` (m, 6): the normal force ``N_i`` on the part has the wrench
  ``−N_i G[i] = N_i (n_i; r_i × n_i)``;
- ``Gt[i, j] = g_ij = (d_ij; r_i × d_ij)`` (m, 2, 6): the wrench of a unit tangential force along
  the unit tangent ``d_ij ⟂ n_i`` (any orthonormal pair: the cone is isotropic);
- ``mu[i] >= 0``: Coulomb's ``‖T_i‖ <= μ_i N_i``, a second-order cone (``cp.SOC``).

Equilibrium under the wrench ``w`` (0 for a preload; Eq. 18.1)::

    Σ_i ( N_i (n_i; r_i × n_i) + Σ_j T_ij g_ij ) = −Gᵀ N + Σ_ij T_ij g_ij = w

The programs are scaled as the frictionless ones (docs/theory.md §8): torque rows divided by the
length ``ℓ``, forces by a reference force; Clarabel through :func:`.solver.clarabel_solve`.
Torsional (spin) moments are not preload variables here: a preload's tangential forces only.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import linprog

from hertzfix.contact.point import point_stiffness_of_force
from hertzfix.errors import InfeasiblePreload, InvalidInput, SolverFailed
from hertzfix.geometry.surface import tangent_basis as _surface_tangent_basis
from hertzfix.mechanics.frames import as_gradients, inverse_scale_diagonal, length_scale
from hertzfix.mechanics.preload.feasibility import _fmt
from hertzfix.mechanics.preload.program import _box_max
from hertzfix.mechanics.preload.solver import clarabel_solve, compile_for_clarabel, import_cvxpy
from hertzfix.mechanics.preload.wrench import force_bounds
from hertzfix.tol import tol

__all__ = [
    "tangent_basis",
    "tangential_wrenches",
    "tangential_hessians",
    "friction_residual",
    "FrictionalPreload",
    "MinFriction",
    "nearest_equilibrium_friction",
    "min_friction",
    "friction_escape_twist",
    "FrictionalStiffestResult",
    "frictional_stiffness",
    "stiffest_preload_friction",
]

#: Weight of ``‖T‖²`` against ``‖N − f_target‖²`` in the nearest program (both in units of the
#: reference force): small enough to leave the normal forces at the lexicographic optimum to
#: ~1e-7 of the scale, large enough to make the tangential forces unique.
TANGENTIAL_WEIGHT = 1e-6
#: Relative width of the final bisection bracket of :func:`min_friction`.
MIN_FRICTION_RTOL = 1e-10
#: The bisection's feasibility test: ``min_i N_i / mean_i N_i`` above this (cf. tol.margin_eps).
MIN_FRICTION_MARGIN = 1e-9


# ----------------------------------------------------------------------------- geometry helpers

def tangent_basis(normals) -> np.ndarray:
    """Orthonormal tangent pairs ``(d_i1, d_i2)`` with ``d_i1 × d_i2 = n_i`` (docs/theory.md §18).

    Parameters
    ----------
    normals : (m, 3) float, unit normals into the part

    Returns
    -------
    (m, 2, 3) float, unit vectors ⟂ n_i
    """
    n = np.asarray(normals, dtype=float)
    if n.ndim != 2 or n.shape[1] != 3 or not np.all(np.isfinite(n)):
        raise InvalidInput(f"normals must be a finite (m, 3) array, got shape {n.shape}")
    return _surface_tangent_basis(n)


def tangential_wrenches(points, directions, origin=None) -> np.ndarray:
    """``g_ij = (d_ij; r_i × d_ij)``, the wrench of a unit tangential force (Eq. 18.1).

    Parameters
    ----------
    points : (m, 3) float, m, contact points
    directions : (m, 2, 3) float, unit tangents d_ij
    origin : (3,) float, m, reference point of torques (default 0)

    Returns
    -------
    Gt : (m, 2, 6) float (translation part dimensionless, rotation part m)
    """
    p = np.asarray(points, dtype=float)
    d = np.asarray(directions, dtype=float)
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    r = p - o
    return np.concatenate([d, np.cross(r[:, None, :], d)], axis=-1)


def tangential_hessians(points, directions, origin=None) -> np.ndarray:
    """``D²u_ij = [[0, 0], [0, sym(d rᵀ) − (d·r) I₃]]`` of ``u_ij(q) = d·(t + (exp(θ^) − I) r)``
    at q = 0 (docs/theory.md Eq. 18.5; the translation blocks are zero).

    Parameters
    ----------
    points : (m, 3) float, m
    directions : (m, 2, 3) float, unit tangents
    origin : (3,) float, m

    Returns
    -------
    (m, 2, 6, 6) float, units m (rotation block), 0 elsewhere
    """
    p = np.asarray(points, dtype=float)
    d = np.asarray(directions, dtype=float)
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    r = (p - o)[:, None, :]
    outer = d[..., :, None] * r[..., None, :]
    block = 0.5 * (outer + np.swapaxes(outer, -1, -2)) \
        - np.einsum("ijk,ijk->ij", d, np.broadcast_to(r, d.shape))[..., None, None] * np.eye(3)
    H = np.zeros(d.shape[:2] + (6, 6))
    H[..., 3:, 3:] = block
    return H


def _check(G, Gt, mu=None):
    """Validated ``G`` (m, 6), ``Gt`` (m, 2, 6), ``mu`` (m,) (one error line naming the input)."""
    G = as_gradients(G)
    m = G.shape[0]
    if G.shape[1] != 6:
        raise InvalidInput(f"G must be (m, 6) (spatial) for friction cones, got {G.shape}")
    Gt = np.asarray(Gt, dtype=float)
    if Gt.shape != (m, 2, 6) or not np.all(np.isfinite(Gt)):
        raise InvalidInput(f"Gt must be a finite ({m}, 2, 6) array, got shape {Gt.shape}")
    if mu is None:
        return G, Gt, None
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,)).copy()
    bad = np.flatnonzero(~np.isfinite(mu) | (mu < 0))
    if bad.size:
        raise InvalidInput(f"contact {int(bad[0])}: friction μ must be a finite number >= 0, got "
                           f"{mu[bad[0]]}")
    return G, Gt, mu


def friction_residual(G, Gt, N, T, wrench=None, length=None) -> float:
    """Relative equilibrium residual ``‖S⁻¹(−Gᵀ N + Σ T_ij g_ij − w)‖ / Σ N`` (Eq. 18.1;
    dimensionless; with T = 0 and w = 0 it equals :func:`.wrench.equilibrium_residual`).

    Parameters
    ----------
    G : (m, 6), Gt : (m, 2, 6), N : (m,) N, T : (m, 2) N, wrench : (6,) N, N·m
    length : float, m (default :func:`length_scale` of G)
    """
    G, Gt, _ = _check(G, Gt)
    ell = length_scale(G, length=length)
    w = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    r = (-G.T @ np.asarray(N, float) + np.einsum("ij,ijk->k", np.asarray(T, float), Gt) - w)
    r = r * inverse_scale_diagonal(ell, 6)
    return float(np.linalg.norm(r) / max(float(np.sum(np.abs(N))), np.finfo(float).tiny))


def _project_cones(N, T, mu):
    """T_i scaled into its cone where round-off put it outside (~1e-10); T_i = 0 where μ_i = 0."""
    T = np.where((mu > 0)[:, None], T, 0.0)
    nt = np.linalg.norm(T, axis=1)
    cap = mu * N
    s = np.where(nt > cap, cap / np.where(nt > 0, nt, 1.0), 1.0)
    return T * s[:, None]


def _ratio(N, T, mu):
    """Friction ratio ``‖T_i‖ / (μ_i N_i)`` (nan where μ_i = 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(mu > 0, np.linalg.norm(T, axis=1) / (mu * N), np.nan)


# ----------------------------------------------------------------------------- results

@dataclass(frozen=True)
class FrictionalPreload:
    """Outcome of :func:`nearest_equilibrium_friction`.

    Attributes
    ----------
    forces : (m,) float, N, normal forces N_i
    tangential : (m, 2) float, N, T_ij along the tangents of ``Gt``
    tangential_forces : (m, 3) float, N, ``Σ_j T_ij d_ij`` on the part (d_ij = Gt[i, j, :3])
    friction_ratio : (m,) float, ``‖T_i‖ / (μ_i N_i)`` (nan where μ_i = 0)
    distance : float, N, ``‖N − f_target‖``
    residual : float, relative equilibrium residual (:func:`friction_residual`)
    status : str, cvxpy status
    at_max, at_min : (m,) bool, at f_max / at f_min
    budget_active : bool
    solve_time : float, s
    """

    forces: np.ndarray
    tangential: np.ndarray
    tangential_forces: np.ndarray
    friction_ratio: np.ndarray
    distance: float
    residual: float
    status: str
    at_max: np.ndarray
    at_min: np.ndarray
    budget_active: bool
    solve_time: float


@dataclass(frozen=True)
class MinFriction:
    """Outcome of :func:`min_friction`.

    Attributes
    ----------
    mu : float, the smallest common μ admitting a preload with every N_i >= f_min (inf: none)
    forces : (m,) float, N, or None; a preload at ``mu`` (the most uniform normal forces)
    tangential : (m, 2) float, N, or None
    tangential_forces : (m, 3) float, N, or None
    residual : float, relative equilibrium residual (nan without forces)
    bracket : (float, float), the final bisection bracket (infeasible, feasible)
    iterations : int, SOCP solves of the bisection
    method : str, how it was found
    """

    mu: float
    forces: np.ndarray | None
    tangential: np.ndarray | None
    tangential_forces: np.ndarray | None
    residual: float
    bracket: tuple[float, float]
    iterations: int
    method: str


# ----------------------------------------------------------------------------- nearest (item 1)

class NearestFrictionQP:
    """``min ‖N − f_target‖² + ε ‖T‖²`` s.t. Eq. 18.1, ``‖T_i‖ <= μ_i N_i``, ``f_min <= N <= f_max``
    (, ``Σ N <= total``); all in scaled units (forces / f_ref, torque rows / ℓ). DPP, built once per
    ``(m, budget, bounded)``, re-solved with Parameters. Not safe to share between threads."""

    def __init__(self, m: int, budget: bool = False, bounded: bool = True):
        cp = import_cvxpy()
        self.m, self.budget, self.bounded = int(m), bool(budget), bool(bounded)
        self.G = cp.Parameter((m, 6), name="G_scaled")
        self.Gt1 = cp.Parameter((m, 6), name="Gt1_scaled")
        self.Gt2 = cp.Parameter((m, 6), name="Gt2_scaled")
        self.w = cp.Parameter(6, name="wrench_scaled")
        self.mu = cp.Parameter(m, nonneg=True, name="mu")
        self.target = cp.Parameter(m, name="f_target")
        self.lo = cp.Parameter(m, nonneg=True, name="f_min")
        self.N = cp.Variable(m, name="N")
        self.T = cp.Variable((m, 2), name="T")
        cons = [-self.G.T @ self.N + self.Gt1.T @ self.T[:, 0] + self.Gt2.T @ self.T[:, 1]
                == self.w,
                self.N >= self.lo,
                cp.SOC(cp.multiply(self.mu, self.N), self.T, axis=1)]
        self.hi = self.total = None
        if bounded:
            self.hi = cp.Parameter(m, nonneg=True, name="f_max")
            cons.append(self.N <= self.hi)
        if budget:
            self.total = cp.Parameter(nonneg=True, name="total")
            cons.append(cp.sum(self.N) <= self.total)
        obj = cp.sum_squares(self.N - self.target) + TANGENTIAL_WEIGHT * cp.sum_squares(self.T)
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        assert self.problem.is_dpp()
        compile_for_clarabel(self.problem)


@functools.lru_cache(maxsize=32)
def _cached_nearest(m: int, budget: bool, bounded: bool) -> NearestFrictionQP:
    return NearestFrictionQP(m, budget=budget, bounded=bounded)


def nearest_equilibrium_friction(G, Gt, mu, f_target, f_max=None, f_min=1.0, total=None,
                                 length=None, wrench=None) -> FrictionalPreload:
    """The preload nearest to ``f_target`` in equilibrium with friction cones (Eq. 18.2).

    ``min ‖N − f_target‖² + ε ‖T‖²`` (ε = TANGENTIAL_WEIGHT, in units of the reference force)
    s.t. ``−Gᵀ N + Σ_ij T_ij g_ij = w``, ``‖T_i‖ <= μ_i N_i``, ``f_min <= N <= f_max``,
    ``Σ N <= total``. With μ = 0 it is :func:`.nearest.nearest_equilibrium` (T = 0).

    Parameters
    ----------
    G : (m, 6) float, overlap gradients ``−(n_i; r_i × n_i)``
    Gt : (m, 2, 6) float, tangential wrenches ``(d_ij; r_i × d_ij)``
    mu : float or (m,) float, Coulomb coefficients >= 0
    f_target : (m,) float, N
    f_max : float or (m,) float, N, optional
    f_min : float or (m,) float, N, > 0
    total : float, N, optional budget on Σ N
    length : float, m, optional length scale
    wrench : (6,) float, N and N·m, optional: the total wrench the contacts exert on the part
        (the negative of an external load on it; default 0, a preload)

    Returns
    -------
    FrictionalPreload

    Raises
    ------
    InfeasiblePreload
        Naming the smallest common μ that would allow a preload and the escape twist at ``mu``
        (or the bound or budget that excludes one).
    SolverFailed
        Clarabel failed twice.
    """
    t0 = time.perf_counter()
    G, Gt, mu = _check(G, Gt, mu)
    m = G.shape[0]
    lo, hi = force_bounds(m, f_min, f_max)
    tgt = np.broadcast_to(np.asarray(f_target, dtype=float), (m,))
    if not np.all(np.isfinite(tgt)):
        raise InvalidInput("f_target must be finite (N)")
    if total is not None and not total > 0:
        raise InvalidInput(f"total must be positive (N), got {total}")
    w = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise InvalidInput(f"wrench must be a finite 6-vector (N, N·m), got {w.tolist()}")
    ell = length_scale(G, length=length)
    sv = inverse_scale_diagonal(ell, 6)
    fref = float(max(np.max(hi) if f_max is not None else 0.0, np.max(np.abs(tgt)),
                     np.max(lo), (total or 0.0) / m))
    qp = _cached_nearest(m, total is not None, f_max is not None)
    qp.G.value = G * sv
    qp.Gt1.value = Gt[:, 0] * sv
    qp.Gt2.value = Gt[:, 1] * sv
    qp.w.value = w * sv / fref
    qp.mu.value = mu
    qp.target.value = tgt / fref
    qp.lo.value = lo / fref
    if qp.hi is not None:
        qp.hi.value = hi / fref
    if qp.total is not None:
        qp.total.value = total / fref
    status = clarabel_solve(qp.problem, "nearest-equilibrium program with friction cones")
    if status in ("infeasible", "infeasible_inaccurate") or qp.N.value is None:
        raise_infeasible_friction(G, Gt, mu, lo, f_max, total, ell,
                                  "nearest-equilibrium program with friction cones",
                                  wrench=wrench)
    if status == "optimal_inaccurate":
        warnings.warn("Clarabel returned an inaccurate solution of the nearest-equilibrium "
                      "program with friction cones", RuntimeWarning, stacklevel=2)
    N = np.clip(qp.N.value * fref, lo, hi)
    T = _min_norm_tangential(G, Gt, mu, N, np.asarray(qp.T.value) * fref, w, ell)
    atol = tol.active_rel * fref
    res = friction_residual(G, Gt, N, T, w, length=ell)
    if res > tol.equilibrium_rel:
        warnings.warn(f"frictional equilibrium residual {res:.2e} exceeds tol.equilibrium_rel = "
                      f"{tol.equilibrium_rel:.0e}", RuntimeWarning, stacklevel=2)
    return FrictionalPreload(
        forces=N, tangential=T, tangential_forces=np.einsum("ij,ijk->ik", T, Gt[:, :, :3]),
        friction_ratio=_ratio(N, T, mu), distance=float(np.linalg.norm(N - tgt)), residual=res,
        status=status,
        at_max=(hi - N <= atol) if f_max is not None else np.zeros(m, bool),
        at_min=N - lo <= atol,
        budget_active=bool(total is not None and total - N.sum() <= atol * m),
        solve_time=time.perf_counter() - t0)


def _min_norm_tangential(G, Gt, mu, N, T_solver, w, ell):
    """The least-norm tangential forces completing the normal forces N to equilibrium,
    ``argmin ‖T‖ s.t. Σ T_ij g_ij = w + Gᵀ N`` (scaled rows; contacts with μ_i = 0 excluded),
    where they lie in every cone and balance to tol.equilibrium_rel; else the solver's
    (projected into the cones). The ε‖T‖² of the program makes T unique only to the solver's
    tolerance over ε (~1e-6 of the scale); this makes it exact (T = 0 where N alone balances)."""
    sv = inverse_scale_diagonal(ell, 6)
    fric = mu > 0
    fallback = _project_cones(N, T_solver, mu)
    if not np.any(fric):
        return fallback
    A = (Gt[fric] * sv).reshape(-1, 6).T          # (6, 2k)
    b = (w + G.T @ N) * sv
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    T = np.zeros_like(T_solver)
    T[fric] = x.reshape(-1, 2)
    inside = np.all(np.linalg.norm(T, axis=1) <= mu * N * (1 + 1e-9))
    if inside and friction_residual(G, Gt, N, T, w, length=ell) <= tol.equilibrium_rel * 1e-2:
        return _project_cones(N, T, mu)
    return fallback


# ----------------------------------------------------------------------------- smallest μ (item 2)

class _MarginProgram:
    """``max τ`` s.t. ``−Gᵀ N + Σ T_ij g_ij = 0``, ``‖T_i‖ <= μ_i N_i``, ``N_i >= τ``, ``Σ N = m``,
    ``τ <= 1`` (scaled): a preload with every N_i > 0 exists at μ iff the optimum τ > 0 (the
    problem is homogeneous). DPP in μ; built once per m."""

    def __init__(self, m: int):
        cp = import_cvxpy()
        self.G = cp.Parameter((m, 6), name="G_scaled")
        self.Gt1 = cp.Parameter((m, 6), name="Gt1_scaled")
        self.Gt2 = cp.Parameter((m, 6), name="Gt2_scaled")
        self.mu = cp.Parameter(m, nonneg=True, name="mu")
        self.N = cp.Variable(m, name="N")
        self.T = cp.Variable((m, 2), name="T")
        self.tau = cp.Variable(name="tau")
        cons = [-self.G.T @ self.N + self.Gt1.T @ self.T[:, 0] + self.Gt2.T @ self.T[:, 1] == 0,
                self.N >= self.tau, cp.sum(self.N) == m, self.tau <= 1,
                cp.SOC(cp.multiply(self.mu, self.N), self.T, axis=1)]
        self.problem = cp.Problem(cp.Maximize(self.tau), cons)
        assert self.problem.is_dpp()
        compile_for_clarabel(self.problem)

    def margin(self, mu):
        """(τ*, N, T) at the coefficients ``mu`` (scaled units; τ* = −inf when infeasible)."""
        self.mu.value = mu
        status = clarabel_solve(self.problem, "smallest-friction program")
        if status in ("infeasible", "infeasible_inaccurate") or self.tau.value is None:
            return -np.inf, None, None
        return float(self.tau.value), np.asarray(self.N.value), np.asarray(self.T.value)


@functools.lru_cache(maxsize=32)
def _cached_margin(m: int) -> _MarginProgram:
    return _MarginProgram(m)


def _unbounded_friction_lp(Gs, Gts):
    """A preload with unbounded friction: ``N >= 1``, T free, equilibrium (HiGHS LP, scaled).
    Returns (N, T) or None when none exists (then no finite μ admits one either)."""
    m = Gs.shape[0]
    A_eq = np.hstack([-Gs.T, Gts.reshape(2 * m, 6).T])
    res = linprog(np.r_[np.ones(m), np.zeros(2 * m)], A_eq=A_eq, b_eq=np.zeros(6),
                  bounds=[(1.0, None)] * m + [(None, None)] * (2 * m), method="highs")
    if res.status == 2:
        return None
    if res.status != 0:
        raise SolverFailed(f"HiGHS LP failed in the smallest-friction program: {res.message}")
    return res.x[:m], res.x[m:].reshape(m, 2)


def min_friction(G, Gt, f_min=1.0, frictional=None, length=None, rtol=MIN_FRICTION_RTOL,
                 ) -> MinFriction:
    """The smallest common Coulomb coefficient admitting a preload (Eq. 18.3).

    ``μ* = inf { μ : ∃ N >= f_min, ‖T_i‖ <= μ N_i, −Gᵀ N + Σ T_ij g_ij = 0 }``. Quasiconvex (μN is
    bilinear; there is no exact convex reformulation of a max of ratios with different
    denominators), solved by bisection on μ over the SOCP :class:`_MarginProgram`: the bracket
    starts at [0, max_i ‖T_i‖/N_i of the unbounded-friction LP] and ends ``rtol`` wide; the
    returned μ is its feasible end (an upper bound on μ* within ``rtol``, up to the solver's
    feasibility tolerance ~1e-10). The problem is homogeneous, so ``f_min`` only scales the forces.

    Parameters
    ----------
    G : (m, 6) float, Gt : (m, 2, 6) float
    f_min : float, N, > 0, the smallest normal force of the returned preload
    frictional : (m,) bool, optional, the contacts that carry friction (the others μ = 0);
        default all
    length : float, m, optional length scale
    rtol : float, relative width of the final bracket

    Returns
    -------
    MinFriction
        ``mu = inf`` (forces None) when even unbounded friction cannot hold the part.
    """
    G, Gt, _ = _check(G, Gt)
    m = G.shape[0]
    lo, _ = force_bounds(m, f_min, None)
    mask = np.ones(m, bool) if frictional is None else \
        np.broadcast_to(np.asarray(frictional, bool), (m,))
    ell = length_scale(G, length=length)
    sv = inverse_scale_diagonal(ell, 6)
    Gs, Gts = G * sv, Gt * sv
    masked = Gts * mask[:, None, None]
    unb = _unbounded_friction_lp(Gs, masked)
    if unb is None:
        return MinFriction(np.inf, None, None, None, float("nan"), (np.inf, np.inf), 0,
                           "unbounded-friction LP infeasible")
    prog = _cached_margin(m)
    prog.G.value, prog.Gt1.value, prog.Gt2.value = Gs, Gts[:, 0], Gts[:, 1]
    N0, T0 = unb
    mu_hi = float(np.max(np.linalg.norm(T0, axis=1) / N0))
    tau, N, T = prog.margin(np.zeros(m))
    it = 1
    if tau > MIN_FRICTION_MARGIN:
        mu_lo = mu_hi = 0.0
        best = (N, T)
        method = "frictionless LP-feasible: μ* = 0"
    else:
        # the LP's forces admit μ_hi; confirm on the SOCP (grow it if the solver disagrees)
        mu_lo = 0.0
        best = None
        for _ in range(60):
            tau, N, T = prog.margin(mu_hi * mask)
            it += 1
            if tau > MIN_FRICTION_MARGIN:
                best = (N, T)
                break
            mu_lo, mu_hi = mu_hi, 2.0 * mu_hi + 1e-12
        if best is None:  # pragma: no cover - the LP's forces are a certificate
            raise SolverFailed("the smallest-friction bisection found no feasible upper bound")
        while mu_hi - mu_lo > rtol * mu_hi:
            mid = 0.5 * (mu_lo + mu_hi)
            tau, N, T = prog.margin(mid * mask)
            it += 1
            if tau > MIN_FRICTION_MARGIN:
                mu_hi, best = mid, (N, T)
            else:
                mu_lo = mid
        method = f"bisection on μ over SOCP feasibility (bracket width {rtol:.0e} relative)"
    assert best is not None and best[0] is not None and best[1] is not None
    Ns, Ts = best
    scale = float(np.max(lo / Ns))
    Nf = Ns * scale
    Tf = _project_cones(Nf, Ts * scale, mu_hi * mask)
    return MinFriction(mu=float(mu_hi), forces=Nf, tangential=Tf,
                       tangential_forces=np.einsum("ij,ijk->ik", Tf, Gt[:, :, :3]),
                       residual=friction_residual(G, Gt, Nf, Tf, length=ell),
                       bracket=(float(mu_lo), float(mu_hi)), iterations=it, method=method)


# ----------------------------------------------------------------------------- refusal (item 3)

def friction_escape_twist(G, Gt, mu, length=None):
    """A twist ξ = (v, ω) along which the part escapes the frictional contacts (Eq. 18.4).

    The alternative of Eq. 18.1 (the dual cone of ``‖T_i‖ <= μ_i N_i`` is ``s_i >= μ_i ‖u_i‖``):
    either a preload with every N_i > 0 exists, or a twist opens every contact at least μ_i times
    as fast as it slides there: ``s_i = −G[i]·ξ >= μ_i ‖(g_i1·ξ, g_i2·ξ)‖``. First ``max τ`` with
    ``s_i − μ_i ‖u_i‖ >= τ`` (every contact opens, ``‖ξ̃‖∞ <= 1`` scaled); else ``max Σ s_i`` with
    ``s_i >= μ_i ‖u_i‖`` (some open, none closes or slides more than its cone allows).

    Parameters
    ----------
    G : (m, 6), Gt : (m, 2, 6), mu : (m,) >= 0, length : float, m

    Returns
    -------
    (twist (6,) or None, separation (m,) or None, length ℓ)
        ``twist`` normalized to ``‖(v, ℓ ω)‖ = 1`` (m, rad per unit); ``separation`` ``s_i``.
    """
    cp = import_cvxpy()
    G, Gt, mu = _check(G, Gt, mu)
    m = G.shape[0]
    ell = length_scale(G, length=length)
    sv = inverse_scale_diagonal(ell, 6)
    Gs, Gts = G * sv, Gt * sv
    xi = cp.Variable(6)
    s = -Gs @ xi
    u = cp.hstack([cp.reshape(Gts[:, 0] @ xi, (m, 1), order="F"),
                   cp.reshape(Gts[:, 1] @ xi, (m, 1), order="F")])
    mu_u = cp.multiply(mu[:, None] * np.ones((1, 2)), u)
    tau = cp.Variable()
    p1 = cp.Problem(cp.Maximize(tau), [cp.SOC(s - tau, mu_u, axis=1), xi <= 1, xi >= -1,
                                       tau >= 0, tau <= 1])
    x = None
    st = clarabel_solve(p1, "escape-twist program with friction cones")
    if st.startswith("optimal") and tau.value is not None and tau.value > tol.margin_eps:
        x = np.asarray(xi.value)
    else:
        p2 = cp.Problem(cp.Maximize(cp.sum(s)), [cp.SOC(s, mu_u, axis=1), xi <= 1, xi >= -1])
        st = clarabel_solve(p2, "escape-twist program with friction cones")
        if st.startswith("optimal") and p2.value is not None and p2.value > tol.margin_eps:
            x = np.asarray(xi.value)
    if x is None:
        return None, None, ell
    x = x / np.linalg.norm(x)
    twist = x * sv
    return twist, -G @ twist, ell


def _mu_text(mu) -> str:
    return f"μ = {mu[0]:.4g}" if np.all(mu == mu[0]) else f"μ = {_fmt(mu)}"


def raise_infeasible_friction(G, Gt, mu, lo, f_max, total, ell, what: str,
                              wrench=None) -> NoReturn:
    """Raise InfeasiblePreload for a frictional program Clarabel found infeasible.

    Without bounds a preload exists at ``mu`` iff :class:`_MarginProgram` has τ > 0. If none
    exists, the message names the smallest common μ that allows one (:func:`min_friction`,
    printed as a number) and the escape twist at ``mu`` (:func:`friction_escape_twist`, worded
    as :func:`.feasibility.check_feasible`'s); else the stress limits or budget (the smallest
    factor on f_max and the smallest total, each from its own SOCP).
    """
    cp = import_cvxpy()
    m = G.shape[0]
    sv = inverse_scale_diagonal(ell, 6)
    Gs, Gts = G * sv, Gt * sv
    if wrench is not None and np.any(np.asarray(wrench) != 0):
        raise InfeasiblePreload(f"the {what} has no solution: the contacts with friction "
                                f"{_mu_text(mu)} cannot balance the wrench {_fmt(wrench)} within "
                                "the force bounds", None)
    prog = _cached_margin(m)
    prog.G.value, prog.Gt1.value, prog.Gt2.value = Gs, Gts[:, 0], Gts[:, 1]
    tau, _, _ = prog.margin(mu)
    if not tau > MIN_FRICTION_MARGIN:
        mf = min_friction(G, Gt, f_min=lo, length=ell)
        need = (f"the smallest common μ that allows one is {mf.mu:.6g}" if np.isfinite(mf.mu)
                else "no friction coefficient allows one (even unbounded tangential forces "
                     "cannot balance the normal forces)")
        twist, sep, _ = friction_escape_twist(G, Gt, mu, length=ell)
        msg = (f"no preload with every contact loaded holds the part in equilibrium with "
               f"friction {_mu_text(mu)}: {need}")
        if twist is not None and sep is not None:
            opening = np.flatnonzero(sep > tol.margin_eps * np.max(np.abs(sep)))
            which = ("every contact separates" if opening.size == m else
                     f"contacts {opening.tolist()} separate, the others stay in contact "
                     "(without sliding where μ > 0)")
            msg += (f"; the part can escape along translation {_fmt(twist[:3])} with rotation "
                    f"{_fmt(twist[3:])} rad per unit (length scale {ell:.4g} m); {which}")
        raise InfeasiblePreload(msg, twist)
    # a preload exists: the bounds or the budget exclude it
    N = cp.Variable(m)
    T = cp.Variable((m, 2))
    eq = -Gs.T @ N + Gts[:, 0].T @ T[:, 0] + Gts[:, 1].T @ T[:, 1] == 0
    cone = cp.SOC(cp.multiply(mu, N), T, axis=1)
    fref = float(np.max(lo))
    reasons = []
    if f_max is not None:
        hi = np.broadcast_to(np.asarray(f_max, float), (m,))
        r = cp.Variable()
        p = cp.Problem(cp.Minimize(r), [eq, cone, N >= lo / fref, N <= r * hi / fref])
        if clarabel_solve(p, "stress-limit factor with friction").startswith("optimal") \
                and r.value is not None and r.value > 1 + tol.lp_slack:
            reasons.append(f"equilibrium with every N_i >= f_min needs the forces at "
                           f"{float(r.value):.4g} times their stress limit f_max")
    if total is not None:
        p = cp.Problem(cp.Minimize(cp.sum(N)), [eq, cone, N >= lo / fref])
        if clarabel_solve(p, "smallest total force with friction").startswith("optimal") \
                and p.value is not None and p.value * fref > total * (1 + tol.lp_slack):
            reasons.append(f"equilibrium with every N_i >= f_min needs a total force of at "
                           f"least {p.value * fref:.6g} N, the budget is {total:.6g} N")
    if not reasons:
        reasons.append("the stress limits f_max and the total budget cannot be met together "
                       "with f_min and equilibrium")
    raise InfeasiblePreload(f"no admissible preload with friction {_mu_text(mu)}: "
                            + "; ".join(reasons), None)


# ----------------------------------------------------------------------------- stiffest (item 4)

def frictional_stiffness(G, Gt, D2u, N, T, c, kt_coef, hessians=None, torsion_coef=None,
                         ) -> np.ndarray:
    """K(N, T) of Hertz point contacts with no-slip tangential springs (docs/theory.md Eq. 18.6):

        K = Σ_i [ f′(N_i) g_i g_iᵀ + N_i Ψ_i + k_t(N_i) Σ_j g_ij g_ijᵀ − Σ_j T_ij D²u_ij
                  + k_θ(N_i) (0; n_i)(0; n_i)ᵀ ],

    ``f′ = (3/2) c^{2/3} N^{1/3}``, ``k_t,ij = κ_ij N_i^{1/3}`` (Mindlin's k ∝ a ∝ N^{1/3} at a
    fixed ellipse shape), ``k_θ,i = κθ_i N_i`` (Lubkin's k_θ ∝ a³ ∝ N).

    Parameters
    ----------
    G : (m, 6), Gt : (m, 2, 6), D2u : (m, 2, 6, 6) (:func:`tangential_hessians`)
    N : (m,) N, T : (m, 2) N
    c : (m,) N/m^{3/2}, Hertz coefficients
    kt_coef : (m, 2) float, κ_ij in N/m per N^{1/3} (zeros: frictionless)
    hessians : (m, 6, 6) float or None, Ψ_i
    torsion_coef : (m,) float, κθ_i in N·m/rad per N, or None

    Returns
    -------
    K : (6, 6) float, N/m, N, N·m blocks (symmetric)
    """
    G = np.asarray(G, float)
    Gt = np.asarray(Gt, float)
    N = np.asarray(N, float)
    m = G.shape[0]
    fp = point_stiffness_of_force(N, np.broadcast_to(np.asarray(c, float), (m,)))
    kt = np.asarray(kt_coef, float) * np.cbrt(N)[:, None]
    K = np.einsum("i,ij,ik->jk", fp, G, G) + np.einsum("ia,iaj,iak->jk", kt, Gt, Gt)
    K -= np.einsum("ia,iajk->jk", np.asarray(T, float), np.asarray(D2u, float))
    if hessians is not None:
        K += np.einsum("i,ijk->jk", N, np.asarray(hessians, float))
    if torsion_coef is not None:
        e = np.zeros((m, 6))
        e[:, 3:] = -G[:, :3]   # (0; n_i)
        K += np.einsum("i,ij,ik->jk", np.asarray(torsion_coef, float) * N, e, e)
    return 0.5 * (K + K.T)


@dataclass(frozen=True)
class FrictionalStiffestResult:
    """Outcome of :func:`stiffest_preload_friction`.

    Attributes
    ----------
    forces : (m,) N; tangential : (m, 2) N; tangential_forces : (m, 3) N on the part
    friction_ratio : (m,) ``‖T_i‖ / (μ_i N_i)`` (nan where μ_i = 0)
    t : float, the solver's optimum (units of K/W)
    lambda_min : float, ``λ_min(K(N, T), W)`` by ``scipy.linalg.eigh`` at the returned forces
    K : (6, 6) float, :func:`frictional_stiffness` at the returned forces (Ψ at their overlaps)
    status : str
    dual_bound : float, Lagrangian upper bound on the optimum for the last Ψ; gap = bound − λ
    at_max, at_min : (m,) bool; budget_active : bool
    iterations : int, conic solves of the Ψ fixed point; converged : bool
    residual : float, relative equilibrium residual; solve_time : float, s
    """

    forces: np.ndarray
    tangential: np.ndarray
    tangential_forces: np.ndarray
    friction_ratio: np.ndarray
    t: float
    lambda_min: float
    K: np.ndarray
    status: str
    dual_bound: float
    gap: float
    at_max: np.ndarray
    at_min: np.ndarray
    budget_active: bool
    iterations: int
    converged: bool
    residual: float
    solve_time: float


class StiffestFrictionProgram:
    """``max t`` s.t. ``K(N, T) − t W ⪰ 0`` (Eq. 18.6 with ``σ_i <= N_i^{1/3}`` in place of
    N^{1/3}: K is affine in (σ, N, T)), Eq. 18.1, ``‖T_i‖ <= μ_i N_i``, bounds, budget; scaled as
    :class:`.program.StiffestPreloadProgram`. DPP; built once per ``(m, budget)``."""

    def __init__(self, m: int, budget: bool = False):
        cp = import_cvxpy()
        self.m, self.budget = int(m), bool(budget)
        self.G = cp.Parameter((m, 6), name="G_scaled")
        self.Gt1 = cp.Parameter((m, 6), name="Gt1_scaled")
        self.Gt2 = cp.Parameter((m, 6), name="Gt2_scaled")
        self.mu = cp.Parameter(m, nonneg=True, name="mu")
        self.A = cp.Parameter((36, m), name="A_cube_root")
        self.P = cp.Parameter((36, m), name="P_linear")
        self.D1 = cp.Parameter((36, m), name="D2u_1")
        self.D2 = cp.Parameter((36, m), name="D2u_2")
        self.W = cp.Parameter((6, 6), PSD=True, name="W")
        self.lo = cp.Parameter(m, nonneg=True, name="f_min")
        self.hi = cp.Parameter(m, nonneg=True, name="f_max")
        self.phi = cp.Variable(m, name="N")
        self.sigma = cp.Variable(m, name="s")
        self.t1 = cp.Variable(m, name="T1")
        self.t2 = cp.Variable(m, name="T2")
        self.t = cp.Variable(name="t")
        X = cp.reshape(self.A @ self.sigma + self.P @ self.phi - self.D1 @ self.t1
                       - self.D2 @ self.t2, (6, 6), order="F")
        X = 0.5 * (X + X.T)
        self.lmi = X - self.t * self.W >> 0
        self.equilibrium = (-self.G.T @ self.phi + self.Gt1.T @ self.t1 + self.Gt2.T @ self.t2
                            == 0)
        cons = [self.lmi, self.equilibrium, self.sigma <= cp.power(self.phi, 1.0 / 3.0),
                self.phi >= self.lo, self.phi <= self.hi,
                cp.SOC(cp.multiply(self.mu, self.phi), cp.vstack([self.t1, self.t2]), axis=0)]
        self.total = self.budget_con = None
        if budget:
            self.total = cp.Parameter(nonneg=True, name="total")
            self.budget_con = cp.sum(self.phi) <= self.total
            cons.append(self.budget_con)
        self.problem = cp.Problem(cp.Maximize(self.t), cons)
        assert self.problem.is_dpp()
        compile_for_clarabel(self.problem)


@functools.lru_cache(maxsize=32)
def _cached_stiffest(m: int, budget: bool) -> StiffestFrictionProgram:
    return StiffestFrictionProgram(m, budget=budget)


def _friction_bound(G, Gt, D2u, c, kt_coef, Psi, theta, mu, Z, nu, mb, lo, hi, total):
    """Weak-duality bound: ``max`` over the box and the cones of
    ``⟨Z, K⟩ + νᵀ(eq) − μ_b(ΣN − total)`` (>= the optimum for any Z ⪰ 0 with tr(ZW) = 1):
    per contact ``a N^{1/3} + (β + μ‖c‖) N``, since ``max_{‖T‖<=μN} cᵀT = μ‖c‖N``."""
    qn = np.einsum("ij,jk,ik->i", G, Z, G)
    qt = np.einsum("iaj,jk,iak->ia", Gt, Z, Gt)
    a = point_stiffness_of_force(1.0, c) * qn + np.sum(kt_coef * qt, axis=1)
    b = np.einsum("ijk,jk->i", Psi + theta, Z)
    dz = -np.einsum("iajk,jk->ia", D2u, Z)
    best = np.inf
    for sgn in (1.0, -1.0, 0.0):
        beta = b - sgn * (G @ nu) - mb
        cc = dz + sgn * np.einsum("iaj,j->ia", Gt, nu)
        beta = beta + mu * np.linalg.norm(cc, axis=1)
        x = _box_max(a, beta, lo, hi)
        val = float(np.sum(a * np.cbrt(x) + beta * x)) + (mb * total if total is not None else 0.0)
        best = min(best, val)
    return best


def stiffest_preload_friction(G, Gt, D2u, mu, c, kt_coef, W, f_max=None, f_min=1.0, total=None,
                              hessian=None, torsion_coef=None, length=None,
                              cone_fraction=1.0) -> FrictionalStiffestResult:
    """The preload with friction cones that maximizes ``λ_min(K(N, T), W)`` (Eq. 18.6).

    ``max t`` s.t. ``Σ_i [ σ_i ((3/2) c_i^{2/3} g_i g_iᵀ + Σ_j κ_ij g_ij g_ijᵀ) + N_i (Ψ_i +
    κθ_i e_i e_iᵀ) − Σ_j T_ij D²u_ij ] − t W ⪰ 0``, ``σ_i <= N_i^{1/3}`` (power cone),
    ``−Gᵀ N + Σ T_ij g_ij = 0``, ``‖T_i‖ <= μ_i N_i``, ``f_min <= N <= f_max``, ``Σ N <= total``.
    f′ and k_t both grow as N^{1/3} (concave), k_θ as N, the preload term is linear in T: the
    program is convex for fixed Ψ, which a callable ``hessian`` iterates to a fixed point as
    :func:`.program.stiffest_preload` does. With μ = 0 and κ = 0 it is that program.

    Parameters
    ----------
    G : (m, 6), Gt : (m, 2, 6), D2u : (m, 2, 6, 6) (:func:`tangential_hessians`, the same tangents)
    mu : float or (m,) >= 0
    c : (m,) float, N/m^{3/2}, Hertz coefficients
    kt_coef : (m, 2) float, κ_ij = k_t,ij / N_i^{1/3} (N/m per N^{1/3}), >= 0
    W : (6, 6) SPD, mass matrix or ``k0 S²``
    f_max, f_min, total : as :func:`.program.stiffest_preload` (f_max or total required)
    hessian : None, (m, 6, 6) Ψ_i, or callable of the overlaps ``(N/c)^{2/3}``
    torsion_coef : (m,) float, κθ_i = k_θ,i / N_i (N·m/rad per N), optional
    length : float, m
    cone_fraction : float in (0, 1], η: the tangential preload is kept to ``‖T_i‖ <= η μ_i N_i``.
        The optimum often puts T on the cone's edge (the −T D²u term rewards it), where the
        no-slip springs of K are about to fail (Cattaneo–Mindlin, Eq. 16.8: the tangent stiffness
        is k (1 − |T|/(μN))^{1/3}); η < 1 keeps a margin. Refusals then name η μ.

    Returns
    -------
    FrictionalStiffestResult

    Raises
    ------
    InfeasiblePreload
        As :func:`nearest_equilibrium_friction` (smallest μ, escape twist).
    SolverFailed
    """
    t_start = time.perf_counter()
    G, Gt, mu = _check(G, Gt, mu)
    m = G.shape[0]
    D2u = np.asarray(D2u, float)
    if D2u.shape != (m, 2, 6, 6) or not np.all(np.isfinite(D2u)):
        raise InvalidInput(f"D2u must be a finite ({m}, 2, 6, 6) array, got {D2u.shape}")
    if f_max is None and total is None:
        raise InvalidInput("the stiffest preload needs f_max (stress limits) or a total budget")
    lo, hi = force_bounds(m, f_min, f_max)
    if total is not None:
        if not total > 0:
            raise InvalidInput(f"total must be positive (N), got {total}")
        hi = np.minimum(hi, float(total))
    c = np.broadcast_to(np.asarray(c, float), (m,)).copy()
    if np.any(~np.isfinite(c)) or np.any(c <= 0):
        raise InvalidInput(f"contact coefficients c must be positive and finite, got {c}")
    kt_coef = np.broadcast_to(np.asarray(kt_coef, float), (m, 2)).copy()
    if np.any(~np.isfinite(kt_coef)) or np.any(kt_coef < 0):
        raise InvalidInput("kt_coef must be finite and >= 0 (N/m per N^(1/3))")
    tc = np.zeros(m) if torsion_coef is None else \
        np.broadcast_to(np.asarray(torsion_coef, float), (m,)).copy()
    if not (isinstance(cone_fraction, (int, float)) and 0 < cone_fraction <= 1):
        raise InvalidInput(f"cone_fraction must be in (0, 1], got {cone_fraction!r}")
    mu_coulomb, mu = mu, mu * float(cone_fraction)
    W = 0.5 * (np.asarray(W, float) + np.asarray(W, float).T)
    if W.shape != (6, 6) or np.linalg.eigvalsh(W)[0] <= 0:
        raise InvalidInput("W (mass matrix or k0 S²) must be a positive definite (6, 6) array")
    ell = length_scale(G, W, length)
    sv = inverse_scale_diagonal(ell, 6)
    S2 = sv[:, None] * sv[None, :]
    e = np.zeros((m, 6))
    e[:, 3:] = -G[:, :3]
    theta = tc[:, None, None] * np.einsum("ij,ik->ijk", e, e)

    def psi_of(N):
        if hessian is None:
            return np.zeros((m, 6, 6))
        P = np.asarray(hessian(np.cbrt(N / c) ** 2) if callable(hessian) else hessian, float)
        if P.shape != (m, 6, 6) or not np.all(np.isfinite(P)):
            raise InvalidInput(f"hessians must be a finite ({m}, 6, 6) array, got {P.shape}")
        return 0.5 * (P + np.swapaxes(P, 1, 2))

    prog = _cached_stiffest(m, total is not None)
    fref = float(np.max(hi))
    c13 = fref ** (1.0 / 3.0)
    Acube = (point_stiffness_of_force(fref, c)[:, None, None] * np.einsum("ij,ik->ijk", G, G)
             + c13 * np.einsum("ia,iaj,iak->ijk", kt_coef, Gt, Gt)) * S2
    Dt = fref * D2u * S2
    Wt = W * S2
    w_ref = np.linalg.norm(Wt, 2)
    prog.G.value, prog.Gt1.value, prog.Gt2.value = G * sv, Gt[:, 0] * sv, Gt[:, 1] * sv
    prog.mu.value = mu
    prog.W.value = Wt / w_ref
    prog.lo.value, prog.hi.value = lo / fref, hi / fref
    if prog.total is not None:
        prog.total.value = total / fref

    iterate = callable(hessian)
    if iterate:
        N = nearest_equilibrium_friction(G, Gt, mu, hi, f_max=hi, f_min=lo, total=total,
                                         length=ell).forces
    else:
        N = hi
    Psi = psi_of(N)
    it, converged, t_prev = 0, not iterate, None
    what = "stiffest-preload program with friction cones"
    while True:
        it += 1
        Pt = fref * (Psi + theta) * S2
        k_ref = max(np.linalg.norm(Acube.sum(0), 2), np.linalg.norm(Pt.sum(0), 2),
                    np.finfo(float).tiny)
        prog.A.value = (Acube / k_ref).reshape(m, 36).T
        prog.P.value = (Pt / k_ref).reshape(m, 36).T
        prog.D1.value = (Dt[:, 0] / k_ref).reshape(m, 36).T
        prog.D2.value = (Dt[:, 1] / k_ref).reshape(m, 36).T
        status = clarabel_solve(prog.problem, what)
        if status in ("infeasible", "infeasible_inaccurate") or prog.phi.value is None:
            raise_infeasible_friction(G, Gt, mu, lo, f_max, total, ell, what)
        N_new = np.clip(prog.phi.value * fref, lo, hi)
        T = np.column_stack([prog.t1.value, prog.t2.value]) * fref
        t = float(prog.t.value) * k_ref / w_ref
        Z = sv[:, None] * prog.lmi.dual_value * sv[None, :] / w_ref
        nu = k_ref / (w_ref * fref) * sv * np.asarray(prog.equilibrium.dual_value, float)
        mb = abs(float(prog.budget_con.dual_value)) * k_ref / (w_ref * fref) \
            if prog.budget_con is not None else 0.0
        Psi_solved = Psi
        moved = np.max(np.abs(N_new - N)) / fref
        N = N_new
        if not iterate:
            break
        Psi = psi_of(N)
        if moved <= tol.fixed_point_rtol or (
                t_prev is not None and abs(t - t_prev) <= tol.fixed_point_ttol * abs(t)):
            converged = True
            break
        t_prev = t
        if it >= 20:
            warnings.warn(f"the Ψ fixed point did not converge in {it} solves", RuntimeWarning,
                          stacklevel=2)
            break
    if status == "optimal_inaccurate":
        warnings.warn(f"Clarabel returned an inaccurate solution of the {what}", RuntimeWarning,
                      stacklevel=2)
    T = _project_cones(N, T, mu)
    K = frictional_stiffness(G, Gt, D2u, N, T, c, kt_coef, psi_of(N), tc)
    lam = float(eigh(K, W, eigvals_only=True)[0])
    Zs = 0.5 * (Z + Z.T)
    bound = _friction_bound(G, Gt, D2u, c, kt_coef, Psi_solved, theta, mu, Zs, nu, mb, lo, hi,
                            total)
    atol = tol.active_rel * fref
    return FrictionalStiffestResult(
        forces=N, tangential=T, tangential_forces=np.einsum("ij,ijk->ik", T, Gt[:, :, :3]),
        friction_ratio=_ratio(N, T, mu_coulomb), t=t, lambda_min=lam, K=K, status=status,
        dual_bound=bound, gap=bound - lam,
        at_max=(hi - N <= atol) if f_max is not None else np.zeros(m, bool),
        at_min=N - lo <= atol,
        budget_active=bool(total is not None and total - N.sum() <= atol * m),
        iterations=it, converged=converged, residual=friction_residual(G, Gt, N, T, length=ell),
        solve_time=time.perf_counter() - t_start)
