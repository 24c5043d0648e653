"""The application layer: what a user runs, on top of the core and the planners.

It is the only part of :mod:`hertzfix` that imports :mod:`hertzfix.planners` (the core never
does). Today it holds the Python front door :func:`hertzfix.app.python_api.plan`, reached as
``hertzfix.plan``.
"""

from .python_api import Plan as Plan
from .python_api import plan as plan

__all__ = ["Plan", "plan"]
