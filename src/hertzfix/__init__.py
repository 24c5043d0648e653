"""hertzfix: stiffness of parts held by frictionless Hertzian contacts, and fixture planning.

The core (this package) is pure functions over arrays plus small frozen dataclasses; the planners
live in :mod:`hertzfix.planners` and import the core, never the other way round.
"""

__version__ = "0.1.0"
