"""Boundary validation shared by the contact laws: float arrays, finite, with a sign.

Each check raises :class:`~hertzfix.errors.InvalidInput` naming the argument and what is wrong.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import InvalidInput

__all__ = ["as_finite", "as_positive", "as_nonnegative"]


def _shown(a: np.ndarray, bad: np.ndarray) -> str:
    """The offending entries of ``a`` on one line: the value of a scalar, else the first three
    bad entries with their indices (a message is one line, whatever the array's size)."""
    if a.ndim == 0:
        return f"{float(a)!r}"
    idx = np.argwhere(bad)
    def where(i):
        return tuple(int(j) for j in i) if a.ndim > 1 else int(i[0])

    shown = ", ".join(f"{float(a[tuple(i)])!r} at {where(i)}" for i in idx[:3])
    more = f" and {len(idx) - 3} more" if len(idx) > 3 else ""
    return f"{shown}{more} (of {a.size} entries)"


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
        raise InvalidInput(f"{name} must be finite, got {_shown(a, ~np.isfinite(a))}")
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
        raise InvalidInput(f"{name} must be > 0, got {_shown(a, a <= 0)}")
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
        raise InvalidInput(f"{name} must be >= 0, got {_shown(a, a < 0)}")
    return a
