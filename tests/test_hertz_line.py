"""hertz/line.py: the Hertz line contact of two cylinders (docs/theory.md §7, Eq. 6)."""

from __future__ import annotations

import numpy as np
import pytest

from hertzfix import contact as hertz
from hertzfix.errors import InvalidInput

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
