"""Batched screening of contact sets: equilibrium preloads and quality for many sets at once.

For B candidate sets of m contacts (indices into a Problem's candidates) this computes, with no
Python loop over sets:

1. a preload in equilibrium, Σ f_i g_i = 0, within f_min <= f_i <= f_max,i and the optional
   budget Σ f_i <= F — for m = 7 (one-dimensional null space of Gᵀ) in closed form, the largest
   admissible multiple of the null vector (K grows with every f_i); for m > 7 the projection of
   f_max onto that set (the nearest-equilibrium QP of hertzfix.mechanics.preload) by Dykstra's
   alternating projections;
2. K̃ = Σ f'_i g̃_i g̃_iᵀ + f_i Ψ̃_i with f' = (3/2) c^{2/3} f^{1/3} (Hertz, Eq. 3 and 10) in the
   objective's whitened coordinates, and its λ_min = λ_min(K x = λ W x) (docs/theory.md §10).

Sets with no admissible equilibrium get quality −inf. This is the planner's screening model
(Ψ at the stress-limited overlap); plans are finished with the exact programs of
hertzfix.mechanics.preload and re-evaluated by hertzfix.mechanics.grasp.analyze.
"""

from __future__ import annotations

import numpy as np

from .problem import repeated_sites

__all__ = ["Screen", "screen", "screen_swaps", "equilibrium_forces", "well_posed", "INFEASIBLE",
           "SEARCH_RANK", "friction_equilibrium", "curvature_equilibrium"]

#: Relative residual ‖Σ f g‖ / (‖f‖ ‖G‖) accepted as equilibrium in screening. Dykstra converges
#: linearly; 1e-7 is reached in < 300 sweeps on the sets met in practice, and far below what
#: moves λ_min (the final plan is re-solved exactly).
EQ_TOL = 1e-7
#: The same for a set of d + 1 contacts whose gradients do not span all d motions: its
#: equilibrium lies in a null space of dimension >= 2 that Dykstra approaches only linearly, and
#: a set with no exact equilibrium (seen: a shaft held on its cylinder and one side of its flat,
#: rel 1.7e-10, rejected by the exact LP of the final program) passes 1e-7. Such a set restrains
#: a motion only through curvature (λ_min ~ 0), so demanding round-off costs the search nothing.
EQ_TOL_DEFICIENT = 1e-12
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
    :func:`equilibrium_forces` handles through the general path).

    Full rank means σ_min > 1e-9 σ_max. The basis comes from a complete QR (6x cheaper than the
    SVD in numpy's batched LAPACK); the rank test from the eigenvalues of GᵀG, which resolve
    σ_min/σ_max down to ~1e-7 only, so the few sets below 1e-6 there get the exact SVD test."""
    q, _ = np.linalg.qr(G, mode="complete")
    d = G.shape[-1]
    gram = np.linalg.eigvalsh(np.swapaxes(G, -1, -2) @ G)
    rank_ok = gram[..., 0] > 1e-12 * gram[..., -1]
    unsure = ~rank_ok
    if np.any(unsure):
        s = np.linalg.svd(G[unsure], compute_uv=False)
        rank_ok[unsure] = s[..., -1] > 1e-9 * s[..., 0]
    return q[..., d:], rank_ok


#: σ_min/σ_max of G below which the swap search treats a set as not resisting some motion to
#: first order (full_rank_only): such a set's first-order stiffness in that direction is
#: ~1e-12 of the others, and sets just above screen()'s 1e-9 rank test form near-degenerate
#: plateaus whose neighbourhoods only Dykstra can screen.
SEARCH_RANK = 1e-6


def well_posed(G, rel=SEARCH_RANK):
    """(B,) bool: σ_min > rel σ_max for stacked G (B, m, 6), from the eigenvalues of GᵀG
    (accurate for rel >= 1e-7)."""
    gram = np.linalg.eigvalsh(np.swapaxes(G, -1, -2) @ G)
    return gram[..., 0] > rel**2 * gram[..., -1]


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
        if m == d + 1:                 # rank-deficient sets of d + 1: exact equilibrium only
            ok &= res <= EQ_TOL_DEFICIENT
        forces[general] = f
        feasible[general] = ok
        margin[general] = np.where(ok, 0.0, -np.minimum(res, 1.0))
    # a set that cannot restrain all six motions: climb its smallest singular value
    low = ~full_rank & ~feasible
    if np.any(low):
        sv = np.linalg.svd(G[low], compute_uv=False)
        margin[low] = -1.0 + sv[:, -1] / np.maximum(sv[:, 0], 1e-300)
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
    scale = f_max.max(axis=-1, keepdims=True)
    for it in range(iterations):
        if it % 25 == 24:
            x_prev = x
        y = p_eq(x + p)
        p = x + p - y
        z = p_box(y + q)
        q = y + q - z
        w = p_budget(z + r)
        r = z + r - w
        x = w
        # stop once every set's iterate has settled (Dykstra's fixed point: further sweeps
        # change nothing above round-off relative to the forces' scale)
        if it % 25 == 24 and np.all(np.abs(x - x_prev) <= 1e-13 * scale):
            break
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
    ``quality`` maps λ to the reported quality (default: λ itself).

    With friction (``terms.frictional``) the preload has tangential forces within the cones
    (:func:`friction_equilibrium`) and K its tangential springs; frictionless sets of fewer than
    d + 1 contacts are held, if at all, through curvature (:func:`curvature_equilibrium`).

    A set that uses one site (surface point) twice, with two tip radii, is no contact set: its
    score is −inf (docs/theory.md §25)."""
    idx = np.asarray(idx)
    twice = repeated_sites(terms, idx)
    if np.any(twice):
        B, m = idx.shape
        out = Screen(np.full(B, -np.inf), np.full(B, -np.inf), np.zeros((B, m)),
                     np.zeros(B, dtype=bool), np.full(B, -np.inf))
        if not np.all(twice):
            one = screen(terms, idx[~twice], f_min_fraction, total, quality)
            for name in Screen.__slots__:
                getattr(out, name)[~twice] = getattr(one, name)
        return out
    f_max = terms.f_max[idx]
    f_min = f_min_fraction * f_max.min(axis=-1)
    lam = np.full(len(idx), -np.inf)
    if terms.frictional:
        forces, tang, feasible, margin = friction_equilibrium(terms, idx, f_max, f_min, total)
        if np.any(feasible):
            lam[feasible] = terms.factors.lambda_min(idx[feasible], forces[feasible],
                                                     tangential=tang[feasible])
    elif idx.shape[1] <= terms.G.shape[1]:
        forces, feasible, margin, lam = curvature_equilibrium(terms, idx, f_max, f_min, total)
    else:
        forces, feasible, margin = equilibrium_forces(terms.G[idx], f_max, f_min, total)
        if np.any(feasible):               # K and its λ_min only where a preload exists
            lam[feasible] = terms.factors.lambda_min(idx[feasible], forces[feasible])
    q = lam if quality is None else np.where(feasible, quality(lam), -np.inf)
    return Screen(q, lam, forces, feasible, margin)


#: Relative equilibrium residual accepted for a preload with friction in screening (Dykstra over
#: the cones converges linearly; the final plan is re-solved by the exact cone program).
EQ_TOL_FRICTION = 1e-6
#: Dykstra's sweeps between convergence checks in :func:`friction_equilibrium`; after
#: GIVE_UP_AFTER sweeps a set whose relative residual is still above GIVE_UP_RESIDUAL is retired
#: as infeasible (sets with a preload are at ~1e-4 by then; the margin keeps its residual).
CHECK_EVERY = 25
GIVE_UP_AFTER = 100
GIVE_UP_RESIDUAL = 1e-2
#: Largest move of a contact on the part's surface (in tip radii), at first order, that takes a
#: frictionless set of <= d contacts into an exact equilibrium layout: such sets are in
#: equilibrium only on a lower-dimensional family of layouts (three balls in three dimples: their
#: normals coplanar and concurrent), which sampled candidates meet only approximately; the
#: finished plan moves them there (planners.finish, Gauss–Newton on the same residual).
SETTLE_MAX = 1.0
#: Share of the residual that the first-order move must be able to cancel (the linearized
#: equation J du = −r consistent to this fraction), else no nearby layout is in equilibrium.
SETTLE_CONSISTENT = 0.1


def settling_move(terms, idx, forces):
    """The smallest move of the contacts on the part's surfaces that brings a set's preload
    direction into equilibrium, at first order (docs/theory.md Eq. 23.2): with v = forces,
    r = Σ v_i g̃_i and ∂g_i/∂s_ij = (κ_ij d_ij; κ_ij r_i × d_ij − d_ij × n_i) for a move s_ij along
    the principal direction d_ij (curvature κ_ij, + convex; the inward normal turns by −κ s d),
    du = −J⁺ r. Returns (largest move of a contact (B,) m, consistent (B,): J du = −r holds to
    SETTLE_CONSISTENT of ‖r‖)."""
    B, m = idx.shape
    n = terms.normals[idx]
    d = terms.directions[idx]                                   # (B, m, 2, 3)
    k = terms.k[idx]                                            # (B, m, 2)
    rho = terms.rho[idx][:, :, None, :]
    dg = np.concatenate([k[..., None] * d,
                         k[..., None] * np.cross(rho, d) - np.cross(d, n[:, :, None, :])],
                        axis=-1)                                # (B, m, 2, 6)
    dgw = dg @ terms.L_inv.T
    J = np.swapaxes((forces[:, :, None, None] * dgw).reshape(B, 2 * m, 6), 1, 2)   # (B, 6, 2m)
    r = np.einsum("bi,bij->bj", forces, terms.Gw[idx])
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    inv = np.where(sv > 1e-9 * sv[:, :1], 1.0 / np.where(sv > 0, sv, 1.0), 0.0)
    du = -np.einsum("bki,bk,bjk,bj->bi", Vt, inv, U, r)         # (B, 2m)
    left = np.linalg.norm(np.einsum("bij,bj->bi", J, du) + r, axis=-1)
    consistent = left <= SETTLE_CONSISTENT * np.maximum(np.linalg.norm(r, axis=-1), 1e-300)
    return np.linalg.norm(du.reshape(B, m, 2), axis=-1).max(axis=-1), consistent


def friction_equilibrium(terms, idx, f_max, f_min, total=None, iterations=600):
    """Preloads with friction for sets idx (B, m): normal forces N (B, m) in [f_min, f_max]
    (and Σ N <= total) and tangential forces T (B, m, 2) along the candidates' tangents with
    ‖T_i‖ <= η μ_i N_i (``terms.mu_use``), in equilibrium −Σ N_i g_i + Σ T_ij g_ij = 0
    (docs/theory.md Eq. 18.1) — the point of that set nearest (N, T) = (f_max, 0), by Dykstra's
    alternating projections onto the equilibrium subspace, the force box and the cones (each in
    closed form, batched). Returns (N, T, feasible (B,), margin (B,) = −relative residual where
    infeasible)."""
    B, m = idx.shape
    A = np.concatenate([-terms.Gw[idx], terms.Gtw[idx][:, :, 0], terms.Gtw[idx][:, :, 1]],
                       axis=1)                                          # (B, 3m, 6)
    mu = terms.mu_use[idx]
    f_min = np.broadcast_to(np.asarray(f_min, dtype=float).reshape(B, -1), (B, m))
    u, sv, _ = np.linalg.svd(A, full_matrices=False)
    Q = u * (sv > 1e-9 * sv[..., :1])[:, None, :]
    f_max = np.asarray(f_max, dtype=float)

    x = np.concatenate([f_max, np.zeros((B, 2 * m))], axis=1)
    out = x.copy()
    p = np.zeros_like(x)
    q = np.zeros_like(x)
    r = np.zeros_like(x)
    act = np.arange(B)                       # sets still iterating
    Aa, Qa, mua, lo_a, hi_a = A, Q, mu, f_min, f_max
    scale = f_max.max(axis=-1, keepdims=True)
    gnorm = np.linalg.norm(A, axis=(1, 2))
    for it in range(iterations if len(act) else 0):
        if it % CHECK_EVERY == CHECK_EVERY - 1:
            x_prev = x
        y = x + p
        y = y - np.einsum("bij,bj->bi", Qa, np.einsum("bij,bi->bj", Qa, y))
        p = x + p - y
        z = y + q
        z[:, :m] = np.clip(z[:, :m], lo_a, hi_a)
        if total is not None:
            z[:, :m] -= np.maximum(z[:, :m].sum(axis=1) - total, 0.0)[:, None] / m
        q = y + q - z
        w = _project_cones(z + r, mua, m)
        r = z + r - w
        x = w
        if it % CHECK_EVERY == CHECK_EVERY - 1:
            # retire the sets that settled (Dykstra's fixed point) and, after
            # GIVE_UP_AFTER sweeps, those still far from equilibrium (no preload: screening
            # only needs their residual as the margin)
            settled = np.all(np.abs(x - x_prev) <= 1e-13 * scale[act], axis=1)
            if it + 1 >= GIVE_UP_AFTER:
                rel = np.linalg.norm(np.einsum("bi,bij->bj", x, Aa), axis=-1) / np.maximum(
                    gnorm[act] * np.linalg.norm(x, axis=-1), 1e-300)
                settled |= rel > GIVE_UP_RESIDUAL
            if np.any(settled):
                out[act[settled]] = x[settled]
                keep = ~settled
                act = act[keep]
                if len(act) == 0:
                    break
                x, p, q, r = x[keep], p[keep], q[keep], r[keep]
                Aa, Qa, mua, lo_a, hi_a = Aa[keep], Qa[keep], mua[keep], lo_a[keep], hi_a[keep]
    if len(act):
        out[act] = x
    x = out
    N, T = x[:, :m], np.stack([x[:, m:2 * m], x[:, 2 * m:]], axis=-1)
    res = np.linalg.norm(np.einsum("bi,bij->bj", x, A), axis=-1)
    rel = res / np.maximum(np.linalg.norm(A, axis=(1, 2)) * np.linalg.norm(x, axis=-1), 1e-300)
    ok = (rel <= EQ_TOL_FRICTION) & (N >= f_min * (1 - 1e-6)).all(axis=1) \
        & (N <= f_max * (1 + 1e-6)).all(axis=1)
    if total is not None:
        ok &= N.sum(axis=1) <= total * (1 + 1e-6)
    return N, T, ok, np.where(ok, 0.0, -np.minimum(rel, 1.0))


def _project_cones(x, mu, m):
    """Projection of x = (N (m), T1 (m), T2 (m)) rows onto ‖T_i‖ <= μ_i N_i (the second-order
    cone scaled by μ, in closed form)."""
    N, T1, T2 = x[:, :m], x[:, m:2 * m], x[:, 2 * m:]
    s = np.hypot(T1, T2)
    inside = s <= mu * N
    polar = mu * s <= -N
    Np = np.where(inside, N, np.where(polar, 0.0, (N + mu * s) / (1.0 + mu * mu)))
    scale = np.where(inside, 1.0, np.where(polar, 0.0, mu * Np / np.maximum(s, 1e-300)))
    return np.concatenate([Np, T1 * scale, T2 * scale], axis=1)


def curvature_equilibrium(terms, idx, f_max, f_min, total=None):
    """Frictionless sets of m <= d contacts (B, m): the preload along the least-resisted
    combination of their gradients (the left singular vector u of G̃ (m, 6) of its smallest
    singular value; exactly in equilibrium where G̃ is rank-deficient), scaled as the m = d + 1
    closed form of :func:`equilibrium_forces`, and the first-order move of the contacts on the
    surfaces into an exact equilibrium layout (:func:`settling_move`; docs/theory.md §23).

    A set is feasible when u is positive, K (with its curvature part) is positive definite and
    that move is consistent and at most SETTLE_MAX tip radii. Returns
    (forces (B, m), feasible (B,), margin (B,) <= 0, lam (B,) λ_min(K̃) (−inf where infeasible)).
    """
    B, m = idx.shape
    Gw = terms.Gw[idx]
    U, sv, _ = np.linalg.svd(Gw, full_matrices=False)              # U (B, m, m)
    v = U[:, :, -1]
    v = v * np.sign(v.sum(axis=-1, keepdims=True))
    vmax = np.abs(v).max(axis=-1, keepdims=True)
    positive = (v > SIGN_TOL * vmax).all(axis=-1)
    vs = np.where(positive[:, None], v, 1.0)
    s_hi = np.min(f_max / vs, axis=-1)
    if total is not None:
        s_hi = np.minimum(s_hi, total / vs.sum(axis=-1))
    s_lo = np.max(np.broadcast_to(np.asarray(f_min, float).reshape(B, -1), (B, m)) / vs, axis=-1)
    ok = positive & (s_hi >= s_lo * (1 - 1e-12))
    forces = np.where(ok[:, None], s_hi[:, None] * vs, 0.0)
    gap = np.where(positive, np.minimum(s_hi / np.maximum(s_lo, 1e-300) - 1.0, 0.0), 0.0)
    margin = np.clip(v.min(axis=-1) / np.maximum(vmax[:, 0], 1e-300) + gap, -1.0, 0.0)
    lam = np.full(B, -np.inf)
    if not np.any(ok):
        return forces, ok, np.where(ok, 0.0, margin - 1e-3), lam
    sel = np.flatnonzero(ok)
    K = terms.factors.stiffness(idx[sel], forces[sel])
    w = np.linalg.eigvalsh(K)
    held = w[:, 0] > 0
    move, consistent = settling_move(terms, idx[sel], forces[sel])
    settle = move / terms.tip[idx[sel]].min(axis=-1)
    good = held & consistent & (settle <= SETTLE_MAX)
    feasible = np.zeros(B, dtype=bool)
    feasible[sel[good]] = True
    lam[sel[good]] = w[good, 0]
    # not held: climb λ_min towards 0; too far from an equilibrium layout: climb the move down
    margin[sel] = np.where(held, -0.5 * np.minimum(np.where(consistent, settle / SETTLE_MAX - 1.0,
                                                            1.0), 1.0),
                           -0.5 - 0.5 * np.minimum(-w[:, 0] / np.maximum(np.abs(w[:, -1]),
                                                                         1e-300), 1.0))
    margin[sel[good]] = 0.0
    return forces, feasible, np.where(feasible, 0.0, np.minimum(margin, -1e-12)), lam


#: Swap blocks whose six kept gradients are worse conditioned than this go through the general
#: :func:`screen` (the closed form below divides by them).
SWAP_COND = 1e8


def screen_swaps(terms, current, f_min_fraction=0.05, total=None, quality=None, floor=None,
                 full_rank_only=False):
    """Scores of all single swaps of a 7-set ``current`` (m,) = (d + 1,), without forming them.

    Replacing contact p by candidate j keeps the six gradients A_p = G[rest]; the new set's null
    vector is v = (−A_p⁻ᵀ g_j, 1), so one 6x6 solve per position gives the null vectors of all
    n − m swaps at that position, and K of every swap is a matrix product of the swap's forces
    with the kept contacts' terms (no SVD and no per-set stacking). The preload, feasibility,
    margin and score follow :func:`equilibrium_forces` and :func:`screen` exactly (to round-off);
    positions whose A_p has cond > SWAP_COND go through :func:`screen`.

    floor : λ (units of λ_min(K, W)), optional. Swaps that provably cannot reach it — a
    Rayleigh quotient of K at the current set's lowest eigenvectors, an upper bound on λ_min, is
    below it — skip the eigenvalue solve and are scored by that bound (still below the floor).
    A search that only needs swaps better than the current set passes the current λ.

    full_rank_only : score swaps that leave a motion (nearly) unresisted to first order
    (σ_min/σ_max of G below SEARCH_RANK) −inf without screening them (their preload needs
    Dykstra, and their quality, from the curvature terms alone, is tiny).

    Returns (sets (m·(n − m), m) int, sorted rows; score (m·(n − m),)).
    """
    cur = np.sort(np.asarray(current))
    m, n = len(cur), len(terms)
    outside = outside_of(cur, n)
    no = len(outside)
    rest = np.stack([np.delete(cur, p) for p in range(m)])             # (m, m − 1)
    # the sorted rows of rest[p] ∪ {j}: j goes in at its searchsorted place (no row sort)
    at = np.stack([np.searchsorted(r, outside) for r in rest])[..., None]   # (m, no, 1)
    col = np.arange(m)
    sets = np.where(col < at, rest[:, None, np.minimum(col, m - 2)],
                    np.where(col == at, outside[None, :, None],
                             rest[:, None, np.maximum(col - 1, 0)])).reshape(m * no, m)
    score = np.full(m * no, INFEASIBLE - 1.0)
    A = terms.G[rest]                                                  # (m, 6, 6)
    good = np.linalg.cond(A) <= SWAP_COND
    for p in np.flatnonzero(~good):
        block = np.arange(p * no, (p + 1) * no)
        if floor is not None and np.isfinite(floor):
            bound = _weak_twist_bound(terms, rest[p], outside)
            low = bound < floor
            score[block[low]] = bound[low] if quality is None else quality(bound[low])
            block = block[~low]
        if len(block) and full_rank_only:
            full = well_posed(terms.G[sets[block]])
            score[block[~full]] = -np.inf
            block = block[full]
        if len(block):
            score[block] = screen(terms, sets[block], f_min_fraction, total, quality).score
    P = np.flatnonzero(good)
    if len(P) == 0:
        return sets, _other_sites(terms, rest, outside, score)
    # entries first: V[e, p, j] is entry e of the null vector of swap (position P[p], cand. j)
    V = np.empty((m, len(P), no))
    V[:-1] = -_solve_many(np.swapaxes(A[P], 1, 2), terms.G[outside].T).transpose(1, 0, 2)
    V[-1] = 1.0
    V = V.reshape(m, -1)
    V *= np.where(V.sum(axis=0) >= 0, 1.0, -1.0)
    fmax = np.empty_like(V)
    fmax[:-1] = np.repeat(terms.f_max[rest[P]].T, no, axis=1)
    fmax[-1] = np.tile(terms.f_max[outside], len(P))
    vmax = np.abs(V).max(axis=0)
    positive = (V > SIGN_TOL * vmax).all(axis=0)
    vs = np.where(positive, V, 1.0)
    s_hi = np.min(fmax / vs, axis=0)
    if total is not None:
        s_hi = np.minimum(s_hi, total / vs.sum(axis=0))
    s_lo = np.max(f_min_fraction * fmax.min(axis=0) / vs, axis=0)
    ok = positive & (s_hi >= s_lo * (1 - 1e-12))
    gap = np.where(positive, np.minimum(s_hi / np.maximum(s_lo, 1e-300) - 1.0, 0.0), 0.0)
    margin = np.clip(V.min(axis=0) / np.maximum(vmax, 1e-300) + gap, -1.0, 1.0)
    sc = INFEASIBLE + np.minimum(margin, 0.0)
    if np.any(ok):
        # the swaps' contacts (the kept ones of their position, then the new one) and forces;
        # K of all of them in one sparse product over the candidates' stacked factors
        sel = np.flatnonzero(ok)
        idx = np.empty((len(sel), m), dtype=np.int64)
        idx[:, :-1] = rest[P][sel // no]
        idx[:, -1] = outside[sel % no]
        K = terms.factors.stiffness(idx, (s_hi[sel] * V[:, sel]).T).reshape(-1, 36)
        lam = np.full(len(K), np.nan)
        todo = np.ones(len(K), dtype=bool)
        if floor is not None and np.isfinite(floor):
            probes = _current_eigenvectors(terms, cur, f_min_fraction, total)
            if probes is not None:
                bound = (K @ probes.T).min(axis=1)
                todo = bound >= floor
                lam[~todo] = bound[~todo]
        if np.any(todo):
            lam[todo] = np.linalg.eigvalsh(K[todo].reshape(-1, 6, 6))[:, 0]
        sc[ok] = lam if quality is None else quality(lam)
    score.reshape(m, no)[P] = sc.reshape(len(P), no)
    return sets, _other_sites(terms, rest, outside, score)


def _other_sites(terms, rest, outside, score):
    """``score`` (m·no,) of :func:`screen_swaps` with −inf for the swaps that put a candidate on
    the site of a kept contact (the same surface point with another tip radius, docs/theory.md
    §25); a swap to another radius at the replaced contact's own site stays."""
    if terms.site is not None:
        site = terms.site
        score[(site[outside][None, :, None] == site[rest][:, None, :]).any(axis=-1)
              .reshape(-1)] = -np.inf
    return score


def outside_of(current, n):
    """The candidates 0..n−1 not in ``current``, ascending (np.setdiff1d without its sort)."""
    mask = np.ones(n, dtype=bool)
    mask[current] = False
    return np.flatnonzero(mask)


def _solve_many(A, B):
    """X (p, d, k) with A[i] X[i] = B for stacked A (p, d, d) and one right-hand side B (d, k).

    Inverses and one step of iterative refinement: two small matrix products instead of numpy's
    broadcast solve, which copies B per matrix and is ~10x slower at k ~ 1000; the refinement
    brings the residual back to a backward-stable solve's (cond(A) <= SWAP_COND here)."""
    Ainv = np.linalg.inv(A)
    X = Ainv @ B
    X += Ainv @ (B - A @ X)
    return X


def _current_eigenvectors(terms, cur, f_min_fraction, total, k=3):
    """Outer products (k, 36) of the k lowest eigenvectors of the current set's K̃ (unit
    vectors: their Rayleigh quotients bound every swap's λ_min from above), None if the
    current set has no equilibrium preload."""
    idx = cur[None]
    f_max = terms.f_max[idx]
    forces, feasible, _ = equilibrium_forces(terms.G[idx], f_max,
                                             f_min_fraction * f_max.min(axis=-1), total)
    if not feasible[0]:
        return None
    f = forces[0]
    Gw = terms.Gw[cur]
    fp = terms.fprime(cur, f)
    K = (Gw * fp[:, None]).T @ Gw + np.einsum("i,ijk->jk", f, terms.Psiw[cur])
    _, U = np.linalg.eigh(K)
    U = U[:, :k].T
    return (U[:, :, None] * U[:, None, :]).reshape(k, 36)


def _weak_twist_bound(terms, rest, outside):
    """Upper bounds (no,) on λ_min(K̃) of the sets rest ∪ {j}, j in ``outside``, when the kept
    gradients A = G[rest] are (nearly) rank-deficient, valid for every admissible preload.

    With t the twist A resists least and x = Lᵀ t / ‖Lᵀ t‖ (whitened, unit), λ_min(K̃) <=
    xᵀ K̃ x = Σ_i f'_i (g̃_i·x)² + f_i x̃ᵀΨ̃_i x̃, and f' = (3/2) c^{2/3} f^{1/3} grows with f,
    so f_i <= f_max,i bounds each term. Sets that barely touch t (rank-deficient: the general
    screen would run Dykstra on them) get a bound near Σ f_max max(ψ, 0), which is usually below
    any feasible quality: they can be skipped without solving for their preload."""
    _, _, vt = np.linalg.svd(terms.G[rest])
    t = vt[-1]                                     # the least-resisted twist (6,)
    # whitening: g̃ = L⁻¹ g, so g̃·x = g·t / ‖Lᵀ t‖ with x = Lᵀ t / ‖Lᵀ t‖; from Gw, Psiw alone:
    # pick x as the unit vector with g̃_i·x ∝ g_i·t, i.e. solve Gw x = G t in least squares
    both = np.concatenate([rest, outside])
    x, *_ = np.linalg.lstsq(terms.Gw[both], terms.G[both] @ t, rcond=None)
    x /= max(np.linalg.norm(x), 1e-300)

    def per_contact(idx):
        gx = terms.Gw[idx] @ x
        psi = np.einsum("j,ijk,k->i", x, terms.Psiw[idx], x)
        fm = terms.f_max[idx]
        return terms.fprime(idx, fm) * gx**2 + fm * np.maximum(psi, 0.0)

    return per_contact(rest).sum() + per_contact(outside)
