"""Twist coordinates and their scaling: S = diag(I, ℓ I) and the length ℓ (docs/theory.md §1, §8).

A twist of dimension ``d`` is ``(v, ω)``, translation first: ``d = 6`` in space, ``d = 3`` in the
plane (``(v_x, v_y, ω_z)``). Every program is solved in scaled coordinates, torque rows divided by
``ℓ`` (``G S⁻¹``), so the solvers see O(1) numbers whatever the units of the part.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInput

__all__ = ["MIN_ARM", "n_translation", "as_gradients", "length_scale", "scale_vector",
           "scaled_weight"]

#: Lever arms (m) below this are round-off (normals through the origin), see :func:`length_scale`.
MIN_ARM = 1e-9

def n_translation(dim: int) -> int:
    """Number of translation coordinates of a twist of dimension ``dim`` (3 planar, 6 spatial)."""
    if dim == 6:
        return 3
    if dim == 3:
        return 2
    raise InvalidInput(f"twist dimension must be 3 (planar) or 6 (spatial), got {dim}")


def as_gradients(G) -> np.ndarray:
    G = np.asarray(G, dtype=float)
    """``G`` as a finite (m, 3) or (m, 6) float array of overlap gradients (m >= 1)."""
    if G.ndim != 2 or G.shape[0] < 1:
        raise InvalidInput(f"gradients must be an (m, 3) or (m, 6) array, got shape {G.shape}")
    n_translation(G.shape[1])
    if not np.all(np.isfinite(G)):
        raise InvalidInput("gradients must be finite")
    return G


def length_scale(G, W=None, length=None) -> float:
    """Length ``ℓ`` (m) used to mix translations and rotations (docs/theory.md §8, ``S = diag(I, ℓ
    I)``).

    ``length`` if given; else the radius of gyration ``sqrt(tr W_ωω / tr W_vv)`` of the weight
    ``W`` (exactly ``ℓ`` for ``W = k0 S²``); else the RMS lever arm ``‖ρ_i × n_i‖`` of the torque
    rows of ``G``; else 1 m (all normals through the origin — RMS arm below ``MIN_ARM`` — and no
    weight given).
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
    # Normals through the origin leave torque rows of round-off size (~1e-19 m): dividing by
    # such an "arm" would blow the noise up to O(1). A nanometre is below any real lever arm.
    return arm if arm > MIN_ARM else 1.0


def scale_vector(dim: int, length: float) -> np.ndarray:
    """Diagonal of ``S⁻¹``: ones on translations, ``1/ℓ`` on rotations."""
    nt = n_translation(dim)
    s = np.ones(dim)
    s[nt:] = 1.0 / length
    return s

def scaled_weight(k0: float, length: float, dim: int = 6) -> np.ndarray:
    """``W = k0 S²`` with ``S = diag(I, ℓ I)`` (docs/theory.md §8): λ_min(K, W) = λ_min(K̄).

    Parameters
    ----------
    k0 : float, N/m, characteristic contact stiffness (e.g. ``E* ℓ``)
    length : float, m, characteristic length ℓ
    dim : int, 3 (planar) or 6 (spatial)

    Returns
    -------
    (dim, dim) float, diagonal, N/m on translations and N·m on rotations.
    """
    nt = n_translation(dim)
    d = np.ones(dim)
    d[nt:] = length**2
    return float(k0) * np.diag(d)
