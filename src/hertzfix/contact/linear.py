"""The linear-spring baseline F = k δ (the classic grasp model) and its match to Hertz.

docs/theory.md §6: the matched spring has the Hertz stiffness at the preload, k = F'(δ0).
"""

from __future__ import annotations

import numpy as np

from hertzfix.contact._validate import as_finite
from hertzfix.contact.point import point_stiffness

__all__ = ["linear_force", "linear_stiffness", "matched_spring_constant"]

def linear_force(delta, k):
    """Linear spring F = k δ for δ > 0, 0 when separated (the classic grasp model).

    Parameters
    ----------
    delta : (n,) float, m
    k : (n,) float, N/m

    Returns
    -------
    F : (n,) float, N
    """
    return np.asarray(k) * np.maximum(as_finite(delta, "overlap delta"), 0.0)


def linear_stiffness(delta, k):
    """Linear spring stiffness: k for δ > 0, 0 when separated.

    Parameters
    ----------
    delta : (n,) float, m
    k : (n,) float, N/m

    Returns
    -------
    k : (n,) float, N/m
    """
    d = as_finite(delta, "overlap delta")
    return np.where(d > 0, np.asarray(k, dtype=float), 0.0)


def matched_spring_constant(delta0, c):
    """Spring constant of the linear model matched to Hertz at the preload: k = F'(δ0).

    Parameters
    ----------
    delta0 : (n,) float, m
        Nominal preload overlap.
    c : (n,) float, N/m^(3/2)
        Hertz coefficient (Eq. 3).

    Returns
    -------
    k : (n,) float, N/m
    """
    return point_stiffness(delta0, c)
