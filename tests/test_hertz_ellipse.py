"""hertz/ellipse.py: the eccentricity of the contact ellipse (Eq. 2) and the β coefficients
(docs/theory.md §6) against quadrature, series limits and published tables.

Every tolerance carries the reason for its size.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipe, ellipk

from hertzfix import contact as hertz
from hertzfix.errors import InvalidInput
from hertzfix.mechanics.formats import grasp_from_dict
from hertzfix.mechanics.grasp import analyze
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


@pytest.mark.parametrize("ratio", [1e4, 1e6])
def test_eccentricity_near_one(ratio, grasp_of, point_contact):
    """A general tip with relative radii r1/r2 = 1e4 and 1e6 on a flat face: finite answers,
    b/a = sqrt(1 − e²), and Eq. 2 satisfied."""
    k2 = 100.0
    finger = {"shape": "general", "principal": [k2, k2 / ratio],
              "directions": [[1, 0, 0], [0, 1, 0]], "material": "steel"}
    c = analyze(grasp_from_dict(grasp_of(point_contact(finger=finger, overlap=1e-7)))).contacts[0]
    assert c.r_rel[0] / c.r_rel[1] == pytest.approx(ratio, rel=1e-9)
    assert 0.99 < c.eccentricity < 1 and np.isfinite(c.force) and c.force > 0
    a, b = c.semi_axes
    m1 = (b / a) ** 2
    assert hertz.eq2_ratio(np.array([m1]))[0] == pytest.approx(ratio, rel=1e-8)
