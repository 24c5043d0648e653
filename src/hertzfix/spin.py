"""Motions that no frictionless contact on the reachable surface can resist (an axis of spin).

A frictionless contact at x with inward normal n resists the twist (v, ω) (about the origin) to
first order only through n·(v + ω × x) (docs/theory.md §2, Eq. 9: ∇δ = −(n; x × n)). If a twist
is reciprocal to EVERY candidate's wrench (n; x × n), no choice of contacts resists it to first
order. A surface all of whose normal lines are reciprocal to one screw is invariant under that
screw motion (normals in a linear complex: surfaces of revolution, cylinders, helicoids), so the
motion is unresisted at every order — a surface of revolution spun about its axis, a sphere about
its centre, an extrusion slid along itself — and the part is not held at all (an optional test of
the curvature terms tᵀ Ψ t, docs/theory.md §4, is available). On a faceted
mesh the facets would resist it: that stiffness is an artefact, and the plan is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Unresisted", "unresisted_motions", "nearly_unresisted", "screw_axis", "NULL_REL",
           "NEAR_ANGLE"]

#: Singular value of the candidates' scaled wrench matrix, relative to the largest, below which
#: a twist counts as unresisted: recognized surfaces give normals exact to ~1e-12, so 1e-7 is
#: far above their noise; a local freeform fit (normals good to ~1e-3) never reaches it.
NULL_REL: float = 1e-7
#: Largest angle (rad) between a candidate's normal and the plane normal to a twist's velocity
#: there for which the twist still counts as unresisted on a mesh: 2°. A faceted surface of
#: revolution whose facets are not recognized (local fits) leaves its spin within ~1° of
#: unresisted; any feature that really resists it (a flat, a slot, a spoke, a tooth flank)
#: tilts its normals by tens of degrees. A mode held only within 2° is at least ~30x softer
#: (in frequency) than its contacts' normal stiffness would make it: the facets talking.
NEAR_ANGLE: float = math.radians(2.0)
#: |tᵀ Ψ_i t| relative to ‖Ψ_i‖ below which the curvature term does not resist either.
CURVATURE_REL: float = 1e-6


@dataclass(frozen=True)
class Unresisted:
    """An unresisted twist: ``twist`` (6,) unit (v m/s-like, ω rad), and its screw axis:
    ``point`` (3,) m on the axis, ``direction`` (3,) unit, ``pitch`` m/rad (inf: translation)."""

    twist: np.ndarray
    point: np.ndarray
    direction: np.ndarray
    pitch: float

    def describe(self, unit: float = 1e-3, unit_name: str = "mm") -> str:
        d = (np.round(self.direction, 4) + 0.0).tolist()      # + 0.0: no "-0.0"
        if not np.isfinite(self.pitch):
            return f"translation along {d}"
        p = (np.round(self.point / unit, 4) + 0.0).tolist()
        kind = "rotation" if abs(self.pitch) < 1e-9 else f"screw (pitch {self.pitch / unit:.4g} " \
                                                          f"{unit_name}/rad)"
        return f"{kind} about the axis through {p} {unit_name} along {d}"


def screw_axis(twist: np.ndarray, origin) -> tuple[np.ndarray, np.ndarray, float]:
    """Screw axis of a twist (v, ω) about ``origin``: (point (3,) m, unit direction, pitch m/rad).

    For ω ≠ 0: direction ω/|ω|, point origin + ω × v / |ω|², pitch ω·v / |ω|². For ω = 0 a pure
    translation: direction v/|v|, the origin, pitch inf.
    """
    v, w = np.asarray(twist[:3], float), np.asarray(twist[3:], float)
    ww = float(w @ w)
    if ww <= 1e-24 * max(float(v @ v), 1e-300):
        return np.asarray(origin, float).copy(), v / np.linalg.norm(v), float("inf")
    return (np.asarray(origin, float) + np.cross(w, v) / ww, w / np.sqrt(ww),
            float(w @ v) / ww)


def unresisted_motions(points, normals, origin, length, hessians=None) -> list[Unresisted]:
    """Twists that no candidate contact resists (see the module docstring).

    Parameters
    ----------
    points : (n, 3) float, m      candidate contact points.
    normals : (n, 3) float        unit normals into the part.
    origin : (3,) float, m        reference point of the twists.
    length : float, m             characteristic length (rotations are scaled by it).
    hessians : (n, 6, 6) float, optional   Ψ_i of the candidates; with them, only twists whose
                                  curvature terms vanish too are returned.

    Returns
    -------
    list of Unresisted (empty: every motion can be resisted by some contacts).
    """
    x = np.asarray(points, float) - np.asarray(origin, float)
    n = np.asarray(normals, float)
    if len(n) == 0:
        return []
    G = np.hstack([n, np.cross(x, n) / length])          # wrench rows, torque scaled by 1/ℓ
    _, sv, vt = np.linalg.svd(G, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(6 - len(sv))]) if len(sv) < 6 else sv
    B = vt[sv <= NULL_REL * sv[0]]                        # (k, 6) null basis, scaled twists
    if len(B) == 0:
        return []
    # name pure motions: the translations in the null space (ω = 0), then what is orthogonal
    # to them (for a cylinder: the slide along the axis and the spin about it)
    _, s_w, vt_w = np.linalg.svd(B[:, 3:].T, full_matrices=True)   # (3, k)
    s_w = np.concatenate([s_w, np.zeros(len(B) - len(s_w))]) if len(s_w) < len(B) else s_w
    trans = vt_w[s_w <= 1e-9] @ B if len(B) else np.zeros((0, 6))
    if len(trans):
        _, s_c, vt_c = np.linalg.svd(trans @ B.T, full_matrices=True)
        s_c = np.concatenate([s_c, np.zeros(len(B) - len(s_c))]) if len(s_c) < len(B) else s_c
        rots = vt_c[s_c <= 1e-9] @ B
        basis = np.vstack([rots, trans])
    else:
        basis = B
    out = []
    for t in basis:
        t = t.copy()
        t[3:] /= length                                   # back to (v, ω)
        t /= np.linalg.norm(t)
        if hessians is not None:
            H = np.asarray(hessians, float)
            q = np.einsum("i,nij,j->n", t, H, t)
            norm = np.linalg.norm(H.reshape(len(H), -1), axis=1)
            if np.any(np.abs(q) > CURVATURE_REL * np.maximum(norm, 1e-300) * (t @ t)):
                continue
        point, direction, pitch = screw_axis(t, origin)
        out.append(Unresisted(t, point, direction, pitch))
    return out


def nearly_unresisted(points, normals, origin, length,
                      angle=NEAR_ANGLE) -> tuple[Unresisted, float] | None:
    """The twist that every candidate resists least, when all resist it within ``angle``.

    The twist t minimizing the largest |n_i · u_i| (u_i the unit velocity of t at x_i: the sine
    of the angle between the normal and the plane normal to the motion) is approximated by
    Lawson's iteratively reweighted least squares on the scaled wrench matrix (docs/theory.md
    §2, Eq. 9). Points the twist hardly moves (speed below 1e-3 of the largest) are not
    counted: a normal there says nothing about the motion.

    Parameters
    ----------
    points : (n, 3) float, m      candidate contact points.
    normals : (n, 3) float        unit normals into the part.
    origin : (3,) float, m        reference point of the twists.
    length : float, m             characteristic length.
    angle : float or (n,) float, rad   the largest deviation that still counts as unresisted,
                                  per candidate (a local fit on coarse facets errs more).

    Returns
    -------
    (Unresisted, largest deviation in rad), or None when some candidate resists every motion
    by more than its ``angle``.
    """
    x = np.asarray(points, float) - np.asarray(origin, float)
    n = np.asarray(normals, float)
    if len(n) < 6:
        return None
    tol = np.sin(np.broadcast_to(np.asarray(angle, float), (len(n),)))
    G = np.hstack([n, np.cross(x, n) / length]) / tol[:, None]

    def worst_of(t):
        vel = t[:3] + np.cross(t[3:], x)
        speed = np.linalg.norm(vel, axis=1)
        moved = speed > 1e-3 * speed.max()
        dev = np.zeros(len(n))
        dev[moved] = np.abs(np.einsum("ij,ij->i", n[moved], vel[moved])) / speed[moved]
        return dev / tol, float(np.arcsin(min(dev.max(), 1.0)))

    def rotation(t):                      # the same axis, pitch 0
        w2 = float(t[3:] @ t[3:])
        if w2 <= 1e-24 * float(t @ t):
            return t
        r = t.copy()
        r[:3] -= (float(t[3:] @ t[:3]) / w2) * t[3:]
        return r / np.linalg.norm(r)

    w = np.full(len(n), 1.0 / len(n))
    tried = []
    for _ in range(8):
        t = np.linalg.svd(G * np.sqrt(w)[:, None], full_matrices=False)[2][-1].copy()
        t[3:] /= length
        t /= np.linalg.norm(t)
        dev, worst = worst_of(t)
        tried.append((t, worst))
        w = w * np.maximum(dev, 1e-12)
        w /= w.sum()
    # prefer what a user recognizes: the least-squares twist as a pure rotation, then as is,
    # then the minimax one (Lawson's iterate with the smallest largest deviation)
    least, minimax = tried[0][0], min(tried, key=lambda tw: tw[1])[0]
    for t in (rotation(least), least, rotation(minimax), minimax):
        rel, worst = worst_of(t)
        if rel.max() <= 1.0:
            point, direction, pitch = screw_axis(t, origin)
            return Unresisted(t, point, direction, pitch), worst
    return None
