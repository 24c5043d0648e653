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

__all__ = ["Unresisted", "unresisted_motions", "nearly_unresisted", "screw_axis", "common_centre",
           "normal_lines_centre", "NULL_REL", "NEAR_ANGLE"]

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
    ``point`` (3,) m on the axis, ``direction`` (3,) unit, ``pitch`` m/rad (inf: translation).
    ``every_axis``: the rotations about every axis through ``point`` are unresisted (a sphere
    about its centre); ``twist`` and ``direction`` are then one of them."""

    twist: np.ndarray
    point: np.ndarray
    direction: np.ndarray
    pitch: float
    every_axis: bool = False

    def describe(self, unit: float = 1e-3, unit_name: str = "mm") -> str:
        d = (np.round(self.direction, 4) + 0.0).tolist()      # + 0.0: no "-0.0"
        if not np.isfinite(self.pitch):
            return f"translation along {d}"
        p = (np.round(self.point / unit, 4) + 0.0).tolist()
        if self.every_axis:
            return (f"free rotations about every axis through the centre {p} {unit_name} "
                    f"(rotation about the axis through {p} {unit_name} along any direction)")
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


def common_centre(twists, origin, rel: float = 1e-6) -> np.ndarray | None:
    """The point every axis of ``twists`` passes through, when they are the rotations about
    every axis through one point (a sphere's centre), else None.

    Twists (v, ω) about ``origin`` are pure rotations about axes through c exactly when
    v = (c − origin) × ω for each (docs/theory.md §2); with three independent ω they span every
    rotation about c. c is solved by least squares from −[ω]× (c − origin) = v.

    Parameters
    ----------
    twists : (k, 6) float   (v, ω) about ``origin`` (any scale).
    origin : (3,) float, m
    rel : float             largest residual ‖v − (c − origin) × ω‖ relative to
                            ‖v‖ + ‖c − origin‖ ‖ω‖ (Frobenius norms over the k twists):
                            recognized spheres give ~1e-12; a null space found at NULL_REL
                            (1e-7) is exact to about that, so 1e-6 is above its noise.

    Returns
    -------
    (3,) float, m, or None (fewer than three independent rotations, or no common point).
    """
    T = np.asarray(twists, float).reshape(-1, 6)
    if len(T) != 3:
        return None
    v, w = T[:, :3], T[:, 3:]
    sw = np.linalg.svd(w, compute_uv=False)
    if sw[-1] <= 1e-6 * sw[0]:                        # the ω do not span every direction
        return None
    A = np.concatenate([_cross_matrix(-wj) for wj in w])      # (9, 3): v_j = −ω_j × c
    b = v.reshape(-1)
    c, *_ = np.linalg.lstsq(A, b, rcond=None)
    resid = float(np.linalg.norm(A @ c - b))
    if resid > rel * (float(np.linalg.norm(v)) + float(np.linalg.norm(c) * np.linalg.norm(w))
                      + 1e-300):
        return None
    return np.asarray(origin, float) + c


def normal_lines_centre(points, normals) -> np.ndarray | None:
    """The point nearest to every normal line (x_i, n_i) in least squares, or None when the
    normals do not spread over every direction (a rim, a band: their lines need not meet).

    c minimizes Σ ‖(I − n_i n_iᵀ)(c − x_i)‖²: (Σ P_i) c = Σ P_i x_i with P_i = I − n_i n_iᵀ.
    On a sphere every normal line passes through its centre.

    Parameters
    ----------
    points : (n, 3) float, m
    normals : (n, 3) float, unit

    Returns
    -------
    (3,) float, m (in the points' frame), or None.
    """
    x = np.asarray(points, float)
    n = np.asarray(normals, float)
    if len(n) == 0:
        return None
    nn = n[:, :, None] * n[:, None, :]                                # (n, 3, 3)
    # the normals' spread: Σ n nᵀ / n has trace 1; its smallest eigenvalue is the mean sin² of
    # the normals' angle to the plane they come closest to: a band or a rim gives ~0 (a facet
    # tilt of 2° gives 1e-3), a sphere's cap of half-angle 30° gives 0.06
    if np.linalg.eigvalsh(nn.mean(axis=0))[0] < 1e-2:
        return None
    P = np.eye(3)[None, :, :] - nn
    return np.linalg.solve(P.sum(axis=0), np.einsum("nij,nj->i", P, x))


def _cross_matrix(w) -> np.ndarray:
    """(3, 3) [w]×: [w]× x = w × x."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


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
    list of Unresisted (empty: every motion can be resisted by some contacts). A sphere gives
    one, ``every_axis`` True, at its centre (:func:`common_centre`): its three rotations are
    one motion to name, not three axes.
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
    H = None if hessians is None else np.asarray(hessians, float)

    def curvature_resists(t):
        if H is None:
            return False
        q = np.einsum("i,nij,j->n", t, H, t)
        norm = np.linalg.norm(H.reshape(len(H), -1), axis=1)
        return bool(np.any(np.abs(q) > CURVATURE_REL * np.maximum(norm, 1e-300) * (t @ t)))

    # a sphere: the rotations about every axis through its centre (one motion to name)
    unscaled = B.copy()
    unscaled[:, 3:] /= length
    centre = common_centre(unscaled, origin)
    if centre is not None and not any(curvature_resists(t) for t in unscaled):
        t = unscaled[0] / np.linalg.norm(unscaled[0])
        _, direction, _ = screw_axis(t, origin)
        return [Unresisted(t, centre, direction, 0.0, every_axis=True)]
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
        if curvature_resists(t):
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
    by more than its ``angle``. When the twist is a rotation and the rotations about the two
    axes through the same point perpendicular to it are within ``angle`` too (a faceted
    sphere), it has ``every_axis`` set and the deviation is the largest of the three.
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

    # a sphere first: every normal line within its angle of one centre c leaves every rotation
    # about c within it (n = cos θ r̂ + sin θ e with r = x − c, and the velocity ω × r ⟂ r, so
    # |n · u| <= sin θ)
    centre = normal_lines_centre(x, n)
    if centre is not None:
        r = x - centre
        sin = np.linalg.norm(np.cross(r, n), axis=1) / np.maximum(np.linalg.norm(r, axis=1),
                                                                  1e-300)
        if np.all(sin <= tol):
            c = centre + np.asarray(origin, float)
            z = np.array([0.0, 0.0, 1.0])
            twist = np.concatenate([np.cross(centre, z), z])
            return (Unresisted(twist / np.linalg.norm(twist), c, z, 0.0, every_axis=True),
                    float(np.arcsin(min(float(sin.max()), 1.0))))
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
