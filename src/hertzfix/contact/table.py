"""Tabulated Hertz point-contact coefficients for batch evaluation (docs/theory.md §6).

Solving Eq. 2 exactly (``elliptic_parameters``) costs a vectorized Newton solve: ~5 µs per
contact, too slow for the 10⁵–10⁶ contacts a planner or a benchmark evaluates in one call.
The coefficients are smooth functions of s = ln(r_rel1/r_rel2), so they are tabulated once from
the exact solution on a uniform grid in s and interpolated with a cubic spline; outside the table
the exact solver is used. Accuracy (tests/test_batch.py): relative error below 1e-9.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from hertzfix.contact.ellipse import beta_coefficients, elliptic_parameters

__all__ = ["RATIO_TABLE_MAX", "tabulated_coefficients", "tabulated_beta1", "table_state",
           "install_table"]

#: Largest r_rel1/r_rel2 in the table (covers the eccentricities met in practice, e > 0.99999).
RATIO_TABLE_MAX = 1e6
#: Grid nodes; with spacing h = 13.8/4095 the spline's error ~h⁴·|f⁗| is below 1e-10.
_NODES = 4096
_FINE = 2**17


_TABLE: tuple | None = None     # (grid (_FINE,), table (_FINE, 4)), built at the first use


def _splines():
    global _TABLE
    if _TABLE is None:
        _TABLE = _build()
    return _TABLE


def table_state():
    """The table as built in this process ((grid, values) arrays), or None if it was not: for
    a process that prepared a part to hand it back with it (:func:`install_table`)."""
    return _TABLE


def install_table(state) -> None:
    """Use a table :func:`table_state` gave in another process of this same code (where none
    was built here yet): the same arrays the build would give, without the ~0.05 s build."""
    global _TABLE
    if _TABLE is None and state is not None:
        grid, values = state
        if grid.shape == (_FINE,) and values.shape == (_FINE, 4):
            _TABLE = (grid, values)


def _build():
    s = np.linspace(0.0, np.log(RATIO_TABLE_MAX), _NODES)
    m, m1 = elliptic_parameters(np.exp(s))
    b1, b2, b3 = beta_coefficients(np.sqrt(m), m1)
    # ln(m1) rather than e: e ~ sqrt(s) near s = 0 is not smooth, ln(1 − e²) is.
    spline = CubicSpline(s, np.stack([np.log(m1), b1, b2, b3], axis=-1), axis=0)
    # A dense table for linear interpolation (np.interp is ~10x faster than the spline): with
    # spacing h = 13.8/2^17 its error h²/8·|f''| is below 1e-10 (checked in tests/test_batch.py).
    fine = np.linspace(0.0, np.log(RATIO_TABLE_MAX), _FINE)
    return fine, spline(fine)


def _interp(ratio, columns):
    """Linear interpolation of table columns at s = ln(ratio) on the uniform grid: one index
    computation and one gather for all columns (faster than one np.interp per column)."""
    grid, table = _splines()
    h = grid[1] - grid[0]
    pos = np.clip(np.log(ratio), 0.0, grid[-1]) / h
    i = np.minimum(pos.astype(np.intp), len(grid) - 2)
    w = (pos - i)[..., None]
    lo, hi = table[i], table[i + 1]          # gather rows first: table[:, columns] copies it
    return (lo * (1.0 - w) + hi * w)[..., columns]


def tabulated_beta1(ratio):
    """β1 alone (the only coefficient the stiffness needs, Eq. 3), interpolated (§6).

    Parameters
    ----------
    ratio : (...) float
        r_rel1/r_rel2 >= 1, within the table (<= RATIO_TABLE_MAX; larger ratios are clipped —
        use :func:`tabulated_coefficients` when they can occur).

    Returns
    -------
    beta1 : (...) float, 1
    """
    return _interp(np.asarray(ratio, dtype=float), [1])[..., 0]


def tabulated_coefficients(ratio):
    """(e, β1, β2, β3) for r_rel1/r_rel2 = ratio, interpolated (docs/theory.md §6, Eq. 2).

    Parameters
    ----------
    ratio : (...) float
        r_rel1/r_rel2 >= 1; beyond RATIO_TABLE_MAX the exact solution is used.

    Returns
    -------
    e, beta1, beta2, beta3 : (...) float, 1
    """
    ratio = np.asarray(ratio, dtype=float)
    vals = _interp(ratio, [0, 1, 2, 3])
    e = np.sqrt(np.maximum(-np.expm1(vals[..., 0]), 0.0))
    b1, b2, b3 = vals[..., 1], vals[..., 2], vals[..., 3]
    out = ratio > RATIO_TABLE_MAX
    if np.any(out):
        m, m1x = elliptic_parameters(ratio[out])
        bx = beta_coefficients(np.sqrt(m), m1x)
        e, b1, b2, b3 = e.copy(), b1.copy(), b2.copy(), b3.copy()
        e[out] = np.sqrt(m)
        b1[out], b2[out], b3[out] = bx
    return e, b1, b2, b3
