"""hertz/table.py: the tabulated point-contact coefficients against the exact solution of Eq. 2."""

import numpy as np
import pytest

from hertzfix import contact as hertz
from hertzfix.contact.table import tabulated_coefficients


@pytest.mark.parametrize("lo,hi", [(1.0, 1.0 + 1e-6), (1.0, 10.0), (10.0, 1e4), (1e4, 1e6)])
def test_table_matches_exact_solution(lo, hi):
    rng = np.random.default_rng(1)
    ratio = np.exp(rng.uniform(np.log(lo), np.log(hi), 500))
    e, b1, b2, b3 = tabulated_coefficients(ratio)
    m, m1 = hertz.elliptic_parameters(ratio)
    x1, x2, x3 = hertz.beta_coefficients(np.sqrt(m), m1)
    # 1e-9: linear interpolation on 2^17 nodes of a cubic spline on 4096 exact nodes.
    for got, want in [(b1, x1), (b2, x2), (b3, x3)]:
        np.testing.assert_allclose(got, want, rtol=1e-9)
    np.testing.assert_allclose(e, np.sqrt(m), atol=1e-8)


def test_table_beyond_range_is_exact():
    e, b1, _, _ = tabulated_coefficients(np.array([3e7]))
    m, m1 = hertz.elliptic_parameters(np.array([3e7]))
    assert b1[0] == hertz.beta_coefficients(np.sqrt(m), m1)[0][0]
