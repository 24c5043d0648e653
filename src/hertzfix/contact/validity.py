"""Where Hertz theory holds: the contact semi-axis against the smaller relevant radius (§6).

docs/theory.md §6: the half-space approximation of Hertz theory neglects terms of order (a/R)².
"""

from __future__ import annotations

import numpy as np

from hertzfix.contact._validate import as_positive

__all__ = ["HERTZ_VALID_RATIO", "valid_radius", "validity_limited_overlap"]

#: Largest contact semi-axis over the smaller relevant radius for which Hertz theory holds
#: (docs/theory.md §6): the half-space approximation neglects terms of order (a/R)², about a
#: percent at 0.1 (Johnson, Contact Mechanics, §4.2).
HERTZ_VALID_RATIO = 0.1

def validity_limited_overlap(radius, r_rel, beta3, m1):
    """Largest overlap keeping Hertz valid: a ≤ 0.1 r (docs/theory.md §6, Eq. 5 inverted).

    a = β3 (r_rel δ)^(1/2) m1^(−1/4) ≤ ``HERTZ_VALID_RATIO`` r gives
    δ_max = (0.1 r m1^(1/4) / β3)² / r_rel, with r the smaller relevant radius (r_rel2 and the
    bodies' own radii at the contact).

    Parameters
    ----------
    radius : (n,) float, m
        The smaller relevant radius r.
    r_rel : (n,) float, m
    beta3 : (n,) float, 1
    m1 : (n,) float, 1
        1 − e² = (b/a)².

    Returns
    -------
    delta_max : (n,) float, m
    """
    r = as_positive(radius, "radius for Hertz validity")
    a_max = HERTZ_VALID_RATIO * r * np.asarray(m1, dtype=float) ** 0.25
    return (a_max / np.asarray(beta3, dtype=float)) ** 2 / np.asarray(r_rel, dtype=float)


def valid_radius(r_rel_min, L_A, L_B):
    """The smaller relevant radius r of the validity limit a ≤ 0.1 r (docs/theory.md §6).

    The smaller relative radius and each body's own smallest radius of curvature at the contact
    (a body that is flat there does not limit).

    Parameters
    ----------
    r_rel_min : (m,) float, m
        The smaller principal relative radius r_rel2 (point contact) or r_rel (line contact).
    L_A, L_B : (m, 3, 3) float, 1/m
        Weingarten maps of the finger and of the part at the contacts.

    Returns
    -------
    r : (m,) float, m
        inf only where r_rel_min is inf and both bodies are flat.
    """
    kappa = np.maximum(np.abs(np.linalg.eigvalsh(L_A)).max(axis=-1),
                       np.abs(np.linalg.eigvalsh(L_B)).max(axis=-1))
    with np.errstate(divide="ignore"):
        return np.minimum(np.asarray(r_rel_min, float), np.where(kappa > 0, 1.0 / kappa, np.inf))
