"""Hertz–Mindlin contacts: the tangential and torsional stiffness of a Hertz contact that
sticks, and its partial and full slip (docs/theory.md §16).

A tangential force Q on a Hertz contact that sticks everywhere carries Cattaneo's traction
q = Q / (2πab) (1 − x²/a² − y²/b²)^(−1/2), which moves the whole contact ellipse rigidly; each
body's compliance along an axis of the ellipse is Cerruti's solution evaluated at the centre
(:func:`cerruti_compliance`). The contact's no-slip tangential stiffness along that axis is
1 / (c_1 + c_2) summed over both bodies (:func:`tangential_stiffness`). Slip starts at the rim
and the contact slides as a whole at |Q| = μN (Coulomb); in between, Cattaneo–Mindlin gives the
displacement (:func:`slip_displacement`).

Pure, vectorized functions of numpy arrays that broadcast against each other (one entry per
contact; scalars work too), SI units (m, N, Pa, rad). ``a >= b`` are the contact ellipse's
semi-axes (:func:`hertzfix.contact.point.semi_axes`); "major" is along a, "minor" along b.
"""

from __future__ import annotations

import numpy as np
from scipy.special import elliprd, elliprf

from hertzfix.contact._validate import as_finite, as_nonnegative, as_positive
from hertzfix.errors import InvalidInput

__all__ = [
    "shear_modulus",
    "cerruti_compliance",
    "cerruti_compliance_quadrature",
    "tangential_stiffness",
    "torsional_stiffness",
    "spin_limit",
    "slip_displacement",
    "slip_force",
    "partial_slip_stiffness",
]


def shear_modulus(E, nu):
    """G = E / (2 (1 + ν)) (docs/theory.md §16).

    Parameters
    ----------
    E : (n,) float, Pa
    nu : (n,) float, 1, in (−1, 0.5]

    Returns
    -------
    (n,) float, Pa
    """
    E = as_positive(E, "Young's modulus E")
    nu = as_finite(nu, "Poisson's ratio nu")
    if np.any((nu <= -1.0) | (nu > 0.5)):
        raise InvalidInput(f"Poisson's ratio nu must be in (-1, 0.5], got {nu}")
    return E / (2.0 * (1.0 + nu))


def _axes(a, b):
    a = as_positive(a, "semi-axis a")
    b = as_positive(b, "semi-axis b")
    if np.any(b > a * (1 + 1e-12)):
        raise InvalidInput("semi-axes must be ordered a >= b (a along the major axis)")
    return a, np.minimum(b, a)


def cerruti_compliance(a, b, G, nu):
    """One body's no-slip tangential compliance along the contact ellipse's axes (docs/theory.md
    Eq. 16.2), in closed form.

    Cerruti's displacement at the centre of the ellipse under Cattaneo's traction is, with
    m = 1 − b²/a² and K, E the complete elliptic integrals of parameter m,

        c_major = [K − ν (E − (1 − m) K) / m] / (2π G a),
        c_minor = [K − ν (K − E) / m] / (2π G a),

    written with Carlson's forms K = R_F(0, 1 − m, 1) and (K − E)/m = R_D(0, 1 − m, 1)/3, which
    have no cancellation as m → 0 (the circle: (2 − ν) / (8 G a) along both).

    Parameters
    ----------
    a, b : (n,) float, m
        Semi-axes, a >= b.
    G : (n,) float, Pa
        The body's shear modulus.
    nu : (n,) float, 1
        Its Poisson's ratio.

    Returns
    -------
    c_major, c_minor : (n,) float, m/N
    """
    a, b = _axes(a, b)
    G = as_positive(G, "shear modulus G")
    nu = as_finite(nu, "Poisson's ratio nu")
    y = (b / a) ** 2                                   # 1 − m
    K = elliprf(0.0, y, 1.0)
    k_minus_e_over_m = elliprd(0.0, y, 1.0) / 3.0      # (K − E)/m
    scale = 1.0 / (2.0 * np.pi * G * a)
    c_major = scale * (K - nu * (K - k_minus_e_over_m))
    c_minor = scale * (K - nu * k_minus_e_over_m)
    return c_major, c_minor


def cerruti_compliance_quadrature(a, b, G, nu, n=4096):
    """:func:`cerruti_compliance` by quadrature of its defining integral (docs/theory.md Eq. 16.1)
    — the independent check of the closed form:

        c_major = 1/(8π G a b) ∫₀^{2π} (1 − ν sin²φ) s(φ) dφ,  s(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2),

    and c_minor with cos²φ in place of sin²φ. The integrand is smooth and 2π-periodic, so the
    trapezoidal rule on ``n`` points converges exponentially.

    Parameters
    ----------
    a, b : float, m
    G : float, Pa
    nu : float, 1
    n : int

    Returns
    -------
    c_major, c_minor : float, m/N
    """
    phi = np.linspace(0.0, 2.0 * np.pi, int(n), endpoint=False)
    s = (np.cos(phi) ** 2 / a ** 2 + np.sin(phi) ** 2 / b ** 2) ** -0.5
    w = 2.0 * np.pi / len(phi) / (8.0 * np.pi * G * a * b)
    return (float(w * np.sum((1.0 - nu * np.sin(phi) ** 2) * s)),
            float(w * np.sum((1.0 - nu * np.cos(phi) ** 2) * s)))


def tangential_stiffness(a, b, G1, nu1, G2, nu2):
    """No-slip tangential stiffness of a Hertz contact along its ellipse's axes (docs/theory.md
    Eq. 16.3): k = 1 / (c_1 + c_2), each body's compliance from :func:`cerruti_compliance`.

    For a circle (a = b) this is Mindlin's k_t = 8a / ((2 − ν_1)/G_1 + (2 − ν_2)/G_2); for equal
    materials k_t / k_n = 2 (1 − ν) / (2 − ν), with k_n = 2 a E* the normal stiffness.

    Parameters
    ----------
    a, b : (n,) float, m
        Semi-axes, a >= b.
    G1, nu1, G2, nu2 : (n,) float
        Shear moduli (Pa) and Poisson's ratios of the two bodies.

    Returns
    -------
    k_major, k_minor : (n,) float, N/m
    """
    c1 = cerruti_compliance(a, b, G1, nu1)
    c2 = cerruti_compliance(a, b, G2, nu2)
    return 1.0 / (c1[0] + c2[0]), 1.0 / (c1[1] + c2[1])


def torsional_stiffness(a, b, G1, G2):
    """No-slip torsional stiffness of a Hertz contact about its normal (docs/theory.md Eq. 16.4):
    k_θ = (16/3) c³ / (1/G_1 + 1/G_2), N·m/rad, with c = a for a circle (Lubkin's no-slip
    result) and c = √(ab) for an ellipse — a stated approximation (the area-equivalent circle),
    exact for circles.

    Parameters
    ----------
    a, b : (n,) float, m
    G1, G2 : (n,) float, Pa

    Returns
    -------
    (n,) float, N·m/rad
    """
    a, b = _axes(a, b)
    c = np.sqrt(a * b)
    return 16.0 / 3.0 * c ** 3 / (1.0 / as_positive(G1, "G1") + 1.0 / as_positive(G2, "G2"))


def spin_limit(mu, N, a, b=None):
    """The torque about the normal at which a Hertz contact spins in full slip (docs/theory.md
    Eq. 16.5): M = (3π/16) μ N c, c = a for a circle (√(ab) for an ellipse, as in
    :func:`torsional_stiffness`).

    Parameters
    ----------
    mu : (n,) float, 1
        Coulomb friction coefficient.
    N : (n,) float, N
        Normal force.
    a : (n,) float, m
    b : (n,) float, m, optional
        Minor semi-axis (default: a circle).

    Returns
    -------
    (n,) float, N·m
    """
    a = as_positive(a, "semi-axis a")
    c = a if b is None else np.sqrt(a * as_positive(b, "semi-axis b"))
    return 3.0 * np.pi / 16.0 * as_nonnegative(mu, "friction mu") \
        * as_nonnegative(N, "normal force N") * c


def _slip_scale(mu, N, k):
    """δ_slip = 3μN / (2k): the tangential displacement at which the contact slides."""
    return 1.5 * as_nonnegative(mu, "friction mu") * as_nonnegative(N, "normal force N") \
        / as_positive(k, "tangential stiffness k")


def slip_displacement(Q, mu, N, k):
    """Tangential displacement of a Hertz contact under a tangential force Q that grows from 0 at
    constant N, Cattaneo–Mindlin (docs/theory.md Eq. 16.6):

        δ_t = (3μN / (2 k)) [1 − (1 − |Q|/(μN))^(2/3)],   |Q| <= μN,

    with k the no-slip stiffness along Q (for a circle 3μN/(2k_t) = 3μN Σ(2 − ν)/G / (16a));
    δ_t ≈ Q/k for small Q and 1.5 μN/k at full slip. Along an axis of an ellipse k is that axis'
    stiffness (a stated approximation: the slip zone is taken as an ellipse similar to the
    contact's, as Cattaneo's solution has it for a circle).

    Parameters
    ----------
    Q : (n,) float, N
        Tangential force, 0 <= |Q| <= μN.
    mu, N, k : (n,) float
        Friction coefficient (1), normal force (N), no-slip stiffness (N/m).

    Returns
    -------
    (n,) float, m, with the sign of Q
    """
    Q = as_finite(Q, "tangential force Q")
    mu = as_nonnegative(mu, "friction mu")
    N = as_nonnegative(N, "normal force N")
    limit = mu * N
    if np.any(np.abs(Q) > limit * (1 + 1e-12)):
        raise InvalidInput("tangential force beyond mu N: the contact slides (full slip)")
    ratio = np.divide(np.abs(Q), limit, out=np.zeros(np.broadcast(Q, limit).shape),
                      where=limit > 0)
    return np.sign(Q) * _slip_scale(mu, N, k) * (1.0 - (1.0 - np.minimum(ratio, 1.0)) ** (2 / 3))


def slip_force(delta_t, mu, N, k):
    """The tangential force of a displacement δ_t, inverse of :func:`slip_displacement`
    (docs/theory.md Eq. 16.7): Q = μN [1 − (1 − |δ_t|/δ_s)^(3/2)] for |δ_t| <= δ_s = 3μN/(2k),
    and μN (full slip: the contact slides) beyond.

    Parameters
    ----------
    delta_t : (n,) float, m
    mu, N, k : (n,) float

    Returns
    -------
    (n,) float, N, with the sign of δ_t
    """
    d = as_finite(delta_t, "tangential displacement delta_t")
    ds = _slip_scale(mu, N, k)
    x = np.divide(np.abs(d), ds, out=np.ones(np.broadcast(d, ds).shape), where=ds > 0)
    return np.sign(d) * np.asarray(mu) * np.asarray(N) \
        * (1.0 - (1.0 - np.minimum(x, 1.0)) ** 1.5)


def partial_slip_stiffness(Q, mu, N, k):
    """The tangent stiffness dQ/dδ_t in partial slip (docs/theory.md Eq. 16.8):
    k (1 − |Q|/(μN))^(1/3); k at Q = 0, 0 at full slip.

    Parameters
    ----------
    Q, mu, N, k : (n,) float

    Returns
    -------
    (n,) float, N/m
    """
    Q = as_finite(Q, "tangential force Q")
    limit = np.asarray(mu, dtype=float) * np.asarray(N, dtype=float)
    ratio = np.divide(np.abs(Q), limit, out=np.ones(np.broadcast(Q, limit).shape),
                      where=limit > 0)
    return as_positive(k, "tangential stiffness k") * (1.0 - np.minimum(ratio, 1.0)) ** (1 / 3)
