"""hertz/linear.py: the linear-spring baseline matched to Hertz at the preload."""

from __future__ import annotations

import pytest

from hertzfix import contact as hertz

E_STAR = 1.137e11          # steel on steel, E* = E / (2 (1 − ν²)), Pa
R = 0.01                   # m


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
