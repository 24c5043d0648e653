"""Contact laws: Hertz point contact, Hertz line contact, the linear-spring baseline, and
Hertz–Mindlin friction (tangential and torsional stiffness, partial and full slip).

Every function is a pure, vectorized function of numpy arrays that broadcast against each other:
one entry per contact, ``delta : (n,) float, m``. Scalars work too. SI units throughout (m, N,
Pa; line-contact loads in N/m). Each function names the equation of ``docs/theory.md`` it implements
(and the paper's equation number, Lin, Burdick & Rimon).

The modules:

- :mod:`.ellipse`: the contact ellipse's eccentricity (Eq. 2) and the β coefficients (§6);
- :mod:`.point`: the point-contact laws (Eq. 3–5) and :class:`PointContact`;
- :mod:`.validity`: where Hertz theory holds (a ≤ 0.1 r, §6);
- :mod:`.line`: the line contact of two cylinders (§7, Eq. 6);
- :mod:`.linear`: the linear-spring baseline;
- :mod:`.table`: tabulated coefficients for batched evaluation;
- :mod:`.mindlin`: Hertz–Mindlin friction: no-slip tangential stiffness along the ellipse's axes
  (Cerruti), torsion, the spin limit, Cattaneo–Mindlin partial slip (§16);
- :mod:`.subsurface`, :mod:`.limits`: sub-surface stress, first yield and force limits (§6b);
- :mod:`.flat`: flat pads, the rigid flat punch on a planar face — normal, tangential, rocking
  and torsional stiffness, edge lift-off, the rounded rim's pressure and force limit (§21).

This package re-exports the public names of the first five, so ``hertz.point_force`` etc. work.
"""

from hertzfix.contact.ellipse import beta_coefficients, eccentricity, elliptic_parameters, eq2_ratio
from hertzfix.contact.line import line_force, line_overlap, line_overlap_limit, line_stiffness
from hertzfix.contact.linear import linear_force, linear_stiffness, matched_spring_constant
from hertzfix.contact.point import (
    PointContact,
    max_pressure,
    point_coefficient,
    point_contact,
    point_force,
    point_overlap,
    point_stiffness,
    point_stiffness_of_force,
    semi_axes,
    stress_limited_force,
    stress_limited_overlap,
)
from hertzfix.contact.validity import HERTZ_VALID_RATIO, valid_radius, validity_limited_overlap

__all__ = [
    "HERTZ_VALID_RATIO",
    "eccentricity",
    "elliptic_parameters",
    "eq2_ratio",
    "beta_coefficients",
    "point_coefficient",
    "point_force",
    "point_stiffness",
    "point_stiffness_of_force",
    "point_overlap",
    "max_pressure",
    "semi_axes",
    "valid_radius",
    "validity_limited_overlap",
    "stress_limited_overlap",
    "stress_limited_force",
    "PointContact",
    "point_contact",
    "line_overlap",
    "line_force",
    "line_stiffness",
    "line_overlap_limit",
    "linear_force",
    "linear_stiffness",
    "matched_spring_constant",
]
