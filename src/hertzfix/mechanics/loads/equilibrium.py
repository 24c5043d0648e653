"""The nonlinear equilibrium Σ f_i ∇δ_i(q) = w(q) by Newton's method with a
backtracking line search, the displacements it gives and the linear model K⁻¹w (docs/theory.md
§11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hertzfix.geometry.surface import skew
from hertzfix.mechanics.frames import scaled_wrench
from hertzfix.mechanics.loads.friction import friction_state
from hertzfix.mechanics.loads.overlap import (
    SLIDE_LIMIT,
    ContactModel,
    _cross,
    overlaps,
    rotation_matrix,
    slide,
)
from hertzfix.tol import tol

__all__ = [
    "Solution",
    "solve_equilibrium",
    "reference_pose",
    "linear_displacement",
    "point_displacement",
]


#: Backtracking halvings per Newton step (down to 1/4096 of it): a step that must be cut more
#: means the tangent model is wrong there — the part is escaping along an unrestrained motion.
LINE_SEARCH_HALVINGS = 12


#: A solve stops when 5 accepted steps in a row each reduce the residual by less than this
#: fraction, or are cut below SHORT_STEP of the Newton step (no equilibrium nearby: a load
#: along a free motion creeps instead of converging; near an equilibrium full steps are taken).
STAGNATION = 0.01


SHORT_STEP = 1 / 64


#: Newton iterations per solve; a converging solve needs 2–6 (quadratic convergence from a
#: warm start), so 40 only stops a solve that has no equilibrium to find (the part escapes).
MAX_ITERATIONS = 40


@dataclass(frozen=True)
class Solution:
    """A solved equilibrium: pose (t (3,) m, R (3, 3)), overlaps (m,) m, forces (m,) N,
    relative residual, Newton iterations, converged flag; with friction (docs/theory.md §19)
    tangential (m, 3) N the tangential forces on the part, moments (m,) N·m the torsion moments
    about the normals and slip_margins (m,) 1 (<= 0: full slip; inf: frictionless or lifted
    off) — None for a frictionless model; rocking (m,) N·m the flat pads' rocking moments
    k_r |n × R n| (0 for spheres; None without pads), docs/theory.md §21."""

    t: np.ndarray
    R: np.ndarray
    delta: np.ndarray
    forces: np.ndarray
    residual: float
    iterations: int
    converged: bool
    tangential: np.ndarray | None = None
    moments: np.ndarray | None = None
    slip_margins: np.ndarray | None = None
    rocking: np.ndarray | None = None


#: Newton iterations of a clamp's plunger solve (§21): the linear pad needs one, a Hertz tip
#: 3–5 from the previous advance.
CLAMP_ITERATIONS = 30

#: A plunger step below this many machine epsilons of the tip positions' size is round-off:
#: the plunger solve has converged (§21).
CLAMP_ROUNDOFF = 64


def _clamp_overlaps(model, t, R, tip_shift):
    """Overlaps and gradients with every force-controlled clamp's plunger advanced along its
    fixed axis n to its own equilibrium (docs/theory.md §21, Eq. 21.16): the contact's force
    along the axis, f(δ) (n_c·n), balances the actuator's C − k_a s (ideal: C). Newton on the
    advance s; the overlap's slope along s is n_c·n."""
    base = np.zeros(model.grasp.m) if tip_shift is None else np.asarray(tip_shift, float)
    if not model.has_clamps:
        delta, grad = overlaps(model, t, R, tip_shift)
        return delta, grad
    c, n = model.clamps, model.grasp.normals[model.clamps]
    C, ka = model.clamp_force, model.k_actuator
    s = np.zeros(len(c))
    shift = base.copy()
    # the overlaps' round-off: tip positions of size |x − o| + |t| carry ~eps of it, so a step
    # below CLAMP_ROUNDOFF eps of that is noise (a converged Newton's next steps are ~1e-18 m
    # there, above 1e-13 δ: the loop ran to CLAMP_ITERATIONS)
    floor = CLAMP_ROUNDOFF * np.finfo(float).eps * (
        float(np.max(np.linalg.norm(model.grasp.points - model.grasp.origin, axis=1)))
        + float(np.linalg.norm(t)) + float(np.max(np.abs(base), initial=0.0)))
    for _ in range(CLAMP_ITERATIONS):
        shift[c] = base[c] + s
        delta, grad = overlaps(model, t, R, shift)
        slope = np.maximum(-np.einsum("ij,ij->i", grad[c, :3], n), 1e-3)   # n_c · n
        g = model.law.force(delta)[c] * slope - C + ka * s
        dg = model.law.stiffness(delta)[c] * slope * slope + ka
        # a tip out of contact (f′ = 0): step by the actuator alone, or back into contact
        step = np.where(dg > 0, g / np.where(dg > 0, dg, 1.0), -np.maximum(delta[c], 0) - 1e-9)
        s = s - step
        if np.all(np.abs(step) <= np.maximum(1e-13 * np.maximum(np.abs(delta[c]), 1e-12),
                                             floor)):
            break
    shift[c] = base[c] + s
    return overlaps(model, t, R, shift)


def _rocking(model, R):
    """The flat pads' rocking springs at orientation R (docs/theory.md §21, Eq. 21.17): with
    m = R n and the tilt φ = n × m, U = ½ k_r |φ|²; its rotational gradient k_r (n·m) φ (6,)
    summed, its derivative along the steps exp(ω) R, k_r [(n·m)((n·m) I − m nᵀ) − φ φᵀ]
    (6, 6) summed, and each pad's moment k_r (n·m)|φ| (m,) N·m."""
    m_ = model.grasp.m
    res, J, mom = np.zeros(6), np.zeros((6, 6)), np.zeros(m_)
    idx = np.flatnonzero(model.k_rock > 0)
    n = model.grasp.normals[idx]
    mm = n @ R.T
    phi = _cross(n, mm)
    c = np.einsum("ij,ij->i", n, mm)
    k = model.k_rock[idx]
    res[3:] = np.einsum("i,ij->j", k * c, phi)
    J[3:, 3:] = np.einsum("i,ijk->jk", k, c[:, None, None] * (
        c[:, None, None] * np.eye(3) - mm[:, :, None] * n[:, None, :])
        - phi[:, :, None] * phi[:, None, :])
    mom[idx] = k * c * np.sqrt(np.einsum("ij,ij->i", phi, phi))
    return res, J, mom


def _state(model, t, R, F, p, torque, tip_shift=None):
    """Residual Σ f_i ∇δ_i − w(q) at pose (t, R) (plus the frictional forces' part, §19, and
    the flat pads' rocking springs, §21) with everything the Jacobian needs: (r (6,), δ (m,),
    ∇δ (m, 6), f (m,), load points about o + t (k, 3), w (6,), FrictionState or None,
    rocking (residual, Jacobian, moments) or None)."""
    delta, grad = _clamp_overlaps(model, t, R, tip_shift)
    f = model.law.force(delta)
    a = (p - model.grasp.origin) @ R.T
    w = np.concatenate([F.sum(0), _cross(a, F).sum(0) + torque])
    r = f @ grad - w
    rock = _rocking(model, R) if model.has_flat else None
    if rock is not None:
        r = r + rock[0]
    if model.friction is None:
        return r, delta, grad, f, a, w, None, rock
    fr = friction_state(model.friction, t, R, delta, f, model.normal_springs(delta), grad)
    return r + fr.residual, delta, grad, f, a, w, fr, rock


def _tangent(model, delta, grad, f, F, a, fr=None, rock=None):
    """∂r/∂q: Σ k ∇δ ∇δᵀ + f Ψ_i (Eq. 10, Ψ at the preload; k the normal springs with the
    clamps' roles, §21) minus the load's own stiffness (a force at a moving point:
    ∂τ/∂θ = F^ a^), plus the frictional forces' exact derivative (``fr``, Eq. 19.4) and the
    pads' rocking springs (``rock``, Eq. 21.17)."""
    m = len(delta)
    J = (grad.T * model.normal_springs(delta)) @ grad \
        + (f @ model.psi0.reshape(m, 36)).reshape(6, 6)
    if rock is not None:
        J = J + rock[1]
    if len(F):
        J[3:, 3:] -= np.einsum("kij,kjl->il", skew(F), skew(a))
    if fr is not None:
        J = J + fr.jacobian
    return J


def _solution(model, t, R, st, rel, it, converged) -> Solution:
    """The Solution of a state (with the frictional forces scattered to all m contacts)."""
    fr, rock = st[6], st[7]
    rocking = None if rock is None else rock[2]
    if fr is None:
        return Solution(t, R, st[1], st[3], rel, it, converged, rocking=rocking)
    m, i = len(st[1]), model.friction.index
    tang, mom, marg = np.zeros((m, 3)), np.zeros(m), np.full(m, np.inf)
    tang[i], mom[i], marg[i] = fr.tangential, fr.moments, fr.margins
    return Solution(t, R, st[1], st[3], rel, it, converged, tang, mom, marg, rocking)


def _step_pose(t, R, step):
    return t + step[:3], rotation_matrix(step[3:]) @ R


def solve_equilibrium(model: ContactModel, F, p, torque, start=None, tip_shift=None,
                      atol=None, rtol=None) -> Solution:
    """Σ f_i(δ_i(q)) ∇δ_i(q) = w(q) under a load, by Newton with backtracking (§11).

    The Jacobian is the tangent stiffness (:func:`_tangent`; exact at q = 0, so convergence is
    quadratic near the preload and fast beyond). Converged when the residual, with torques over
    the length ℓ, is at most ``tol.load_rtol`` of the load's norm (or ``atol``, N, for no load),
    and never below the round-off floor ``model.noise``. With ``rtol`` below ``tol.load_rtol``
    the iteration goes on to that tighter residual (the event search's solves,
    ``EVENT_RTOL``) while ``converged`` keeps meaning the ``tol.load_rtol`` acceptance.

    Parameters
    ----------
    model : ContactModel
    F : (k, 3) float, N
        Forces ...
    p : (k, 3) float, m
        ... at these material points.
    torque : (3,) float, N·m
    start : Solution, optional
        Warm start (default the preload pose).
    tip_shift : (m,) float, m, optional
        Tip position errors along the normals.
    atol : float, N, optional
        Absolute residual target when there is no load.
    rtol : float, optional
        Relative residual to iterate to (default ``tol.load_rtol``).

    Returns
    -------
    Solution
        ``converged`` False when the part escapes or the solve stagnates.
    """
    ell = model.length
    t, R = (np.zeros(3), np.eye(3)) if start is None else (start.t.copy(), start.R.copy())
    F = np.asarray(F, float).reshape(-1, 3)
    p = np.asarray(p, float).reshape(-1, 3)
    torque = np.asarray(torque, float)
    load_norm = np.linalg.norm(scaled_wrench(np.concatenate([F.sum(0), torque]), ell))
    accept = max(tol.load_rtol * load_norm, atol or 0.0, model.noise)
    target = accept if rtol is None else min(accept, max(rtol * load_norm, atol or 0.0,
                                                         model.noise))
    st = _state(model, t, R, F, p, torque, tip_shift)
    norm = np.linalg.norm(scaled_wrench(st[0], ell))
    it = slow = 0
    while norm > target and it < MAX_ITERATIONS:
        it += 1
        r, delta, grad, f, a, _, fr, rock = st
        # the tangent is checked by its outcome: a singular one raises, a nearly singular one
        # gives a step the line search cannot accept (the residual must fall) — either way the
        # solve ends unconverged instead of returning a step it did not verify
        step = _newton_step(_tangent(model, delta, grad, f, F, a, fr, rock), r)
        args = (model, t, R, norm, F, p, torque, tip_shift)
        got = None if step is None else _line_search(step, *args)
        if model.friction is not None and (got is None or _is_slow(got, norm)):
            # Newton crawls where Cattaneo–Mindlin's stiffness vanishes (or its tangent is
            # singular): try the full-slip tangent's step too and keep the better (§19)
            fr_slip = friction_state(model.friction, t, R, delta, f,
                                     model.normal_springs(delta), grad, slip_tangent=True)
            alt = _newton_step(_tangent(model, delta, grad, f, F, a, fr_slip, rock), r)
            got_alt = None if alt is None else _line_search(alt, *args)
            if got_alt is not None and (got is None or got_alt[3] < got[3]):
                got = got_alt
        if got is None:
            break
        t1, R1, st1, n1, lam = got
        slow = slow + 1 if _is_slow(got, norm) else 0
        t, R, st, norm = t1, R1, st1, n1
        if slow >= 5 or slide(model, t, R) \
                > 10 * SLIDE_LIMIT:
            break                          # creeping, or escaping along a free motion
    rel = norm / load_norm if load_norm > 0 else norm
    sol = _solution(model, t, R, st, float(rel), it, bool(norm <= accept))
    if sol.converged and slide(model, sol.t, sol.R) > SLIDE_LIMIT:   # escaped: not held
        sol = _solution(model, t, R, st, float(rel), it, False)
    return sol


def _newton_step(J, r):
    """−J⁻¹ r, or None when J is singular or the step is not finite."""
    try:
        step = -np.linalg.solve(J, r)
    except np.linalg.LinAlgError:
        return None
    return step if np.all(np.isfinite(step)) else None


def _line_search(step, model, t, R, norm, F, p, torque, tip_shift):
    """Backtracking on the residual: the first of step, step/2, … (``LINE_SEARCH_HALVINGS``)
    that lowers the scaled residual below ``norm``, as (t1, R1, state, residual, fraction), or
    None."""
    lam = 1.0
    for _ in range(LINE_SEARCH_HALVINGS):
        t1, R1 = _step_pose(t, R, lam * step)
        with np.errstate(over="ignore", invalid="ignore"):   # a huge trial step: inf or
            st1 = _state(model, t1, R1, F, p, torque, tip_shift)   # nan, rejected below
            n1 = np.linalg.norm(scaled_wrench(st1[0], model.length))
        if n1 < norm:                        # False for nan
            return t1, R1, st1, n1, lam
        lam *= 0.5
    return None


def _is_slow(got, norm) -> bool:
    """An accepted step that lowered the residual by less than ``STAGNATION`` or was cut below
    ``SHORT_STEP``."""
    return bool(got[3] > (1 - STAGNATION) * norm or got[4] < SHORT_STEP)


def point_displacement(sol: Solution, ref: Solution, origin, x):
    """Exact displacement of material points from pose ``ref`` to ``sol``.

    Parameters
    ----------
    sol, ref : Solution
    origin : (3,) float, m
    x : (k, 3) float, m

    Returns
    -------
    (k, 3) float, m
    """
    x = np.asarray(x, float).reshape(-1, 3) - origin
    return (sol.t - ref.t) + x @ (sol.R - ref.R).T


def twist_between(sol: Solution, ref: Solution):
    """The displacement from ``ref`` to ``sol`` as (t, θ).

    Parameters
    ----------
    sol, ref : Solution

    Returns
    -------
    (6,) float
        Translation of the origin (m) and rotation vector (rad).
    """
    rot = Rotation.from_matrix(sol.R @ ref.R.T).as_rotvec()
    return np.concatenate([sol.t - ref.t, rot])


def linear_displacement(K, w, origin, x, stable=True):
    """The linear model (docs/theory.md §11): q = K⁻¹ w and u = t + θ × (x − o).

    K is never inverted unchecked: when it does not hold the part (``stable`` False: a free or
    unstable motion) the linear model has no answer and (None, None) is returned, whatever the
    load (an equilibrium along an unstable motion is not a held part).

    Parameters
    ----------
    K : (6, 6) float
    w : (6,) float, N, N·m
    origin : (3,) float, m
    x : (k, 3) float, m
    stable : bool
        K is positive definite (``Analysis.stable``).

    Returns
    -------
    q : (6,) float or None
        m, rad.
    u : (k, 3) float, m, or None
    """
    if not stable:
        return None, None
    q = np.linalg.solve(np.asarray(K, float), np.asarray(w, float))
    x = np.asarray(x, float).reshape(-1, 3) - origin
    return q, q[:3] + np.cross(q[3:], x)


def reference_pose(model: ContactModel) -> Solution:
    """The unloaded equilibrium, from which displacements are reported.

    The preload may be off equilibrium by the preload solver's ~1e-8.

    Parameters
    ----------
    model : ContactModel

    Returns
    -------
    Solution
    """
    f0 = model.law.force(model.delta0)
    return solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3),
                             atol=1e-10 * float(np.sum(f0)))
