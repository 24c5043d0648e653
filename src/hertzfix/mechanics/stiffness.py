"""Stiffness of a part held by contacts: ∇δ, Ψ = D²δ and K (docs/theory.md §2, §4, §5, §8), and
the frictional terms — tangential gradients g, Hessians D²u, springs and preloads (§17).

Array convention: twists and wrenches are translation first; a batch of m contacts is stored in
rows — gradients (..., m, 6), Hessians (..., m, 6, 6); leading axes (...) index many fixtures at
once and every function broadcasts over them. SI units: m, N, rad. Planar problems use 3-vectors
(vx, vy, ω).
"""

from __future__ import annotations

import numpy as np

from hertzfix.geometry.surface import skew
from hertzfix.mechanics.frames import inverse_scale_diagonal
from hertzfix.tol import tol

__all__ = [
    "overlap_gradient",
    "overlap_hessian",
    "overlap_hessian_split",
    "flat_overlap_hessian",
    "rocking_stiffness_matrix",
    "series_stiffness",
    "planar_overlap_gradient",
    "planar_overlap_hessian",
    "stiffness_matrix",
    "tangential_gradients",
    "tangential_hessians",
    "frictional_stiffness",
    "equilibrium_residual",
    "scaled_stiffness",
    "scaled_hessian",
    "min_eigenvalue",
    "is_positive_definite",
    "soft_modes",
]


def overlap_gradient(rho, n):
    """∇δ = −(n; ρ × n) (docs/theory.md §2, Eq. 9).

    Parameters
    ----------
    rho : (..., 3) float, m
        Lever arm ρ = x − d0 from the part's reference origin.
    n : (..., 3) float
        Unit contact normal into the part.

    Returns
    -------
    (..., 6) float
        Units (1, m): δ changes by ∇δ·(v, ω) for a twist (m, rad).
    """
    rho = np.asarray(rho, dtype=float)
    n = np.asarray(n, dtype=float)
    return -np.concatenate([n, np.cross(rho, n)], axis=-1)


def overlap_hessian(L_finger_tilde, L_part, L_rel_inv, n, rho):
    """Ψ = D²δ(q0) in hybrid coordinates (docs/theory.md §4, Prop. 4.1).

    Ψ_vv = −L_Ã L⁻¹ L_B,  Ψ_vω = L_Ã L⁻¹ (L_B P + N),
    Ψ_ωω = Nᵀ L⁻¹ N − Pᵀ L_Ã L⁻¹ L_B P + sym(N L⁻¹ (L_Ã − L_B) P),  N = n^, P = ρ^.

    Parameters
    ----------
    L_finger_tilde : (..., 3, 3) float, 1/m
        Weingarten map of the imaginary finger Ã.
    L_part : (..., 3, 3) float, 1/m
        Weingarten map of the part at the contact.
    L_rel_inv : (..., 3, 3) float, m
        (L_Ã + L_B)⁻¹ on T (``surface.tangent_inverse``).
    n : (..., 3) float
        Unit normal into the part.
    rho : (..., 3) float, m
        Lever arm.

    Returns
    -------
    (..., 6, 6) float
        Symmetric; blocks in 1/m, 1 and m.
    """
    La, Lb, Li = (np.asarray(x, dtype=float) for x in (L_finger_tilde, L_part, L_rel_inv))
    N, P = skew(n), skew(rho)
    NT, PT = np.swapaxes(N, -1, -2), np.swapaxes(P, -1, -2)
    LaLi = La @ Li
    vv = -LaLi @ Lb
    vw = LaLi @ (Lb @ P + N)
    cross = N @ Li @ (La - Lb) @ P
    ww = NT @ Li @ N - PT @ LaLi @ Lb @ P + 0.5 * (cross + np.swapaxes(cross, -1, -2))
    top = np.concatenate([vv, vw], axis=-1)
    bottom = np.concatenate([np.swapaxes(vw, -1, -2), ww], axis=-1)
    psi = np.concatenate([top, bottom], axis=-2)
    return 0.5 * (psi + np.swapaxes(psi, -1, -2))


def overlap_hessian_split(L_finger_tilde, L_part, L_rel_inv, n, rho):
    """The split Ψ = Ψ_a + Ψ_b of docs/theory.md §4 / Sec. 5 (Ψ_a PSD, Ψ_b what can destabilize).

    𝓛_B = L_B P + N;  Ψ_a = [[L_Ã L⁻¹ L_Ã, L_Ã L⁻¹ 𝓛_B], [𝓛_Bᵀ L⁻¹ L_Ã, 𝓛_Bᵀ L⁻¹ 𝓛_B]];
    Ψ_b = diag(−L_Ã, −Pᵀ L_B P + sym(N P)).

    Parameters
    ----------
    L_finger_tilde, L_part, L_rel_inv, n, rho
        As in :func:`overlap_hessian`.

    Returns
    -------
    psi_a, psi_b : (..., 6, 6) float
    """
    La, Lb, Li = (np.asarray(x, dtype=float) for x in (L_finger_tilde, L_part, L_rel_inv))
    N, P = skew(n), skew(rho)
    calL = Lb @ P + N
    calLT = np.swapaxes(calL, -1, -2)
    a_vv = La @ Li @ La
    a_vw = La @ Li @ calL
    a_ww = calLT @ Li @ calL
    psi_a = np.concatenate([np.concatenate([a_vv, a_vw], axis=-1),
                            np.concatenate([np.swapaxes(a_vw, -1, -2), a_ww], axis=-1)], axis=-2)
    NP = N @ P
    b_ww = -np.swapaxes(P, -1, -2) @ Lb @ P + 0.5 * (NP + np.swapaxes(NP, -1, -2))
    zero = np.zeros_like(La)
    psi_b = np.concatenate([np.concatenate([-La, zero], axis=-1),
                            np.concatenate([zero, b_ww], axis=-1)], axis=-2)
    sym = lambda x: 0.5 * (x + np.swapaxes(x, -1, -2))  # noqa: E731
    return sym(psi_a), sym(psi_b)


def flat_overlap_hessian(n, rho, delta0):
    """Ψ of a flat pad on a planar face (docs/theory.md §21, Eq. 21.12): the overlap of the pad's
    centre c = x + δ0 n (fixed in the world) below the displaced plane,
    δ(q) = (R n)·(c − t − R ρ) with the origin at 0, has the exact Hessian at q = 0

        Ψ = [[0, N], [Nᵀ, sym(N P̃)]],   N = n^, P̃ = ρ̃^, ρ̃ = ρ + δ0 n,

    (sym(N P̃) = (ρ̃ nᵀ + n ρ̃ᵀ)/2 − (n·ρ̃) I). It is the sphere-on-plane Hessian of §4 without
    the rolling term Nᵀ L_Ã⁻¹ N: the pad's point of contact does not roll.

    Parameters
    ----------
    n : (..., 3) float
        Unit normal into the part.
    rho : (..., 3) float, m
        Lever arm of the contact point x.
    delta0 : (...) float, m
        The pad's preload overlap.

    Returns
    -------
    (..., 6, 6) float
        Symmetric; blocks 0, 1 and m.
    """
    n = np.asarray(n, dtype=float)
    rt = np.asarray(rho, dtype=float) + np.asarray(delta0, dtype=float)[..., None] * n
    outer = n[..., :, None] * rt[..., None, :]
    ww = 0.5 * (outer + np.swapaxes(outer, -1, -2)) \
        - np.sum(n * rt, axis=-1)[..., None, None] * np.eye(3)
    N = skew(n)
    out = np.zeros(n.shape[:-1] + (6, 6))
    out[..., :3, 3:] = N
    out[..., 3:, :3] = np.swapaxes(N, -1, -2)
    out[..., 3:, 3:] = ww
    return out


def rocking_stiffness_matrix(k_r, n):
    """The rocking springs of flat pads, Σ_i k_r,i Σ_j (0; d_ij)(0; d_ij)ᵀ = Σ_i k_r,i
    diag(0, I − n_i n_iᵀ) (docs/theory.md §21, Eq. 21.13): the tilt of the part's face against
    the pad about the two tangent axes through the pad's centre.

    Parameters
    ----------
    k_r : (..., m) float, N·m/rad
        (4/3) E* a0³ (0 for the contacts that are not flat pads).
    n : (..., m, 3) float
        Unit normals.

    Returns
    -------
    (..., 6, 6) float
    """
    n = np.asarray(n, dtype=float)
    P_T = np.eye(3) - n[..., :, None] * n[..., None, :]
    ww = np.einsum("...i,...ijk->...jk", np.asarray(k_r, dtype=float), P_T)
    out = np.zeros(ww.shape[:-2] + (6, 6))
    out[..., 3:, 3:] = ww
    return out


def series_stiffness(k_contact, k_actuator):
    """A clamp's normal spring in K (docs/theory.md §21, Eq. 21.15): its contact in series with
    its actuator, k = k_n k_a / (k_n + k_a); k_a = 0 (ideal force control) gives 0.

    Parameters
    ----------
    k_contact : (...) float, N/m
        f′ of the contact (> 0).
    k_actuator : (...) float, N/m
        >= 0.

    Returns
    -------
    (...) float, N/m
    """
    kn = np.asarray(k_contact, dtype=float)
    ka = np.asarray(k_actuator, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = kn * ka / (kn + ka)
    return np.where(ka > 0, k, 0.0)


def planar_overlap_gradient(rho, n):
    """Planar ∇δ = −(n; ρ × n) on (vx, vy, ω) (docs/theory.md §5 with Eq. 9).

    Parameters
    ----------
    rho : (..., 2) float, m
    n : (..., 2) float
        Unit normal into the part.

    Returns
    -------
    (..., 3) float
        Units (1, 1, m).
    """
    rho = np.asarray(rho, dtype=float)
    n = np.asarray(n, dtype=float)
    cross = rho[..., 0] * n[..., 1] - rho[..., 1] * n[..., 0]
    return -np.concatenate([n, cross[..., None]], axis=-1)


def planar_overlap_hessian(r_finger_tilde, r_part, n, rho):
    """Planar D²δ on (vx, vy, ω) (docs/theory.md §5, Cor. 4.2; the scan's factor 2 is spurious).

    D²δ = 1/(r_Ã + r_B) [[−n̄ n̄ᵀ, (r_B − ρ) n̄], [(r_B − ρ) n̄ᵀ, (r_B − ρ)(r_Ã + ρ)]],
    ρ = −(ρ_vec · n), n̄ = R(−π/2) n. Written with κ_B = 1/r_B so that a flat face (r_B = ±inf)
    gives the limit [[0, n̄], [n̄ᵀ, r_Ã + ρ]] exactly.

    Parameters
    ----------
    r_finger_tilde : (...) float, m
        Signed radius of the imaginary finger, r_A − δ0 (+ convex).
    r_part : (...) float, m
        Signed radius of the part's curve (+ convex, − concave, inf flat).
    n : (..., 2) float
        Unit normal into the part.
    rho : (..., 2) float, m
        Lever arm.

    Returns
    -------
    (..., 3, 3) float
    """
    ra = np.asarray(r_finger_tilde, dtype=float)
    kb = 1.0 / np.asarray(r_part, dtype=float)
    n = np.asarray(n, dtype=float)
    rho_s = -np.sum(np.asarray(rho, dtype=float) * n, axis=-1)
    nbar = np.stack([n[..., 1], -n[..., 0]], axis=-1)
    denom = kb * ra + 1.0                       # (r_Ã + r_B) κ_B
    c_vv = -kb / denom                          # 1/(r_Ã + r_B)
    c_vw = (1.0 - rho_s * kb) / denom           # (r_B − ρ)/(r_Ã + r_B)
    c_ww = c_vw * (ra + rho_s)
    out = np.zeros(np.broadcast_shapes(ra.shape, kb.shape, rho_s.shape) + (3, 3))
    out[..., :2, :2] = c_vv[..., None, None] * nbar[..., :, None] * nbar[..., None, :]
    out[..., :2, 2] = c_vw[..., None] * nbar
    out[..., 2, :2] = out[..., :2, 2]
    out[..., 2, 2] = c_ww
    return out


def stiffness_matrix(stiffness, force, gradients, hessians=None):
    """K = Σ_i [ f'_i ∇δ_i ∇δ_iᵀ + f_i Ψ_i ] and its two parts (docs/theory.md §2, Eq. 10).

    Parameters
    ----------
    stiffness : (..., m) float, N/m
        f'_i(δ_i0).
    force : (..., m) float, N
        f_i(δ_i0).
    gradients : (..., m, d) float
        ∇δ_i (d = 6, or 3 in the plane).
    hessians : (..., m, d, d) float, optional
        Ψ_i; None for the first-order part alone (K_second_order = 0).

    Returns
    -------
    K, K_first_order, K_second_order : (..., d, d) float
    """
    G = np.asarray(gradients, dtype=float)
    kp = np.asarray(stiffness, dtype=float)
    f = np.asarray(force, dtype=float)
    k1 = np.swapaxes(G * kp[..., None], -1, -2) @ G
    if hessians is None:
        k2 = np.zeros_like(k1)
    else:
        k2 = np.einsum("...i,...ijk->...jk", f, np.asarray(hessians, dtype=float))
    return k1 + k2, k1, k2


def tangential_gradients(rho, d):
    """g_ij = ∇u_ij = (d_ij; ρ_i × d_ij) at q = 0 (docs/theory.md §17, Eq. 17.2).

    u_ij(q) = d_ij · (t + (R(θ) − I) ρ_i) is the tangential displacement of the part's material
    point at contact i along the world-fixed unit tangent d_ij.

    Parameters
    ----------
    rho : (..., m, 3) float, m
        Lever arms from the origin.
    d : (..., m, 2, 3) float
        Unit tangent directions d_i1, d_i2 (⟂ n_i).

    Returns
    -------
    (..., m, 2, 6) float
        Units (1, m).
    """
    rho = np.asarray(rho, dtype=float)[..., None, :]
    d = np.asarray(d, dtype=float)
    rho = np.broadcast_to(rho, d.shape)
    return np.concatenate([d, np.cross(rho, d)], axis=-1)


def tangential_hessians(rho, d):
    """D²u_ij at q = 0 in hybrid coordinates (docs/theory.md §17, Eq. 17.3):
    [[0, 0], [0, sym(d ρᵀ) − (d · ρ) I₃]] (translation block zero).

    Parameters
    ----------
    rho : (..., m, 3) float, m
    d : (..., m, 2, 3) float
        Unit tangent directions.

    Returns
    -------
    (..., m, 2, 6, 6) float
        Units m in the rotation block (zero elsewhere).
    """
    rho = np.asarray(rho, dtype=float)[..., None, :]
    d = np.asarray(d, dtype=float)
    rho = np.broadcast_to(rho, d.shape)
    outer = d[..., :, None] * rho[..., None, :]
    ww = 0.5 * (outer + np.swapaxes(outer, -1, -2)) \
        - np.sum(d * rho, axis=-1)[..., None, None] * np.eye(3)
    out = np.zeros(d.shape[:-1] + (6, 6))
    out[..., 3:, 3:] = ww
    return out


def frictional_stiffness(k_t, T0, g, hessians, k_theta, n):
    """The frictional terms of K and their split (docs/theory.md §17, Eq. 17.4):

    K_f = Σ_i [ Σ_j ( k_ij g_ij g_ijᵀ − T0_ij D²u_ij ) + k_θ,i (0; n_i)(0; n_i)ᵀ ],

    first order: the tangential and torsional springs; second order: −Σ T0_ij D²u_ij.

    Parameters
    ----------
    k_t : (..., m, 2) float, N/m
        Tangential stiffness along d_i1, d_i2 (0 for a frictionless contact).
    T0 : (..., m, 2) float, N
        Tangential preload on the part along d_i1, d_i2.
    g : (..., m, 2, 6) float
        :func:`tangential_gradients`.
    hessians : (..., m, 2, 6, 6) float
        :func:`tangential_hessians`.
    k_theta : (..., m) float, N·m/rad
        Torsional stiffness (0 without torsion).
    n : (..., m, 3) float
        Unit normals.

    Returns
    -------
    K_f, K_f_first_order, K_f_second_order : (..., 6, 6) float
    """
    g = np.asarray(g, dtype=float)
    k1 = np.einsum("...ij,...ija,...ijb->...ab", np.asarray(k_t, dtype=float), g, g)
    w = np.concatenate([np.zeros_like(np.asarray(n, dtype=float)), n], axis=-1)
    k1 = k1 + np.einsum("...i,...ia,...ib->...ab", np.asarray(k_theta, dtype=float), w, w)
    k2 = -np.einsum("...ij,...ijab->...ab", np.asarray(T0, dtype=float),
                    np.asarray(hessians, dtype=float))
    return k1 + k2, k1, k2


def equilibrium_residual(force, gradients, tangential_forces=None, tangential_grads=None):
    """Σ_i f_i ∇δ_i − Σ_ij T0_ij g_ij = ∇U(0) (docs/theory.md §2, §17): zero at an equilibrium
    grasp; minus the wrench of the contact forces on the part.

    Parameters
    ----------
    force : (..., m) float, N
    gradients : (..., m, d) float
    tangential_forces : (..., m, 2) float, N, optional
        T0_ij along the tangent directions (friction; d = 6).
    tangential_grads : (..., m, 2, 6) float, optional
        g_ij (:func:`tangential_gradients`).

    Returns
    -------
    (..., d) float
        Units (N, N·m).
    """
    r = np.einsum("...i,...ij->...j", np.asarray(force, dtype=float),
                  np.asarray(gradients, dtype=float))
    if tangential_forces is not None:
        r = r - np.einsum("...ij,...ija->...a", np.asarray(tangential_forces, dtype=float),
                          np.asarray(tangential_grads, dtype=float))
    return r


def scaled_stiffness(K, length, k0):
    """K̄ = S⁻¹ K S⁻¹ / k0, dimensionless (docs/theory.md §8).

    Parameters
    ----------
    K : (..., d, d) float
        d = 6 or 3.
    length : float, m
        ℓ of S = diag(I, ℓ I) (:mod:`hertzfix.mechanics.frames`).
    k0 : float, N/m

    Returns
    -------
    (..., d, d) float, 1
    """
    K = np.asarray(K, dtype=float)
    s_inv = inverse_scale_diagonal(length, K.shape[-1])
    return K * s_inv[:, None] * s_inv[None, :] / k0


def scaled_hessian(hessian, length, delta_bar):
    """Ψ̄ = δ̄0 S⁻¹ Ψ S⁻¹ (docs/theory.md §8), dimensionless.

    Parameters
    ----------
    hessian : (..., d, d) float
    length : float, m
    delta_bar : (...) float, 1
        δ̄0 = f_T / k0.

    Returns
    -------
    (..., d, d) float, 1
    """
    psi = np.asarray(hessian, dtype=float)
    s_inv = inverse_scale_diagonal(length, psi.shape[-1])
    return np.asarray(delta_bar, dtype=float)[..., None, None] * psi * s_inv[:, None] * s_inv


def min_eigenvalue(K):
    """λ_min of symmetric matrices, batched.

    Parameters
    ----------
    K : (..., d, d) float

    Returns
    -------
    (...) float
    """
    return np.linalg.eigvalsh(K)[..., 0]


def is_positive_definite(K, rel=None):
    """λ_min(K) > rel · ‖K‖₂: positive definite beyond round-off.

    Parameters
    ----------
    K : (..., d, d) float
        Should be scaled (K̄) so that the translation and rotation blocks are commensurate.
    rel : float, optional
        Default tol.stable_rel.

    Returns
    -------
    (...) bool
    """
    rel = tol.stable_rel if rel is None else rel
    w = np.linalg.eigvalsh(K)
    return w[..., 0] > rel * np.abs(w).max(axis=-1)


def soft_modes(K, rel=None):
    """The motions a scaled stiffness K̄ does not hold: its eigenpairs with λ <= rel · ‖K̄‖₂.

    The complement of :func:`is_positive_definite` (same threshold): K̄ is positive definite
    exactly when none is returned. |λ| <= rel ‖K̄‖₂ is a free motion (no stiffness: round-off of
    a singular K), λ below −rel ‖K̄‖₂ an unstable one (docs/theory.md §8, §10).

    Parameters
    ----------
    K : (d, d) float
        Scaled (K̄, dimensionless) so that translations and rotations are commensurate.
    rel : float, optional
        Default tol.stable_rel.

    Returns
    -------
    eigenvalues : (k,) float, 1
        Ascending.
    vectors : (k, d) float
        Unit eigenvectors as rows (scaled twists (v, ℓω)).
    threshold : float, 1
        rel · ‖K̄‖₂: eigenvalues within ±threshold are free motions.
    """
    rel = tol.stable_rel if rel is None else rel
    w, V = np.linalg.eigh(np.asarray(K, dtype=float))
    threshold = float(rel * np.abs(w).max())
    keep = w <= threshold
    return w[keep], V[:, keep].T, threshold

