"""Contact laws: Hertz point contact, Hertz line contact and the linear-spring baseline.

Every function is a pure, vectorized function of numpy arrays that broadcast against each other:
one entry per contact, ``delta : (n,) float, m``. Scalars work too. SI units throughout (m, N,
Pa; line-contact loads in N/m). Each function names the equation of ``docs/theory.md`` it implements
(and the paper's equation number, Lin, Burdick & Rimon).

Elliptic integrals
------------------
Eq. 2 and the β coefficients of docs/theory.md §6 are written with the complete elliptic integrals
K(e), E(e). The differences K − E and (1 − e²)⁻¹E − K cancel catastrophically as e → 0, so they
are evaluated through Carlson's symmetric integral R_D (DLMF 19.25.1), which has no cancellation
anywhere:

    K − E              = (m/3) R_D(0, m1, 1)
    (1 − e²)⁻¹E − K    = (m/3) R_D(0, 1, m1)          with m = e², m1 = 1 − e² = (b/a)²

Near e → 1 the complementary parameter ``m1`` is the accurate variable (1 − e² computed from e
loses digits), so the functions that need it accept ``m1`` and :class:`PointContact` carries it.
Below ``tol.e_series`` the documented series limits are used (they agree with the closed forms to
~1e-16 there; the tests check the continuity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipe, ellipkm1, elliprd, expit, lambertw, logit

from .errors import InvalidInput
from .tol import tol

__all__ = [
    "HERTZ_VALID_RATIO",
    "eccentricity",
    "elliptic_parameters",
    "eq2_ratio",
    "beta_coefficients",
    "point_coefficient",
    "point_force",
    "point_stiffness",
    "point_overlap",
    "max_pressure",
    "semi_axes",
    "validity_limited_overlap",
    "stress_limited_overlap",
    "stress_limited_force",
    "PointContact",
    "point_contact",
    "line_overlap",
    "line_force",
    "line_stiffness",
    "line_overlap_limit",
    "linear_force",
    "linear_stiffness",
    "matched_spring_constant",
]

#: Largest contact semi-axis over the smaller relevant radius for which Hertz theory holds
#: (docs/theory.md §6): the half-space approximation neglects terms of order (a/R)², about a
#: percent at 0.1 (Johnson, Contact Mechanics, §4.2).
HERTZ_VALID_RATIO = 0.1

# Largest ratio r_rel1/r_rel2 accepted: b/a = sqrt(m1) must stay a normal double (m1 ≥ 1e-300).
_RATIO_MAX = 1e295
# Below this ratio − 1 the inverse series of Eq. 2 (error ~ (ratio − 1)^4 relative) replaces the
# bisection, whose m is only good to ~1e-16 absolute because Eq. 2 depends on m through m1 = 1 − m.
_RATIO_SERIES = 1e-5
# Safeguarded Newton on Eq. 2 converges in ~5 steps from the 2/3 rule; bisection fallbacks
# (each halves the bracket of width ~700) need at most ~60 more.
_NEWTON_MAX = 100


def _array(x, name: str) -> np.ndarray:
    """``x`` as a float array, refusing non-finite entries (boundary validation)."""
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"{name} must be finite, got {x!r}")
    return a


def _positive(x, name: str) -> np.ndarray:
    a = _array(x, name)
    if np.any(a <= 0):
        raise InvalidInput(f"{name} must be > 0, got {x!r}")
    return a


def _nonnegative(x, name: str) -> np.ndarray:
    a = _array(x, name)
    if np.any(a < 0):
        raise InvalidInput(f"{name} must be >= 0, got {x!r}")
    return a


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
    ratio = _array(ratio, "ratio r_rel1/r_rel2")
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
    ratio = _array(ratio, "ratio r_rel1/r_rel2")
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
    e = _array(e, "eccentricity e")
    if np.any((e < 0) | (e >= 1)):
        raise InvalidInput(f"eccentricity e must be in [0, 1), got {e!r}")
    m = e * e
    m1 = (1.0 - m) if m1 is None else _array(m1, "complementary parameter m1")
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


# --------------------------------------------------------------------------------------------
# Point contact laws (Eq. 3–5)
# --------------------------------------------------------------------------------------------

def point_coefficient(E_star, r_rel, beta1):
    """Hertz coefficient c of F = c δ^(3/2): c = (4/3) β1 E* r_rel^(1/2) (Eq. 3).

    Parameters
    ----------
    E_star : (n,) float, Pa
        Effective modulus.
    r_rel : (n,) float, m
        Geometric-mean relative radius sqrt(r_rel1 r_rel2).
    beta1 : (n,) float, 1

    Returns
    -------
    c : (n,) float, N/m^(3/2)
    """
    return 4.0 / 3.0 * np.asarray(beta1) * np.asarray(E_star) * np.sqrt(r_rel)


def point_force(delta, c):
    """Hertz force F = c δ^(3/2) (Eq. 3); a separated contact (δ ≤ 0) carries no force.

    Parameters
    ----------
    delta : (n,) float, m
        Overlap.
    c : (n,) float, N/m^(3/2)
        From :func:`point_coefficient`.

    Returns
    -------
    F : (n,) float, N
    """
    d = np.maximum(_array(delta, "overlap delta"), 0.0)
    return np.asarray(c) * d * np.sqrt(d)


def point_stiffness(delta, c):
    """Contact stiffness F'(δ) = (3/2) c δ^(1/2) (derivative of Eq. 3); 0 for δ ≤ 0.

    Parameters
    ----------
    delta : (n,) float, m
    c : (n,) float, N/m^(3/2)

    Returns
    -------
    k : (n,) float, N/m
    """
    d = np.maximum(_array(delta, "overlap delta"), 0.0)
    return 1.5 * np.asarray(c) * np.sqrt(d)


def point_overlap(force, c):
    """Inverse of Eq. 3: δ = (F / c)^(2/3).

    Parameters
    ----------
    force : (n,) float, N
        Compressive contact force ≥ 0.
    c : (n,) float, N/m^(3/2)

    Returns
    -------
    delta : (n,) float, m
    """
    f = _nonnegative(force, "contact force")
    return np.cbrt((f / np.asarray(c)) ** 2)


def max_pressure(delta, E_star, r_rel, beta2):
    """Peak contact pressure p_max = (2/π) β2 E* (δ / r_rel)^(1/2) (Eq. 4).

    Parameters
    ----------
    delta : (n,) float, m
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta2 : (n,) float, 1

    Returns
    -------
    p_max : (n,) float, Pa
    """
    d = np.maximum(_array(delta, "overlap delta"), 0.0)
    return 2.0 / np.pi * np.asarray(beta2) * np.asarray(E_star) * np.sqrt(d / np.asarray(r_rel))


def semi_axes(delta, r_rel, e, beta3, m1=None):
    """Semi-axes a ≥ b of the contact ellipse (Eq. 5).

    c = sqrt(ab) = β3 (r_rel δ)^(1/2), a = c (1 − e²)^(−1/4), b = c (1 − e²)^(1/4);
    a lies along the principal direction of r_rel1.

    Parameters
    ----------
    delta : (n,) float, m
    r_rel : (n,) float, m
    e : (n,) float, 1
    beta3 : (n,) float, 1
    m1 : (n,) float, 1, optional
        1 − e² if known more accurately than from e.

    Returns
    -------
    a, b : (n,) float, m
    """
    d = np.maximum(_array(delta, "overlap delta"), 0.0)
    e = np.asarray(e, dtype=float)
    m1 = (1.0 - e * e) if m1 is None else np.asarray(m1, dtype=float)
    cm = np.asarray(beta3) * np.sqrt(np.asarray(r_rel) * d)
    q = m1 ** 0.25
    return cm / q, cm * q


def validity_limited_overlap(radius, r_rel, beta3, m1):
    """Largest overlap keeping Hertz valid: a ≤ 0.1 r (docs/theory.md §6, Eq. 5 inverted).

    a = β3 (r_rel δ)^(1/2) m1^(−1/4) ≤ ``HERTZ_VALID_RATIO`` r gives
    δ_max = (0.1 r m1^(1/4) / β3)² / r_rel, with r the smaller relevant radius (r_rel2 and the
    bodies' own radii at the contact).

    Parameters
    ----------
    radius : (n,) float, m
        The smaller relevant radius r.
    r_rel : (n,) float, m
    beta3 : (n,) float, 1
    m1 : (n,) float, 1
        1 − e² = (b/a)².

    Returns
    -------
    delta_max : (n,) float, m
    """
    r = _positive(radius, "radius for Hertz validity")
    a_max = HERTZ_VALID_RATIO * r * np.asarray(m1, dtype=float) ** 0.25
    return (a_max / np.asarray(beta3, dtype=float)) ** 2 / np.asarray(r_rel, dtype=float)


def stress_limited_overlap(p_allow, E_star, r_rel, beta2):
    """Largest overlap with p_max ≤ p_a: δ_max = r_rel (π p_a / (2 β2 E*))² (Eq. 4 inverted).

    Parameters
    ----------
    p_allow : (n,) float, Pa
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta2 : (n,) float, 1

    Returns
    -------
    delta_max : (n,) float, m
    """
    p = _nonnegative(p_allow, "allowable pressure")
    return np.asarray(r_rel) * (np.pi * p / (2.0 * np.asarray(beta2) * np.asarray(E_star))) ** 2


def stress_limited_force(p_allow, E_star, r_rel, beta1, beta2):
    """Largest force with p_max ≤ p_a: F_max = c δ_max^(3/2) (Eq. 3 at Eq. 4's limit).

    Parameters
    ----------
    p_allow : (n,) float, Pa
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta1, beta2 : (n,) float, 1

    Returns
    -------
    F_max : (n,) float, N
    """
    d = stress_limited_overlap(p_allow, E_star, r_rel, beta2)
    return point_force(d, point_coefficient(E_star, r_rel, beta1))


@dataclass(frozen=True, eq=False)
class PointContact:
    """Hertz point contacts with their geometry-dependent constants (docs/theory.md §6).

    Build with :func:`point_contact`. All attributes are (n,) float arrays (or 0-d).

    Attributes
    ----------
    r_rel1, r_rel2 : m     Principal relative radii, r_rel1 ≥ r_rel2 > 0.
    r_rel : m              sqrt(r_rel1 r_rel2).
    e : 1                  Eccentricity of the contact ellipse.
    m1 : 1                 1 − e² = (b/a)², carried at full precision.
    beta1, beta2, beta3 : 1
    c : N/m^(3/2)          F = c δ^(3/2).
    E_star : Pa            Effective modulus.
    """

    r_rel1: np.ndarray
    r_rel2: np.ndarray
    r_rel: np.ndarray
    e: np.ndarray
    m1: np.ndarray
    beta1: np.ndarray
    beta2: np.ndarray
    beta3: np.ndarray
    c: np.ndarray
    E_star: np.ndarray

    def force(self, delta):
        """F(δ), N (Eq. 3)."""
        return point_force(delta, self.c)

    def stiffness(self, delta):
        """F'(δ), N/m."""
        return point_stiffness(delta, self.c)

    def overlap(self, force):
        """δ(F), m (Eq. 3 inverted)."""
        return point_overlap(force, self.c)

    def p_max(self, delta):
        """Peak pressure, Pa (Eq. 4)."""
        return max_pressure(delta, self.E_star, self.r_rel, self.beta2)

    def semi_axes(self, delta):
        """(a, b), m (Eq. 5)."""
        return semi_axes(delta, self.r_rel, self.e, self.beta3, m1=self.m1)

    def validity_ratio(self, delta):
        """a / r_rel2, 1: Hertz theory needs it ≪ 1 (docs/theory.md §6)."""
        return self.semi_axes(delta)[0] / self.r_rel2

    def overlap_limit(self, p_allow):
        """δ_max with p_max ≤ p_allow, m."""
        return stress_limited_overlap(p_allow, self.E_star, self.r_rel, self.beta2)

    def force_limit(self, p_allow):
        """F_max with p_max ≤ p_allow, N."""
        return stress_limited_force(p_allow, self.E_star, self.r_rel, self.beta1, self.beta2)


def point_contact(r_rel1, r_rel2, E_star, exact=True):
    """Build :class:`PointContact` from the principal relative radii and E* (docs/theory.md §6).

    Parameters
    ----------
    r_rel1, r_rel2 : (n,) float, m
        Principal radii of relative curvature, r_rel1 ≥ r_rel2 > 0.
    E_star : (n,) float, Pa
        Effective modulus > 0.
    exact : bool
        Solve Eq. 2 (True) or use a/b = (r_rel1/r_rel2)^(2/3) (False).

    Returns
    -------
    PointContact
    """
    r1 = _array(r_rel1, "relative radius r_rel1")
    r2 = _array(r_rel2, "relative radius r_rel2")
    if np.any(r2 <= 0):
        raise InvalidInput(f"relative radius r_rel2 must be > 0 (non-conforming contact), "
                           f"got {r_rel2!r}")
    if np.any(r1 < r2):
        raise InvalidInput(f"relative radii must be ordered r_rel1 >= r_rel2, got r_rel1="
                           f"{r_rel1!r}, r_rel2={r_rel2!r}")
    E = _positive(E_star, "effective modulus E_star")
    r1, r2, E = np.broadcast_arrays(r1, r2, E)
    ratio = r1 / r2
    if exact:
        m, m1 = elliptic_parameters(ratio)
    else:
        m1 = np.exp(-4.0 / 3.0 * np.log(ratio))
        m = -np.expm1(-4.0 / 3.0 * np.log(ratio))
    e = np.sqrt(m)
    b1, b2, b3 = beta_coefficients(e, m1=m1)
    r = np.sqrt(r1 * r2)
    return PointContact(r_rel1=r1.copy(), r_rel2=r2.copy(), r_rel=r, e=e, m1=m1, beta1=b1,
                        beta2=b2, beta3=b3, c=point_coefficient(E, r, b1), E_star=E.copy())


# --------------------------------------------------------------------------------------------
# Line contact (docs/theory.md §7, Eq. 6)
# --------------------------------------------------------------------------------------------

def _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """C and L̄ of the line law written as δ = C F (L̄ − ln F) (docs/theory.md §7).

    With C_i = (1 − ν_i²)/(π E_i), b = (4 F r_rel/(π E*))^(1/2) and b1 = b at F = 1 N/m,
    2 ln(2ℓ_i/b) = 2 ln(2ℓ_i/b1) − ln F, so δ = Σ C_i F (L_i − ln F) with
    L_i = 2 ln(2ℓ_i/b1) − ν_i/(1 − ν_i); C = Σ C_i, L̄ = Σ C_i L_i / C (F in N/m).
    """
    EA = _positive(E_A, "E_A")
    EB = _positive(E_B, "E_B")
    nA = _array(nu_A, "nu_A")
    nB = _array(nu_B, "nu_B")
    if np.any((nA <= -1) | (nA >= 0.5) | (nB <= -1) | (nB >= 0.5)):
        raise InvalidInput(f"Poisson ratios must be in (-1, 0.5), got nu_A={nu_A!r}, nu_B={nu_B!r}")
    r = _positive(r_rel, "line-contact relative radius r_rel")
    lA = _positive(depth_A, "reference depth depth_A")
    lB = _positive(depth_B, "reference depth depth_B")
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
    F = _nonnegative(force_per_length, "line load force_per_length")
    C, L = _line_constants(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B)
    logF = np.log(np.where(F > 0, F, 1.0))
    if np.any((F > 0) & (logF >= L - 1.0)):
        raise InvalidInput("line load beyond the monotone range of Eq. 6 (F >= exp(Lbar - 1), "
                           "contact half-width comparable to the reference depths)")
    return np.where(F > 0, C * F * (L - logF), 0.0)


def line_overlap_limit(E_A, nu_A, E_B, nu_B, r_rel, depth_A, depth_B):
    """End of the valid range of the line law: (F_crit, δ_crit) where dδ/dF = 0 (docs/theory.md §7).

    F_crit = exp(L̄ − 1) N/m and δ_crit = C F_crit; see :func:`line_overlap`.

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
    d = _nonnegative(delta, "line-contact overlap delta")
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


# --------------------------------------------------------------------------------------------
# Linear spring baseline
# --------------------------------------------------------------------------------------------

def linear_force(delta, k):
    """Linear spring F = k δ for δ > 0, 0 when separated (the classic grasp model).

    Parameters
    ----------
    delta : (n,) float, m
    k : (n,) float, N/m

    Returns
    -------
    F : (n,) float, N
    """
    return np.asarray(k) * np.maximum(_array(delta, "overlap delta"), 0.0)


def linear_stiffness(delta, k):
    """Linear spring stiffness: k for δ > 0, 0 when separated.

    Parameters
    ----------
    delta : (n,) float, m
    k : (n,) float, N/m

    Returns
    -------
    k : (n,) float, N/m
    """
    d = _array(delta, "overlap delta")
    return np.where(d > 0, np.asarray(k, dtype=float), 0.0)


def matched_spring_constant(delta0, c):
    """Spring constant of the linear model matched to Hertz at the preload: k = F'(δ0).

    Parameters
    ----------
    delta0 : (n,) float, m
        Nominal preload overlap.
    c : (n,) float, N/m^(3/2)
        Hertz coefficient (Eq. 3).

    Returns
    -------
    k : (n,) float, N/m
    """
    return point_stiffness(delta0, c)
