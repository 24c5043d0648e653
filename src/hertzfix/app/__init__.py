"""The application layer: what a user runs, on top of the core and the planners.

It is the only part of :mod:`hertzfix` that imports :mod:`hertzfix.planners` (the core never
does). Today it holds the Python front door :func:`hertzfix.app.python_api.plan`, reached as
``hertzfix.plan``. Its names are resolved on first use (PEP 562), so that ``hertzfix.app.cli``
starts without the planners and scipy: ``plan --time-limit`` counts their import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__all__ = ["Plan", "plan"]

if TYPE_CHECKING:
    from hertzfix.app.python_api import Plan as Plan
    from hertzfix.app.python_api import plan as plan


def __getattr__(name):
    if name in __all__:
        from hertzfix.app import python_api

        return getattr(python_api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
