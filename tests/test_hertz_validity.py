"""hertz/validity.py: the validity limit a <= 0.1 r (docs/theory.md §6)."""

from __future__ import annotations

import numpy as np
import pytest

from hertzfix import hertz
from hertzfix.errors import InvalidInput

E_STAR = 1.137e11          # steel on steel, E* = E / (2 (1 − ν²)), Pa
R = 0.01                   # m


def test_validity_limited_overlap_gives_a_equal_tenth_of_radius():
    """At the validity overlap the major semi-axis is exactly 0.1 of the given radius (Eq. 5)."""
    pc = hertz.point_contact([10 * R, R], [R, R], E_STAR)
    d = hertz.validity_limited_overlap(pc.r_rel2, pc.r_rel, pc.beta3, pc.m1)
    a, _ = pc.semi_axes(d)
    np.testing.assert_allclose(a, 0.1 * pc.r_rel2, rtol=1e-13)
    with pytest.raises(InvalidInput, match="radius"):
        hertz.validity_limited_overlap(0.0, 1.0, 1.0, 1.0)
