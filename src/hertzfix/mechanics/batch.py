"""Stiffness of many fixtures at once, for spherical tips (docs/theory.md §2, §4, §6).

The generic path (:mod:`hertzfix.mechanics.grasp`) works with 3x3 Weingarten maps and batched
inverses,
which numpy evaluates slowly for millions of tiny matrices. Here every contact is written in its
own principal frame (t1, t2, n) — t1, t2 the part's principal directions, right-handed with n —
where for a spherical tip L_Ã = a I, L_B = diag(k1, k2) and L_rel⁻¹ = diag(1/(a + k_j)) are
diagonal, so Prop. 4.1 reduces to sums of outer products of 3-vectors (t_j and u_j = t_j × ρ):

    Ψ_vv = −Σ x_j t_j t_jᵀ,          x_j = a k_j / (a + k_j),  l_j = 1/(a + k_j)
    Ψ_vω =  Σ x_j t_j u_jᵀ − a l1 t1 t2ᵀ + a l2 t2 t1ᵀ
    Ψ_ωω =  l2 t1 t1ᵀ + l1 t2 t2ᵀ − Σ x_j u_j u_jᵀ + sym(z1 t2 u1ᵀ − z2 t1 u2ᵀ),  z_j = l_j(a − k_j)

(from Ψ in the tangent basis: Tᵀ N = J Tᵀ, N T = T J, Tᵀ P = [u1ᵀ; u2ᵀ], J = [[0, −1], [1, 0]]).
K is then one batched matrix product of stacked 6-vectors. tests/test_batch.py checks every
entry against the generic path.

The fast path for searches, :class:`StiffnessFactors`: a planner evaluates millions of fixtures
drawn from the same n candidates, whose ∇δ ∇δᵀ and Ψ do not change during the search. They are
flattened once into the rows of one (2n, 36) matrix H; the K of B fixtures (index sets (B, m),
forces (B, m)) is then C H with C the sparse (B, 2n) matrix holding f'_i and f_i in the columns
of the fixture's candidates — one compiled sparse-times-dense product (scipy's CSR kernel: 2m
axpy's of length 36 per fixture, no temporaries, no fancy-index writes), which costs a fraction
of numpy's batched eigvalsh of the same 6x6 matrices.

Shapes: leading axes (...) index fixtures, then m contacts. SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from hertzfix.contact.point import point_stiffness_of_force
from hertzfix.contact.table import RATIO_TABLE_MAX, tabulated_beta1, tabulated_coefficients
from hertzfix.errors import ConformingContact, InvalidInput

__all__ = ["ContactTerms", "contact_terms", "fixture_stiffness", "assemble_stiffness",
           "StiffnessFactors", "hertz_stiffness"]


@dataclass(frozen=True)
class ContactTerms:
    """Per-contact terms of Eq. 10, arrays over (..., m).

    gradients (..., m, 6); hessians (..., m, 6, 6) Ψ at the given overlaps; c (..., m) N/m^1.5
    with F = c δ^1.5; force (..., m) N; stiffness (..., m) N/m; r_rel1 >= r_rel2 (..., m) m;
    eccentricity, beta1, beta2, beta3 (..., m).
    """

    gradients: np.ndarray
    hessians: np.ndarray | None
    c: np.ndarray
    force: np.ndarray
    stiffness: np.ndarray
    r_rel1: np.ndarray
    r_rel2: np.ndarray
    eccentricity: np.ndarray
    beta1: np.ndarray
    beta2: np.ndarray
    beta3: np.ndarray


def _cross(a, b):
    """a × b over the last axis (np.cross is several times slower on large batches)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _hertz(k, tip_radius, E_star, overlap, full=True):
    """Hertz law of a spherical tip on a face with principal curvatures k (..., m, 2).
    ``full=False`` computes only what K needs (c, f, f'); the rest is returned as None."""
    kappa_tip = 1.0 / np.asarray(tip_radius, dtype=float)
    rel = kappa_tip[..., None] + k                              # relative curvatures (..., m, 2)
    lo, hi = np.minimum(rel[..., 0], rel[..., 1]), np.maximum(rel[..., 0], rel[..., 1])
    if np.any(lo <= 0):
        idx = np.argwhere(lo <= 0)[0]
        raise ConformingContact(f"contact {tuple(int(i) for i in idx)}: relative curvature is not "
                                "positive definite (the tip is not more curved than the face)")
    ratio = hi / lo
    if full or np.any(ratio > RATIO_TABLE_MAX):
        e, b1, b2, b3 = tabulated_coefficients(ratio)
    else:
        b1, e, b2, b3 = tabulated_beta1(ratio), None, None, None
    c = (4.0 / 3.0) * b1 * np.asarray(E_star, dtype=float) / np.sqrt(np.sqrt(lo * hi))
    d = np.asarray(overlap, dtype=float)
    sq = np.sqrt(d)
    return c, c * d * sq, 1.5 * c * sq, 1.0 / lo, 1.0 / hi, e, b1, b2, b3


def _pairs(normals, directions, k, tip_radius, overlap, rho):
    """Outer-product factors of Ψ and ∇δ (see the module docstring).

    Returns (top_left (..., m, 2, 3), top_right (..., m, 2, 6), bot_left (..., m, 4, 3),
    bot_right (..., m, 4, 3), grads (..., m, 6)) with
    Ψ = sym([[Σ top_left ⊗ top_right], [0, Σ bot_left ⊗ bot_right]]) — the upper 3 rows from the
    first pair, the lower-right block from the second.
    """
    n = np.asarray(normals, dtype=float)
    t1 = np.asarray(directions, dtype=float)[..., 0, :]
    t2 = _cross(n, t1)                      # right-handed: t1 × t2 = n; L_B unchanged by the sign
    a = 1.0 / (np.asarray(tip_radius, dtype=float) - np.asarray(overlap, dtype=float))
    if np.any(a <= 0):
        raise InvalidInput("an overlap is not smaller than its tip radius")
    k1, k2 = k[..., 0, None], k[..., 1, None]
    a = a[..., None]
    l1, l2 = 1.0 / (a + k1), 1.0 / (a + k2)
    x1, x2 = a * k1 * l1, a * k2 * l2
    z1, z2 = l1 * (a - k1), l2 * (a - k2)
    u1, u2 = _cross(t1, rho), _cross(t2, rho)
    shape = t1.shape[:-1]
    top_left = np.empty(shape + (2, 3))
    top_left[..., 0, :], top_left[..., 1, :] = t1, t2
    top_right = np.empty(shape + (2, 6))
    top_right[..., 0, :3] = -x1 * t1
    top_right[..., 0, 3:] = 2 * (x1 * u1 - a * l1 * t2)
    top_right[..., 1, :3] = -x2 * t2
    top_right[..., 1, 3:] = 2 * (x2 * u2 + a * l2 * t1)
    bot_left = np.empty(shape + (4, 3))
    bot_left[..., 0, :], bot_left[..., 1, :] = t1, t2
    bot_left[..., 2, :], bot_left[..., 3, :] = u1, u2
    bot_right = np.empty(shape + (4, 3))
    bot_right[..., 0, :] = l2 * t1 - z2 * u2
    bot_right[..., 1, :] = l1 * t2 + z1 * u1
    bot_right[..., 2, :] = -x1 * u1
    bot_right[..., 3, :] = -x2 * u2
    grads = np.empty(shape + (6,))
    grads[..., :3] = -n
    grads[..., 3:] = -_cross(rho, n)
    return (top_left, top_right, bot_left, bot_right), grads


def _sym_blocks(top, bot):
    """sym([[top (…, 3, 6)], [0, bot (…, 3, 3)]]) as (…, 6, 6)."""
    out = np.zeros(top.shape[:-2] + (6, 6))
    out[..., :3, :] = top
    out[..., 3:, 3:] += bot
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def contact_terms(points, normals, curvatures, directions, tip_radius, E_star, overlap,
                  origin=(0.0, 0.0, 0.0), hessians=True) -> ContactTerms:
    """∇δ, Ψ and the Hertz law of spherical tips on a part, batched (Eq. 9, Prop. 4.1, Eq. 3).

    points (..., m, 3) m; normals (..., m, 3) unit into the part; curvatures (..., m, 2) 1/m of
    the part (+ convex); directions (..., m, 2, 3) unit principal directions ⟂ n; tip_radius,
    E_star (Pa), overlap (m): (..., m); origin (3,) m. ``hessians=False`` skips Ψ.
    """
    k = np.asarray(curvatures, dtype=float)
    c, f, fp, r1, r2, e, b1, b2, b3 = _hertz(k, tip_radius, E_star, overlap)
    rho = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float)
    (tl, tr, bl, br), grads = _pairs(normals, directions, k, tip_radius, overlap, rho)
    psi = None
    if hessians:
        psi = _sym_blocks(np.swapaxes(tl, -1, -2) @ tr, np.swapaxes(bl, -1, -2) @ br)
    return ContactTerms(grads, psi, c, f, fp, r1, r2, e, b1, b2, b3)


def assemble_stiffness(gradients, stiffness, force, factors):
    """K, K1, K2 from ∇δ (..., m, 6), f' and f (..., m) and the outer-product factors of Ψ
    returned by ``_pairs``: three batched products (docs/theory.md §2, Eq. 10)."""
    G = np.asarray(gradients)
    k1 = np.swapaxes(G * stiffness[..., None], -1, -2) @ G
    tl, tr, bl, br = factors
    f = force[..., None, None]
    lead = tl.shape[:-3]
    top = np.swapaxes(tl.reshape(lead + (-1, 3)), -1, -2) @ (tr * f).reshape(lead + (-1, 6))
    bot = np.swapaxes(bl.reshape(lead + (-1, 3)), -1, -2) @ (br * f).reshape(lead + (-1, 3))
    k2 = _sym_blocks(top, bot)
    return k1 + k2, k1, k2


def fixture_stiffness(points, normals, curvatures, directions, tip_radius, E_star, overlap,
                      origin=(0.0, 0.0, 0.0), chunk=8192):
    """K with its first- and second-order parts for many fixtures of spherical tips (Eq. 10).

    Arguments as in :func:`contact_terms`, with leading fixture axes; processed in chunks of
    ``chunk`` fixtures to bound memory. Returns (K, K1, K2), each (..., 6, 6), and the forces
    (..., m) in N.
    """
    pts = np.asarray(points, dtype=float)
    lead = pts.shape[:-2]
    m = pts.shape[-2]

    def flat(x, tail):
        return np.broadcast_to(np.asarray(x, dtype=float), lead + (m,) + tail).reshape(
            (-1, m) + tail)

    P, N = flat(pts, (3,)), flat(normals, (3,))
    Kc, D = flat(curvatures, (2,)), flat(directions, (2, 3))
    Rt, Es, Dl = flat(tip_radius, ()), flat(E_star, ()), flat(overlap, ())
    nfix = P.shape[0]
    K = np.empty((nfix, 6, 6))
    K1 = np.empty((nfix, 6, 6))
    K2 = np.empty((nfix, 6, 6))
    F = np.empty((nfix, m))
    o = np.asarray(origin, dtype=float)
    for s in range(0, nfix, chunk):
        sl = slice(s, s + chunk)
        _, f, fp, *_ = _hertz(Kc[sl], Rt[sl], Es[sl], Dl[sl], full=False)
        factors, grads = _pairs(N[sl], D[sl], Kc[sl], Rt[sl], Dl[sl], P[sl] - o)
        K[sl], K1[sl], K2[sl] = assemble_stiffness(grads, fp, f, factors)
        F[sl] = f
    return (K.reshape(lead + (6, 6)), K1.reshape(lead + (6, 6)), K2.reshape(lead + (6, 6)),
            F.reshape(lead + (m,)))


def hertz_stiffness(c, force):
    """Contact stiffness f' = dF/dδ of the Hertz law F = c δ^(3/2) at the force F.

    docs/theory.md §6 (Eq. 3): δ = (F / c)^(2/3), f' = (3/2) c δ^(1/2) = (3/2) c^(2/3) F^(1/3).
    c (...) N/m^1.5 and force (...) N broadcast; returns N/m with their broadcast shape.
    """
    return point_stiffness_of_force(force, c)


@dataclass(frozen=True, eq=False)
class StiffnessFactors:
    """Per-candidate factors of K = Σ_i f'_i g_i g_iᵀ + f_i Ψ_i (docs/theory.md §2, Eq. 10),
    stacked once for fast assembly over many fixtures (see the module docstring); with friction
    also the no-slip tangential and torsional springs and the tangential preload terms of
    docs/theory.md Eq. 17.4:

        K += Σ_i [ Σ_j κ_ij f_i^{1/3} g_ij g_ijᵀ − Σ_j T_ij D²u_ij + κθ_i f_i e_i e_iᵀ ]

    (k_t = κ N^{1/3}, k_θ = κθ N: Mindlin's springs at a fixed ellipse shape, §18).

    H (r n, 36): rows i < n are g_i g_iᵀ, rows n + i are Ψ_i, each 6x6 flattened row-major; with
    friction rows 2n + i, 3n + i are g_i1 g_i1ᵀ, g_i2 g_i2ᵀ, rows 4n + i, 5n + i are D²u_i1,
    D²u_i2, rows 6n + i are e_i e_iᵀ, e_i = (0; n_i) (r = 7; else r = 2);
    c (n,) N/m^1.5 Hertz coefficients (F = c δ^1.5); k_linear (n,) N/m constant spring
    stiffnesses (the linear model) or None (Hertz); kt_coef (n, 2) N/m per N^{1/3} and
    torsion_coef (n,) N·m/rad per N, or None (frictionless). Any units the caller whitened g, Ψ,
    g_ij, D²u and e with (e.g. g̃ = L⁻¹ g, Ψ̃ = L⁻¹ Ψ L⁻ᵀ) carry over to K.
    """

    H: np.ndarray
    c: np.ndarray
    k_linear: np.ndarray | None = None
    kt_coef: np.ndarray | None = None
    torsion_coef: np.ndarray | None = None

    @classmethod
    def from_terms(cls, gradients, hessians, c, k_linear=None, tangential=None,
                   tangential_hessians=None, kt_coef=None, torsion_coef=None,
                   torsion_axes=None) -> StiffnessFactors:
        """From g (n, 6), Ψ (n, 6, 6) (symmetric) and c (n,) [, k_linear (n,)]; with friction
        also g_ij (n, 2, 6), D²u_ij (n, 2, 6, 6), κ (n, 2), κθ (n,) and e_i (n, 6)."""
        g = np.asarray(gradients, dtype=float)
        psi = np.asarray(hessians, dtype=float)
        n = len(g)
        if g.shape != (n, 6) or psi.shape != (n, 6, 6):
            raise InvalidInput(f"gradients must be (n, 6) and hessians (n, 6, 6); got "
                               f"{g.shape} and {psi.shape}")
        friction = tangential is not None
        H = np.empty(((7 if friction else 2) * n, 36))
        H[:n] = (g[:, :, None] * g[:, None, :]).reshape(n, 36)
        H[n:2 * n] = psi.reshape(n, 36)
        kl = None if k_linear is None else np.asarray(k_linear, dtype=float)
        if not friction:
            return cls(H, np.asarray(c, dtype=float), kl)
        gt = np.asarray(tangential, dtype=float)
        d2 = np.asarray(tangential_hessians, dtype=float)
        e = np.asarray(torsion_axes, dtype=float)
        for j in range(2):
            H[(2 + j) * n:(3 + j) * n] = (gt[:, j, :, None] * gt[:, j, None, :]).reshape(n, 36)
            H[(4 + j) * n:(5 + j) * n] = d2[:, j].reshape(n, 36)
        H[6 * n:] = (e[:, :, None] * e[:, None, :]).reshape(n, 36)
        return cls(H, np.asarray(c, dtype=float), kl, np.asarray(kt_coef, dtype=float),
                   np.asarray(torsion_coef, dtype=float))

    def __len__(self):
        return len(self.c)

    def fprime(self, idx, force):
        """f' (B, m) N/m of candidates idx (B, m) at forces (B, m) N: Hertz, or k_linear."""
        if self.k_linear is None:
            return hertz_stiffness(self.c[idx], force)
        return np.broadcast_to(self.k_linear[idx], np.shape(force))

    def coefficients(self, idx, force, fprime=None, tangential=None):
        """The sparse (B, r n) matrix C of K = C H: row b holds f'_i at column idx[b, i] and f_i
        at column n + idx[b, i] (with friction also κ_ij f_i^{1/3}, −T_ij and κθ_i f_i in the
        friction columns). ``fprime`` (B, m) overrides the Hertz/linear f'; ``tangential``
        (B, m, 2) N: the tangential preload T_ij along the candidates' tangents (zero if None)."""
        idx = np.asarray(idx)
        f = np.asarray(force, dtype=float)
        B, m = idx.shape
        n = len(self)
        fp = self.fprime(idx, f) if fprime is None else fprime
        r = len(self.H) // n
        cols = idx[:, None, :] + n * np.arange(r)[None, :, None]          # (B, r, m)
        data = np.empty((B, r, m))
        data[:, 0] = fp
        data[:, 1] = f
        if r > 2:
            kt = self.kt_coef[idx] * np.cbrt(f)[..., None]
            data[:, 2], data[:, 3] = kt[..., 0], kt[..., 1]
            T = np.zeros((B, m, 2)) if tangential is None else np.asarray(tangential, float)
            data[:, 4], data[:, 5] = -T[..., 0], -T[..., 1]
            data[:, 6] = self.torsion_coef[idx] * f
        indptr = np.arange(0, r * m * B + 1, r * m, dtype=np.int64)
        return sp.csr_matrix((data.ravel(), cols.ravel(), indptr), shape=(B, r * n))

    def stiffness(self, idx, force, fprime=None, tangential=None):
        """K (B, 6, 6) of the fixtures idx (B, m) at contact forces (B, m) N (Eq. 10; with
        friction Eq. 17.4, ``tangential`` (B, m, 2) N the tangential preloads)."""
        C = self.coefficients(idx, force, fprime, tangential)
        return np.asarray(C @ self.H).reshape(-1, 6, 6)

    def lambda_min(self, idx, force, fprime=None, tangential=None):
        """λ_min (B,) of K (numpy's batched eigvalsh)."""
        return np.linalg.eigvalsh(self.stiffness(idx, force, fprime, tangential))[:, 0]
