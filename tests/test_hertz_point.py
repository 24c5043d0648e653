"""hertz/point.py: the Hertz point-contact laws (Eq. 3–5, docs/theory.md §6): classic limits,
derivatives, inverses, validation and Boussinesq's integral.

Every tolerance carries the reason for its size.
"""

from __future__ import annotations

import numpy as np
import pytest

from hertzfix import contact as hertz
from hertzfix.errors import InvalidInput

E_STAR = 1.137e11          # steel on steel, E* = E / (2 (1 − ν²)), Pa
R = 0.01                   # m


def test_circular_limit_equals_classic_hertz():
    delta = np.array([1e-8, 1e-6, 3e-5])
    pc = hertz.point_contact(R, R, E_STAR)
    assert float(pc.e) == 0.0
    # exact at e = 0 up to rounding of the arithmetic (a few ulp)
    np.testing.assert_allclose(pc.force(delta), 4 / 3 * E_STAR * np.sqrt(R) * delta**1.5,
                               rtol=1e-15)
    a, b = pc.semi_axes(delta)
    np.testing.assert_allclose(a, np.sqrt(R * delta), rtol=1e-15)
    np.testing.assert_allclose(b, np.sqrt(R * delta), rtol=1e-15)
    np.testing.assert_allclose(pc.p_max(delta), 2 / np.pi * E_STAR * np.sqrt(delta / R),
                               rtol=1e-15)
    # nearly circular: e ~ 1e-5, β − 1 ~ e⁴ ~ 1e-20; r_rel = R sqrt(1 + 1e-10)
    near = hertz.point_contact(R * (1 + 1e-10), R, E_STAR)
    np.testing.assert_allclose(near.force(delta), pc.force(delta), rtol=1e-10)


@pytest.mark.parametrize("ratio", [1.0, 3.0, 100.0, 1e5])
def test_stiffness_is_derivative_and_overlap_is_inverse(ratio):
    pc = hertz.point_contact(ratio * R, R, E_STAR)
    delta = np.array([1e-7, 2e-6, 5e-5])
    h = delta * 1e-5
    fd = (pc.force(delta + h) - pc.force(delta - h)) / (2 * h)
    # central difference: truncation ~ (h/δ)² ~ 1e-10, rounding ~ 1e-16 δ/h ~ 1e-11
    np.testing.assert_allclose(pc.stiffness(delta), fd, rtol=1e-9)
    # the cube root and power are each correctly rounded: a few ulp
    np.testing.assert_allclose(pc.overlap(pc.force(delta)), delta, rtol=1e-14)
    np.testing.assert_allclose(pc.stiffness(delta), 1.5 * pc.force(delta) / delta, rtol=1e-14)
    assert np.all(pc.force([-1e-6, 0.0]) == 0.0) and np.all(pc.stiffness([-1e-6]) == 0.0)


def test_stress_limited_overlap_inverts_eq4():
    pc = hertz.point_contact([10 * R, R], [R, R], E_STAR)
    p_a = 1.2e9
    d_max = pc.overlap_limit(p_a)
    np.testing.assert_allclose(pc.p_max(d_max), p_a, rtol=1e-14)  # Eq. 4 inverted, rounding
    np.testing.assert_allclose(pc.force_limit(p_a), pc.force(d_max), rtol=1e-14)


def test_point_contact_validation_messages():
    with pytest.raises(InvalidInput, match="r_rel1 >= r_rel2"):
        hertz.point_contact(R, 2 * R, E_STAR)
    with pytest.raises(InvalidInput, match="non-conforming"):
        hertz.point_contact(R, -R, E_STAR)
    with pytest.raises(InvalidInput, match="E_star"):
        hertz.point_contact(R, R, -1.0)
    with pytest.raises(InvalidInput, match="finite"):
        hertz.point_contact(np.nan, R, E_STAR)
    with pytest.raises(InvalidInput, match="force"):
        hertz.point_overlap(-1.0, 1e10)


def test_point_contact_is_vectorized():
    r1 = np.array([R, 3 * R, 100 * R])
    pc = hertz.point_contact(r1, R, E_STAR)
    for i, r in enumerate(r1):
        one = hertz.point_contact(r, R, E_STAR)
        assert float(one.c) == pc.c[i] and float(one.e) == pc.e[i]


def _boussinesq_displacement(x0, y0, a, b, p0, E_star, n_theta=4096):
    """u(x0) = (1/(π E*)) ∫∫ p dA / |x0 − x'| for p = p0 sqrt(1 − x²/a² − y²/b²).

    Polar coordinates (t, θ) around the field point: dA/|x0 − x'| = dt dθ, no singularity. Along
    each ray p = p0 sqrt(q2 (t₊ − t)(t − t₋)), whose integral from 0 to t₊ is the area of a circle
    segment (elementary); the θ integral of this smooth periodic function uses the trapezoid
    rule, which converges geometrically.
    """
    th = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    c, s = np.cos(th), np.sin(th)
    q2 = c**2 / a**2 + s**2 / b**2
    q1 = -2 * (x0 * c / a**2 + y0 * s / b**2)
    q0 = 1 - x0**2 / a**2 - y0**2 / b**2
    centre = q1 / (2 * q2)
    rad = np.sqrt(q1**2 + 4 * q2 * q0) / (2 * q2)
    seg = np.pi * rad**2 / 4 + 0.5 * (centre * np.sqrt(rad**2 - centre**2)
                                      + rad**2 * np.arcsin(centre / rad))
    ray = np.sqrt(q2) * seg
    return p0 / (np.pi * E_star) * ray.mean() * 2 * np.pi


def _load(a, b, p0, n=40):
    """∫∫ p dA over the ellipse: x = a ρ cos φ, y = b ρ sin φ, ρ = sin t (Gauss–Legendre in t)."""
    t, w = np.polynomial.legendre.leggauss(n)
    t = (t + 1) * np.pi / 4
    w = w * np.pi / 4
    radial = np.sum(w * np.cos(t) * np.sin(t) * np.cos(t))   # ∫ sqrt(1 − ρ²) ρ dρ = 1/3
    return a * b * p0 * 2 * np.pi * radial


@pytest.mark.parametrize("ratio", [1.0, 3.0, 10.0, 100.0])
def test_boussinesq_displacement_and_load(ratio):
    r2 = 0.01
    r1 = ratio * r2
    delta = 2e-6
    pc = hertz.point_contact(r1, r2, E_STAR)
    a, b = (float(v) for v in pc.semi_axes(delta))
    p0 = float(pc.p_max(delta))
    for fx, fy in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.6), (0.3, -0.4), (-0.7, 0.5)]:
        x0, y0 = fx * a, fy * b
        u = _boussinesq_displacement(x0, y0, a, b, p0, E_STAR)
        expected = delta - x0**2 / (2 * r1) - y0**2 / (2 * r2)
        # the trapezoid rule on 4096 angles is converged to rounding even for b/a = 0.055
        # (observed ≤ 1e-15 relative, already with 1024 angles): 1e-12 leaves margin
        assert u == pytest.approx(expected, rel=1e-12)
    # Gauss–Legendre with 40 nodes integrates the smooth radial factor to rounding
    assert _load(a, b, p0) == pytest.approx(float(pc.force(delta)), rel=1e-12)


def test_stiffness_of_force_is_the_stiffness_at_the_overlap_of_that_force():
    """f'(F) = (3/2) c^(2/3) F^(1/3) equals F'(δ) at δ = (F/c)^(2/3) (Eq. 3), and is the slope
    dF/dδ by central differences of the exact law."""
    c = hertz.point_contact(0.02, 0.01, 1.1e11).c
    F = np.array([1e-3, 1.0, 250.0, 4e4])
    k = hertz.point_stiffness_of_force(F, c)
    np.testing.assert_allclose(k, hertz.point_stiffness(hertz.point_overlap(F, c), c),
                               rtol=1e-14)
    d = hertz.point_overlap(F, c)
    h = 1e-6 * d          # truncation (h/δ)² ~ 1e-12, rounding 1e-16 δ/h ~ 1e-10
    fd = (hertz.point_force(d + h, c) - hertz.point_force(d - h, c)) / (2 * h)
    np.testing.assert_allclose(k, fd, rtol=1e-8)
