"""hertz/validity.py: the validity limit a <= 0.1 r (docs/theory.md §6)."""

from __future__ import annotations

import numpy as np
import pytest

from hertzfix import contact as hertz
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


def test_valid_radius_is_the_smallest_relevant_radius():
    """min(r_rel2, each body's smallest radius of curvature); flat bodies do not limit."""
    n = np.array([0.0, 0.0, 1.0])
    P = np.eye(3) - np.outer(n, n)
    L_A = np.stack([P / 0.005, P / 0.005, np.zeros((3, 3))])     # a 5 mm sphere; a flat tip
    L_B = np.stack([np.zeros((3, 3)), np.diag([1 / 0.002, 0.0, 0.0]), np.zeros((3, 3))])
    r = hertz.valid_radius(np.array([0.01, 0.01, np.inf]), L_A, L_B)
    np.testing.assert_allclose(r[:2], [0.005, 0.002], rtol=1e-15)
    assert r[2] == np.inf
