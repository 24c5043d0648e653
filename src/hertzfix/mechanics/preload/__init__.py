"""Frictionless equilibrium of a held part and the programs over its preloads.

Array conventions (docs/theory.md §1, §2): contact i has the overlap gradient
``g_i = ∇δ_i = −(n_i; ρ_i × n_i)`` (Eq. 9), translation first; ``G`` is ``(m, d)`` with these rows,
``d = 6`` in space and ``d = 3`` in the plane (``(v_x, v_y, ω_z)``, planar rows ``−(n; ρ × n)_z``).
Normal forces ``f`` are ``(m,)`` in N, every ``f_i > 0``; equilibrium is ``Gᵀ f = 0``.
Internally every program is scaled (docs/theory.md §8) with :mod:`hertzfix.mechanics.frames`.

The modules:

- :mod:`.wrench`: the grasp matrix, the equilibrium residual, per-contact force bounds;
- :mod:`.feasibility`: does a preload exist (HiGHS LPs), the escape twist when it does not;
- :mod:`.solver`: the Clarabel call shared by the conic programs;
- :mod:`.nearest`: the nearest-equilibrium QP (the cheap screening program);
- :mod:`.program`: the stiffest-preload conic program and the local method;
- :mod:`.friction`: the same programs with Coulomb friction cones, the smallest μ (§18);
- :mod:`.clamps`: the least clamp forces that hold load cases with a margin (§22).

This package re-exports their public names.
"""

from hertzfix.mechanics.preload.clamps import ClampForces, minimal_clamp_forces
from hertzfix.mechanics.preload.feasibility import Feasibility, check_feasible
from hertzfix.mechanics.preload.friction import (
    FrictionalPreload,
    FrictionalStiffestResult,
    MinFriction,
    min_friction,
    nearest_equilibrium_friction,
    stiffest_preload_friction,
)
from hertzfix.mechanics.preload.nearest import (
    NearestEquilibrium,
    NearestEquilibriumQP,
    nearest_equilibrium,
)
from hertzfix.mechanics.preload.program import (
    PreloadResult,
    StiffestPreloadProgram,
    local_preload,
    prepare_program,
    stiffest_preload,
    stiffness_of_forces,
)
from hertzfix.mechanics.preload.wrench import equilibrium_residual, grasp_matrix

__all__ = [
    "grasp_matrix",
    "equilibrium_residual",
    "Feasibility",
    "check_feasible",
    "NearestEquilibrium",
    "NearestEquilibriumQP",
    "nearest_equilibrium",
    "PreloadResult",
    "StiffestPreloadProgram",
    "stiffest_preload",
    "prepare_program",
    "local_preload",
    "stiffness_of_forces",
    "FrictionalPreload",
    "FrictionalStiffestResult",
    "MinFriction",
    "nearest_equilibrium_friction",
    "min_friction",
    "stiffest_preload_friction",
    "ClampForces",
    "minimal_clamp_forces",
]
