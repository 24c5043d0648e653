"""Flat pads: a rigid flat circular punch of face radius a0 on a planar face (docs/theory.md §21).

A flat-faced rest button or clamp pad pressed onto a planar part face is a flat punch: the
contact area is the whole face (radius a0) at every load, so the normal law is linear,
f = 2 a0 E* δ (Eq. 21.1), and the pad also resists tangential motion (no slip: Eq. 21.2), rocking
(Eq. 21.3) and twisting (Eq. 21.4). The rocking pressure adds to the normal one until the rim on
one side unloads, at |M| = f a0 / 3 (edge lift-off, Eq. 21.6). A sharp rim has an inverse
square-root pressure singularity; a pad with a rounded rim (edge radius R) has a finite peak
pressure, derived by Sneddon's method for the axisymmetric punch (Eq. 21.7–21.9), and a stated
conservative pressure rule gives its force limit (Eq. 21.10).

Pure, vectorized functions of numpy arrays that broadcast against each other (one entry per
contact; scalars work too), SI units (m, N, Pa, rad).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq, minimize_scalar

from hertzfix.contact._validate import as_finite, as_nonnegative, as_positive
from hertzfix.errors import InvalidInput

__all__ = [
    "normal_stiffness",
    "normal_force",
    "normal_overlap",
    "tangential_stiffness",
    "rocking_stiffness",
    "torsional_stiffness",
    "spin_limit",
    "punch_pressure",
    "liftoff_moment",
    "rounded_load",
    "rounded_overlap",
    "rounded_pressure",
    "rounded_contact_radius",
    "rounded_max_pressure",
    "rounded_force_limit",
]


def normal_stiffness(a0, E_star):
    """k_n = 2 a0 E* (docs/theory.md §21, Eq. 21.1; [J] §3.8).

    Parameters
    ----------
    a0 : (n,) float, m
        Face radius.
    E_star : (n,) float, Pa
        Effective modulus of the pair (§6).

    Returns
    -------
    (n,) float, N/m
    """
    return 2.0 * as_positive(a0, "flat pad radius a0") * as_positive(E_star, "E*")


def normal_force(delta, a0, E_star):
    """f = 2 a0 E* max(δ, 0): linear in the overlap while the pad touches (Eq. 21.1).

    Parameters
    ----------
    delta : (n,) float, m
        Overlap (approach) of the pad's centre into the face.
    a0 : (n,) float, m
    E_star : (n,) float, Pa

    Returns
    -------
    (n,) float, N
    """
    return normal_stiffness(a0, E_star) * np.maximum(as_finite(delta, "overlap"), 0.0)


def normal_overlap(force, a0, E_star):
    """δ = f / (2 a0 E*), the inverse of :func:`normal_force` (Eq. 21.1).

    Parameters
    ----------
    force : (n,) float, N, >= 0
    a0 : (n,) float, m
    E_star : (n,) float, Pa

    Returns
    -------
    (n,) float, m
    """
    return as_nonnegative(force, "force") / normal_stiffness(a0, E_star)


def tangential_stiffness(a0, G1, nu1, G2, nu2):
    """No-slip tangential stiffness k_t = 8 a0 / ((2 − ν1)/G1 + (2 − ν2)/G2) (Eq. 21.2).

    The bonded flat punch's traction q = Q / (2π a0 √(a0² − r²)) moves the face rigidly (the
    same traction as Mindlin's circle, §16); isotropic in the face.

    Parameters
    ----------
    a0 : (n,) float, m
    G1, G2 : (n,) float, Pa
        Shear moduli of the two bodies.
    nu1, nu2 : (n,) float, 1

    Returns
    -------
    (n,) float, N/m
    """
    a0 = as_positive(a0, "flat pad radius a0")
    G1, G2 = as_positive(G1, "shear modulus G1"), as_positive(G2, "shear modulus G2")
    return 8.0 * a0 / ((2.0 - as_finite(nu1, "nu1")) / G1 + (2.0 - as_finite(nu2, "nu2")) / G2)


def rocking_stiffness(a0, E_star):
    """k_r = (4/3) E* a0³ about any axis of the face through its centre (Eq. 21.3).

    The tilt θ of the rigid face needs the pressure p = C x / √(a0² − r²) with
    C = 3 M / (2π a0³) (Eq. 21.5); checked against a quadrature of Boussinesq's surface
    displacement in tests/test_flat_pad.py.

    Parameters
    ----------
    a0 : (n,) float, m
    E_star : (n,) float, Pa

    Returns
    -------
    (n,) float, N·m/rad
    """
    return 4.0 / 3.0 * as_positive(E_star, "E*") * as_positive(a0, "flat pad radius a0") ** 3


def torsional_stiffness(a0, G1, G2):
    """No-slip torsional stiffness k_θ = (16/3) a0³ / (1/G1 + 1/G2) about the normal (Eq. 21.4).

    The twisted bonded face carries τ = 3 M r / (4π a0³ √(a0² − r²)) (Reissner–Sagoci), which
    turns it rigidly by θ = 3 M / (16 G a0³) on each body (checked by quadrature of Cerruti's
    displacement in tests/test_flat_pad.py).

    Parameters
    ----------
    a0 : (n,) float, m
    G1, G2 : (n,) float, Pa

    Returns
    -------
    (n,) float, N·m/rad
    """
    a0 = as_positive(a0, "flat pad radius a0")
    G1, G2 = as_positive(G1, "shear modulus G1"), as_positive(G2, "shear modulus G2")
    return 16.0 / 3.0 * a0 ** 3 / (1.0 / G1 + 1.0 / G2)


def spin_limit(mu, N, a0):
    """Full-slip twisting moment of a flat pad, M = (π/4) μ N a0 (Eq. 21.11): μ ∫ r p dA with the
    punch pressure p = N / (2π a0 √(a0² − r²)).

    Parameters
    ----------
    mu : (n,) float, 1
    N : (n,) float, N, >= 0
    a0 : (n,) float, m

    Returns
    -------
    (n,) float, N·m
    """
    return np.pi / 4.0 * as_nonnegative(mu, "friction mu") * as_nonnegative(N, "force") \
        * as_positive(a0, "flat pad radius a0")


def punch_pressure(x, y, force, first_moments, a0):
    """The pressure under a flat pad carrying a force and a rocking moment (Eq. 21.5):

    p = [ f / (2π a0) + 3 (m_x x + m_y y) / (2π a0³) ] / √(a0² − r²),

    with (m_x, m_y) = (∫ x p dA, ∫ y p dA) the pressure's first moments about the face's centre
    (the rocking moment is their cross product with the normal).

    Parameters
    ----------
    x, y : (k,) float, m
        Points of the face, r < a0.
    force : float, N
    first_moments : (2,) float, N·m
        (m_x, m_y).
    a0 : float, m

    Returns
    -------
    (k,) float, Pa
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    mx, my = np.asarray(first_moments, float)
    s = np.sqrt(a0 ** 2 - x ** 2 - y ** 2)
    return (force / (2 * np.pi * a0) + 3 * (mx * x + my * y) / (2 * np.pi * a0 ** 3)) / s


def liftoff_moment(force, a0):
    """The rocking moment at which the rim begins to unload, M_lift = f a0 / 3 (Eq. 21.6).

    The coefficient of the rim singularity 1/√(a0² − r²) in Eq. 21.5 is
    f/(2π a0) − 3|M|/(2π a0²) on the unloading side: zero at |M| = f a0 / 3.

    Parameters
    ----------
    force : (n,) float, N, >= 0
    a0 : (n,) float, m

    Returns
    -------
    (n,) float, N·m
    """
    return as_nonnegative(force, "force") * as_positive(a0, "flat pad radius a0") / 3.0


def _check_rounded(a, b, R):
    a, b, R = float(a), float(b), float(R)
    if not (np.isfinite(b) and b > 0 and np.isfinite(R) and R > 0):
        raise InvalidInput(f"a rounded pad needs its face radius and edge radius > 0 m, got "
                           f"{b}, {R}")
    if not (np.isfinite(a) and a >= b):
        raise InvalidInput(f"the contact radius of a rounded pad must be >= its face radius "
                           f"{b} m, got {a}")
    return a, b, R


def rounded_load(a, b, R, E_star):
    """Force of a flat pad of face radius b with a rim rounded to radius R (profile
    z = (r − b)²/(2R) beyond b) whose contact has spread to radius a >= b (Eq. 21.8):

    f = (E*/(3R)) [ (4a² − b²) √(a² − b²) − 3 a² b arccos(b/a) ]   (b = 0: Hertz, 4E*a³/(3R)).

    Parameters
    ----------
    a, b, R : float, m
    E_star : float, Pa

    Returns
    -------
    float, N
    """
    a, b, R = _check_rounded(a, b, R)
    s = np.sqrt(max(a * a - b * b, 0.0))
    return float(E_star / (3 * R) * ((4 * a * a - b * b) * s - 3 * a * a * b * np.arccos(b / a)))


def rounded_overlap(a, b, R):
    """Approach of the rounded pad at contact radius a (Eq. 21.7):
    δ = (a/R) [ √(a² − b²) − b arccos(b/a) ]   (the pressure vanishes at r = a).

    Parameters
    ----------
    a, b, R : float, m

    Returns
    -------
    float, m
    """
    a, b, R = _check_rounded(a, b, R)
    return float(a / R * (np.sqrt(max(a * a - b * b, 0.0)) - b * np.arccos(b / a)))


def rounded_pressure(r, a, b, R, E_star):
    """Pressure of the rounded pad at radius r <= a (Eq. 21.9, Sneddon's method):

    p(r) = (E* / (π R)) ∫_{max(r, b)}^{a} [2 √(t² − b²) − b arccos(b/t)] / √(t² − r²) dt,

    integrated with t = √(r² + u²) (no singularity left).

    Parameters
    ----------
    r : float, m
    a, b, R : float, m
    E_star : float, Pa

    Returns
    -------
    float, Pa
    """
    a, b, R = _check_rounded(a, b, R)
    r = float(r)
    if r >= a:
        return 0.0
    lo = np.sqrt(max(max(r, b) ** 2 - r * r, 0.0))
    hi = np.sqrt(a * a - r * r)

    def g(u):
        t = np.sqrt(r * r + u * u)
        return (2 * np.sqrt(max(t * t - b * b, 0.0)) - b * np.arccos(min(b / t, 1.0))) / t

    scale = (hi - lo) * g(hi)             # bounds the integral (g grows with u)
    with warnings.catch_warnings():
        # within a few nm of the contact's edge the integral is ~1e-13 of its scale and quad
        # reports the round-off of √(t² − b²) there; the pressure balances the force to 1e-7
        # (tests/test_flat_pad.py)
        warnings.simplefilter("ignore", IntegrationWarning)
        val, _ = quad(g, lo, hi, epsabs=1e-12 * scale, epsrel=1e-10, limit=200)
    return float(E_star / (np.pi * R) * val)


def rounded_contact_radius(force, b, R, E_star):
    """The contact radius a >= b of a rounded pad carrying ``force`` (Eq. 21.8 solved by brentq;
    f(a) grows monotonically from 0 at a = b).

    Parameters
    ----------
    force : float, N, > 0
    b, R : float, m
    E_star : float, Pa

    Returns
    -------
    float, m
    """
    force = float(force)
    if not (np.isfinite(force) and force > 0):
        raise InvalidInput(f"force must be a finite number > 0 N, got {force}")
    _check_rounded(b, b, R)
    hi = b * (1 + 1e-6)
    while rounded_load(hi, b, R, E_star) < force:
        hi = b + 2 * (hi - b)
        if hi > 1e6 * (b + R):
            raise InvalidInput(f"force {force:g} N is out of range for a rounded pad")
    return float(brentq(lambda a: rounded_load(a, b, R, E_star) - force, b, hi,
                        xtol=1e-15 * b, rtol=1e-14))


def rounded_max_pressure(force, b, R, E_star):
    """The peak pressure of a rounded pad carrying ``force`` (Eq. 21.9): p(r) grows up to r = b
    (the same integrand over the same range with a smaller √(t² − r²)) and its maximum lies in
    [b, a], found by a bounded search there.

    Parameters
    ----------
    force : float, N, > 0
    b, R : float, m
    E_star : float, Pa

    Returns
    -------
    p_max : float, Pa
    r_max : float, m
        Where it is reached.
    """
    a = rounded_contact_radius(force, b, R, E_star)
    res = minimize_scalar(lambda r: -rounded_pressure(r, a, b, R, E_star), bounds=(b, a),
                          method="bounded", options={"xatol": 1e-6 * (a - b) + 1e-300})
    p_b = rounded_pressure(b, a, b, R, E_star)
    if p_b >= -res.fun:
        return p_b, b
    return float(-res.fun), float(res.x)


def rounded_force_limit(p_limit, b, R, E_star):
    """The largest force of a rounded pad whose peak pressure stays within ``p_limit``
    (Eq. 21.10: the stated rule p_max <= Y / SF; p_max grows with the force).

    Parameters
    ----------
    p_limit : float, Pa, > 0
    b, R : float, m
    E_star : float, Pa

    Returns
    -------
    float, N
    """
    p_limit = float(p_limit)
    if not (np.isfinite(p_limit) and p_limit > 0):
        raise InvalidInput(f"the pressure limit must be a finite number > 0 Pa, got {p_limit}")
    # a lower bound: the mean pressure never exceeds the peak, f <= π a² p_max
    lo = 1e-12 * p_limit * b * b
    hi = np.pi * b * b * p_limit
    while rounded_max_pressure(hi, b, R, E_star)[0] < p_limit:
        hi *= 2.0
    return float(brentq(lambda f: rounded_max_pressure(f, b, R, E_star)[0] - p_limit, lo, hi,
                        rtol=1e-10))
