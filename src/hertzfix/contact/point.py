"""Hertz point contact: force, stiffness, overlap, pressure and ellipse size (Eq. 3–5).

docs/theory.md §6. Pure, vectorized functions of numpy arrays that broadcast against each other
(one entry per contact, ``delta : (n,) float, m``; scalars work too), SI units (m, N, Pa).
:func:`point_contact` bundles the geometry-dependent constants of n contacts in a
:class:`PointContact`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hertzfix.contact._validate import as_finite, as_nonnegative, as_positive
from hertzfix.contact.ellipse import beta_coefficients, elliptic_parameters
from hertzfix.errors import InvalidInput

__all__ = [
    "point_coefficient",
    "point_force",
    "point_stiffness",
    "point_overlap",
    "point_stiffness_of_force",
    "max_pressure",
    "semi_axes",
    "stress_limited_overlap",
    "stress_limited_force",
    "PointContact",
    "point_contact",
]

# --------------------------------------------------------------------------------------------
# Point contact laws (Eq. 3–5)
# --------------------------------------------------------------------------------------------

def point_coefficient(E_star, r_rel, beta1):
    """Hertz coefficient c of F = c δ^(3/2): c = (4/3) β1 E* r_rel^(1/2) (Eq. 3).

    Parameters
    ----------
    E_star : (n,) float, Pa
        Effective modulus.
    r_rel : (n,) float, m
        Geometric-mean relative radius sqrt(r_rel1 r_rel2).
    beta1 : (n,) float, 1

    Returns
    -------
    c : (n,) float, N/m^(3/2)
    """
    return 4.0 / 3.0 * np.asarray(beta1) * np.asarray(E_star) * np.sqrt(r_rel)


def point_force(delta, c):
    """Hertz force F = c δ^(3/2) (Eq. 3); a separated contact (δ ≤ 0) carries no force.

    Parameters
    ----------
    delta : (n,) float, m
        Overlap.
    c : (n,) float, N/m^(3/2)
        From :func:`point_coefficient`.

    Returns
    -------
    F : (n,) float, N
    """
    d = np.maximum(as_finite(delta, "overlap delta"), 0.0)
    return np.asarray(c) * d * np.sqrt(d)


def point_stiffness(delta, c):
    """Contact stiffness F'(δ) = (3/2) c δ^(1/2) (derivative of Eq. 3); 0 for δ ≤ 0.

    Parameters
    ----------
    delta : (n,) float, m
    c : (n,) float, N/m^(3/2)

    Returns
    -------
    k : (n,) float, N/m
    """
    d = np.maximum(as_finite(delta, "overlap delta"), 0.0)
    return 1.5 * np.asarray(c) * np.sqrt(d)


def point_overlap(force, c):
    """Inverse of Eq. 3: δ = (F / c)^(2/3).

    Parameters
    ----------
    force : (n,) float, N
        Compressive contact force ≥ 0.
    c : (n,) float, N/m^(3/2)

    Returns
    -------
    delta : (n,) float, m
    """
    f = as_nonnegative(force, "contact force")
    return np.cbrt((f / np.asarray(c)) ** 2)


def point_stiffness_of_force(force, c):
    """Contact stiffness at the overlap that carries ``force``: f'(F) = (3/2) c^(2/3) F^(1/3).

    Eq. 3 with δ = (F / c)^(2/3) put into F'(δ) = (3/2) c δ^(1/2) (docs/theory.md §6); concave
    in F, which makes the stiffest-preload program convex (§10).

    Parameters
    ----------
    force : (n,) float, N
        Compressive contact force ≥ 0 (not checked: the preload programs call this in loops).
    c : (n,) float, N/m^(3/2)

    Returns
    -------
    k : (n,) float, N/m
    """
    return 1.5 * np.cbrt(np.asarray(c, dtype=float) ** 2 * np.asarray(force, dtype=float))


def max_pressure(delta, E_star, r_rel, beta2):
    """Peak contact pressure p_max = (2/π) β2 E* (δ / r_rel)^(1/2) (Eq. 4).

    Parameters
    ----------
    delta : (n,) float, m
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta2 : (n,) float, 1

    Returns
    -------
    p_max : (n,) float, Pa
    """
    d = np.maximum(as_finite(delta, "overlap delta"), 0.0)
    return 2.0 / np.pi * np.asarray(beta2) * np.asarray(E_star) * np.sqrt(d / np.asarray(r_rel))


def semi_axes(delta, r_rel, e, beta3, m1=None):
    """Semi-axes a ≥ b of the contact ellipse (Eq. 5).

    c = sqrt(ab) = β3 (r_rel δ)^(1/2), a = c (1 − e²)^(−1/4), b = c (1 − e²)^(1/4);
    a lies along the principal direction of r_rel1.

    Parameters
    ----------
    delta : (n,) float, m
    r_rel : (n,) float, m
    e : (n,) float, 1
    beta3 : (n,) float, 1
    m1 : (n,) float, 1, optional
        1 − e² if known more accurately than from e.

    Returns
    -------
    a, b : (n,) float, m
    """
    d = np.maximum(as_finite(delta, "overlap delta"), 0.0)
    e = np.asarray(e, dtype=float)
    m1 = (1.0 - e * e) if m1 is None else np.asarray(m1, dtype=float)
    cm = np.asarray(beta3) * np.sqrt(np.asarray(r_rel) * d)
    q = m1 ** 0.25
    return cm / q, cm * q


def stress_limited_overlap(p_allow, E_star, r_rel, beta2):
    """Largest overlap with p_max ≤ p_a: δ_max = r_rel (π p_a / (2 β2 E*))² (Eq. 4 inverted).

    Parameters
    ----------
    p_allow : (n,) float, Pa
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta2 : (n,) float, 1

    Returns
    -------
    delta_max : (n,) float, m
    """
    p = as_nonnegative(p_allow, "allowable pressure")
    return np.asarray(r_rel) * (np.pi * p / (2.0 * np.asarray(beta2) * np.asarray(E_star))) ** 2


def stress_limited_force(p_allow, E_star, r_rel, beta1, beta2):
    """Largest force with p_max ≤ p_a: F_max = c δ_max^(3/2) (Eq. 3 at Eq. 4's limit).

    Parameters
    ----------
    p_allow : (n,) float, Pa
    E_star : (n,) float, Pa
    r_rel : (n,) float, m
    beta1, beta2 : (n,) float, 1

    Returns
    -------
    F_max : (n,) float, N
    """
    d = stress_limited_overlap(p_allow, E_star, r_rel, beta2)
    return point_force(d, point_coefficient(E_star, r_rel, beta1))


@dataclass(frozen=True, eq=False)
class PointContact:
    """Hertz point contacts with their geometry-dependent constants (docs/theory.md §6).

    Build with :func:`point_contact`. All attributes are (n,) float arrays (or 0-d).

    Attributes
    ----------
    r_rel1, r_rel2 : m     Principal relative radii, r_rel1 ≥ r_rel2 > 0.
    r_rel : m              sqrt(r_rel1 r_rel2).
    e : 1                  Eccentricity of the contact ellipse.
    m1 : 1                 1 − e² = (b/a)², carried at full precision.
    beta1, beta2, beta3 : 1
    c : N/m^(3/2)          F = c δ^(3/2).
    E_star : Pa            Effective modulus.
    """

    r_rel1: np.ndarray
    r_rel2: np.ndarray
    r_rel: np.ndarray
    e: np.ndarray
    m1: np.ndarray
    beta1: np.ndarray
    beta2: np.ndarray
    beta3: np.ndarray
    c: np.ndarray
    E_star: np.ndarray

    def force(self, delta):
        """F(δ) of these contacts (Eq. 3).

        Parameters
        ----------
        delta : (n,) float, m

        Returns
        -------
        F : (n,) float, N
        """
        return point_force(delta, self.c)

    def stiffness(self, delta):
        """F'(δ) of these contacts (Eq. 3).

        Parameters
        ----------
        delta : (n,) float, m

        Returns
        -------
        k : (n,) float, N/m
        """
        return point_stiffness(delta, self.c)

    def overlap(self, force):
        """δ(F) of these contacts (Eq. 3 inverted).

        Parameters
        ----------
        force : (n,) float, N

        Returns
        -------
        delta : (n,) float, m
        """
        return point_overlap(force, self.c)

    def p_max(self, delta):
        """Peak pressure of these contacts (Eq. 4).

        Parameters
        ----------
        delta : (n,) float, m

        Returns
        -------
        p_max : (n,) float, Pa
        """
        return max_pressure(delta, self.E_star, self.r_rel, self.beta2)

    def semi_axes(self, delta):
        """Semi-axes (a, b) of the contact ellipse of these contacts (Eq. 5).

        Parameters
        ----------
        delta : (n,) float, m

        Returns
        -------
        a, b : (n,) float, m
        """
        return semi_axes(delta, self.r_rel, self.e, self.beta3, m1=self.m1)

    def validity_ratio(self, delta):
        """a / r_rel2: Hertz theory needs it ≪ 1 of these contacts (docs/theory.md §6).

        Parameters
        ----------
        delta : (n,) float, m

        Returns
        -------
        ratio : (n,) float, 1
        """
        return self.semi_axes(delta)[0] / self.r_rel2

    def overlap_limit(self, p_allow):
        """δ_max with p_max ≤ p_allow of these contacts (Eq. 4 inverted).

        Parameters
        ----------
        p_allow : (n,) float, Pa

        Returns
        -------
        delta_max : (n,) float, m
        """
        return stress_limited_overlap(p_allow, self.E_star, self.r_rel, self.beta2)

    def force_limit(self, p_allow):
        """F_max with p_max ≤ p_allow of these contacts (Eq. 3 at Eq. 4's limit).

        Parameters
        ----------
        p_allow : (n,) float, Pa

        Returns
        -------
        F_max : (n,) float, N
        """
        return stress_limited_force(p_allow, self.E_star, self.r_rel, self.beta1, self.beta2)


def point_contact(r_rel1, r_rel2, E_star, exact=True):
    """Build :class:`PointContact` from the principal relative radii and E* (docs/theory.md §6).

    Parameters
    ----------
    r_rel1, r_rel2 : (n,) float, m
        Principal radii of relative curvature, r_rel1 ≥ r_rel2 > 0.
    E_star : (n,) float, Pa
        Effective modulus > 0.
    exact : bool
        Solve Eq. 2 (True) or use a/b = (r_rel1/r_rel2)^(2/3) (False).

    Returns
    -------
    PointContact
    """
    r1 = as_finite(r_rel1, "relative radius r_rel1")
    r2 = as_finite(r_rel2, "relative radius r_rel2")
    if np.any(r2 <= 0):
        raise InvalidInput(f"relative radius r_rel2 must be > 0 (non-conforming contact), "
                           f"got {r_rel2!r}")
    if np.any(r1 < r2):
        raise InvalidInput(f"relative radii must be ordered r_rel1 >= r_rel2, got r_rel1="
                           f"{r_rel1!r}, r_rel2={r_rel2!r}")
    E = as_positive(E_star, "effective modulus E_star")
    r1, r2, E = np.broadcast_arrays(r1, r2, E)
    ratio = r1 / r2
    if exact:
        m, m1 = elliptic_parameters(ratio)
    else:
        m1 = np.exp(-4.0 / 3.0 * np.log(ratio))
        m = -np.expm1(-4.0 / 3.0 * np.log(ratio))
    e = np.sqrt(m)
    b1, b2, b3 = beta_coefficients(e, m1=m1)
    r = np.sqrt(r1 * r2)
    return PointContact(r_rel1=r1.copy(), r_rel2=r2.copy(), r_rel=r, e=e, m1=m1, beta1=b1,
                        beta2=b2, beta3=b3, c=point_coefficient(E, r, b1), E_star=E.copy())
