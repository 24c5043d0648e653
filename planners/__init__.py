"""hertzfix.planners: where to put the contacts on a part, and how hard to preload them.

The core (``hertzfix``) never imports this package. Planners: ``greedy`` (log-det start),
``swap`` (multistart greedy + batched swap search, the default), ``random`` and ``exhaustive``
(baselines); every plan is refined continuously on the surface and finished with the stiffest
preload program.
"""

from . import baselines as baselines  # noqa: F401  (registers the planners)
from . import greedy as greedy  # noqa: F401
from . import swap as swap  # noqa: F401
from .base import PLANNERS as PLANNERS
from .base import Plan as Plan
from .base import get_planner as get_planner
from .problem import PlanSettings as PlanSettings
from .problem import Problem as Problem
from .problem import build_problem as build_problem

__all__ = ["PLANNERS", "Plan", "PlanSettings", "Problem", "build_problem", "get_planner"]
