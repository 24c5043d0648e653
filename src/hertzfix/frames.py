"""Twist coordinates and their scaling: S = diag(I, ℓ I) and the length ℓ (docs/theory.md §1, §8).

A twist of dimension ``d`` is ``(v, ω)``, translation first: ``d = 6`` in space, ``d = 3`` in the
plane (``(v_x, v_y, ω_z)``); a wrench ``(F, τ)`` is ordered the same way. Translations and
rotations are made commensurate with a length ℓ: the scaled twist is ``S ξ = (v, ℓ ω)``, the
scaled wrench ``S⁻¹ w = (F, τ/ℓ)``, the scaled stiffness ``K̄ = S⁻¹ K S⁻¹ / k0`` (§8). This module
is the one home of S: the stiffness, the preload programs and the load cases all use it.
"""

from __future__ import annotations

import numpy as np

from .errors import InvalidInput
from .tol import tol

__all__ = ["n_translation", "as_gradients", "length_scale", "scale_diagonal",
           "scaling_matrix", "inverse_scale_diagonal", "scaled_wrench", "scaled_weight"]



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
