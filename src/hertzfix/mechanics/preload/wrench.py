"""Contact wrenches and forces: the grasp matrix, the equilibrium residual, the force bounds.

docs/theory.md §1, §2: contact i has the overlap gradient ``g_i = ∇δ_i = −(n_i; ρ_i × n_i)``
(Eq. 9); ``G`` is ``(m, d)`` with these rows; normal forces ``f`` are ``(m,)`` in N, every
``f_i > 0``; equilibrium is ``Gᵀ f = 0``.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.mechanics.frames import as_gradients, inverse_scale_diagonal, length_scale

__all__ = ["grasp_matrix", "equilibrium_residual", "force_bounds"]


def grasp_matrix(gradients) -> np.ndarray:
    """Grasp (wrench) matrix of frictionless contacts.

    The wrench of contact i on the part is ``f_i (n_i; ρ_i × n_i) = −f_i g_i`` (docs/theory.md §1:
    the
    finger pushes the part along +n_i), so the total contact wrench is ``W f = −Gᵀ f`` and
    equilibrium without external load is ``W f = 0``.

    Parameters
    ----------
    gradients : (m, d) float, rows ``g_i = ∇δ_i`` (translation part dimensionless, rotation part m)

    Returns
    -------
    W : (d, m) float, column i the unit wrench (N per N; torque rows in N·m per N) of contact i.
    """
    G = as_gradients(gradients)
    return -G.T


def equilibrium_residual(G, f, length=None) -> float:
    """Relative equilibrium residual ``‖S⁻¹ Gᵀ f‖ / Σ f`` (dimensionless, cf. tol.equilibrium_rel).

    Torque rows are divided by the length scale so that force and torque residuals are comparable
    (docs/theory.md §2, §8).

    Parameters
    ----------
    G : (m, d) float
        Overlap gradients.
    f : (m,) float, N
    length : float, m, optional
        Default :func:`hertzfix.mechanics.frames.length_scale` of ``G``.

    Returns
    -------
    float
    """
    G = as_gradients(G)
    f = np.asarray(f, dtype=float)
    ell = length_scale(G, length=length)
    r = (G.T @ f) * inverse_scale_diagonal(ell, G.shape[1])
    return float(np.linalg.norm(r) / max(np.sum(np.abs(f)), np.finfo(float).tiny))

def force_bounds(m, f_min, f_max):
    """Per-contact force bounds from scalars or arrays.

    Parameters
    ----------
    m : int
        Number of contacts.
    f_min : float or (m,) float, N
        Positive and finite.
    f_max : float or (m,) float, N, optional
        Positive, not below f_min; None: no upper bound.

    Returns
    -------
    lo, hi : (m,) float, N
        ``hi`` is inf without ``f_max``.

    Raises
    ------
    InvalidInput
        A non-positive f_min or f_max, or f_max < f_min (naming the contact).
    """
    lo = np.broadcast_to(np.asarray(f_min, dtype=float), (m,)).copy()
    if np.any(~np.isfinite(lo)) or np.any(lo <= 0):
        raise InvalidInput(f"f_min must be positive and finite (N), got {f_min}")
    if f_max is None:
        hi = np.full(m, np.inf)
    else:
        hi = np.broadcast_to(np.asarray(f_max, dtype=float), (m,)).copy()
        if np.any(np.isnan(hi)) or np.any(hi <= 0):
            raise InvalidInput(f"f_max must be positive (N), got {f_max}")
        bad = np.flatnonzero(hi < lo)
        if bad.size:
            i = int(bad[0])
            raise InvalidInput(
                f"contact {i}: f_max = {hi[i]:.6g} N is below f_min = {lo[i]:.6g} N"
            )
    return lo, hi
