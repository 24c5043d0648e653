"""The stiffest preload (DESIGN "The planning problem"; docs/theory.md §2, §6, §8, §10).

For fixed contact locations, choose the normal forces ``f`` (N) that maximize the frame-invariant
quality ``λ_min`` of ``K(f) x = λ W x``::

    max t   s.t.  K(f) − t W ⪰ 0,   Gᵀ f = 0,   f_min <= f <= f_max,   Σ f <= total,
    K(f) = Σ_i [ f'_i(f_i) g_i g_iᵀ + f_i Ψ_i ]                                   (Eq. 10)

``W`` (d, d) SPD is the spatial inertia ``M`` (then ``λ_min = ω_1²`` in 1/s², docs/theory.md §10b)
or
``k0 S²`` (then ``λ_min`` is that of the scaled ``K̄ = S⁻¹ K S⁻¹ / k0``, §10a, dimensionless).

Hertz point contacts have ``F = c δ^{3/2}`` (c in N/m^{3/2}), so ``f' = (3/2) c^{2/3} f^{1/3}`` is
concave in f, ``K(f)`` is matrix-concave and the problem is convex: with ``s_i <= f_i^{1/3}``
(power cone) the LMI is ``Σ_i s_i A_i + Σ_i f_i Ψ_i − t W ⪰ 0`` with
``A_i = (3/2) c_i^{2/3} g_i g_iᵀ``. Linear springs (``F = k δ``, constant ``f' = k``) make K
affine in f, also convex: they enter the same program as a constant term. For laws whose ``f'``
is not concave in f (Hertz line contacts, Eq. 6, where ``f'`` grows like ``f / log f``; general
callables) K(f) is not concave and :func:`local_preload` offers a local method.

Ψ_i depends weakly on the overlaps (the imaginary finger shrinks by δ, docs/theory.md §3); pass a
callable ``hessian_at(delta) -> (m, d, d)`` to iterate ``solve with Ψ(δ_k) → δ_{k+1}`` to a fixed
point, or a fixed ``(m, d, d)`` array.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh, null_space
from scipy.optimize import minimize

from hertzfix.contact.point import point_stiffness_of_force
from hertzfix.errors import InvalidInput
from hertzfix.mechanics.frames import (
    as_gradients,
    inverse_scale_diagonal,
    length_scale,
    n_translation,
)
from hertzfix.mechanics.preload.feasibility import raise_infeasible
from hertzfix.mechanics.preload.nearest import _cached_qp, nearest_equilibrium
from hertzfix.mechanics.preload.solver import clarabel_solve, compile_for_clarabel, import_cvxpy
from hertzfix.mechanics.preload.wrench import equilibrium_residual, force_bounds
from hertzfix.mechanics.stiffness import stiffness_matrix
from hertzfix.tol import tol

__all__ = [
    "PreloadResult",
    "StiffestPreloadProgram",
    "stiffest_preload",
    "prepare_program",
    "local_preload",
    "stiffness_of_forces",
]


#: Ψ fixed point: solves at the most (it converges in 2–4; tol.fixed_point_rtol/ttol end it).
FIXED_POINT_MAXITER = 20


def _law_mask(law, m: int) -> np.ndarray:
    """True for Hertz point contacts, False for linear springs."""
    laws = [law] * m if isinstance(law, str) else list(law)
    if len(laws) != m or any(x not in ("hertz", "linear") for x in laws):
        raise InvalidInput(f"law must be 'hertz', 'linear' or a length-{m} sequence of them, "
                           f"got {law!r}")
    return np.array([x == "hertz" for x in laws])


def _overlaps(f, c, hertz):
    """δ_i: ``(f/c)^{2/3}`` for Hertz (docs/theory.md §6, Eq. 3), ``f/k`` for linear springs (m)."""
    return np.where(hertz, np.cbrt(f / c) ** 2, f / c)


def _fprime(f, c, hertz):
    """f'_i = dF/dδ: ``(3/2) c^{2/3} f^{1/3}`` (Hertz) or ``k`` (linear), N/m."""
    return np.where(hertz, point_stiffness_of_force(f, c), c)


def stiffness_of_forces(G, f, c, hessians=None, law="hertz") -> np.ndarray:
    """``K(f) = Σ_i [ f'_i g_i g_iᵀ + f_i Ψ_i ]`` (Eq. 10) for Hertz or linear-spring contacts.

    Parameters
    ----------
    G : (m, d) float, overlap gradients
    f : (m,) float, N, normal forces
    c : (m,) float, N/m^{3/2} (Hertz) or N/m (linear)
    hessians : (m, d, d) float or None, Ψ_i (None: first order only)
    law : "hertz", "linear" or (m,) sequence of them

    Returns
    -------
    K : (d, d) float, N/m, N, N·m blocks (translation first)
    """
    G = np.asarray(G, dtype=float)
    f = np.asarray(f, dtype=float)
    hertz = _law_mask(law, G.shape[0])
    fp = _fprime(f, np.asarray(c, dtype=float), hertz)
    K, _, _ = stiffness_matrix(fp, f, G, hessians)
    return 0.5 * (K + K.T)


def _lambda_min(K, W) -> float:
    return float(eigh(K, W, eigvals_only=True)[0])


@dataclass(frozen=True)
class PreloadResult:
    """Outcome of :func:`stiffest_preload` / :func:`local_preload`.

    Attributes
    ----------
    forces : (m,) float, N
    overlaps : (m,) float, m, ``δ_i`` from the force law
    t : float, the solver's optimal ``t`` (units of K/W; 1/s² for W = M)
    lambda_min : float, the honest ``λ_min(K(f), W)`` from ``scipy.linalg.eigh`` at the returned f
    frequency : float, Hz, ``sqrt(λ_min)/2π`` (the lowest natural frequency when W = M)
    K : (d, d) float, stiffness at the returned forces (Ψ at the returned overlaps if iterated)
    status : str, ``"optimal"``, ``"optimal_inaccurate"`` or ``"local"``
    dual_bound : float, a certified upper bound on the optimum (Lagrangian bound from the duals;
        ``nan`` for the local method)
    gap : float, ``dual_bound − lambda_min`` (>= 0 up to solver accuracy)
    at_max, at_min : (m,) bool, contacts at their stress limit f_max / at f_min
    budget_active : bool, ``Σ f = total`` binds
    iterations : int, conic solves of the Ψ fixed point (1 for a fixed Ψ)
    converged : bool, whether the Ψ fixed point converged
    residual : float, relative equilibrium residual
    dual_psd : (d, d) float or None, ``Z ⪰ 0`` with ``tr(Z W) = 1`` (multiplier of the LMI)
    dual_equilibrium : (d,) float or None, multiplier ν of ``Gᵀ f = 0`` (units of t per N)
    dual_budget : float, multiplier of ``Σ f <= total`` (units of t per N, 0 if none)
    solve_time : float, s, wall time of all solves including the fixed point
    """

    forces: np.ndarray
    overlaps: np.ndarray
    t: float
    lambda_min: float
    frequency: float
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
    dual_psd: np.ndarray | None
    dual_equilibrium: np.ndarray | None
    dual_budget: float
    solve_time: float


def _box_max(a, beta, lo, hi):
    """Maximizer over [lo, hi] of the concave ``a x^{1/3} + β x`` (a >= 0), elementwise."""
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = np.where(beta < 0, (a / (-3.0 * beta)) ** 1.5, np.inf)
    xs = np.where((a <= 0) & (beta < 0), lo, xs)
    return np.clip(xs, lo, hi)


def _lagrangian_bound(G, c, hertz, Psi, Z, nu, mu, lo, hi, total):
    """Weak-duality bound ``max_{lo<=f<=hi} ⟨Z, K(f)⟩ + νᵀGᵀf − μ(Σf − total)`` >= optimum.

    Valid for any ``Z ⪰ 0`` with ``tr(Z W) = 1``, any ν and any μ >= 0, since
    ``⟨Z, K⟩ >= λ_min(K, W)``; tight at the optimum with the solver's multipliers.
    """
    q = np.einsum("ij,jk,ik->i", G, Z, G)
    a = np.where(hertz, point_stiffness_of_force(1.0, c) * q, 0.0)   # ⟨Z, f'_i g gᵀ⟩ = a f^(1/3)
    const = float(np.sum(np.where(hertz, 0.0, c * q)))
    b = np.einsum("ijk,jk->i", Psi, Z)
    best = np.inf
    for sgn in (1.0, -1.0, 0.0):  # cvxpy's sign convention for ν is irrelevant: take the best
        beta = b + sgn * (G @ nu) - mu
        x = _box_max(a, beta, lo, hi)
        val = const + float(np.sum(a * np.cbrt(x) + beta * x))
        if total is not None:
            val += mu * total
        best = min(best, val)
    return best


class StiffestPreloadProgram:
    """The conic program of :func:`stiffest_preload`, built once and re-solved with Parameters.

    Variables ``φ = f / f_ref`` (m), ``σ`` (m) with ``σ <= φ^{1/3}`` and ``t``. Parameters (all in
    scaled units, docs/theory.md §8: torque rows / ℓ, forces / f_ref, K / k_ref, W / w_ref): ``G``
    (m, d),
    ``A`` (d², m) with columns ``vec((3/2) c_i^{2/3} f_ref^{1/3} g̃_i g̃_iᵀ)``, ``Psi`` (d², m)
    with columns ``vec(f_ref Ψ̃_i)``, ``K0`` (d, d) the linear springs' constant term, ``W``,
    bounds and budget. ``problem.is_dpp()`` is true: it is canonicalized once, when built, and
    solves skip it.
    Not safe to share between threads.

    Parameters
    ----------
    m : int, number of contacts
    dim : int, 3 (planar) or 6 (spatial)
    budget : bool, include ``Σ f <= total``
    """

    def __init__(self, m: int, dim: int, budget: bool = False):
        cp = import_cvxpy()   # only building the program needs it (not the LP check)

        n_translation(dim)
        t0 = time.perf_counter()
        self.m, self.dim, self.budget = int(m), int(dim), bool(budget)
        d2 = dim * dim
        self.G = cp.Parameter((m, dim), name="G_scaled")
        self.A = cp.Parameter((d2, m), name="A_first_order")
        self.Psi = cp.Parameter((d2, m), name="Psi_second_order")
        self.K0 = cp.Parameter((dim, dim), symmetric=True, name="K_linear")
        self.W = cp.Parameter((dim, dim), PSD=True, name="W")
        self.lo = cp.Parameter(m, nonneg=True, name="f_min")
        self.hi = cp.Parameter(m, nonneg=True, name="f_max")
        self.phi = cp.Variable(m, name="f")
        self.sigma = cp.Variable(m, name="s")
        self.t = cp.Variable(name="t")
        X = cp.reshape(self.A @ self.sigma + self.Psi @ self.phi, (dim, dim), order="F") + self.K0
        X = 0.5 * (X + X.T)  # cvxpy cannot prove the reshape symmetric; the data are symmetric
        self.lmi = X - self.t * self.W >> 0
        self.equilibrium = self.G.T @ self.phi == 0
        cons = [self.lmi, self.equilibrium, self.sigma <= cp.power(self.phi, 1.0 / 3.0),
                self.phi >= self.lo, self.phi <= self.hi]
        self.total = self.budget_con = None
        if budget:
            self.total = cp.Parameter(nonneg=True, name="total")
            self.budget_con = cp.sum(self.phi) <= self.total
            cons.append(self.budget_con)
        self.problem = cp.Problem(cp.Maximize(self.t), cons)
        if not self.problem.is_dpp():  # pragma: no cover - a programming error
            raise AssertionError("stiffest-preload program is not DPP")
        # canonicalized now (~0.05 s), where the program is built (a warm-up in hertzfix plan
        # --jobs N), rather than at its first solve
        compile_for_clarabel(self.problem)
        self.build_time = time.perf_counter() - t0

    # one conic solve with a fixed Ψ
    def _solve_once(self, G, c, hertz, Psi, W, lo, hi, total, ell):
        m, d = self.m, self.dim
        sv = inverse_scale_diagonal(ell, d)
        Gs = G * sv
        fref = float(np.max(hi))
        outer = np.einsum("ij,ik->ijk", Gs, Gs)
        At = np.where(hertz, point_stiffness_of_force(fref, c), 0.0)[:, None, None] * outer
        K0 = np.einsum("i,ijk->jk", np.where(hertz, 0.0, c), outer)
        Pt = fref * Psi * sv[None, :, None] * sv[None, None, :]
        k_ref = max(np.linalg.norm(At.sum(0) + K0, 2), np.linalg.norm(Pt.sum(0), 2),
                    np.finfo(float).tiny)
        Wt = W * sv[:, None] * sv[None, :]
        w_ref = np.linalg.norm(Wt, 2)
        self.G.value = Gs
        self.A.value = (At / k_ref).reshape(m, d * d).T
        self.Psi.value = (Pt / k_ref).reshape(m, d * d).T
        self.K0.value = K0 / k_ref
        self.W.value = 0.5 * (Wt + Wt.T) / w_ref
        self.lo.value = lo / fref
        self.hi.value = hi / fref
        if self.budget:
            self.total.value = total / fref
        status = clarabel_solve(self.problem, "stiffest-preload program")
        if status in ("infeasible", "infeasible_inaccurate") or self.phi.value is None:
            raise_infeasible(G, lo, hi, total, ell, "stiffest-preload program")
        f = np.clip(self.phi.value * fref, lo, hi)
        t = float(self.t.value) * k_ref / w_ref
        Z = sv[:, None] * self.lmi.dual_value * sv[None, :] / w_ref
        nu = k_ref / (w_ref * fref) * sv * np.asarray(self.equilibrium.dual_value, float)
        mu = 0.0
        if self.budget:
            mu = abs(float(self.budget_con.dual_value)) * k_ref / (w_ref * fref)
        return status, f, t, 0.5 * (Z + Z.T), nu, mu

    def solve(self, G, c, W, f_max=None, f_min=1.0, total=None, hessian=None, law="hertz",
              length=None) -> PreloadResult:
        """Stiffest preload for one placement, re-using the program built for this shape.

        Parameters
        ----------
        G, c, W, f_max, f_min, total, hessian, law, length
            As in :func:`stiffest_preload`.

        Returns
        -------
        PreloadResult

        Raises
        ------
        InfeasiblePreload, SolverFailed
            As in :func:`stiffest_preload`.
        """
        t_start = time.perf_counter()
        G = as_gradients(G)
        m, d = self.m, self.dim
        if G.shape != (m, d):
            raise InvalidInput(f"G must have shape {(m, d)}, got {G.shape}")
        if self.budget != (total is not None):
            raise InvalidInput(f"total does not match how this program was built "
                               f"(budget={self.budget})")
        if f_max is None and total is None:
            raise InvalidInput("the stiffest preload needs f_max (stress limits) or a total "
                               "budget: K grows without bound with the forces")
        lo, hi = force_bounds(m, f_min, f_max)
        if total is not None:
            if not total > 0:
                raise InvalidInput(f"total must be positive (N), got {total}")
            hi = np.minimum(hi, float(total))
        c = np.broadcast_to(np.asarray(c, dtype=float), (m,)).copy()
        if np.any(~np.isfinite(c)) or np.any(c <= 0):
            raise InvalidInput(f"contact coefficients c must be positive and finite, got {c}")
        hertz = _law_mask(law, m)
        W = np.asarray(W, dtype=float)
        if W.shape != (d, d) or not np.all(np.isfinite(W)):
            raise InvalidInput(f"W must be a finite ({d}, {d}) array, got shape {W.shape}")
        W = 0.5 * (W + W.T)
        if np.linalg.eigvalsh(W)[0] <= 0:
            raise InvalidInput("W (mass matrix or k0 S²) must be positive definite")
        ell = length_scale(G, W, length)

        def psi_of(f):
            if hessian is None:
                return np.zeros((m, d, d))
            if callable(hessian):
                P = np.asarray(hessian(_overlaps(f, c, hertz)), dtype=float)
            else:
                P = np.asarray(hessian, dtype=float)
            if P.shape != (m, d, d) or not np.all(np.isfinite(P)):
                raise InvalidInput(f"hessians must be a finite ({m}, {d}, {d}) array, "
                                   f"got shape {P.shape}")
            return 0.5 * (P + np.swapaxes(P, 1, 2))

        iterate = callable(hessian)
        if iterate:  # start the fixed point from the equilibrium nearest to the stress limits
            f = nearest_equilibrium(G, hi, f_max=hi, f_min=lo, total=total, length=ell).forces
        else:
            f = None
        Psi = psi_of(f)
        it, converged, t_prev = 0, not iterate, None
        fref = float(np.max(hi))
        while True:
            it += 1
            status, f_new, t, Z, nu, mu = self._solve_once(G, c, hertz, Psi, W, lo, hi, total, ell)
            Psi_solved = Psi  # the certificate (Z, ν, μ) is for this Ψ
            if not iterate:
                f = f_new
                break
            moved = np.max(np.abs(f_new - f)) / fref
            f = f_new
            Psi = psi_of(f)
            if moved <= tol.fixed_point_rtol or (
                    t_prev is not None and abs(t - t_prev) <= tol.fixed_point_ttol * abs(t)):
                converged = True
                break
            t_prev = t
            if it >= FIXED_POINT_MAXITER:
                warnings.warn(f"the Ψ fixed point did not converge in {it} solves (forces still "
                              f"move by {moved:.1e} of f_max)", RuntimeWarning, stacklevel=2)
                break
        if status == "optimal_inaccurate":
            warnings.warn("Clarabel returned an inaccurate solution of the stiffest-preload "
                          "program; the forces are kept, check `gap`", RuntimeWarning,
                          stacklevel=2)
        # honest K at the returned forces, with Ψ at the returned overlaps
        laws = ["hertz" if h else "linear" for h in hertz]
        K = stiffness_of_forces(G, f, c, psi_of(f) if iterate else Psi, law=laws)
        lam = _lambda_min(K, W)
        bound = _lagrangian_bound(G, c, hertz, Psi_solved, Z, nu, mu, lo, hi, total)
        atol = tol.active_rel * fref
        return PreloadResult(
            forces=f, overlaps=_overlaps(f, c, hertz), t=t, lambda_min=lam,
            frequency=float(np.sqrt(max(lam, 0.0)) / (2 * np.pi)), K=K, status=status,
            dual_bound=bound, gap=bound - lam,
            at_max=(hi - f <= atol) if f_max is not None else np.zeros(m, bool),
            at_min=f - lo <= atol,
            budget_active=bool(total is not None and total - f.sum() <= atol * m),
            iterations=it, converged=converged, residual=equilibrium_residual(G, f, ell),
            dual_psd=Z, dual_equilibrium=nu, dual_budget=mu,
            solve_time=time.perf_counter() - t_start)


@functools.lru_cache(maxsize=64)
def _cached_program(m: int, dim: int, budget: bool) -> StiffestPreloadProgram:
    return StiffestPreloadProgram(m, dim, budget=budget)


def prepare_program(m: int, dim: int = 6, budget: bool = False) -> None:
    """Import cvxpy and build the parametrized program :func:`stiffest_preload` will use for
    ``m`` contacts in ``dim`` dimensions (with the force budget if ``budget``) — ~0.2 s, most of
    it cvxpy's import (~1 s when scipy.stats was imported before: see
    :func:`hertzfix.mechanics.preload.solver.import_cvxpy`): ``hertzfix plan --jobs N`` does it
    while a
    child process prepares the part, or as the search starts, so that the final preload does not
    wait for it. The nearest-equilibrium QP its solve starts from is built too."""
    _cached_program(int(m), int(dim), bool(budget))
    _cached_qp(int(m), int(dim), bool(budget), True)


def stiffest_preload(G, c, W, f_max=None, f_min=1.0, total=None, hessian=None, law="hertz",
                     length=None) -> PreloadResult:
    """Preload maximizing ``λ_min(K(f), W)``: the convex inner problem of the planner.

    Solves ``max t`` s.t. ``Σ_i [ (3/2) c_i^{2/3} s_i g_i g_iᵀ + f_i Ψ_i ] − t W ⪰ 0``,
    ``s_i <= f_i^{1/3}``, ``Gᵀ f = 0``, ``f_min <= f <= f_max``, ``Σ f <= total`` with Clarabel;
    the program for each ``(m, d, budget)`` is built once (:class:`StiffestPreloadProgram`).
    Linear-spring contacts (``law="linear"``, ``c = k`` in N/m) contribute ``k g gᵀ`` (K stays
    concave). For laws with non-concave ``f'`` use :func:`local_preload`.

    Parameters
    ----------
    G : (m, d) float, overlap gradients ``∇δ_i`` (Eq. 9), d = 6 or 3 (planar)
    c : (m,) float, N/m^{3/2}, Hertz coefficients ``F = c δ^{3/2}`` (N/m for linear springs)
    W : (d, d) float, SPD, the mass matrix M (kg, kg·m, kg·m²) or ``k0 S²``
        (:func:`~hertzfix.mechanics.frames.scaled_weight`)
    f_max : float or (m,) float, N, stress limits (docs/theory.md §6); required unless ``total``
    given
    f_min : float or (m,) float, N, > 0
    total : float, N, optional total clamping budget
    hessian : None, (m, d, d) float (Ψ_i, m⁻¹ / 1 / m blocks), or callable
        ``hessian_at(delta: (m,) m) -> (m, d, d)`` iterated to a fixed point
    law : "hertz", "linear" or (m,) sequence of them
    length : float, m, optional length scale ℓ for the internal scaling

    Returns
    -------
    PreloadResult

    Raises
    ------
    InfeasiblePreload
        No admissible preload; carries the escape twist when the part can escape.
    SolverFailed
        Clarabel failed twice (the second time with more iterations).
    """
    G = as_gradients(G)
    prog = _cached_program(G.shape[0], G.shape[1], total is not None)
    return prog.solve(G, c, W, f_max=f_max, f_min=f_min, total=total, hessian=hessian, law=law,
                      length=length)


def local_preload(G, W, fprime, f_max=None, f_min=1.0, total=None, hessian=None, overlap=None,
                  f0=None, fsecond=None, length=None, maxiter=200) -> PreloadResult:
    """Local maximization of ``λ_min(K(f), W)`` for a general force law (K not concave).

    For Hertz line contacts (Eq. 6) or any law given as callables, ``f'(f)`` need not be concave
    and the conic program does not apply. This parametrizes the equilibrium polytope by the null
    space N of ``Gᵀ`` (``f = f0 + N z``), starts from :func:`nearest_equilibrium` to the stress
    limits (or ``f0``), and runs SLSQP on ``max t`` s.t. ``λ_j(K(f), W) >= t`` for every j and
    the bounds. The result is a local optimum (``status="local"``, ``dual_bound = nan``).

    Parameters
    ----------
    G : (m, d) float
    W : (d, d) float, SPD
    fprime : callable ``(m,) N -> (m,) N/m``, contact stiffness ``f'_i(f_i)`` (separable)
    f_max, f_min, total : as in :func:`stiffest_preload`
    hessian : None, (m, d, d) float, or callable of the overlaps (then ``overlap`` is required)
    overlap : callable ``(m,) N -> (m,) m``, the inverse force law ``δ_i(f_i)``
    f0 : (m,) float, N, optional feasible start
    fsecond : callable ``(m,) -> (m,)``, ``f''_i`` in N/m²; default central differences of fprime
    length : float, m, optional length scale
    maxiter : int, SLSQP iterations per Ψ update

    Returns
    -------
    PreloadResult
    """

    t_start = time.perf_counter()
    G = as_gradients(G)
    m, d = G.shape
    if f_max is None and total is None:
        raise InvalidInput("local_preload needs f_max or a total budget")
    lo, hi = force_bounds(m, f_min, f_max)
    if total is not None:
        hi = np.minimum(hi, float(total))
    W = 0.5 * (np.asarray(W, float) + np.asarray(W, float).T)
    ell = length_scale(G, W, length)
    if callable(hessian) and overlap is None:
        raise InvalidInput("a callable hessian needs `overlap` (δ as a function of f)")
    if f0 is None:
        f0 = nearest_equilibrium(G, hi, f_max=hi, f_min=lo, total=total, length=ell).forces
    f0 = np.asarray(f0, dtype=float)
    N = null_space(G.T)
    fref = float(np.max(hi))
    if fsecond is None:
        def fsecond(f):
            h = 1e-4 * f  # central differences: error ~h² f''' , ~1e-8 relative for smooth laws
            return (fprime(f + h) - fprime(f - h)) / (2 * h)

    def psi_of(f):
        if hessian is None:
            return np.zeros((m, d, d))
        P = np.asarray(hessian(overlap(f)) if callable(hessian) else hessian, float)
        return 0.5 * (P + np.swapaxes(P, 1, 2))

    outer = np.einsum("ij,ik->ijk", G, G)
    wn = np.linalg.norm(W, 2)

    def K_of(f, Psi):
        return np.einsum("i,ijk->jk", fprime(f), outer) + np.einsum("i,ijk->jk", f, Psi)

    kscale = np.linalg.norm(K_of(hi, psi_of(hi)), 2) / wn or 1.0

    A_ineq = np.vstack([N, -N] + ([np.ones((1, m)) @ N] if total is not None else []))

    def b_ineq(z):
        f = f0 + N @ z
        parts = [f - lo, hi - f]
        if total is not None:
            parts.append([total - f.sum()])
        return np.concatenate(parts) / fref

    Psi = psi_of(f0)
    z = np.zeros(N.shape[1])
    it, converged = 0, not callable(hessian)
    f = f0
    while True:
        it += 1

        def eig_cons(x, Psi=Psi):
            fz = f0 + N @ x[:-1]
            lam = eigh(K_of(fz, Psi), W, eigvals_only=True) / kscale
            return lam - x[-1]

        def eig_jac(x, Psi=Psi):
            fz = f0 + N @ x[:-1]
            lam, V = eigh(K_of(fz, Psi), W)  # V is W-orthonormal: vᵀ W v = 1
            dK = fsecond(fz)[:, None, None] * outer + Psi  # ∂K/∂f_i, (m, d, d)
            dl = np.einsum("ja,ijk,ka->ai", V, dK, V) / kscale  # (d eigen, m)
            return np.hstack([dl @ N, -np.ones((d, 1))])

        x0 = np.r_[z, eig_cons(np.r_[z, 0.0]).min()]
        cons = [{"type": "ineq", "fun": eig_cons, "jac": eig_jac},
                {"type": "ineq", "fun": lambda x: b_ineq(x[:-1]),
                 "jac": lambda x: np.hstack([A_ineq, np.zeros((A_ineq.shape[0], 1))]) / fref}]
        res = minimize(lambda x: -x[-1], x0, jac=lambda x: np.r_[np.zeros(x.size - 1), -1.0],
                       constraints=cons, method="SLSQP",
                       options={"maxiter": maxiter, "ftol": 1e-12})
        z = res.x[:-1]
        f_new = np.clip(f0 + N @ z, lo, hi)
        moved = np.max(np.abs(f_new - f)) / fref
        f = f_new
        if not callable(hessian):
            break
        Psi_new = psi_of(f)
        if moved <= tol.fixed_point_rtol and it > 1 or it >= FIXED_POINT_MAXITER:
            converged = moved <= tol.fixed_point_rtol
            break
        Psi = Psi_new
    if not res.success:
        warnings.warn(f"SLSQP did not report success in local_preload: {res.message}",
                      RuntimeWarning, stacklevel=2)
    K = K_of(f, Psi)
    K = 0.5 * (K + K.T)
    lam = _lambda_min(K, W)
    atol = tol.active_rel * fref * 1e2  # SLSQP meets active bounds to ~1e-8..1e-6 of the scale
    delta = overlap(f) if overlap is not None else np.full(m, np.nan)
    return PreloadResult(
        forces=f, overlaps=np.asarray(delta, float), t=float(res.x[-1] * kscale), lambda_min=lam,
        frequency=float(np.sqrt(max(lam, 0.0)) / (2 * np.pi)), K=K, status="local",
        dual_bound=float("nan"), gap=float("nan"),
        at_max=(hi - f <= atol) if f_max is not None else np.zeros(m, bool),
        at_min=f - lo <= atol,
        budget_active=bool(total is not None and total - f.sum() <= atol * m),
        iterations=it, converged=converged, residual=equilibrium_residual(G, f, ell),
        dual_psd=None, dual_equilibrium=None, dual_budget=0.0,
        solve_time=time.perf_counter() - t_start)
