"""limits.py: force limits of point and line contacts (docs/theory.md §6, §6b, §7) — each limit
checked by putting it back into the law it inverts."""

import numpy as np
import pytest

from hertzfix import contact as hertz
from hertzfix.contact import limits
from hertzfix.errors import InvalidInput
from hertzfix.materials import Material, get_material

E_STAR = 7.5e10            # Pa, aluminium on steel (about)
R_REL = 0.004              # m


def test_line_half_width_and_pressure_closed_forms():
    """b = (4 F r/(π E*))^(1/2) and p0 = 2F/(π b) (Eq. 6's Hertz line contact)."""
    F = np.array([10.0, 1e3, 1e5])
    b = limits.line_half_width(F, R_REL, E_STAR)
    np.testing.assert_allclose(b, np.sqrt(4 * F * R_REL / (np.pi * E_STAR)), rtol=1e-15)
    np.testing.assert_allclose(limits.line_max_pressure(F, R_REL, E_STAR), 2 * F / (np.pi * b),
                               rtol=1e-14)


def test_line_limits_invert_the_pressure_and_the_half_width():
    p0 = np.array([2e8, 6e8])
    F = limits.line_stress_limited_load(p0, R_REL, E_STAR)
    np.testing.assert_allclose(limits.line_max_pressure(F, R_REL, E_STAR), p0, rtol=1e-14)
    r = np.array([0.002, 0.05])
    F = limits.line_validity_limited_load(r, R_REL, E_STAR)
    np.testing.assert_allclose(limits.line_half_width(F, R_REL, E_STAR),
                               hertz.HERTZ_VALID_RATIO * r, rtol=1e-14)


def test_point_limits_are_the_smaller_of_stress_and_validity():
    """The stress limit puts the governing body at first yield / SF; the validity limit puts
    a at 0.1 r; the limit is the smaller, and the label says which."""
    law = hertz.point_contact(np.array([0.02, 0.5]), np.array([0.01, 0.3]), E_STAR)
    yl = limits.YieldLimit.of(get_material("aluminium-6061"),
                              [get_material("bearing-steel")] * 2, "tresca", 1.5)
    r_valid = np.array([0.01, 0.3])
    pl = limits.point_limits(law, yl, r_valid)
    p_lim = np.nanmin(pl.p0_limit, axis=1)
    d_stress = law.overlap(pl.force_stress)
    np.testing.assert_allclose(law.p_max(d_stress), p_lim, rtol=1e-12)
    a, _ = law.semi_axes(law.overlap(pl.force_validity))
    np.testing.assert_allclose(a, hertz.HERTZ_VALID_RATIO * r_valid, rtol=1e-12)
    np.testing.assert_array_equal(pl.force_limit, np.minimum(pl.force_stress, pl.force_validity))
    assert pl.limit == tuple("validity" if v < s else "stress"
                             for s, v in zip(pl.force_stress, pl.force_validity, strict=True))
    # at the stress limit the governing body (the smaller p0 limit) is at ratio 1
    np.testing.assert_allclose(np.nanmax(pl.stress_ratios(law.p_max(d_stress)), axis=1), 1.0,
                               rtol=1e-12)


def test_unknown_yield_leaves_the_validity_limit():
    custom = Material(200e9, 0.3)                                   # no yield strength
    yl = limits.YieldLimit.of(custom, [custom], "tresca", 1.5)
    law = hertz.point_contact(np.array([0.02]), np.array([0.01]), E_STAR)
    pl = limits.point_limits(law, yl, np.array([0.01]))
    assert np.isnan(pl.force_stress[0]) and np.isnan(pl.force_limit[0])
    assert pl.limit == ("validity",) and pl.force_validity[0] > 0
    with pytest.raises(InvalidInput, match="contact 0"):
        limits.require_known(yl, pl.force_limit)
