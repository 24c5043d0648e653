"""Force limits of contacts: first yield of either body / SF, and Hertz validity (§6, §6b, §7).

A contact's largest force is the smaller of

- the **stress** limit: the peak pressure p0 at which the weaker body first yields, with each
  body's own ν and σY and the sub-surface factor c(b/a, ν) of :mod:`hertzfix.contact.subsurface`,
  divided by the safety factor SF (Tresca: 2 c p0 ≤ σY/SF; von Mises: c p0 ≤ σY/SF), and
- the **validity** limit: the contact's semi-axis a (half-width b for a line contact) at most
  ``HERTZ_VALID_RATIO`` = 0.1 of the smaller relevant radius (docs/theory.md §6).

A body without a yield strength (a custom material without ``yield_strength``) leaves the stress
limit of its contacts unknown (NaN); a preload program that needs the limit refuses, naming the
body and the field (:func:`require_known`). Arrays are rows over contacts; SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hertzfix import contact as hertz
from hertzfix.contact import subsurface
from hertzfix.errors import InvalidInput

__all__ = ["BODIES", "YieldLimit", "PointLimits", "point_limits", "line_half_width",
           "line_max_pressure", "line_stress_limited_load", "line_validity_limited_load",
           "require_known", "force_limits"]

#: The two bodies of a contact, in the order of every (n, 2) array here.
BODIES = ("part", "finger")


@dataclass(frozen=True)
class YieldLimit:
    """First-yield pressure of the two bodies of contacts (docs/theory.md §6b).

    yield_strength, nu : (n, 2) float (Pa, 1), columns (part, finger); criterion "tresca" |
    "von-mises"; safety_factor > 0.
    """

    yield_strength: np.ndarray
    nu: np.ndarray
    criterion: str = "tresca"
    safety_factor: float = 1.5

    def __post_init__(self):
        if self.criterion not in subsurface.CRITERIA:
            raise InvalidInput(f"criterion must be 'tresca' or 'von-mises', got {self.criterion!r}")
        if not (isinstance(self.safety_factor, (int, float)) and self.safety_factor > 0
                and np.isfinite(self.safety_factor)):
            raise InvalidInput(f"--safety-factor must be a positive number, got "
                               f"{self.safety_factor!r}")

    @classmethod
    def of(cls, part_material, finger_materials, criterion="tresca", safety_factor=1.5):
        """The first-yield data of n contacts of one part (docs/theory.md §6b).

        Parameters
        ----------
        part_material : Material
        finger_materials : sequence of Material
            One per contact.
        criterion : {"tresca", "von-mises"}
        safety_factor : float

        Returns
        -------
        YieldLimit
        """
        ys = np.array([[part_material.yield_strength, f.yield_strength] for f in finger_materials])
        nu = np.array([[part_material.nu, f.nu] for f in finger_materials])
        return cls(ys.reshape(-1, 2), nu.reshape(-1, 2), criterion, float(safety_factor))

    def take(self, idx) -> YieldLimit:
        """The limit of some of the contacts.

        Parameters
        ----------
        idx : int array or bool mask

        Returns
        -------
        YieldLimit
        """
        return YieldLimit(self.yield_strength[idx], self.nu[idx], self.criterion,
                          self.safety_factor)

    def factors(self, b_over_a, depth=True):
        """c(b/a, ν) and the depth z/b of the maximum for both bodies (docs/theory.md §6b).

        Parameters
        ----------
        b_over_a : (n,) float, 1
            Aspect of each contact ellipse.
        depth : bool
            False: skip the depths (half the interpolation work).

        Returns
        -------
        c : (n, 2) float, 1
            (part, finger); NaN where ν is outside the table.
        z : (n, 2) float, 1, or None
        """
        r, nu = np.broadcast_arrays(np.asarray(b_over_a, dtype=float)[..., None], self.nu)
        # the table covers ν in [0, 0.5]; a body outside it has an unknown limit (NaN)
        ok = (nu >= subsurface.NU_RANGE[0]) & (nu <= subsurface.NU_RANGE[1])
        c, z = subsurface.stress_factor(r, np.where(ok, nu, 0.3), self.criterion, depth)
        return np.where(ok, c, np.nan), (np.where(ok, z, np.nan) if depth else None)

    def pressures(self, b_over_a):
        """First-yield peak pressure over the safety factor of both bodies (docs/theory.md §6b).

        Parameters
        ----------
        b_over_a : (n,) float, 1

        Returns
        -------
        (n, 2) float, Pa
            (part, finger); NaN where a yield strength is unknown.
        """
        c, _ = self.factors(b_over_a, depth=False)
        return subsurface.first_yield_pressure(self.yield_strength, c, self.criterion,
                                               self.safety_factor)


@dataclass(frozen=True)
class PointLimits:
    """Force limits of point contacts (n,) and what governs them.

    factor, depth (n, 2): c(b/a, ν) and z/b of the maximum for (part, finger); p0_limit (n, 2) Pa;
    governing (n,) int index into BODIES of the smaller p0_limit, −1 if a body's yield is
    unknown; force_stress (n,) N (NaN if unknown); force_validity (n,) N; force_limit (n,) N,
    the smaller (NaN if the stress limit is unknown); limit (n,) "stress" | "validity", the one
    that binds ("validity" where the stress limit is unknown: it is the only one known).
    """

    factor: np.ndarray
    depth: np.ndarray
    p0_limit: np.ndarray
    governing: np.ndarray
    force_stress: np.ndarray
    force_validity: np.ndarray
    force_limit: np.ndarray
    limit: tuple

    def stress_ratios(self, p0):
        """p0 / p0_limit per body: 1 at first yield / SF (docs/theory.md §6b).

        Parameters
        ----------
        p0 : (n,) float, Pa

        Returns
        -------
        (n, 2) float, 1
            (part, finger); NaN where unknown.
        """
        return np.asarray(p0, dtype=float)[:, None] / self.p0_limit


def _governing(p0_limit):
    known = np.all(np.isfinite(p0_limit), axis=1)
    return np.where(known, np.argmin(np.where(np.isfinite(p0_limit), p0_limit, np.inf), axis=1),
                    -1)


def point_limits(law: hertz.PointContact, yl: YieldLimit, valid_radius):
    """Stress and validity force limits of Hertz point contacts (docs/theory.md §6, §6b).

    Parameters
    ----------
    law : hertz.PointContact with n contacts
    yl : YieldLimit of the n contacts
    valid_radius : (n,) float, m
        The smaller relevant radius for Hertz validity (r_rel2 and the bodies' radii).

    Returns
    -------
    PointLimits
    """
    ratio = np.sqrt(law.m1)                         # b/a, exact from Eq. 2
    c, depth = yl.factors(ratio)
    p0 = yl.pressures(ratio)
    gov = _governing(p0)
    p_lim = np.min(np.where(np.isfinite(p0), p0, np.inf), axis=1)
    p_lim = np.where(gov >= 0, p_lim, np.nan)
    f_stress = np.full(len(p_lim), np.nan)
    ok = np.isfinite(p_lim)
    f_stress[ok] = hertz.stress_limited_force(p_lim[ok], law.E_star[ok], law.r_rel[ok],
                                              law.beta1[ok], law.beta2[ok])
    d_val = hertz.validity_limited_overlap(valid_radius, law.r_rel, law.beta3, law.m1)
    f_val = law.force(d_val)
    f_lim = np.where(ok, np.minimum(f_stress, f_val), np.nan)
    limit = tuple("validity" if (not k or fv < fs) else "stress"
                  for k, fs, fv in zip(ok, f_stress, f_val, strict=True))
    return PointLimits(c, depth, p0, gov, f_stress, f_val, f_lim, limit)


def line_half_width(load, r_rel, E_star):
    """Half-width of a Hertz line contact, b = (4 F r_rel / (π E*))^(1/2) (docs/theory.md §7).

    Parameters
    ----------
    load : (n,) float, N/m
        Line load F.
    r_rel : (n,) float, m
        Relative radius of the two cylinders.
    E_star : (n,) float, Pa
        Effective modulus.

    Returns
    -------
    b : (n,) float, m
    """
    return np.sqrt(4.0 * np.maximum(np.asarray(load, float), 0.0) * np.asarray(r_rel)
                   / (np.pi * np.asarray(E_star)))


def line_max_pressure(load, r_rel, E_star):
    """Peak pressure of a line contact, p0 = 2F/(π b) = (F E* / (π r_rel))^(1/2) (§7, §6b).

    Parameters
    ----------
    load : (n,) float, N/m
        Line load F.
    r_rel : (n,) float, m
        Relative radius of the two cylinders.
    E_star : (n,) float, Pa
        Effective modulus.

    Returns
    -------
    p0 : (n,) float, Pa
    """
    return np.sqrt(np.maximum(np.asarray(load, float), 0.0) * np.asarray(E_star)
                   / (np.pi * np.asarray(r_rel)))


def line_stress_limited_load(p0_limit, r_rel, E_star):
    """Largest load per length with p0 ≤ p0_limit: F = π r_rel p0² / E* (§7 inverted).

    Parameters
    ----------
    p0_limit : (n,) float, Pa
    r_rel : (n,) float, m
    E_star : (n,) float, Pa

    Returns
    -------
    F : (n,) float, N/m
    """
    return np.pi * np.asarray(r_rel) * np.asarray(p0_limit, float) ** 2 / np.asarray(E_star)


def line_validity_limited_load(radius, r_rel, E_star):
    """Largest load per length with b ≤ 0.1 r: F = π E* (0.1 r)² / (4 r_rel) (§6, §7).

    Parameters
    ----------
    radius : (n,) float, m
        The smaller relevant radius r.
    r_rel : (n,) float, m
    E_star : (n,) float, Pa

    Returns
    -------
    F : (n,) float, N/m
    """
    b = hertz.HERTZ_VALID_RATIO * np.asarray(radius, float)
    return np.pi * np.asarray(E_star) * b * b / (4.0 * np.asarray(r_rel))


def require_known(yl: YieldLimit, force_limit, what="the preload program"):
    """Refuse an unknown force limit, naming the contact, the body and the field.

    Parameters
    ----------
    yl : YieldLimit
        Of the n contacts.
    force_limit : (n,) float, N
    what : str
        What needs the limit (for the message).

    Raises
    ------
    InvalidInput
        Where ``force_limit`` is NaN (a body's yield strength is unknown).
    """
    bad = np.flatnonzero(~np.isfinite(np.asarray(force_limit, dtype=float)))
    if len(bad):
        i = int(bad[0])
        if not np.all(np.isfinite(yl.yield_strength[i])):
            body = BODIES[int(np.flatnonzero(~np.isfinite(yl.yield_strength[i]))[0])]
            raise InvalidInput(f"contact {i}: {what} needs a stress limit, but the {body}'s "
                               "material has no yield strength; give 'yield_strength' (Pa) in "
                               "its material (or yield=... in a material spec)")
        lo, hi = subsurface.NU_RANGE
        body = BODIES[int(np.flatnonzero((yl.nu[i] < lo) | (yl.nu[i] > hi))[0])]
        raise InvalidInput(f"contact {i}: {what} needs a stress limit, but the {body}'s Poisson "
                           f"ratio is outside the sub-surface stress table "
                           f"[{subsurface.NU_RANGE[0]}, {subsurface.NU_RANGE[1]}]")


def force_limits(grasp, criterion="tresca", safety_factor=1.5, need_stress=True):
    """Largest force of every contact (docs/theory.md §6, §6b): first yield / SF or validity.

    Parameters
    ----------
    grasp : Grasp
    criterion : {"tresca", "von-mises"}
    safety_factor : float
    need_stress : bool
        True: refuse (naming the body and the field) if a yield strength is unknown; False: fall
        back to the validity limit there.

    Returns
    -------
    f_max : (m,) float, N
    gradients : (m, 6) float
    law : hertz.PointContact
    E_star : (m,) float, Pa
    limits : PointLimits
    """
    lim, law, yl, grads, E_star = grasp.force_limits(criterion, safety_factor)
    f_max = lim.force_limit
    if need_stress:
        require_known(yl, f_max, "--preload")
    f_max = np.where(np.isfinite(f_max), f_max, lim.force_validity)
    return f_max, grads, law, E_star, lim
