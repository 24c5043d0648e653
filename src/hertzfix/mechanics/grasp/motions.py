"""Motions a grasp does not hold, named for the user (docs/theory.md §2, §8, §10).

A grasp holds the part when its stiffness K is positive definite. When it is not, the motions
it does not hold are the eigenvectors of the scaled K̄ with eigenvalue at or below the
stability threshold (:func:`hertzfix.mechanics.stiffness.soft_modes`): *free* motions (no stiffness
at all) and *unstable* ones (negative stiffness: the part is pushed further along them). A twist
is named by its screw axis — a translation along a direction, or a rotation (a screw, with
its pitch) about an axis through a point — with :func:`hertzfix.geometry.spin.screw_axis`.

Twists are (v, ω) about the grasp's origin, translation first; SI units (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hertzfix.geometry.spin import Unresisted, screw_axis
from hertzfix.mechanics.frames import readable_twists, scale_diagonal
from hertzfix.mechanics.stiffness import soft_modes

__all__ = ["Motion", "motions_of", "free_motions", "motions_to_dict"]

#: A screw whose pitch is below this (m/rad) is a rotation: the twists are unit vectors from
#: eigenvectors accurate to ~1e-12, so a rotation's pitch is round-off of that size times ℓ.
ROTATION_PITCH = 1e-9


@dataclass(frozen=True)
class Motion:
    """A motion the grasp does not hold (or does not locate).

    kind "free" (no stiffness), "unstable" (negative stiffness) or "unlocated" (not restrained
    by the contact normals to first order, docs/theory.md §11); twist (6,) (v, ω) about the
    grasp's origin, of unit norm in the scaled metric (v, ℓω); its screw axis: point (3,) m
    (the origin for a translation), direction (3,) unit, pitch m/rad (inf: a translation);
    scaled_eigenvalue, its Rayleigh quotient in K̄ (1), None for an unlocated motion.
    """

    kind: str
    twist: np.ndarray
    point: np.ndarray
    direction: np.ndarray
    pitch: float
    scaled_eigenvalue: float | None = None

    @property
    def motion(self) -> str:
        """"translation", "rotation" or "screw"."""
        if not np.isfinite(self.pitch):
            return "translation"
        return "rotation" if abs(self.pitch) < ROTATION_PITCH else "screw"

    def describe(self) -> str:
        """In words, lengths in mm: "rotation about the axis through [0, 0, 0] mm along
        [0, 0, 1]" or "translation along [1, 0, 0]"."""
        return Unresisted(self.twist, self.point, self.direction, self.pitch).describe()


def motions_of(B, length: float, origin, kind: str, K_scaled=None) -> tuple[Motion, ...]:
    """Readable motions spanning the scaled twists B (docs/theory.md §8).

    Parameters
    ----------
    B : (k, 6) float
        Rows spanning the motions, scaled twists (v, ℓω).
    length : float, m
    origin : (3,) float, m
        Reference point of the twists.
    kind : str
        "free", "unstable" or "unlocated".
    K_scaled : (6, 6) float, optional
        K̄, for each motion's Rayleigh quotient.

    Returns
    -------
    tuple of Motion
        Translations first (:func:`hertzfix.mechanics.frames.readable_twists`).
    """
    out = []
    for t in readable_twists(B, length):
        point, direction, pitch = screw_axis(t, origin)
        lam = None
        if K_scaled is not None:
            x = t * scale_diagonal(length, 6)                 # scaled, unit
            lam = float(x @ np.asarray(K_scaled, float) @ x)
        if abs(pitch) < ROTATION_PITCH:
            pitch = 0.0
        out.append(Motion(kind, t, point, direction, float(pitch), lam))
    return tuple(out)


def free_motions(K_scaled, length: float, origin, rel=None) -> tuple[Motion, ...]:
    """The motions K̄ does not hold: free ones (|λ| <= threshold) then unstable ones (λ below
    −threshold), each set as a readable basis of its span (:func:`motions_of`).

    Parameters
    ----------
    K_scaled : (6, 6) float
        K̄ (dimensionless).
    length : float, m
        ℓ of the scaling.
    origin : (3,) float, m
    rel : float, optional
        Relative threshold (default tol.stable_rel, the one of ``Analysis.stable``).

    Returns
    -------
    tuple of Motion
        Empty exactly when K̄ is positive definite.
    """
    w, V, thr = soft_modes(K_scaled, rel)
    free = V[np.abs(w) <= thr]
    unstable = V[w < -thr]
    return (motions_of(free, length, origin, "free", K_scaled)
            + motions_of(unstable, length, origin, "unstable", K_scaled))


def motions_to_dict(motions) -> list:
    """The JSON list of motions (docs/formats.md): kind, motion ("translation", "rotation",
    "screw"), twist (6,), direction (3,), point (3,) m or null (a translation has no axis
    point), pitch_m_per_rad or null (a translation), scaled_eigenvalue or null, description.

    Parameters
    ----------
    motions : iterable of Motion

    Returns
    -------
    list of dict
    """
    out = []
    for m in motions:
        trans = m.motion == "translation"
        out.append({"kind": m.kind, "motion": m.motion, "twist": np.asarray(m.twist).tolist(),
                    "direction": np.asarray(m.direction).tolist(),
                    "point": None if trans else np.asarray(m.point).tolist(),
                    "pitch_m_per_rad": None if trans else float(m.pitch),
                    "scaled_eigenvalue": m.scaled_eigenvalue, "description": m.describe()})
    return out
