"""Frame-invariant quality of a held part (docs/theory.md §10).

λ_min(K) mixes N/m with N·m/rad and depends on the origin; the generalized eigenvalues of
K x = λ M x, with M the 6x6 spatial inertia about the same origin, do not: λ_i = ω_i², the
squared natural angular frequencies of the part on its compliant contacts. Batched over leading
axes. SI units.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.geometry.surface import skew
from hertzfix.geometry.types import radius_of_gyration

__all__ = [
    "spatial_inertia",
    "generalized_eigenvalues",
    "natural_frequencies",
    "natural_frequencies_about_com",
    "radius_of_gyration",
    "characteristic_length",
    "adjoint",
]


def spatial_inertia(mass, center_of_mass, inertia_com):
    """M = [[m I, −m c^], [m c^, I_o]], I_o = I_c + m(|c|² I − c cᵀ) (docs/theory.md §10).

    Parameters
    ----------
    mass : float, kg
    center_of_mass : (3,) float, m
        Relative to the reference origin.
    inertia_com : (3, 3) float, kg·m²
        About the centre of mass.

    Returns
    -------
    (6, 6) float
        Translation first.
    """
    c = np.asarray(center_of_mass, dtype=float)
    m = float(mass)
    C = skew(c)
    I_o = np.asarray(inertia_com, dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.block([[m * np.eye(3), -m * C], [m * C, I_o]])


def generalized_eigenvalues(K, M):
    """Eigenvalues λ of K x = λ M x, ascending, via the Cholesky factor of M (docs/theory.md §10).

    Parameters
    ----------
    K : (..., d, d) float
        Symmetric, N/m etc.
    M : (d, d) or (..., d, d) float
        SPD.

    Returns
    -------
    (..., d) float, 1/s²
    """
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(M))):
        raise InvalidInput("the stiffness or the mass matrix is not finite: an input is out of "
                           "range for its unit (SI: m, N, kg, kg·m²)")
    L = np.linalg.cholesky(np.asarray(M, dtype=float))
    Li = np.linalg.inv(L)
    A = Li @ np.asarray(K, dtype=float) @ np.swapaxes(Li, -1, -2)
    return np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))


def natural_frequencies(K, M):
    """Natural frequencies f_i = sqrt(λ_i)/2π of ``K x = λ M x``, ascending (docs/theory.md §10).

    An unstable mode (λ < 0) is reported as −sqrt(−λ)/2π so that the sign survives.

    Parameters
    ----------
    K : (..., d, d) float
        Stiffness (N/m, N, N·m blocks).
    M : (..., d, d) float
        Spatial inertia (kg, kg·m, kg·m² blocks), SPD.

    Returns
    -------
    (..., d) float, Hz
    """
    lam = generalized_eigenvalues(K, M)
    return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)


def natural_frequencies_about_com(K, mass, com_offset, inertia_com):
    """Natural frequencies (Hz) with K x = λ M x solved in the centre-of-mass frame (§10).

    The eigenvalues do not depend on the reference point (K and M transform by the same
    congruence, docs/theory.md §10), but M about a far-away origin is badly conditioned; about the
    centre of mass it is block diagonal, diag(m I, I_c). K is moved there with
    K_c = Adᵀ K Ad, Ad = adjoint(I, c − o) (exact at equilibrium, where K is a tensor).

    Parameters
    ----------
    K : (..., 6, 6) float
        About the origin o.
    mass : float, kg
    com_offset : (3,) float, m
        c − o.
    inertia_com : (3, 3) float, kg·m²

    Returns
    -------
    (..., 6) float, Hz
        Ascending (unstable modes negative, as in :func:`natural_frequencies`).
    """
    Ad = adjoint(np.eye(3), np.asarray(com_offset, dtype=float))
    Kc = Ad.T @ np.asarray(K, dtype=float) @ Ad
    Mc = spatial_inertia(mass, np.zeros(3), inertia_com)
    return natural_frequencies(Kc, Mc)


def characteristic_length(points, mass_properties=None):
    """The length ℓ of the scaled K̄ (docs/theory.md §8).

    Parameters
    ----------
    points : (m, 3) float, m
        Contact points.
    mass_properties : MassProperties or None

    Returns
    -------
    float, m
        The radius of gyration when mass properties are known, else the RMS distance of the
        contact points from their centroid.
    """
    if mass_properties is not None:
        return radius_of_gyration(mass_properties.mass, mass_properties.inertia)
    p = np.asarray(points, dtype=float)
    ell = float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))
    if ell <= 0:
        ell = float(np.max(np.linalg.norm(p, axis=1))) or 1.0
    return ell


def adjoint(R, t):
    """Twist transformation for a change of reference frame, so that K' = Adᵀ K Ad (§10).

    The new frame has its origin at o' = o + t (t in the old axes) and axes rotated so that new
    components = R · old components. A twist (v', ω') about o' in the new axes is, about o in the
    old axes, v = Rᵀ v' + t × (Rᵀ ω'), ω = Rᵀ ω', i.e. ξ_old = Ad ξ_new with
    Ad = [[Rᵀ, t^ Rᵀ], [0, Rᵀ]]. Stiffness (a quadratic form on twists) and spatial inertia both
    transform as X' = Adᵀ X Ad, which leaves the eigenvalues of K x = λ M x unchanged.

    Parameters
    ----------
    R : (3, 3) float
        Rotation.
    t : (3,) float, m

    Returns
    -------
    (6, 6) float
    """
    R = np.asarray(R, dtype=float)
    Rt = R.T
    T = skew(np.asarray(t, dtype=float))
    return np.block([[Rt, T @ Rt], [np.zeros((3, 3)), Rt]])
