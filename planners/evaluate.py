"""Batched screening of contact sets: equilibrium preloads and quality for many sets at once.

For B candidate sets of m contacts (indices into a Problem's candidates) this computes, with no
Python loop over sets:

1. a preload in equilibrium, Σ f_i g_i = 0, within f_min <= f_i <= f_max,i and the optional
   budget Σ f_i <= F — for m = 7 (one-dimensional null space of Gᵀ) in closed form, the largest
   admissible multiple of the null vector (K grows with every f_i); for m > 7 the projection of
   f_max onto that set (the nearest-equilibrium QP of hertzfix.equilibrium) by Dykstra's
   alternating projections;
2. K̃ = Σ f'_i g̃_i g̃_iᵀ + f_i Ψ̃_i with f' = (3/2) c^{2/3} f^{1/3} (Hertz, Eq. 3 and 10) in the
   objective's whitened coordinates, and its λ_min = λ_min(K x = λ W x) (FORMULAS §10).

Sets with no admissible equilibrium get quality −inf. This is the planner's screening model
(Ψ at the stress-limited overlap); plans are finished with the exact programs of
hertzfix.preload and re-evaluated by hertzfix.grasp.analyze.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Screen", "screen", "equilibrium_forces", "INFEASIBLE"]

#: Relative residual ‖Σ f g‖ / (‖f‖ ‖G‖) accepted as equilibrium in screening. Dykstra converges
#: linearly; 1e-7 is reached in < 300 sweeps on the sets met in practice, and far below what
#: moves λ_min (the final plan is re-solved exactly).
EQ_TOL = 1e-7
#: Null vectors whose entries change sign (beyond this fraction of the largest) cannot preload
#: every contact: the set is not in force closure.
SIGN_TOL = 1e-9
#: Score of an infeasible set before its margin in [−1, 0] is added: below any quality (Hz or
#: scaled λ of a real part), far above −inf so that the search can climb the margin.
INFEASIBLE = -1e9


class Screen:
    """Result of :func:`screen`: quality (B,) (−inf where infeasible), lam (B,) λ_min(K, W),
    forces (B, m) N, feasible (B,) bool, margin (B,) <= 0 where infeasible: how far the set is
    from admitting an equilibrium preload (a search climbs it towards feasibility), and
    score (B,): quality where feasible, INFEASIBLE + margin elsewhere."""

    __slots__ = ("quality", "lam", "forces", "feasible", "margin", "score")

    def __init__(self, quality, lam, forces, feasible, margin):
        self.quality, self.lam, self.forces, self.feasible = quality, lam, forces, feasible
        self.margin = margin
        self.score = np.where(feasible, quality, INFEASIBLE + np.minimum(margin, 0.0))


def _null_space(G):
    """Orthonormal basis of null(Gᵀ) for stacked G (B, m, d): (B, m, m − r) with the rank r
    taken as d where G has full column rank (sets of lower rank get a larger null space, which
    :func:`equilibrium_forces` handles through the general path)."""
    u, s, _ = np.linalg.svd(G, full_matrices=True)
    d = G.shape[-1]
    rank_ok = s[..., -1] > 1e-9 * s[..., 0]
    return u[..., d:], rank_ok


def equilibrium_forces(G, f_max, f_min, total=None, iterations=400):
    """Admissible equilibrium preloads for stacked sets (see the module docstring).

    G : (B, m, 6) gradients; f_max : (B, m) N; f_min : (B,) or (B, m) N; total : N or None.
    returns (forces (B, m) N, feasible (B,) bool, margin (B,) in [−1, 1]: for m = 7 the
    smallest null-vector entry over the largest (or the bound gap), else −residual)
    """
    G = np.asarray(G, dtype=float)
    B, m, d = G.shape
    f_max = np.asarray(f_max, dtype=float)
    f_min = np.broadcast_to(np.asarray(f_min, dtype=float).reshape(B, -1), (B, m))
    forces = np.zeros((B, m))
    feasible = np.zeros(B, dtype=bool)
    margin = np.full(B, -1.0)
    N, full_rank = _null_space(G)
    if m == d + 1:
        v = N[..., 0]
        v = v * np.sign(v.sum(axis=-1, keepdims=True))
        vmax = np.abs(v).max(axis=-1, keepdims=True)
        positive = (v > SIGN_TOL * vmax).all(axis=-1) & full_rank
        vs = np.where(positive[:, None], v, 1.0)
        s_hi = np.min(f_max / vs, axis=-1)
        if total is not None:
            s_hi = np.minimum(s_hi, total / vs.sum(axis=-1))
        s_lo = np.max(f_min / vs, axis=-1)
        ok = positive & (s_hi >= s_lo * (1 - 1e-12))
        forces[ok] = s_hi[ok, None] * v[ok]
        feasible[ok] = True
        gap = np.where(positive, np.minimum(s_hi / np.maximum(s_lo, 1e-300) - 1.0, 0.0), 0.0)
        sign_margin = v.min(axis=-1) / np.maximum(vmax[:, 0], 1e-300)
        margin = np.where(full_rank, np.clip(sign_margin + gap, -1.0, 1.0), -1.0)
        general = ~full_rank        # rank-deficient sets: fall through to the projection
    else:
        general = np.ones(B, dtype=bool)
    if np.any(general):
        f, ok, res = _dykstra(G[general], f_max[general], f_min[general], total, iterations)
        forces[general] = f
        feasible[general] = ok
        margin[general] = np.where(ok, 0.0, -np.minimum(res, 1.0))
    # a set that cannot restrain all six motions: climb its smallest singular value
    sv = np.linalg.svd(G, compute_uv=False)
    low = ~full_rank & ~feasible
    margin[low] = -1.0 + sv[low, -1] / np.maximum(sv[low, 0], 1e-300)
    return forces, feasible, margin


def _dykstra(G, f_max, f_min, total, iterations):
    """Project f_max onto {Gᵀ f = 0} ∩ [f_min, f_max] (∩ {Σ f <= total}) by Dykstra's method."""
    B, m, d = G.shape
    u, s, _ = np.linalg.svd(G, full_matrices=False)
    keep = s > 1e-9 * s[..., :1]
    Q = u * keep[:, None, :]                    # basis of range(G) (columns), zero where dropped

    def p_eq(x):                                # onto null(Gᵀ) = range(G)⊥
        return x - np.einsum("bij,bj->bi", Q, np.einsum("bij,bi->bj", Q, x))

    def p_box(x):
        return np.clip(x, f_min, f_max)

    def p_budget(x):
        if total is None:
            return x
        excess = np.maximum(x.sum(axis=-1) - total, 0.0) / m
        return x - excess[:, None]

    x = f_max.copy()
    p = np.zeros_like(x)
    q = np.zeros_like(x)
    r = np.zeros_like(x)
    for _ in range(iterations):
        y = p_eq(x + p)
        p = x + p - y
        z = p_box(y + q)
        q = y + q - z
        w = p_budget(z + r)
        r = z + r - w
        x = w
    x = p_box(x)
    gnorm = np.linalg.norm(G, axis=(1, 2))
    res = np.linalg.norm(np.einsum("bi,bij->bj", x, G), axis=-1)
    rel = res / np.maximum(gnorm * np.linalg.norm(x, axis=-1), 1e-300)
    ok = rel <= EQ_TOL
    if total is not None:
        ok &= x.sum(axis=-1) <= total * (1 + 1e-9)
    return x, ok, rel


def screen(terms, idx, f_min_fraction=0.05, total=None, quality=None) -> Screen:
    """Equilibrium preload and λ_min(K, W) for contact sets idx (B, m) into ``terms``
    (a planners.problem.ContactSet). f_min = f_min_fraction × the smallest f_max of the set;
    ``quality`` maps λ to the reported quality (default: λ itself)."""
    idx = np.asarray(idx)
    f_max = terms.f_max[idx]
    f_min = f_min_fraction * f_max.min(axis=-1)
    forces, feasible, margin = equilibrium_forces(terms.G[idx], f_max, f_min, total)
    Gw = terms.Gw[idx]
    c = terms.c[idx]
    f = np.where(feasible[:, None], forces, 0.0)
    fp = 1.5 * np.cbrt(c * c * f)
    K = np.swapaxes(Gw * fp[..., None], -1, -2) @ Gw
    K += np.einsum("bi,bijk->bjk", f, terms.Psiw[idx])
    lam = np.linalg.eigvalsh(K)[..., 0]
    lam = np.where(feasible, lam, -np.inf)
    q = lam if quality is None else np.where(feasible, quality(lam), -np.inf)
    return Screen(q, lam, forces, feasible, margin)
