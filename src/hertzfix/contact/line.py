"""Hertz line contact of two cylinders, written as δ = C F (L̄ − ln F) (docs/theory.md §7, Eq. 6).

Loads are per unit length (N/m); the law is used on its monotone branch F < exp(L̄ − 1).
"""

from __future__ import annotations

import numpy as np
from scipy.special import lambertw

from hertzfix.contact._validate import as_finite, as_nonnegative, as_positive
from hertzfix.errors import InvalidInput

__all__ = ["line_overlap", "line_force", "line_stiffness", "line_overlap_limit"]

def _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """C and L̄ of the line law written as δ = C F (L̄ − ln F) (docs/theory.md §7).

    With C_i = (1 − ν_i²)/(π E_i), b = (4 F r_rel/(π E*))^(1/2) and b1 = b at F = 1 N/m,
    2 ln(2ℓ_i/b) = 2 ln(2ℓ_i/b1) − ln F, so δ = Σ C_i F (L_i − ln F) with
    L_i = 2 ln(2ℓ_i/b1) − ν_i/(1 − ν_i); C = Σ C_i, L̄ = Σ C_i L_i / C (F in N/m).
    """
    EA = as_positive(E_A, "E_A")
    EB = as_positive(E_B, "E_B")
    nA = as_finite(nu_A, "nu_A")
    nB = as_finite(nu_B, "nu_B")
    if np.any((nA <= -1) | (nA >= 0.5) | (nB <= -1) | (nB >= 0.5)):
        raise InvalidInput(f"Poisson ratios must be in (-1, 0.5), got nu_A={nu_A!r}, nu_B={nu_B!r}")
    r = as_positive(r_rel, "line-contact relative radius r_rel")
    lA = as_positive(depth_A, "reference depth depth_A")
    lB = as_positive(depth_B, "reference depth depth_B")
    CA = (1.0 - nA**2) / (np.pi * EA)
    CB = (1.0 - nB**2) / (np.pi * EB)
    C = CA + CB                                       # = 1 / (π E*)
    log_b1 = 0.5 * np.log(4.0 * r * C)                # b1 = (4 r_rel / (π E*))^(1/2), m
    LA = 2.0 * (np.log(2.0 * lA) - log_b1) - nA / (1.0 - nA)
    LB = 2.0 * (np.log(2.0 * lB) - log_b1) - nB / (1.0 - nB)
    return C, (CA * LA + CB * LB) / C


def line_overlap(force_per_length, E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """Approach δ = δ_A + δ_B of two cylinders under load F per length (docs/theory.md §7, Eq. 6).

    δ_i = F (1 − ν_i²)/(π E_i) (2 ln(2 ℓ_i / b) − ν_i/(1 − ν_i)), b = (4 F r_rel/(π E*))^(1/2).

    Valid range: the law is used on its monotone branch, dδ/dF > 0, i.e.
    F < F_crit = exp(L̄ − 1) (see :func:`line_overlap_limit`); beyond it b is comparable to the
    reference depths and the formula has no meaning, so InvalidInput is raised.

    Parameters
    ----------
    force_per_length : (n,) float, N/m
        F ≥ 0.
    E_A, E_B : (n,) float, Pa
    nu_A, nu_B : (n,) float, 1
    r_rel : (n,) float, m
        1/r_rel = 1/r_A + 1/r_B (signed), must be > 0.
    depth_A, depth_B : (n,) float, m
        Reference depths ℓ_A, ℓ_B on the contact normal.

    Returns
    -------
    delta : (n,) float, m
    """
    F = as_nonnegative(force_per_length, "line load force_per_length")
    C, L = _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    logF = np.log(np.where(F > 0, F, 1.0))
    if np.any((F > 0) & (logF >= L - 1.0)):
        raise InvalidInput("line load beyond the monotone range of Eq. 6 (F >= exp(Lbar - 1), "
                           "contact half-width comparable to the reference depths)")
    return np.where(F > 0, C * F * (L - logF), 0.0)


def line_overlap_limit(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """End of the valid range of the line law: (F_crit, δ_crit) where dδ/dF = 0 (docs/theory.md §7).

    F_crit = exp(L̄ − 1) N/m and δ_crit = C F_crit; see :func:`line_overlap`.

    Parameters
    ----------
    E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B
        As in :func:`line_overlap`.

    Returns
    -------
    F_crit : (n,) float, N/m
    delta_crit : (n,) float, m
    """
    C, L = _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    F_crit = np.exp(L - 1.0)
    return F_crit, C * F_crit


def line_force(delta, E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """Invert the line law δ = C F (L̄ − ln F) for F (docs/theory.md §7, Eq. 6).

    With y = L̄ − ln F the equation is y − ln y = w, w = ln(C/δ) + L̄, on the monotone branch
    y > 1. Its solution is y = −W₋₁(−e^(−w)) (Lambert W, lower branch), polished by safeguarded
    Newton steps on g(y) = y − ln y − w (g' = 1 − 1/y > 0); then F = δ / (C y).

    Valid range 0 ≤ δ < δ_crit = C exp(L̄ − 1) (:func:`line_overlap_limit`); larger overlaps have
    no solution on the monotone branch and raise InvalidInput.

    Parameters
    ----------
    delta : (n,) float, m
        Approach ≥ 0.
    E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B
        As in :func:`line_overlap`.

    Returns
    -------
    force_per_length : (n,) float, N/m
    """
    d = as_nonnegative(delta, "line-contact overlap delta")
    C, L = _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    d, C, L = np.broadcast_arrays(d, C, L)
    pos = d > 0
    w = np.log(C) + L - np.log(np.where(pos, d, 1.0))
    if np.any(pos & (w <= 1.0)):
        raise InvalidInput("line-contact overlap beyond the monotone range of Eq. 6 "
                           "(delta >= C exp(Lbar - 1)): no force gives it")
    w = np.where(pos, w, 2.0)
    y = np.real(-lambertw(-np.exp(-w), k=-1))
    y = np.where(np.isfinite(y) & (y > 1.0), y, w + np.log(w))
    for _ in range(3):
        step = (y - np.log(y) - w) / (1.0 - 1.0 / y)
        y_new = y - step
        y = np.where(y_new > 1.0, y_new, 0.5 * (y + 1.0))
    return np.where(pos, d / (C * y), 0.0)


def line_stiffness(delta, E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """Line-contact stiffness f'(δ) = 1 / (dδ/dF) (docs/theory.md §7).

    dδ/dF = Σ_i (1 − ν_i²)/(π E_i) (2 ln(2ℓ_i/b) − ν_i/(1 − ν_i) − 1) = C (L̄ − ln F − 1).

    Parameters
    ----------
    delta : (n,) float, m
    E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B
        As in :func:`line_overlap`.

    Returns
    -------
    k : (n,) float, N/m per m of length (Pa); 0 at δ = 0.
    """
    F = line_force(delta, E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    C, L = _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    pos = F > 0
    dd_dF = C * (L - np.log(np.where(pos, F, 1.0)) - 1.0)
    return np.where(pos, 1.0 / np.where(pos, dd_dF, 1.0), 0.0)
