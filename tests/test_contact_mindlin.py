"""Hertz–Mindlin contact laws (hertzfix.contact.mindlin, docs/theory.md §16): the no-slip
tangential stiffness against Mindlin's circle and the Cerruti quadrature, Cattaneo–Mindlin
partial slip against its own inverse and derivative, the spin limit against a quadrature of
the full-slip traction."""

from __future__ import annotations

import math

import pytest
from scipy.integrate import quad

from hertzfix.contact import mindlin
from hertzfix.errors import InvalidInput
from hertzfix.materials import get_material

STEEL = get_material("bearing-steel")
AL = get_material("aluminium-6061")


def _g(m):
    return m.E / (2 * (1 + m.nu))


def test_shear_modulus():
    assert mindlin.shear_modulus(200e9, 0.25) == pytest.approx(80e9, rel=1e-15)
    with pytest.raises(InvalidInput, match="Poisson"):
        mindlin.shear_modulus(200e9, 0.6)


@pytest.mark.parametrize("a", [1e-5, 3.7e-4, 2e-3])
def test_circular_tangential_stiffness_is_mindlins(a):
    """k_t = 8a / ((2 − ν1)/G1 + (2 − ν2)/G2) to 1e-12, along both axes."""
    G1, G2 = _g(STEEL), _g(AL)
    expect = 8 * a / ((2 - STEEL.nu) / G1 + (2 - AL.nu) / G2)
    k1, k2 = mindlin.tangential_stiffness(a, a, G1, STEEL.nu, G2, AL.nu)
    assert k1 == pytest.approx(expect, rel=1e-12)
    assert k2 == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("ratio", [1.0, 0.5, 0.2, 0.1, 0.01])
def test_elliptical_compliance_equals_the_cerruti_quadrature(ratio):
    a = 1.3e-3
    for G, nu in ((_g(STEEL), STEEL.nu), (_g(AL), AL.nu), (1.0, 0.0), (1.0, 0.5)):
        closed = mindlin.cerruti_compliance(a, ratio * a, G, nu)
        quadr = mindlin.cerruti_compliance_quadrature(a, ratio * a, G, nu, n=20000)
        assert closed[0] == pytest.approx(quadr[0], rel=1e-6)
        assert closed[1] == pytest.approx(quadr[1], rel=1e-6)


@pytest.mark.parametrize("ratio, major, minor", [(1.0, 0.5988, 0.5988), (0.5, 0.5969, 0.6382),
                                                 (0.2, 0.6513, 0.7504), (0.1, 0.7371, 0.8862)])
def test_one_body_stiffness_table(ratio, major, minor):
    """k / (8 G √(ab)) for one body with ν = 0.33 (the verified table of the issue)."""
    a, G = 1.0, 1.0
    c = mindlin.cerruti_compliance(a, ratio * a, G, 0.33)
    s = 8 * G * math.sqrt(a * ratio * a)
    assert 1 / (c[0] * s) == pytest.approx(major, abs=5e-5)
    assert 1 / (c[1] * s) == pytest.approx(minor, abs=5e-5)


def test_tangential_over_normal_stiffness_for_equal_materials():
    """k_t / k_n = 2(1 − ν)/(2 − ν), with k_n = 2 a E* the Hertz normal stiffness."""
    from hertzfix.contact.point import point_coefficient, point_stiffness

    E, nu, R, delta = STEEL.E, STEEL.nu, 5e-3, 2e-6
    E_star = E / (2 * (1 - nu ** 2))
    a = math.sqrt(R * delta)                                 # sphere on a flat, same steel
    k_n = float(point_stiffness(delta, point_coefficient(E_star, R, 1.0)))
    assert k_n == pytest.approx(2 * a * E_star, rel=1e-12)
    k_t = mindlin.tangential_stiffness(a, a, _g(STEEL), nu, _g(STEEL), nu)[0]
    assert k_t / k_n == pytest.approx(2 * (1 - nu) / (2 - nu), rel=1e-12)


def test_the_minor_axis_is_stiffer_and_the_order_is_checked():
    k1, k2 = mindlin.tangential_stiffness(2e-4, 1e-4, _g(STEEL), STEEL.nu, _g(AL), AL.nu)
    assert k2 > k1
    with pytest.raises(InvalidInput, match="a >= b"):
        mindlin.cerruti_compliance(1e-4, 2e-4, 1e9, 0.3)


def test_cattaneo_mindlin_partial_slip():
    a = 1e-4
    k = mindlin.tangential_stiffness(a, a, _g(STEEL), STEEL.nu, _g(AL), AL.nu)[0]
    mu, N = 0.3, 50.0
    # small loads: the no-slip spring; full slip: 1.5 times the linear Q/k
    q = 1e-6 * mu * N
    assert mindlin.slip_displacement(q, mu, N, k) == pytest.approx(q / k, rel=1e-6)
    assert mindlin.slip_displacement(mu * N, mu, N, k) == pytest.approx(1.5 * mu * N / k,
                                                                         rel=1e-14)
    # the circle's closed form, δ = 3μN Σ(2 − ν)/G / (16 a) [1 − (1 − Q/μN)^(2/3)]
    sigma = (2 - STEEL.nu) / _g(STEEL) + (2 - AL.nu) / _g(AL)
    for frac in (0.5, 0.9):
        d = mindlin.slip_displacement(frac * mu * N, mu, N, k)
        assert d == pytest.approx(3 * mu * N * sigma / (16 * a) * (1 - (1 - frac) ** (2 / 3)),
                                  rel=1e-12)
        # slip_force is its inverse, partial_slip_stiffness its derivative
        assert mindlin.slip_force(d, mu, N, k) == pytest.approx(frac * mu * N, rel=1e-12)
        h = 1e-6 * d
        fd = (mindlin.slip_force(d + h, mu, N, k) - mindlin.slip_force(d - h, mu, N, k)) / (2 * h)
        assert mindlin.partial_slip_stiffness(frac * mu * N, mu, N, k) == pytest.approx(fd,
                                                                                       rel=1e-6)
    assert mindlin.slip_force(10.0, mu, N, k) == pytest.approx(mu * N)     # sliding
    assert mindlin.slip_displacement(-0.5 * mu * N, mu, N, k) < 0
    with pytest.raises(InvalidInput, match="full slip"):
        mindlin.slip_displacement(1.01 * mu * N, mu, N, k)


def test_spin_limit_is_the_full_slip_traction_torque():
    """M = ∫ μ p(r) r dA with the Hertz pressure p = p0 √(1 − r²/a²), N = (2/3) π a² p0."""
    mu, N, a = 0.25, 80.0, 1.5e-4
    p0 = 3 * N / (2 * math.pi * a * a)
    torque = quad(lambda r: mu * p0 * math.sqrt(1 - (r / a) ** 2) * r * 2 * math.pi * r, 0, a)[0]
    assert mindlin.spin_limit(mu, N, a) == pytest.approx(torque, rel=1e-9)


def test_torsional_stiffness_of_a_circle():
    a, G1, G2 = 2e-4, _g(STEEL), _g(AL)
    assert mindlin.torsional_stiffness(a, a, G1, G2) == pytest.approx(
        16 / 3 * a ** 3 / (1 / G1 + 1 / G2), rel=1e-14)
