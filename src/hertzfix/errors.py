"""Domain exceptions of hertzfix, in one place (cvxpy's ``error.py`` habit).

Every error a user can cause derives from :class:`HertzfixError`; the CLI prints its message on one
line and exits with status 2. Messages name the field or file and say what was expected and what
came, e.g. ``contact 3: normal must be a unit 3-vector, got [0, 0, 0]``.
"""

from __future__ import annotations

__all__ = [
    "HertzfixError",
    "InvalidInput",
    "InvalidGrasp",
    "InvalidMaterial",
    "InvalidPart",
    "ConformingContact",
    "InfeasiblePreload",
    "SolverFailed",
    "PlanningError",
]


class HertzfixError(Exception):
    """Base class of every error hertzfix raises on purpose."""


class InvalidInput(HertzfixError, ValueError):
    """An input value is malformed (wrong shape, NaN, out of range, wrong type)."""


class InvalidGrasp(InvalidInput):
    """A grasp file or grasp object is malformed."""


class InvalidMaterial(InvalidInput):
    """A material name is unknown or a material specification is malformed."""


class InvalidPart(InvalidInput):
    """A mesh file cannot be loaded, or describes no part that can be held."""


class ConformingContact(InvalidInput):
    """The relative curvature is not positive definite on the tangent plane (docs/theory.md §3).

    The contact is conforming or interpenetrating; Hertz theory does not apply.
    """


class InfeasiblePreload(HertzfixError):
    """No preload with every force at least f_min holds the part in equilibrium.

    ``escape_twist`` (6,) float, (m/s, rad/s) up to scale: a direction in which the part moves away
    from every contact, from the dual of the feasibility problem (or None).
    """

    def __init__(self, message: str, escape_twist=None):
        super().__init__(message)
        self.escape_twist = escape_twist


class SolverFailed(HertzfixError):
    """A convex solver failed; the message carries a hint."""


class PlanningError(HertzfixError):
    """A planning request cannot be met (too few contacts, no reachable candidates, ...)."""


class OutOfTime(PlanningError):
    """[issue 31] No plan can be reported within the time limit (``hertzfix plan
    --time-limit``): the part's preparation had not ended by the last moment from which a
    search and the plan's verification could still end inside it. The command ends at its limit
    with exit status :data:`exit_status` and this one-line message."""

    exit_status = 3
