"""The frictional contact forces of the load solve: Mindlin's no-slip springs, Cattaneo–Mindlin
partial slip and Coulomb full slip along the tangent plane, and the soft-finger torsion spring
up to the spin limit (docs/theory.md §16, §19).

Contact i (μ_i > 0): the tip is fixed in the world, the part moves by the pose (t, R), a material
point x going to o + t + R (x − o). The tangential displacements are
u_ij = d_ij · (t + (R − I) r_i), j = 1, 2 (Eq. 19.1), along world-fixed unit directions d_i1, d_i2
⟂ n_i (the contact ellipse's major and minor axes at the preload, d_i1 × d_i2 = n_i), r_i = x_i − o;
the spin is ψ_i = ½ (d_i2 · R d_i1 − d_i1 · R d_i2) (Eq. 19.1). Derivatives are taken along the
load solve's steps (t + s_t, exp(s_ω) R): torques about the displaced origin o + t.

Array convention: c rows, one per frictional contact (``FrictionModel.index`` into the m
contacts); tangential vectors as (c, 2) components along (d_i1, d_i2); twists and wrenches (6,)
translation first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hertzfix.contact import mindlin
from hertzfix.geometry.surface import tangent_eigen, weingarten

__all__ = [
    "FrictionModel",
    "friction_model",
    "cattaneo_mindlin",
    "slip_capacity",
    "tangential_law",
    "FrictionState",
    "friction_state",
    "frictional_stiffness",
    "SPIN_FACTOR",
]


#: The spin limit M = (3π/16) μ N c (Eq. 16.5).
SPIN_FACTOR = 3.0 * math.pi / 16.0
#: A flat pad's spin limit M = (π/4) μ N a0 (docs/theory.md Eq. 21.11).
FLAT_SPIN_FACTOR = math.pi / 4.0


@dataclass(frozen=True, eq=False)
class FrictionModel:
    """The frictional contacts of a load model (c of the m contacts, those with μ > 0).

    index (c,) int into the m contacts; mu (c,) 1; d (c, 2, 3) unit tangent directions (major,
    minor axis of the preload's contact ellipse, d1 × d2 = n); r (c, 3) m lever arms x_i − o;
    n (c, 3) unit normals; k (c, 2) N/m no-slip stiffness along d (Eq. 16.3); T0 (c, 2) N the
    preload's tangential force on the part along d; torsion (c,) bool; k_theta (c,) N·m/rad
    (0 without torsion, Eq. 16.4); c0 (c,) m √(ab) at the preload; delta0 (c,) m the preload
    overlaps (the current spin radius is c0 √(δ/δ0), Hertz's a ∝ δ^½, Eq. 5); flat (c,) bool
    the flat pads: torsion always, spin limit (π/4) μ N a0 with the fixed face radius a0 = c0
    (docs/theory.md Eq. 21.11).
    """

    index: np.ndarray
    mu: np.ndarray
    d: np.ndarray
    r: np.ndarray
    n: np.ndarray
    k: np.ndarray
    T0: np.ndarray
    torsion: np.ndarray
    k_theta: np.ndarray
    c0: np.ndarray
    delta0: np.ndarray
    flat: np.ndarray | None = None


def friction_model(grasp, analysis) -> FrictionModel | None:
    """The frictional contacts of a preloaded grasp, or None when no contact has μ > 0.

    Tangent directions: the analysis' ``tangential_directions`` (§17) where it reports them,
    else the principal directions of the relative curvature L_A + L_B (the contact ellipse's
    axes; a along the smaller curvature, Eq. 5), d2 = n × d1. Stiffnesses from
    :mod:`hertzfix.contact.mindlin` at the preload's semi-axes.

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp`` (its preload overlaps and semi-axes).

    Returns
    -------
    FrictionModel or None
    """
    mu_all = np.asarray(getattr(grasp, "friction", None) if getattr(grasp, "friction", None)
                        is not None else np.zeros(grasp.m), dtype=float)
    idx = np.flatnonzero(mu_all > 0)
    if not len(idx):
        return None
    n = np.asarray(grasp.normals, float)[idx]
    L_B = weingarten(grasp.part_curvatures[idx], grasp.part_directions[idx])
    L_A = np.stack([grasp.fingers[i].weingarten(grasp.normals[i]) for i in idx])
    _, dirs = tangent_eigen(L_A + L_B, n)
    d1 = dirs[:, 0]
    reported = [getattr(analysis.contacts[i], "tangential_directions", None) for i in idx]
    for j, dr in enumerate(reported):
        if dr is not None and np.linalg.norm(dr[0]) > 0.5:
            d1[j] = dr[0]
    d2 = np.cross(n, d1)
    d = np.stack([d1, d2], axis=1)
    a = np.array([analysis.contacts[i].semi_axes[0] for i in idx])
    b = np.array([analysis.contacts[i].semi_axes[1] for i in idx])
    part = grasp.part_material
    Gp = mindlin.shear_modulus(part.E, part.nu)
    Gt = np.array([mindlin.shear_modulus(grasp.fingers[i].material.E,
                                         grasp.fingers[i].material.nu) for i in idx])
    nut = np.array([grasp.fingers[i].material.nu for i in idx])
    k1, k2 = mindlin.tangential_stiffness(a, b, Gp, part.nu, Gt, nut)
    tors_all = getattr(grasp, "carries_torsion", getattr(grasp, "torsion", None))
    torsion = np.zeros(len(idx), bool) if tors_all is None else np.asarray(tors_all, bool)[idx]
    k_theta = np.where(torsion, mindlin.torsional_stiffness(a, b, Gp, Gt), 0.0)
    T_all = getattr(grasp, "tangential_forces", None)
    T = np.zeros((len(idx), 3)) if T_all is None else np.asarray(T_all, float)[idx]
    T0 = np.einsum("cjk,ck->cj", d, T)
    delta0 = np.array([analysis.contacts[i].overlap for i in idx])
    flat = np.array([grasp.fingers[i].shape == "flat" for i in idx], dtype=bool)
    return FrictionModel(idx, mu_all[idx], d, grasp.points[idx] - grasp.origin, n,
                         np.stack([k1, k2], axis=1), T0, torsion, k_theta, np.sqrt(a * b),
                         delta0, flat)


def cattaneo_mindlin(x):
    """The Cattaneo–Mindlin force as a fraction of its capacity C and its derivatives
    (docs/theory.md Eq. 19.2), in terms of x = ρ / (1.5 C), ρ = |K_t u| the no-slip force of the
    displacement (C = μN without a tangential preload):

        φ = Q/C = 1 − (1 − x)^(3/2) (x < 1), 1 beyond (full slip);
        s = Q/ρ = φ / (1.5 x) (1 at x = 0);  Q_ρ = ∂Q/∂ρ = (1 − x)^(1/2) (0 beyond);
        Q_C = ∂Q/∂C = φ − 1.5 x (1 − x)^(1/2) = x² (3/4 + x/4) / (1 + (1 − x)^(1/2) (1 + x/2))
        (1 beyond).

    φ is computed as −expm1(1.5 log1p(−x)) and Q_C in its last form, both exact to round-off at
    small x (where Q ≈ ρ and Q_C ≈ 3x²/8).

    Parameters
    ----------
    x : (c,) float, 1, >= 0 (inf: no capacity)

    Returns
    -------
    phi, s, q_rho, q_c : (c,) float, 1
    """
    x = np.asarray(x, dtype=float)
    xc = np.minimum(x, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(x < 1.0, -np.expm1(1.5 * np.log1p(-xc)), 1.0)
        s = np.where(x > 0, phi / (1.5 * np.where(x > 0, x, 1.0)), 1.0)
        root = np.sqrt(1.0 - xc)
    s = np.where(np.isinf(x), 0.0, s)
    q_rho = np.where(x < 1.0, root, 0.0)
    q_c = np.where(x < 1.0, xc * xc * (0.75 + 0.25 * xc) / (1.0 + root * (1.0 + 0.5 * xc)), 1.0)
    return phi, s, q_rho, q_c


def slip_capacity(T0, e, muN):
    """How far the tangential force can grow from the preload's T0 along −e before it reaches
    Coulomb's cone |T| = μN (docs/theory.md Eq. 19.2): C = max(p + √(p² + (μN)² − |T0|²), 0),
    p = T0·e, the far end of the ray T0 − C e in the disc, so that |T0 − C e| = μN; C = μN
    without a preload. Where T0 lies outside the cone (the normal force fell under the load) the
    ray may miss the disc: C = max(p, 0), its closest approach, and the force is returned to the
    cone (Eq. 19.3); C is continuous across the cone's edge.

    Parameters
    ----------
    T0 : (c, 2) float, N
    e : (c, 2) float
        Unit directions of the no-slip force increment (zero rows where u = 0).
    muN : (c,) float, N

    Returns
    -------
    C : (c,) float, N
    dC_dp : (c,) float, 1
        ∂C/∂p = C/√(…) (1 where the ray misses the disc and p > 0; 0 where C = 0).
    dC_dmuN : (c,) float, 1
        ∂C/∂(μN) = μN/√(…) (0 where the ray misses the disc or C = 0).
    """
    p = np.sum(T0 * e, axis=1)
    disc = p * p + muN * muN - np.sum(T0 * T0, axis=1)
    hits = disc > 0
    root = np.sqrt(np.where(hits, disc, 0.0))
    C = np.maximum(p + root, 0.0)
    pos = C > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        dp = np.where(pos, np.where(hits, C / np.where(hits, root, 1.0), 1.0), 0.0)
        dm = np.where(pos & hits, muN / np.where(hits, root, 1.0), 0.0)
    none = ~np.any(T0 != 0, axis=1)                 # no preload: C = μN exactly, for any N >= 0
    return np.where(none, muN, C), np.where(none, 1.0, dp), np.where(none, 1.0, dm)


def tangential_law(u, N, mu, k, T0, slip_tangent=False):
    """The tangential force of each frictional contact on the part and its derivatives
    (docs/theory.md Eq. 19.2–19.3): Cattaneo–Mindlin along the no-slip force direction, from the
    preload's T0 up to Coulomb's cone with the current normal force.

    v = K_t u (K_t = diag(k): the no-slip force, −v, of the displacement u), ρ = |v|, e = v/ρ,
    C = :func:`slip_capacity` (μN without a preload), Q = C φ(ρ / (1.5 C))
    (:func:`cattaneo_mindlin`) and T = T0 − Q e: without a preload Q along e is Cattaneo–Mindlin's
    slip_force(e·u, μ, N, k_e) with k_e = 1/(e1²/k1 + e2²/k2) the stiffness along e (Eq. 16.7); for
    small u T = T0 − K_t u exactly (the springs of §17); at full slip T = T0 − C e is on the cone.
    Beyond the cone (T0 outside it) T is returned radially: μN T/|T|. A contact with N = 0 (lifted
    off) carries no tangential force.

    Parameters
    ----------
    u : (c, 2) float, m
        Tangential displacements along (d1, d2).
    N : (c,) float, N
        Current normal forces (>= 0).
    mu : (c,) float, 1
    k : (c, 2) float, N/m
        No-slip stiffness along (d1, d2).
    T0 : (c, 2) float, N
        Preload tangential forces on the part.
    slip_tangent : bool
        Return the derivatives of full slip (Q_ρ = 0, Q_C = 1) for every contact: the secant
        model the load solve tries where Newton crawls towards Cattaneo–Mindlin's vanishing
        stiffness (docs/theory.md §19); the force itself is unchanged.

    Returns
    -------
    T : (c, 2) float, N
        Tangential force on the part along (d1, d2).
    dT_du : (c, 2, 2) float, N/m
    dT_dN : (c, 2) float, 1
    margin : (c,) float, 1
        min(1 − x, 1 − |T_tr|/(μN)): > 0 while the contact sticks (partly), <= 0 in full slip;
        +inf for N = 0 (lifted off, not slipping).
    """
    u, N, mu, k, T0 = (np.asarray(z, dtype=float) for z in (u, N, mu, k, T0))
    muN = mu * N
    v = k * u
    rho = np.sqrt(np.sum(v * v, axis=1))
    live = muN > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(rho[:, None] > 0, v / np.where(rho > 0, rho, 1.0)[:, None], 0.0)
    C, dC_dp, dC_dm = slip_capacity(T0, e, muN)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(C > 0, rho / (1.5 * np.where(C > 0, C, 1.0)), np.where(rho > 0, np.inf, 0.0))
    phi, s, q_rho, q_c = cattaneo_mindlin(x)
    if slip_tangent:
        q_rho, q_c = np.zeros_like(q_rho), np.ones_like(q_c)
    Q = np.where(C > 0, C * phi, 0.0)
    eye = np.eye(2)
    ee = e[:, :, None] * e[:, None, :]
    proj = eye - ee                                         # (I − e eᵀ): de = proj K du / ρ
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_rho = np.where(rho > 0, 1.0 / np.where(rho > 0, rho, 1.0), 0.0)
    # dC = dC_dp T0ᵀ de + dC_dm μ dN;  dQ = Q_ρ dρ + Q_C dC;  dT = −e dQ − Q de
    gC = (dC_dp * inv_rho)[:, None] * np.einsum("ck,ckl->cl", T0, proj)   # ∂C/∂v, (c, 2)
    A = -(q_rho[:, None, None] * ee + s[:, None, None] * proj
          + q_c[:, None, None] * e[:, :, None] * gC[:, None, :]) * k[:, None, :]
    b = -(q_c * dC_dm * mu)[:, None] * e
    T = T0 - Q[:, None] * e
    tau = np.sqrt(np.sum(T * T, axis=1))
    capped = tau > muN * (1 + 1e-12)
    if np.any(capped):
        i = np.flatnonzero(capped)
        h = T[i] / tau[i, None]
        P = (muN[i] / tau[i])[:, None, None] * (eye - h[:, :, None] * h[:, None, :])
        A[i] = P @ A[i]
        b[i] = mu[i, None] * h + np.einsum("cjk,ck->cj", P, b[i])
        T[i] = muN[i, None] * h
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = np.where(live, np.minimum(1.0 - x, 1.0 - tau / np.where(live, muN, 1.0)),
                          np.inf)
    return T, A, b, margin

def _lever_hessian(a, c):
    """∂/∂ω of the rotational gradient c × a of φ = a · (R b) (c = R b) along a step exp(ω) R:
    c aᵀ − (a·c) I, (c, 3, 3) (its symmetric part is the Hessian sym(a cᵀ) − (a·c) I of the
    contract, §17, Eq. 19.4)."""
    return c[:, :, None] * a[:, None, :] - np.einsum("ck,ck->c", a, c)[:, None, None] * np.eye(3)


@dataclass(frozen=True)
class FrictionState:
    """The frictional forces at a pose: residual (6,) N, N·m (their part of Σ f ∇δ − w: minus
    their wrench on the part about o + t), jacobian (6, 6) its derivative along the solve's
    steps, tangential (c, 3) N the tangential forces on the part in the world, moments (c,) N·m
    the torsion moments about n (0 without torsion), margins (c,) 1 (> 0 sticking, <= 0 full
    slip or spinning, inf lifted off)."""

    residual: np.ndarray
    jacobian: np.ndarray
    tangential: np.ndarray
    moments: np.ndarray
    margins: np.ndarray


def friction_state(fm: FrictionModel, t, R, delta, f, fp, grad,
                   slip_tangent=False) -> FrictionState:
    """The frictional forces of every frictional contact at the pose (t, R) and their exact
    derivative along the load solve's steps (docs/theory.md Eq. 19.1–19.4).

    Parameters
    ----------
    fm : FrictionModel
    t : (3,) float, m
    R : (3, 3) float
    delta, f, fp : (m,) float
        Overlaps (m), normal forces (N) and f′ (N/m) of all m contacts at the pose.
    grad : (m, 6) float
        ∇δ at the pose (about o + t).
    slip_tangent : bool
        The Jacobian of full slip instead (:func:`tangential_law`).

    Returns
    -------
    FrictionState
    """
    i = fm.index
    N, kN, gd = np.maximum(f[i], 0.0), fp[i], grad[i]
    d1, d2 = fm.d[:, 0], fm.d[:, 1]
    c = fm.r @ R.T                                               # R r_i
    u = np.einsum("cjk,ck->cj", fm.d, t + c - fm.r)
    G = np.concatenate([fm.d, np.cross(c[:, None, :], fm.d)], axis=2)     # (c, 2, 6)
    T, A, b, margin = tangential_law(u, N, fm.mu, fm.k, fm.T0, slip_tangent)
    dT = np.einsum("cjl,clk->cjk", A, G) + b[:, :, None] * (kN[:, None] * gd)[:, None, :]
    res = -np.einsum("cj,cjk->k", T, G)
    J = -np.einsum("cja,cjb->ab", G, dT)
    for j in range(2):
        J[3:, 3:] -= np.einsum("c,cab->ab", T[:, j], _lever_hessian(fm.d[:, j], c))
    M = np.zeros(len(i))
    if np.any(fm.torsion):
        s = np.flatnonzero(fm.torsion)
        a1, a2 = d1[s] @ R.T, d2[s] @ R.T                          # R d1, R d2
        psi = 0.5 * (np.einsum("ck,ck->c", d2[s], a1) - np.einsum("ck,ck->c", d1[s], a2))
        gpsi = 0.5 * (np.cross(a1, d2[s]) - np.cross(a2, d1[s]))    # rotational gradient
        Hpsi = 0.5 * (_lever_hessian(d2[s], a1) - _lever_hessian(d1[s], a2))
        ds = np.maximum(delta[i][s], 0.0)
        rc = fm.c0[s] * np.sqrt(ds / fm.delta0[s])
        lim = SPIN_FACTOR * fm.mu[s] * N[s] * rc
        with np.errstate(divide="ignore", invalid="ignore"):
            dlim = SPIN_FACTOR * fm.mu[s] * (kN[s] * rc + np.where(
                ds > 0, N[s] * fm.c0[s] / (2 * np.sqrt(ds * fm.delta0[s])), 0.0))
        if fm.flat is not None and np.any(fm.flat[s]):     # a flat face: (π/4) μ N a0
            fl = fm.flat[s]
            lim = np.where(fl, FLAT_SPIN_FACTOR * fm.mu[s] * N[s] * fm.c0[s], lim)
            dlim = np.where(fl, FLAT_SPIN_FACTOR * fm.mu[s] * kN[s] * fm.c0[s], dlim)
        Mel = -fm.k_theta[s] * psi
        cap = np.abs(Mel) >= lim
        Ms = np.where(cap, np.sign(Mel) * lim, Mel)
        G6 = np.concatenate([np.zeros_like(gpsi), gpsi], axis=1)     # (s, 6)
        dM = np.where(cap[:, None], (np.sign(Mel) * dlim)[:, None] * gd[s],
                      -fm.k_theta[s, None] * G6)
        res -= Ms @ G6
        J -= np.einsum("ca,cb->ab", G6, dM)
        J[3:, 3:] -= np.einsum("c,cab->ab", Ms, Hpsi)
        with np.errstate(divide="ignore", invalid="ignore"):
            tm = np.where(lim > 0, 1.0 - np.abs(Mel) / np.where(lim > 0, lim, 1.0),
                          np.where(ds > 0, -np.inf, np.inf))
        margin[s] = np.minimum(margin[s], np.where(N[s] > 0, tm, np.inf))
        M[s] = Ms
    return FrictionState(res, J, np.einsum("cj,cjk->ck", T, fm.d), M, margin)


def frictional_stiffness(fm: FrictionModel, K_normal):
    """The stiffness at the preload with the frictional terms of the contract (docs/theory.md
    §17, §19, Eq. 19.5):
    K = K_normal + Σ_i [ Σ_j ( k_ij g_ij g_ijᵀ − T0_ij D²u_ij ) + k_θ,i (0; n_i)(0; n_i)ᵀ ],
    g_ij = (d_ij; r_i × d_ij), D²u_ij = [[0, 0], [0, sym(d_ij r_iᵀ) − (d_ij · r_i) I]].

    Parameters
    ----------
    fm : FrictionModel
    K_normal : (6, 6) float
        The frictionless stiffness Σ f′ ∇δ ∇δᵀ + f Ψ (Eq. 10).

    Returns
    -------
    (6, 6) float, N/m, N, N·m/rad
    """
    K = np.array(K_normal, dtype=float)
    g = np.concatenate([fm.d, np.cross(fm.r[:, None, :], fm.d)], axis=2)
    K += np.einsum("cj,cja,cjb->ab", fm.k, g, g)
    for j in range(2):
        H = _lever_hessian(fm.d[:, j], fm.r)
        K[3:, 3:] -= np.einsum("c,cab->ab", fm.T0[:, j], 0.5 * (H + np.swapaxes(H, 1, 2)))
    n6 = np.concatenate([np.zeros_like(fm.n), fm.n], axis=1)
    K += np.einsum("c,ca,cb->ab", fm.k_theta, n6, n6)
    return K
