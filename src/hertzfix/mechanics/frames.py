"""Twist coordinates and their scaling: S = diag(I, ℓ I) and the length ℓ (docs/theory.md §1, §8).

A twist of dimension ``d`` is ``(v, ω)``, translation first: ``d = 6`` in space, ``d = 3`` in the
plane (``(v_x, v_y, ω_z)``); a wrench ``(F, τ)`` is ordered the same way. Translations and
rotations are made commensurate with a length ℓ: the scaled twist is ``S ξ = (v, ℓ ω)``, the
scaled wrench ``S⁻¹ w = (F, τ/ℓ)``, the scaled stiffness ``K̄ = S⁻¹ K S⁻¹ / k0`` (§8). This module
is the one home of S: the stiffness, the preload programs and the load cases all use it.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.tol import tol

__all__ = ["n_translation", "as_gradients", "length_scale", "scale_diagonal",
           "scaling_matrix", "inverse_scale_diagonal", "scaled_wrench", "scaled_weight",
           "readable_twists"]

#: A direction (or ω block) counts as zero below this fraction of a unit basis vector when
#: splitting a span of twists into translations and rotations: the spans come from
#: eigenvectors accurate to ~1e-12 (tol.stable_rel leaves 1e-10); 1e-8 is far above both.
_PURE_REL = 1e-8



def n_translation(dim: int) -> int:
    """Number of translation coordinates of a twist of dimension ``dim``.

    Parameters
    ----------
    dim : int
        3 (planar) or 6 (spatial).

    Returns
    -------
    int
        2 in the plane, 3 in space.
    """
    if dim == 6:
        return 3
    if dim == 3:
        return 2
    raise InvalidInput(f"twist dimension must be 3 (planar) or 6 (spatial), got {dim}")


def as_gradients(G) -> np.ndarray:
    """Overlap gradients as a checked float array (boundary validation).

    Parameters
    ----------
    G : array_like, (m, d)
        Rows ``g_i = ∇δ_i`` (docs/theory.md §1, Eq. 9), m >= 1, d = 3 or 6, finite.

    Returns
    -------
    G : (m, d) float
    """
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] < 1:
        raise InvalidInput(f"gradients must be an (m, 3) or (m, 6) array, got shape {G.shape}")
    n_translation(G.shape[1])
    if not np.all(np.isfinite(G)):
        raise InvalidInput("gradients must be finite")
    return G


def length_scale(G, W=None, length=None) -> float:
    """Length ``ℓ`` (m) used to mix translations and rotations (docs/theory.md §8).

    ``length`` if given; else the radius of gyration ``sqrt(tr W_ωω / tr W_vv)`` of the weight
    ``W`` (exactly ``ℓ`` for ``W = k0 S²``); else the RMS lever arm ``‖ρ_i × n_i‖`` of the torque
    rows of ``G``; else 1 m (all normals through the origin — RMS arm below ``tol.min_arm`` — and no
    weight given).

    Parameters
    ----------
    G : (m, d) float
        Overlap gradients.
    W : (d, d) float, optional
        The weight of the generalized eigenproblem ``K x = λ W x``.
    length : float, m, optional
        Given explicitly (must be positive and finite).

    Returns
    -------
    float, m
    """
    if length is not None:
        length = float(length)
        if not (np.isfinite(length) and length > 0):
            raise InvalidInput(f"length scale must be a positive number of metres, got {length}")
        return length
    G = np.asarray(G, dtype=float)
    nt = n_translation(G.shape[1])
    if W is not None:
        W = np.asarray(W, dtype=float)
        tv, tw = np.trace(W[:nt, :nt]), np.trace(W[nt:, nt:])
        if tv > 0 and tw > 0:
            return float(np.sqrt((tw / (W.shape[0] - nt)) / (tv / nt)))
    arm = float(np.sqrt(np.mean(np.sum(G[:, nt:] ** 2, axis=1))))
    # dividing by a round-off "arm" would blow the noise up to O(1)
    return arm if arm > tol.min_arm else 1.0


def scale_diagonal(length: float, dim: int = 6) -> np.ndarray:
    """Diagonal of ``S = diag(I, ℓ I)`` (docs/theory.md §8).

    Parameters
    ----------
    length : float, m
        ℓ.
    dim : int
        3 (planar) or 6 (spatial).

    Returns
    -------
    (dim,) float
        Ones on translations, ℓ (m) on rotations.
    """
    nt = n_translation(dim)
    s = np.ones(dim)
    s[nt:] = float(length)
    return s


def scaling_matrix(length: float, dim: int = 6) -> np.ndarray:
    """``S = diag(I, ℓ I)`` (docs/theory.md §8).

    Parameters
    ----------
    length : float, m
    dim : int
        3 (planar) or 6 (spatial).

    Returns
    -------
    (dim, dim) float
    """
    return np.diag(scale_diagonal(length, dim))


def inverse_scale_diagonal(length: float, dim: int = 6) -> np.ndarray:
    """Diagonal of ``S⁻¹`` (docs/theory.md §8).

    Parameters
    ----------
    length : float, m
    dim : int
        3 (planar) or 6 (spatial).

    Returns
    -------
    (dim,) float
        Ones on translations, 1/ℓ (1/m) on rotations.
    """
    return 1.0 / scale_diagonal(length, dim)


def scaled_wrench(w, length: float) -> np.ndarray:
    """``S⁻¹ w = (F, τ/ℓ)``: a wrench (or equilibrium residual) in newtons throughout (§8).

    Parameters
    ----------
    w : (..., d) float
        Wrenches, (N, N·m), d = 3 or 6.
    length : float, m

    Returns
    -------
    (..., d) float, N
    """
    w = np.asarray(w, dtype=float)
    return w * inverse_scale_diagonal(length, w.shape[-1])


def scaled_weight(k0: float, length: float, dim: int = 6) -> np.ndarray:
    """``W = k0 S²`` (docs/theory.md §8): λ_min(K, W) = λ_min(K̄).

    Parameters
    ----------
    k0 : float, N/m
        Characteristic contact stiffness (e.g. ``E* ℓ``).
    length : float, m
        Characteristic length ℓ.
    dim : int
        3 (planar) or 6 (spatial).

    Returns
    -------
    (dim, dim) float
        Diagonal, N/m on translations and N·m on rotations.
    """
    return float(k0) * np.diag(scale_diagonal(length, dim) ** 2)


def _aligned_basis(U):
    """An orthonormal basis (k, 3) of the span of the rows of U (k, 3), as close to the
    coordinate axes as the span allows: the projections of x, y, z onto the span, longest
    first, Gram–Schmidt orthonormalized (a span containing z gives z exactly)."""
    U = np.asarray(U, dtype=float)
    k = len(U)
    if k == 0:
        return np.zeros((0, 3))
    Q = np.linalg.svd(U, full_matrices=False)[2][:k]          # orthonormal rows, same span
    P = Q.T @ Q                                                # projector onto the span
    cand = sorted(np.eye(3), key=lambda e: -float(np.linalg.norm(P @ e)))
    out: list[np.ndarray] = []
    for e in cand:
        v = P @ e
        for b in out:
            v = v - (b @ v) * b
        nv = float(np.linalg.norm(v))
        if nv > _PURE_REL:
            out.append(v / nv)
        if len(out) == k:
            break
    return np.array(out)


def readable_twists(B, length: float) -> np.ndarray:
    """A basis of a span of twists that a user can read: pure translations first, then
    rotations about coordinate-aligned axes where the span allows (docs/theory.md §1, §8).

    The translations in the span (ω = 0) are split off and aligned with the coordinate axes;
    the rest is recombined so that the rotation vectors are aligned too (x, y, z when it holds
    all three), with their components along the span's translations removed. For the free
    motions of a box pinched between two opposite points this gives "translation along y",
    "translation along z" and "rotation about x through the contacts".

    Parameters
    ----------
    B : (k, d) float
        Rows spanning the motions, as scaled twists (v, ℓω) (e.g. eigenvectors of K̄), d = 6.
    length : float, m
        ℓ of the scaling.

    Returns
    -------
    (k, d) float
        Physical twists (v, ω) (m, rad per unit), each of unit norm in the scaled metric,
        signed so that a rotation's largest ω component (a translation's largest v component)
        is positive (eigenvectors have no sign).
    """
    B = np.asarray(B, dtype=float).reshape(-1, 6)
    k = len(B)
    if k == 0:
        return np.zeros((0, 6))
    B = np.linalg.svd(B, full_matrices=False)[2][:k]           # orthonormal rows, same span
    # c with Σ c_i ω_i = 0: the translations in the span
    _, sv, vt = np.linalg.svd(B[:, 3:].T, full_matrices=True)  # (3, k)
    sv = np.concatenate([sv, np.zeros(k - len(sv))])
    trans = vt[sv <= _PURE_REL] @ B
    rest = vt[sv > _PURE_REL] @ B
    rows = []
    if len(trans):
        rows += [np.concatenate([a, np.zeros(3)]) for a in _aligned_basis(trans[:, :3])]
    if len(rest):
        W = rest[:, 3:]                                         # (j, 3), rank j
        A = _aligned_basis(W)
        # C W = A: the combinations whose ω are the aligned axes (W has full row rank)
        C = np.linalg.lstsq(W.T, A.T, rcond=None)[0].T
        rot = C @ rest
        for t in trans:                                         # drop the free slides
            rot = rot - np.outer(rot @ t, t)
        rows += list(rot)
    out = np.array(rows) * inverse_scale_diagonal(length, 6)
    out /= np.linalg.norm(np.array(rows), axis=1)[:, None]
    # the sign of a rotation by its axis' largest component, of a translation by its own
    w = np.abs(out[:, 3:]) * length
    lead = np.where(w.max(axis=1) > _PURE_REL, 3 + np.argmax(w, axis=1),
                    np.argmax(np.abs(out[:, :3]), axis=1))
    return out * np.sign(out[np.arange(k), lead])[:, None]

