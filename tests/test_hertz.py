"""Numbers for the contact laws of ``hertzfix.hertz`` (docs/theory.md §6, §7).

Every tolerance carries the reason for its size.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipe, ellipk

from hertzfix import hertz
from hertzfix.errors import InvalidInput
from hertzfix.tol import tol

DATA = Path(__file__).parent / "data"
E_STAR = 1.137e11          # steel on steel, E* = E / (2 (1 − ν²)), Pa
R = 0.01                   # m


def _literal_betas(e):
    """β1..β3 exactly as docs/theory.md §6 writes them, with scipy's K, E (cancels as e → 0)."""
    m = e * e
    K, E = ellipk(m), ellipe(m)
    phi = (K - E) * (E / (1 - m) - K)
    b3 = np.sqrt(2) * (1 - m) ** 0.25 * phi**0.25 / (e * np.sqrt(K))
    return np.pi * b3 / (2 * (1 - m) ** 0.25 * K), np.pi / (2 * b3 * (1 - m) ** 0.25 * K), b3


def _quad_elliptic(m1, m=None):
    """K, K − E and (1 − e²)⁻¹E − K by adaptive quadrature of cancellation-free integrands.

    With Δ = sqrt(cos²θ + m1 sin²θ): K = ∫Δ⁻¹, K − E = m ∫ sin²θ/Δ, E/m1 − K = (m/m1) ∫ cos²θ/Δ
    (θ from 0 to π/2). Independent of scipy's ellipk/ellipe and of Carlson's R_D. Pass m too
    when m1 is close to 1 (1 − m1 would lose its digits).
    """
    m = 1.0 - m1 if m is None else m

    def integral(f):
        return quad(f, 0.0, np.pi / 2, points=[np.pi / 2 * (1 - 1e-3)], limit=400,
                    epsabs=0.0, epsrel=1e-13)[0]

    delta = lambda t: np.sqrt(np.cos(t) ** 2 + m1 * np.sin(t) ** 2)  # noqa: E731
    K = integral(lambda t: 1.0 / delta(t))
    kme = m * integral(lambda t: np.sin(t) ** 2 / delta(t))
    num = m / m1 * integral(lambda t: np.cos(t) ** 2 / delta(t))
    return K, kme, num


# ---------------------------------------------------------------------------------------------
# Eq. 2: eccentricity
# ---------------------------------------------------------------------------------------------

def test_eq2_residual_over_ratios_1_to_1e6():
    near_one = [1.0, 1 + 1e-9, 1 + 1e-6, 1 + 1e-5 * (1 - 1e-9), 1 + 1e-5 * (1 + 1e-9)]
    ratios = np.concatenate([near_one, np.logspace(0, 6, 25)])
    m, m1 = hertz.elliptic_parameters(ratios)
    e = hertz.eccentricity(ratios)
    assert e[0] == 0.0 and m1[0] == 1.0
    np.testing.assert_allclose(m + m1, 1.0, rtol=0, atol=4e-16)  # both from one s; 2 ulp of 1
    for ratio, mi, m1i in zip(ratios[1:], m[1:], m1[1:], strict=True):
        if mi == 0:
            continue
        _, kme, num = _quad_elliptic(m1i, mi)
        # quad is good to ~1e-13 relative on these smooth integrands; the root itself to ~1e-15
        assert num / kme == pytest.approx(ratio, rel=1e-11)
        # the root in the R_D form is exact to a few ulp of ln(ratio)
        assert hertz.eq2_ratio(m1i) == pytest.approx(ratio, rel=1e-14)
    # the literal K, E form of Eq. 2 agrees where it does not cancel (1.5 <= ratio <= 1e6)
    sel = (ratios > 1.5)
    K, E = ellipk(m[sel]), ellipe(m[sel])
    # near e → 1, 1/(1 − m) with m rounded loses ~|log10 m1| digits: 1e-9 covers m1 >= 1e-7
    np.testing.assert_allclose((E / (1 - m[sel]) - K) / (K - E), ratios[sel], rtol=1e-9)


def test_eccentricity_is_monotone_and_continuous_at_series_switch():
    ratios = np.logspace(0, 6, 2001)
    e = hertz.eccentricity(ratios)
    assert np.all(np.diff(e) > 0)
    m, m1 = hertz.elliptic_parameters(ratios)
    assert np.all(np.diff(m1) < 0)
    # across the series/bisection switch at ratio − 1 = 1e-5 the two m agree: the series error
    # is ~ u^4 / u ~ 1e-15 relative and the bisection m is good to ~1e-16 / m ~ 1e-11 relative
    lo, hi = hertz.elliptic_parameters([1 + 1e-5 * (1 - 1e-12), 1 + 1e-5 * (1 + 1e-12)])[0]
    assert hi == pytest.approx(lo, rel=1e-9)


def test_eccentricity_extremes_and_accuracy_of_k_prime():
    # m1 = (b/a)² ~ 1/(ratio ln(4/k')) as k' → 0: the bisection must keep m1 to full relative
    # precision (the residual in R_D form is exact), 1e-13 allows for quad's own error
    for ratio in (1e3, 1e6, 1e9):
        _, m1 = hertz.elliptic_parameters(ratio)
        _, kme, num = _quad_elliptic(float(m1))
        assert num / kme == pytest.approx(ratio, rel=1e-10)
    assert float(hertz.eccentricity(1e12)) < 1.0


def test_two_thirds_approximation_close_for_moderate_ratios():
    ratios = np.array([1.0, 1.5, 2.0, 3.0, 5.0, 10.0])
    _, m1 = hertz.elliptic_parameters(ratios)
    a_over_b = 1.0 / np.sqrt(m1)
    # Johnson's a/b ≈ (r1/r2)^(2/3) for moderate ratios: we observe ≤ 0.4% up to 3, ≤ 3.2% at 10
    rel = ratios ** (2 / 3) / a_over_b - 1
    assert np.all(np.abs(rel[ratios <= 3]) < 0.005)
    assert np.all(np.abs(rel) < 0.035)
    e_approx = hertz.eccentricity(ratios, exact=False)
    np.testing.assert_allclose(e_approx, np.sqrt(1 - ratios ** (-4 / 3)), rtol=1e-15)
    # and the resulting Hertz coefficient c differs by < 1% up to ratio 10 (β1 is flat in e)
    c_exact = hertz.point_contact(ratios * R, R, E_STAR).c
    c_approx = hertz.point_contact(ratios * R, R, E_STAR, exact=False).c
    np.testing.assert_allclose(c_approx, c_exact, rtol=0.01)


@pytest.mark.parametrize("bad", [0.5, np.nan, np.inf, -1.0])
def test_eccentricity_rejects_bad_ratio(bad):
    with pytest.raises(InvalidInput, match="ratio"):
        hertz.eccentricity([2.0, bad])


# ---------------------------------------------------------------------------------------------
# β coefficients
# ---------------------------------------------------------------------------------------------

def test_betas_tend_to_one_and_series_is_continuous():
    b = np.array(hertz.beta_coefficients(0.0))
    assert np.all(b == 1.0)
    e_s = tol.e_series
    below = np.array(hertz.beta_coefficients(e_s * (1 - 1e-12)))
    above = np.array(hertz.beta_coefficients(e_s * (1 + 1e-12)))
    # the series is exact to O(m⁴) ~ 1e-32 there and the R_D closed form has no cancellation:
    # they must agree to rounding (4 ulp)
    np.testing.assert_allclose(below, above, rtol=0, atol=1e-15)
    # the series' own coefficients, against the closed form at e = 0.03 (m² terms ~ 3e-9,
    # neglected m⁴ terms ~ 1e-13)
    e = 0.03
    m = e * e
    series = np.array([1 + 3 / 256 * m**2 * (1 + m), 1 + 5 / 256 * m**2 * (1 + m),
                       1 - 1 / 256 * m**2 * (1 + m)])
    np.testing.assert_allclose(np.array(hertz.beta_coefficients(e)), series, rtol=0, atol=1e-12)


def test_betas_closed_form_matches_formulas_md_and_quadrature():
    e = np.array([0.05, 0.3, 0.6, 0.9, 0.99, 0.999])
    # theory.md's literal K, E form is accurate away from e → 0: 1e-12 (it loses ~|log10 e²|
    # digits to K − E; at e = 0.05 that is ~3 of 16)
    np.testing.assert_allclose(np.array(hertz.beta_coefficients(e)), np.array(_literal_betas(e)),
                               rtol=1e-12)
    # near e → 1 pass m1 directly and compare with quadrature (independent of scipy's K, E);
    # quad's 1e-13 relative error, raised to the 1/4 and 1/2 powers, stays below 1e-12
    for m1 in (1e-4, 1e-8, 1e-12, 0.5, 1 - 1e-6):
        K, kme, num = _quad_elliptic(m1)
        m = 1 - m1
        e = np.sqrt(m)
        b3 = np.sqrt(2) * m1**0.25 * (kme * num) ** 0.25 / (e * np.sqrt(K))
        b1 = np.pi * b3 / (2 * m1**0.25 * K)
        b2 = np.pi / (2 * b3 * m1**0.25 * K)
        got = np.array(hertz.beta_coefficients(e, m1=m1))
        np.testing.assert_allclose(got, [b1, b2, b3], rtol=1e-12)


def test_beta_rejects_e_out_of_range():
    with pytest.raises(InvalidInput, match="eccentricity"):
        hertz.beta_coefficients([0.2, 1.0])


# ---------------------------------------------------------------------------------------------
# Point contact: circular limit, derivatives, inverses
# ---------------------------------------------------------------------------------------------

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


def test_validity_limited_overlap_gives_a_equal_tenth_of_radius():
    """At the validity overlap the major semi-axis is exactly 0.1 of the given radius (Eq. 5)."""
    pc = hertz.point_contact([10 * R, R], [R, R], E_STAR)
    d = hertz.validity_limited_overlap(pc.r_rel2, pc.r_rel, pc.beta3, pc.m1)
    a, _ = pc.semi_axes(d)
    np.testing.assert_allclose(a, 0.1 * pc.r_rel2, rtol=1e-13)
    with pytest.raises(InvalidInput, match="radius"):
        hertz.validity_limited_overlap(0.0, 1.0, 1.0, 1.0)


def test_matched_linear_spring():
    pc = hertz.point_contact(3 * R, R, E_STAR)
    d0 = 2e-6
    k = hertz.matched_spring_constant(d0, pc.c)
    assert k == pytest.approx(float(pc.stiffness(d0)), rel=1e-15)
    assert float(hertz.linear_stiffness(d0, k)) == k
    assert float(hertz.linear_force(d0, k)) == pytest.approx(k * d0, rel=1e-15)
    # the matched spring overestimates the Hertz force at the preload by 3/2 (F = (2/3) F' δ)
    assert float(hertz.linear_force(d0, k)) == pytest.approx(1.5 * float(pc.force(d0)), rel=1e-14)
    assert float(hertz.linear_force(-1e-6, k)) == 0.0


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


# ---------------------------------------------------------------------------------------------
# Independent published source: Timoshenko & Goodier, Sec. 140 (Whittemore & Petrenko)
# ---------------------------------------------------------------------------------------------

def test_timoshenko_goodier_table_of_m_and_n():
    ref = json.loads((DATA / "hertz_elliptic_reference.json").read_text())
    theta = np.radians(ref["theta_deg"])
    ratio = (1 + np.cos(theta)) / (1 - np.cos(theta))
    ratio[np.isclose(theta, np.pi / 2)] = 1.0       # cos(90°) rounds to 6e-17
    r2 = 0.02
    r1 = ratio * r2
    load = 25.0
    pc = hertz.point_contact(r1, r2, E_STAR)
    a, b = pc.semi_axes(pc.overlap(load))
    a_plus_b = 0.5 * (1 / r1 + 1 / r2)
    scale = np.cbrt(3 * load / (4 * E_STAR * a_plus_b))
    # hand-computed 3-decimal table: we observe |Δ| ≤ 0.0021 (θ = 70°); 0.0025 is the table's
    # half-unit of rounding plus the documented slips of the early tables (see the JSON)
    np.testing.assert_allclose(a / scale, ref["m"], rtol=0, atol=0.0025)
    np.testing.assert_allclose(b / scale, ref["n"], rtol=0, atol=0.0025)
    # and on average much better than the worst entry: rounding alone gives ~0.0003 rms
    rms = np.sqrt(np.mean(np.concatenate([a / scale - ref["m"], b / scale - ref["n"]]) ** 2))
    assert rms < 0.001


# ---------------------------------------------------------------------------------------------
# Boussinesq check of Eq. 3–5 (docs/theory.md §6)
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# Line contact (docs/theory.md §7)
# ---------------------------------------------------------------------------------------------

LINE = dict(E_A=207e9, nu_A=0.3, E_B=68.9e9, nu_B=0.33, r_rel=0.005, depth_A=0.01, depth_B=0.02)


def test_line_law_direct_formula():
    F = np.array([10.0, 1e3, 1e5])
    E_star = 1 / ((1 - 0.3**2) / 207e9 + (1 - 0.33**2) / 68.9e9)
    b = np.sqrt(4 * F * LINE["r_rel"] / (np.pi * E_star))
    expected = sum(F * (1 - nu**2) / (np.pi * E) * (2 * np.log(2 * ell / b) - nu / (1 - nu))
                   for E, nu, ell in [(207e9, 0.3, 0.01), (68.9e9, 0.33, 0.02)])
    # same formula rearranged into C F (L̄ − ln F): rounding only
    np.testing.assert_allclose(hertz.line_overlap(F, **LINE), expected, rtol=1e-13)


def test_line_force_inverts_overlap_and_stiffness_is_derivative():
    F = np.array([1e-3, 1.0, 1e3, 1e5, 1e6])
    delta = hertz.line_overlap(F, **LINE)
    # Lambert W plus Newton polish on y − ln y = w: exact to a few ulp of y
    np.testing.assert_allclose(hertz.line_force(delta, **LINE), F, rtol=1e-12)
    assert np.all(np.diff(delta) > 0)
    h = delta * 1e-5
    fd = (hertz.line_force(delta + h, **LINE) - hertz.line_force(delta - h, **LINE)) / (2 * h)
    # central difference: truncation (h/δ)² ~ 1e-10 times the log curvature, rounding ~ 1e-11
    np.testing.assert_allclose(hertz.line_stiffness(delta, **LINE), fd, rtol=1e-8)
    assert float(hertz.line_force(0.0, **LINE)) == 0.0
    assert float(hertz.line_stiffness(0.0, **LINE)) == 0.0


def test_line_law_valid_range():
    F_crit, d_crit = hertz.line_overlap_limit(**LINE)
    # at the end of the monotone branch dδ/dF = 0 (the log term equals 1 + ν/(1−ν) weighted)
    F_near = F_crit * (1 - 1e-6)
    np.testing.assert_allclose(hertz.line_overlap(F_near, **LINE), d_crit, rtol=1e-10)
    # close to the branch point F(δ) has a square-root singularity, so compare in δ (the
    # forward map is well conditioned there): rounding only
    d = d_crit * (1 - 1e-6)
    assert float(hertz.line_overlap(hertz.line_force(d, **LINE), **LINE)) == pytest.approx(
        d, rel=1e-12)
    with pytest.raises(InvalidInput, match="monotone range"):
        hertz.line_force(d_crit * 1.01, **LINE)
    with pytest.raises(InvalidInput, match="monotone range"):
        hertz.line_overlap(F_crit * 1.01, **LINE)
    with pytest.raises(InvalidInput, match="r_rel"):
        hertz.line_overlap(1.0, **{**LINE, "r_rel": -0.01})
