"""Surface geometry at a contact: tangent planes, Weingarten maps, the imaginary finger.

Array convention (trimesh's habit, stated once): a batch of m contacts is stored in rows —
normals (m, 3), principal curvatures (m, 2), principal directions (m, 2, 3), 3x3 tangent-plane
maps (m, 3, 3). Every function broadcasts over leading axes. Units: lengths in m, curvatures in
1/m. Normals point INTO the part; a curvature is positive where that body is convex (docs/theory.md
§1,
§3). Weingarten maps are 3x3 symmetric matrices acting on T = n⊥ and zero along n.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import ConformingContact, InvalidInput
from hertzfix.tol import tol

__all__ = [
    "skew",
    "tangent_basis",
    "weingarten",
    "sphere_weingarten",
    "cylinder_weingarten",
    "tangent_pseudo_inverse",
    "classify_contacts",
    "shrunk_weingarten",
    "tangent_inverse",
    "tangent_eigen",
    "relative_curvature",
]


def skew(x):
    """The skew matrix x^ with x^ y = x × y (docs/theory.md §1).

    Parameters
    ----------
    x : (..., 3) float

    Returns
    -------
    (..., 3, 3) float
    """
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -x[..., 2], x[..., 1]
    out[..., 1, 0], out[..., 1, 2] = x[..., 2], -x[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -x[..., 1], x[..., 0]
    return out


def tangent_basis(n):
    """An orthonormal basis (t1, t2) of the tangent plane n⊥, right-handed with n.

    Parameters
    ----------
    n : (..., 3) float
        Unit normals.

    Returns
    -------
    (..., 2, 3) float
        Rows t1, t2 with t1 × t2 = n.
    """
    n = np.asarray(n, dtype=float)
    # Cross with the coordinate axis least aligned with n: |n × e| >= sqrt(2/3), never degenerate.
    axis = np.argmin(np.abs(n), axis=-1)
    e = np.zeros_like(n)
    np.put_along_axis(e, axis[..., None], 1.0, axis=-1)
    t1 = np.cross(n, e)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([t1, t2], axis=-2)


def weingarten(curvatures, directions):
    """Weingarten map L = Σ_k κ_k d_k d_kᵀ (docs/theory.md §3).

    Parameters
    ----------
    curvatures : (..., 2) float, 1/m
        Principal curvatures, + where the body is convex.
    directions : (..., 2, 3) float
        Unit principal directions, ⟂ n and to each other.

    Returns
    -------
    (..., 3, 3) float, 1/m
    """
    k = np.asarray(curvatures, dtype=float)
    d = np.asarray(directions, dtype=float)
    return np.einsum("...k,...ki,...kj->...ij", k, d, d)


def sphere_weingarten(radius, n):
    """Weingarten map of a sphere of radius r at a point with normal n: (1/r)(I − n nᵀ) (§3).

    Parameters
    ----------
    radius : (...) float, m
        > 0; ``inf`` gives a flat tip.
    n : (..., 3) float
        Unit normal.

    Returns
    -------
    (..., 3, 3) float, 1/m
    """
    n = np.asarray(n, dtype=float)
    kappa = 1.0 / np.asarray(radius, dtype=float)
    proj = np.eye(3) - n[..., :, None] * n[..., None, :]
    return kappa[..., None, None] * proj


def cylinder_weingarten(radius, axis, n):
    """Weingarten map of a cylinder of radius r with unit axis t at a point with normal n ⟂ t (§3).

    L = (1/r) u uᵀ with u = n × t, the direction across the cylinder (curvature 0 along t).

    Parameters
    ----------
    radius : (...) float, m
    axis : (..., 3) float
        Unit, ⟂ n.
    n : (..., 3) float
        Unit normal.

    Returns
    -------
    (..., 3, 3) float, 1/m
    """
    u = np.cross(np.asarray(n, dtype=float), np.asarray(axis, dtype=float))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    kappa = 1.0 / np.asarray(radius, dtype=float)
    return kappa[..., None, None] * u[..., :, None] * u[..., None, :]


def shrunk_weingarten(L, delta0):
    """Weingarten map of the imaginary finger Ã: the finger shrunk uniformly by δ0 (§3).

    Each principal curvature κ becomes κ / (1 − δ0 κ), i.e. L_Ã = L (I − δ0 L)⁻¹ (L and
    (I − δ0 L)⁻¹ commute; along n, L is zero and the factor is 1). docs/theory.md §3.

    Parameters
    ----------
    L : (..., 3, 3) float, 1/m
        The finger's map.
    delta0 : (...) float, m
        Preload overlap, with δ0 κ < 1 for every curvature.

    Returns
    -------
    L_tilde : (..., 3, 3) float, 1/m
    """
    L = np.asarray(L, dtype=float)
    d = np.asarray(delta0, dtype=float)[..., None, None]
    return L @ np.linalg.inv(np.eye(3) - d * L)


def tangent_inverse(L, n):
    """Inverse on T of a tangent-plane map: the 2x2 inverse embedded in 3x3, zero along n (§3).

    Since L n = 0 and L is symmetric, (L + n nᵀ)⁻¹ = L_T⁻¹ + n nᵀ.

    Parameters
    ----------
    L : (..., 3, 3) float
        Symmetric, zero along n, invertible on T.
    n : (..., 3) float
        Unit normal.

    Returns
    -------
    (..., 3, 3) float
    """
    n = np.asarray(n, dtype=float)
    nn = n[..., :, None] * n[..., None, :]
    return np.linalg.inv(np.asarray(L, dtype=float) + nn) - nn


def tangent_pseudo_inverse(L, n, rel=None):
    """Pseudo-inverse on T of a map singular along one tangent direction (a line contact, §7).

    Σ_k 1/κ_k d_k d_kᵀ over the eigenvalues κ_k of L on T above ``rel`` times the largest; the
    singular direction is dropped.

    Parameters
    ----------
    L : (..., 3, 3) float
        Symmetric, zero along n.
    n : (..., 3) float
        Unit normal.
    rel : float, optional
        Default tol.pd_rel.

    Returns
    -------
    (..., 3, 3) float
    """
    rel = tol.pd_rel if rel is None else rel
    w, d = tangent_eigen(L, n)
    big = np.abs(w).max(axis=-1, keepdims=True)
    inv = np.where(np.abs(w) > rel * big, 1.0 / np.where(w == 0, 1.0, w), 0.0)
    return np.einsum("...k,...ki,...kj->...ij", inv, d, d)


def classify_contacts(L_finger, L_part, n, labels=None):
    """Point or line contact, from the relative curvature L_rel = L_finger + L_part on T (§3, §7).

    - both principal relative curvatures > 0: a Hertz point contact ("point");
    - one ≈ 0 (within tol.pd_rel of the largest curvature involved), the other > 0: a line
      contact along the singular direction ("line", Eq. 6);
    - both ≈ 0 (flat on flat, equal radii): conforming, ConformingContact;
    - one < 0: the finger is flatter than a concave face: the bodies touch away from this point
      (at the rim), neither a point nor a line contact here, ConformingContact with that message.

    Parameters
    ----------
    L_finger, L_part : (m, 3, 3) float, 1/m
    n : (m, 3) float
        Unit normals into the part.
    labels : sequence of str, optional
        m names for the messages ("contact 3").

    Returns
    -------
    kinds : (m,) str
        "point" or "line".
    line_directions : (m, 3) float
        Unit, along the line (zero rows for point contacts).
    curvatures : (m, 2) float, 1/m
        Principal relative curvatures, ascending.

    Raises
    ------
    ConformingContact
        Naming the contact.
    """
    L_rel = np.asarray(L_finger, dtype=float) + np.asarray(L_part, dtype=float)
    values, directions = tangent_eigen(L_rel, n)
    values, directions = np.atleast_2d(values), np.atleast_3d(directions).reshape(-1, 2, 3)
    scale = np.maximum(np.abs(np.asarray(L_finger)).max(axis=(-1, -2)),
                       np.abs(np.asarray(L_part)).max(axis=(-1, -2))).reshape(-1)
    eps = tol.pd_rel * scale
    kinds, lines = [], np.zeros((len(values), 3))
    for i, (k, e) in enumerate(zip(values, eps, strict=True)):
        name = labels[i] if labels is not None else f"contact {i}"
        if not np.all(np.isfinite(k)):
            raise InvalidInput(f"{name}: relative curvature is not finite")
        if k[0] < -e:
            raise ConformingContact(
                f"{name}: the finger is flatter than the part's concave face (principal relative "
                f"curvatures {k[0]:.6g}, {k[1]:.6g} 1/m): the bodies touch away from this point, "
                "at the rim, so this is neither a point nor a line contact; use a finger more "
                "curved than the face")
        if k[1] <= e:
            raise ConformingContact(
                f"{name}: conforming contact (relative curvature zero in every direction, e.g. "
                "flat on flat or equal radii): Hertz theory does not apply; use a curved finger")
        if k[0] <= e:
            kinds.append("line")
            lines[i] = directions[i, 0]
        else:
            kinds.append("point")
    return np.array(kinds), lines, values


def tangent_eigen(L, n):
    """Eigen-decomposition of a tangent-plane map on T.

    Parameters
    ----------
    L : (..., 3, 3) float
        Symmetric, zero along n.
    n : (..., 3) float
        Unit normal.

    Returns
    -------
    values : (..., 2) float
        Ascending.
    directions : (..., 2, 3) float
        Rows, unit, in T.
    """
    basis = tangent_basis(n)                                # (..., 2, 3)
    L2 = basis @ np.asarray(L, dtype=float) @ np.swapaxes(basis, -1, -2)
    values, vecs = np.linalg.eigh(L2)                       # columns of vecs
    directions = np.swapaxes(vecs, -1, -2) @ basis
    return values, directions


def relative_curvature(L_finger, L_part, n, labels=None):
    """Relative curvature L_rel = L_finger + L_part on T, checked positive definite (§3).

    docs/theory.md §3. An eigenvalue of L_rel on T not positive beyond tol.pd_rel times the
    largest curvature involved is a conforming or interpenetrating contact.

    Parameters
    ----------
    L_finger, L_part : (m, 3, 3) float, 1/m
    n : (m, 3) float
        Unit normals into the part.
    labels : sequence of str, optional
        m names used in the error message ("contact 3").

    Returns
    -------
    L_rel : (m, 3, 3) float, 1/m
    L_rel_inv : (m, 3, 3) float, m
        Its inverse on T.
    curvatures : (m, 2) float, 1/m
        Ascending.
    directions : (m, 2, 3) float
        Unit principal directions.

    Raises
    ------
    ConformingContact
        Naming the contact.
    """
    L_rel = np.asarray(L_finger, dtype=float) + np.asarray(L_part, dtype=float)
    values, directions = tangent_eigen(L_rel, n)
    scale = np.maximum(np.abs(np.asarray(L_finger)).max(axis=(-1, -2)),
                       np.abs(np.asarray(L_part)).max(axis=(-1, -2)))
    bad = values[..., 0] <= tol.pd_rel * scale
    if np.any(bad):
        i = int(np.flatnonzero(np.atleast_1d(bad))[0])
        name = labels[i] if labels is not None else f"contact {i}"
        kv = np.atleast_2d(values)[i]
        raise ConformingContact(
            f"{name}: relative curvature is not positive definite (principal relative curvatures "
            f"{kv[0]:.6g}, {kv[1]:.6g} 1/m): the contact is conforming or interpenetrating and "
            "Hertz theory does not apply; use a finger more curved than the part's face")
    if not np.all(np.isfinite(values)):
        raise InvalidInput("relative curvature is not finite")
    return L_rel, tangent_inverse(L_rel, n), values, directions
