"""Boundary validation shared by the contact laws: float arrays, finite, with a sign.

Each check raises :class:`~hertzfix.errors.InvalidInput` naming the argument and what is wrong.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInput

__all__ = ["as_finite", "as_positive", "as_nonnegative"]


def as_finite(x, name: str) -> np.ndarray:
    """``x`` as a float array, every entry finite (boundary validation).

    Parameters
    ----------
    x : array_like
    name : str
        How the message names the argument.

    Returns
    -------
    numpy.ndarray of float

    Raises
    ------
    InvalidInput
        ``"<name> must be ..., got <x>"``.
    """
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"{name} must be finite, got {x!r}")
    return a


def as_positive(x, name: str) -> np.ndarray:
    """``x`` as a float array, every entry finite and > 0 (boundary validation).

    Parameters
    ----------
    x : array_like
    name : str
        How the message names the argument.

    Returns
    -------
    numpy.ndarray of float

    Raises
    ------
    InvalidInput
        ``"<name> must be ..., got <x>"``.
    """
    a = as_finite(x, name)
    if np.any(a <= 0):
        raise InvalidInput(f"{name} must be > 0, got {x!r}")
    return a


def as_nonnegative(x, name: str) -> np.ndarray:
    """``x`` as a float array, every entry finite and >= 0 (boundary validation).

    Parameters
    ----------
    x : array_like
    name : str
        How the message names the argument.

    Returns
    -------
    numpy.ndarray of float

    Raises
    ------
    InvalidInput
        ``"<name> must be ..., got <x>"``.
    """
    a = as_finite(x, name)
    if np.any(a < 0):
        raise InvalidInput(f"{name} must be >= 0, got {x!r}")
    return a
