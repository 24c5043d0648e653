"""The contact ellipse: eccentricity from the relative radii (Eq. 2) and the β coefficients.

docs/theory.md §6. Eq. 2 and the β coefficients are written with the complete elliptic integrals
K(e), E(e). The differences K − E and (1 − e²)⁻¹E − K cancel catastrophically as e → 0, so they
are evaluated through Carlson's symmetric integral R_D (DLMF 19.25.1), which has no cancellation
anywhere:

    K − E              = (m/3) R_D(0, m1, 1)
    (1 − e²)⁻¹E − K    = (m/3) R_D(0, 1, m1)          with m = e², m1 = 1 − e² = (b/a)²

Near e → 1 the complementary parameter ``m1`` is the accurate variable (1 − e² computed from e
loses digits), so the functions that need it accept ``m1`` and
:class:`~hertzfix.contact.point.PointContact` carries it. Below ``tol.e_series`` the documented
series
limits are used (they agree with the closed forms to ~1e-16 there; the tests check the continuity).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ellipe, ellipkm1, elliprd, expit, logit

from hertzfix.contact._validate import as_finite
from hertzfix.errors import InvalidInput
from hertzfix.tol import tol

__all__ = ["eq2_ratio", "elliptic_parameters", "eccentricity", "beta_coefficients"]

# Largest ratio r_rel1/r_rel2 accepted: b/a = sqrt(m1) must stay a normal double (m1 ≥ 1e-300).
_RATIO_MAX = 1e295
# Below this ratio − 1 the inverse series of Eq. 2 (error ~ (ratio − 1)^4 relative) replaces the
# bisection, whose m is only good to ~1e-16 absolute because Eq. 2 depends on m through m1 = 1 − m.
_RATIO_SERIES = 1e-5
# Safeguarded Newton on Eq. 2 converges in ~5 steps from the 2/3 rule; bisection fallbacks
# (each halves the bracket of width ~700) need at most ~60 more.
_NEWTON_MAX = 100

# --------------------------------------------------------------------------------------------
# Eccentricity (Eq. 2)
# --------------------------------------------------------------------------------------------

def eq2_ratio(m1):
    """Left side of Eq. 2, ``[(1 − e²)⁻¹E(e) − K(e)] / [K(e) − E(e)]``, as a function of m1.

    Evaluated as R_D(0, 1, m1) / R_D(0, m1, 1) (DLMF 19.25.1), exact and cancellation-free;
    it equals 1 at m1 = 1 (e = 0) and grows like 1/(m1 ln(4/sqrt(m1))) as m1 → 0.

    Parameters
    ----------
    m1 : (n,) float, 1
        Complementary parameter 1 − e² = (b/a)², in (0, 1].

    Returns
    -------
    ratio : (n,) float, 1
        r_rel1 / r_rel2 (docs/theory.md §6, Eq. 2).
    """
    m1 = np.asarray(m1, dtype=float)
    return elliprd(0.0, 1.0, m1) / elliprd(0.0, m1, 1.0)


def elliptic_parameters(ratio):
    """Solve Eq. 2 exactly for the parameter m = e² and its complement m1 = 1 − e² = (b/a)².

    Vectorized safeguarded Newton iteration on s = logit(m) = ln(m/m1), started from the 2/3
    rule and kept inside the bracket [logit(1e-6), logit(1 − 1e-300)] (bisection when a step
    leaves it). In s an absolute step resolves both m (small) and m1 (small) to full relative
    precision; the residual g(s) = ln R_D(0,1,m1) − ln R_D(0,m1,1) − ln(ratio) increases
    monotonically in s and is evaluated without cancellation, so the root is exact to rounding.
    For ratio − 1 < 1e-5 the inverse series m = (4/3)u − (14/9)u² + (31/18)u³, u = ratio − 1
    (from ratio = 1 + 3m/4 + 21m²/32 + 309m³/512) is used instead.

    Parameters
    ----------
    ratio : (n,) float, 1
        r_rel1 / r_rel2 ≥ 1, up to 1e295.

    Returns
    -------
    m, m1 : (n,) float, 1
        e² and 1 − e²; both exact (m = 0, m1 = 1) at ratio 1.
    """
    ratio = as_finite(ratio, "ratio r_rel1/r_rel2")
    if np.any(ratio < 1.0):
        raise InvalidInput(f"ratio r_rel1/r_rel2 must be >= 1, got {ratio!r}")
    if np.any(ratio > _RATIO_MAX):
        raise InvalidInput(f"ratio r_rel1/r_rel2 must be <= {_RATIO_MAX:g}, got {ratio!r}")
    u = ratio - 1.0
    log_ratio = np.log(ratio)
    lo = np.full(ratio.shape, logit(1e-6))          # eq2_ratio there: 1 + 7.5e-7 < 1 + 1e-5
    hi = np.full(ratio.shape, -np.log(1e-300))      # m1 = 1e-300: ratio ≈ 3e297 > _RATIO_MAX
    # start from the 2/3 rule, m1 ≈ ratio^(-4/3): s = ln(m/m1)
    x = 4.0 / 3.0 * np.clip(log_ratio, 1e-300, 30.0)
    s = np.clip(np.where(log_ratio > 30.0, 4.0 / 3.0 * log_ratio, np.log(np.expm1(x))), lo, hi)
    for _ in range(_NEWTON_MAX):
        m, m1 = expit(s), expit(-s)
        rd_b = elliprd(0.0, 1.0, m1)
        rd_a = elliprd(0.0, m1, 1.0)
        g = np.log(rd_b) - np.log(rd_a) - log_ratio
        lo = np.where(g < 0, s, lo)
        hi = np.where(g > 0, s, hi)
        # dg/ds from dK/dm = (E − m1 K)/(2 m m1), dE/dm = (E − K)/(2 m), dm/ds = m m1
        E = ellipe(m)
        dg = 3.0 * (E / m1 - 0.5 * ellipkm1(m1)) / rd_b - 1.5 * E / rd_a
        with np.errstate(divide="ignore", invalid="ignore"):
            s_new = s - g / dg
        outside = ~((s_new > lo) & (s_new < hi))    # also catches NaN: bisect instead
        s_new = np.where(outside, 0.5 * (lo + hi), s_new)
        s_new = np.where(g == 0, s, s_new)
        converged = np.abs(s_new - s) <= 4e-16 * np.maximum(1.0, np.abs(s))
        s = s_new
        if np.all(converged | (u < _RATIO_SERIES)):
            break
    m = expit(s)
    m1 = expit(-s)
    small = u < _RATIO_SERIES
    us = np.minimum(u, _RATIO_SERIES)
    m_series = us * (4.0 / 3.0 + us * (-14.0 / 9.0 + us * (31.0 / 18.0)))
    m = np.where(small, m_series, m)
    m1 = np.where(small, 1.0 - m_series, m1)
    return m, m1


def eccentricity(ratio, exact=True):
    """Eccentricity e = sqrt(1 − (b/a)²) of the contact ellipse from r_rel1/r_rel2 (Eq. 2).

    Parameters
    ----------
    ratio : (n,) float, 1
        r_rel1 / r_rel2 ≥ 1.
    exact : bool
        True: solve Eq. 2 (see :func:`elliptic_parameters`). False: the approximation
        a/b = ratio^(2/3), i.e. e = sqrt(1 − ratio^(−4/3)) (docs/theory.md §6, moderate e).

    Returns
    -------
    e : (n,) float, 1
        In [0, 1); exactly 0 at ratio 1.
    """
    if exact:
        m, _ = elliptic_parameters(ratio)
        return np.sqrt(m)
    ratio = as_finite(ratio, "ratio r_rel1/r_rel2")
    if np.any(ratio < 1.0):
        raise InvalidInput(f"ratio r_rel1/r_rel2 must be >= 1, got {ratio!r}")
    return np.sqrt(-np.expm1(-4.0 / 3.0 * np.log(ratio)))


# --------------------------------------------------------------------------------------------
# β coefficients (docs/theory.md §6)
# --------------------------------------------------------------------------------------------

def beta_coefficients(e, m1=None):
    """The Hertz coefficients β1, β2, β3 of docs/theory.md §6 (all → 1 as e → 0).

    With Φ = (K − E)((1 − e²)⁻¹E − K) = (m²/9) R_D(0, m1, 1) R_D(0, 1, m1):

        β3 = sqrt(2) (1 − e²)^(1/4) Φ^(1/4) / (e K^(1/2))
           = sqrt(2/3) m1^(1/4) (R_D(0, m1, 1) R_D(0, 1, m1))^(1/4) / K^(1/2)
        β1 = π β3 / (2 m1^(1/4) K),     β2 = π / (2 β3 m1^(1/4) K)

    For e < tol.e_series the series β3 = 1 − m²/256 − m³/256, β1 = 1 + 3m²/256 + 3m³/256,
    β2 = 1 + 5m²/256 + 5m³/256 (m = e², derived from the series of K and E in m; the linear
    terms cancel) is used.

    Parameters
    ----------
    e : (n,) float, 1
        Eccentricity in [0, 1).
    m1 : (n,) float, 1, optional
        1 − e², if known more accurately than from e (e near 1; see :func:`elliptic_parameters`).

    Returns
    -------
    beta1, beta2, beta3 : (n,) float, 1
    """
    e = as_finite(e, "eccentricity e")
    if np.any((e < 0) | (e >= 1)):
        raise InvalidInput(f"eccentricity e must be in [0, 1), got {e!r}")
    m = e * e
    m1 = (1.0 - m) if m1 is None else as_finite(m1, "complementary parameter m1")
    if np.any((m1 <= 0) | (m1 > 1)):
        raise InvalidInput(f"complementary parameter m1 = 1 - e^2 must be in (0, 1], got {m1!r}")
    rd_a = elliprd(0.0, m1, 1.0)
    rd_b = elliprd(0.0, 1.0, m1)
    K = ellipkm1(m1)                                  # K(m) with m = 1 − m1, accurate as m1 → 0
    q = m1 ** 0.25
    beta3 = np.sqrt(2.0 / 3.0) * q * (rd_a * rd_b) ** 0.25 / np.sqrt(K)
    beta1 = np.pi * beta3 / (2.0 * q * K)
    beta2 = np.pi / (2.0 * beta3 * q * K)
    series = e < tol.e_series
    m2 = m * m
    beta1 = np.where(series, 1.0 + 3.0 / 256.0 * m2 * (1.0 + m), beta1)
    beta2 = np.where(series, 1.0 + 5.0 / 256.0 * m2 * (1.0 + m), beta2)
    beta3 = np.where(series, 1.0 - 1.0 / 256.0 * m2 * (1.0 + m), beta3)
    return beta1, beta2, beta3
