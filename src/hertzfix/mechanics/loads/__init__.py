"""The fixture under load: load cases, the nonlinear equilibrium, lift-off and stress margins.

A load case (format ``hertzfix.loads/1``, SI units, the grasp's frame) is a set of forces F_k
applied at material points p_k of the part, a torque T and/or gravity (the weight m·g at the
centre of mass). The part, held by one-sided Hertz contacts with spherical tips, moves by a
finite rigid motion: a point x goes to X = o + t + R (x − o) (o the grasp's origin). Each contact's
overlap is the exact overlap of the fixed tip sphere with the displaced part's osculating
surface, δ_i = r_i − dist(y_i, ∂B) (docs/theory.md §4, §11), and it carries f_i = F_i(max(δ_i, 0))
(Eq. 3). Equilibrium Σ f_i ∇δ_i(q) = w(q) (§11) is solved by Newton's method with a
backtracking line search on the residual, to a residual of ``tol.load_rtol`` of the load.

Load model: forces keep their direction in the world and act at material points (they move
with the part: a dead load, as gravity and a tool's feed force are); the torque is constant in
the world. A solution in which a tip slides along the part by more than ``SLIDE_LIMIT`` of its
radius counts as not held (the part escapes along a motion the contacts do not restrain).

Friction (docs/theory.md §19): a contact with μ > 0 adds Mindlin's no-slip springs with
Cattaneo–Mindlin partial slip and Coulomb full slip at the current normal force (and with torsion
a spin spring up to the spin limit); each case then reports the multipliers at which the first
contact is in full slip and at which the part slides (:mod:`.friction`).

Array convention: rows over the m contacts — points (m, 3), normals (m, 3); twists and wrenches
translation first (m, rad | N, N·m), torques about the grasp's origin.
"""

from __future__ import annotations

from hertzfix.mechanics.loads.cases import (
    CaseResult,
    analyze_case,
    analyze_loads,
    contact_force_limits,
    loads_stiffness,
    loads_to_dict,
)
from hertzfix.mechanics.loads.equilibrium import (
    LINE_SEARCH_HALVINGS,
    MAX_ITERATIONS,
    SHORT_STEP,
    STAGNATION,
    Solution,
    linear_displacement,
    point_displacement,
    reference_pose,
    solve_equilibrium,
    twist_between,
)
from hertzfix.mechanics.loads.events import (
    EVENT_RTOL,
    FIRST_STEP,
    MAX_GROWTH,
    MULTIPLIER_MAX,
    NARROW,
    OVERSHOOT,
    STEP_HALVINGS,
    find_multiplier,
)
from hertzfix.mechanics.loads.friction import (
    FrictionModel,
    friction_model,
    friction_state,
    frictional_stiffness,
    tangential_law,
)
from hertzfix.mechanics.loads.overlap import (
    ROUNDOFF,
    SLIDE_LIMIT,
    ContactModel,
    Osculating,
    contact_model,
    osculating,
    overlaps,
    rotation_matrix,
    slide,
    surface_distance,
)
from hertzfix.mechanics.loads.reader import (
    CASE_FIELDS,
    LOADS_FORMAT,
    LoadCase,
    Loads,
    case_wrench,
    load_loads,
    load_loads_dict,
    loads_from_dict,
)

__all__ = [
    "LOADS_FORMAT",
    "LoadCase",
    "Loads",
    "loads_from_dict",
    "load_loads",
    "load_loads_dict",
    "case_wrench",
    "ContactModel",
    "contact_model",
    "Osculating",
    "osculating",
    "surface_distance",
    "Solution",
    "solve_equilibrium",
    "CaseResult",
    "analyze_case",
    "find_multiplier",
    "reference_pose",
    "analyze_loads",
    "contact_force_limits",
    "linear_displacement",
    "point_displacement",
    "loads_to_dict",
    "rotation_matrix",
    "MULTIPLIER_MAX",
    "CASE_FIELDS",
    "ROUNDOFF",
    "SLIDE_LIMIT",
    "overlaps",
    "slide",
    "LINE_SEARCH_HALVINGS",
    "MAX_ITERATIONS",
    "SHORT_STEP",
    "STAGNATION",
    "twist_between",
    "EVENT_RTOL",
    "FIRST_STEP",
    "MAX_GROWTH",
    "NARROW",
    "OVERSHOOT",
    "STEP_HALVINGS",
    "loads_stiffness",
    "FrictionModel",
    "friction_model",
    "friction_state",
    "frictional_stiffness",
    "tangential_law",
]
