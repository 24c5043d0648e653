"""The exact overlap under finite motion: each tip sphere against the displaced part's
osculating surface, δ_i = r_i − dist(y_i, ∂B), and how far a tip has slid (docs/theory.md §4,
§11); a flat pad is the depth of its centre below the displaced plane (r = 0, §21). The normal
laws of the load model (Hertz for spheres, linear for flat pads) and the contacts' roles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hertzfix import contact as hertz
from hertzfix.contact import PointContact
from hertzfix.contact import flat as flat_law
from hertzfix.errors import InvalidInput
from hertzfix.geometry.surface import skew
from hertzfix.mechanics.grasp import Analysis, Grasp
from hertzfix.mechanics.loads.friction import FrictionModel, friction_model
from hertzfix.tol import tol

__all__ = [
    "NormalLaw",
    "normal_law",
    "ContactModel",
    "contact_model",
    "Osculating",
    "osculating",
    "surface_distance",
    "rotation_matrix",
]


#: A solution in which some tip centre has slid along the part's surface by more than this
#: fraction of the tip radius (relative to the part) is not a held part: the part escapes along
#: a motion the contacts do not restrain (e.g. a shaft spinning in a frictionless V-block), and
#: the local surface model (exact near the contact only; faces end at edges) no longer holds.
SLIDE_LIMIT = 0.1


#: Round-off of the residual per unit of f′·length: distances are differences of coordinates of
#: size L, accurate to a few ulps (2.2e-16 each).
ROUNDOFF = 8 * 2.2e-16


@dataclass(frozen=True, eq=False)
class Osculating:
    """The osculating surfaces of m contacts, classified once (see :func:`osculating`).

    x, n: points (m, 3) m and inward normals (m, 3); flat: indices of planes; curved: indices
    of the others, each the set of points at distance 1/|κ_m| from a spine — a point (sphere),
    a line (cylinder) or a circle (torus) — through the meridian's centre of curvature T0
    (c, 3) m; axis (c, 3) unit (zero for a sphere); line (c,) 1 for a cylinder; u (c, 3) m,
    for a torus the vector from its axis to T0 (|u| the circle's radius; zero otherwise);
    kappa (c,) 1/m the signed curvature κ_m across the spine (+ convex).
    """

    x: np.ndarray
    n: np.ndarray
    flat: np.ndarray
    curved: np.ndarray
    T0: np.ndarray
    axis: np.ndarray
    line: np.ndarray
    u: np.ndarray
    kappa: np.ndarray


def osculating(x, n, k, d, scale) -> Osculating:
    """An exact surface through each contact point with the part's normal and principal curvatures.

    A plane (κ1 = κ2 = 0), a sphere (κ1 = κ2), a cylinder (one κ zero), else a torus — tube
    radius 1/κ_m along the direction of larger |κ| (the meridian, parallel to the torus axis at
    x) and the axis at x + n/κ_p, κ_p the other curvature (the parallel circle's normal curvature
    1/distance-to-axis). All four have a closed-form distance and agree with the part's surface
    to second order, which is what the overlap's Hessian Ψ sees (docs/theory.md §4; the tests
    check Ψ by finite differences on each kind).

    Parameters
    ----------
    x : (m, 3) float, m
        Contact points.
    n : (m, 3) float
        Unit normals into the part.
    k : (m, 2) float, 1/m
        Principal curvatures, + convex.
    d : (m, 2, 3) float
        Unit principal directions.
    scale : (m,) float, m
        The tip radius (a curvature is zero when |κ| r_tip < ``tol.curvature_zero``).

    Returns
    -------
    Osculating
    """
    x, n, k, d = (np.asarray(a, dtype=float) for a in (x, n, k, d))
    scale = np.asarray(scale, float)
    kz = np.abs(k) * scale[:, None] < tol.curvature_zero
    flat = kz.all(axis=1)
    cyl = kz.any(axis=1) & ~flat
    sph = ~kz.any(axis=1) & (np.abs(k[:, 0] - k[:, 1]) * scale < tol.curvature_zero)
    cur = np.flatnonzero(~flat)
    kc, dc, xc, nc = k[cur], d[cur], x[cur], n[cur]
    jm = np.argmax(np.abs(kc), axis=1)                      # meridian: the larger |κ|
    rows = np.arange(len(cur))
    km, kp = kc[rows, jm], kc[rows, 1 - jm]
    is_cyl, is_sph = cyl[cur], sph[cur]
    is_tor = ~(is_cyl | is_sph)
    T0 = xc + nc / km[:, None]                              # centre of the meridian circle
    # a cylinder's axis is its straight direction (the non-meridian one); a torus' is the
    # meridian's direction at x; a sphere has none
    axis = np.where(is_cyl[:, None], dc[rows, 1 - jm],
                    np.where(is_tor[:, None], dc[rows, jm], 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(is_tor[:, None], (1.0 / km - 1.0 / kp)[:, None] * nc, 0.0)
    return Osculating(x, n, np.flatnonzero(flat), cur, T0, axis, is_cyl.astype(float), u, km)


def _dot(a, b):
    return (a * b).sum(axis=-1)


def _cross(a, b):
    """Row-wise a × b for (..., 3) arrays (np.cross without its axis bookkeeping)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def surface_distance(y, surf: Osculating):
    """Signed distance from points to the osculating surfaces (exact).

    With z = y − T0: the closest spine point is P = T0 for a sphere, T0 + (z·a) a for a
    cylinder, and for a torus (circle of radius ρ = |u| about the axis, through T0)
    P − T0 = [ρ z⊥ + (ρ − |z⊥ + u|) u] / |z⊥ + u|, ρ − |z⊥ + u| = −(|z⊥|² + 2 z⊥·u)/(ρ + |z⊥ + u|),
    a form without the cancellation of the spine's large coordinates (a nearly flat direction
    puts the axis metres away). D = |y − P| and s = sign(κ_m)(D − 1/|κ_m|).

    Parameters
    ----------
    y : (m, 3) float, m
    surf : Osculating

    Returns
    -------
    s : (m,) float, m
        Positive outside the part.
    n_c : (m, 3) float
        Unit inward normal at the closest point, = −∇s.
    """
    y = np.asarray(y, dtype=float)
    s = np.empty(len(y))
    nc = np.empty((len(y), 3))
    i = surf.flat
    if len(i):
        s[i] = -_dot(y[i] - surf.x[i], surf.n[i])
        nc[i] = surf.n[i]
    i = surf.curved
    if len(i):
        z = y[i] - surf.T0
        h = _dot(z, surf.axis)
        zp = z - h[:, None] * surf.axis
        rho = np.sqrt(_dot(surf.u, surf.u))
        zu = np.sqrt(_dot(zp, zp) + 2 * _dot(zp, surf.u) + rho * rho)
        gap = -(_dot(zp, zp) + 2 * _dot(zp, surf.u)) / np.where(rho > 0, rho + zu, 1.0)
        ring = (rho[:, None] * zp + gap[:, None] * surf.u) / np.where(rho > 0, zu, 1.0)[:, None]
        dP = (surf.line * h)[:, None] * surf.axis + np.where(rho[:, None] > 0, ring, 0.0)
        v = z - dP
        D = np.sqrt(_dot(v, v))
        sign = np.sign(surf.kappa)                          # + convex, − concave
        s[i] = sign * (D - 1.0 / np.abs(surf.kappa))
        nc[i] = -sign[:, None] * v / D[:, None]
    return s, nc


@dataclass(frozen=True, eq=False)
class NormalLaw:
    """The normal law of every contact of a load model (docs/theory.md §6, §21): Hertz
    f = c δ^{3/2} (Eq. 3) for the spheres ``sphere`` (indices, ``hertz`` their PointContact),
    f = k_n max(δ, 0) (Eq. 21.1) for the flat pads ``flat`` (indices, ``k_flat`` N/m). All of
    (m,) arrays in and out."""

    m: int
    sphere: np.ndarray
    hertz: PointContact | None
    flat: np.ndarray
    k_flat: np.ndarray

    def force(self, delta):
        """f(δ), (m,) N."""
        delta = np.asarray(delta, dtype=float)
        out = np.zeros(self.m)
        if self.hertz is not None:
            out[self.sphere] = self.hertz.force(delta[self.sphere])
        out[self.flat] = self.k_flat * np.maximum(delta[self.flat], 0.0)
        return out

    def stiffness(self, delta):
        """f′(δ), (m,) N/m (0 where δ <= 0)."""
        delta = np.asarray(delta, dtype=float)
        out = np.zeros(self.m)
        if self.hertz is not None:
            out[self.sphere] = self.hertz.stiffness(delta[self.sphere])
        out[self.flat] = np.where(delta[self.flat] > 0, self.k_flat, 0.0)
        return out

    def k_flat_of(self, idx):
        """The linear springs k_n (N/m) of the flat pads ``idx`` (indices into the m contacts,
        all of them flat pads)."""
        where = {int(j): n for n, j in enumerate(self.flat)}
        return self.k_flat[[where[int(j)] for j in np.atleast_1d(idx)]]

    def overlap(self, force):
        """δ(f), (m,) m."""
        force = np.asarray(force, dtype=float)
        out = np.zeros(self.m)
        if self.hertz is not None:
            out[self.sphere] = self.hertz.overlap(force[self.sphere])
        out[self.flat] = force[self.flat] / self.k_flat
        return out


@dataclass(frozen=True, eq=False)
class ContactModel:
    """The contacts of a grasp for the load solve: tip centres fixed in the world.

    centres (m, 3) m (c_i = x_i − (r_i − δ0_i) n_i, at q = 0 the part frame is the world),
    radii (m,) m, points/normals/curvatures/directions of the part surface at the preload,
    delta0 (m,) m, law (NormalLaw: Hertz or flat per contact), psi0 (m, 6, 6) Ψ at the preload
    (for the Newton Jacobian), origin (3,) m, length m (scales torques in the residual norm),
    noise N: the round-off floor of the residual, ``ROUNDOFF`` · Σ f′_i L_i with L_i the
    largest length in contact i's distance computation; friction: the contacts with μ > 0
    (None: frictionless, the model of §11 unchanged; docs/theory.md §19).

    Flat pads and roles (§21): a flat pad has radius 0 and its centre c = x + δ0 n (the overlap
    is the depth of c below the displaced plane), ``scale`` (m,) m the length a slide is measured
    against (tip radius, pad radius), ``k_rock`` (m,) N·m/rad the pads' rocking springs (None
    without pads), ``a0`` (m,) m the pad radii (NaN for spheres); ``clamps`` the indices of the
    force-controlled clamps (role "clamp", not locked) with their set force ``clamp_force`` (c,)
    N and actuator springs ``k_actuator`` (c,) N/m (0: ideal); a locked clamp is a locator.
    """

    grasp: Grasp
    surface: Osculating
    centres: np.ndarray
    radii: np.ndarray
    delta0: np.ndarray
    law: NormalLaw
    psi0: np.ndarray
    length: float
    noise: float
    friction: FrictionModel | None = None
    scale: np.ndarray | None = None
    k_rock: np.ndarray | None = None
    a0: np.ndarray | None = None
    clamps: np.ndarray | None = None
    clamp_force: np.ndarray | None = None
    k_actuator: np.ndarray | None = None

    @property
    def has_flat(self) -> bool:
        """Some contact is a flat pad (rocking springs, edge lift-off)."""
        return self.k_rock is not None and bool(np.any(self.k_rock > 0))

    @property
    def has_clamps(self) -> bool:
        """Some contact is a force-controlled clamp."""
        return self.clamps is not None and len(self.clamps) > 0

    def normal_springs(self, delta):
        """The normal spring of every contact along the solve's steps (§21, Eq. 21.15): f′ of
        the law for locators, f′ k_a / (f′ + k_a) for a clamp (0 when ideal), (m,) N/m."""
        k = self.law.stiffness(delta)
        if self.has_clamps:
            kc, ka = k[self.clamps], self.k_actuator
            with np.errstate(invalid="ignore", divide="ignore"):
                k[self.clamps] = np.where(ka > 0, kc * ka / (kc + ka), 0.0)
        return k


def normal_law(grasp: Grasp, analysis: Analysis) -> NormalLaw:
    """The normal laws of a grasp's contacts (spheres: Hertz with the analysis' relative radii;
    flat pads: 2 a0 E*), docs/theory.md §6, §21.

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp``.

    Returns
    -------
    NormalLaw
    """
    flat = np.flatnonzero(grasp.flat)
    sphere = np.flatnonzero(~grasp.flat)
    E_star = grasp.effective_moduli()
    law = None
    if len(sphere):
        r1 = np.array([analysis.contacts[i].r_rel[0] for i in sphere])
        r2 = np.array([analysis.contacts[i].r_rel[1] for i in sphere])
        law = hertz.point_contact(r1, r2, E_star[sphere])
    a0 = np.array([grasp.fingers[i].radius for i in flat], dtype=float)
    return NormalLaw(grasp.m, sphere, law, flat,
                     flat_law.normal_stiffness(a0, E_star[flat]) if len(flat) else np.zeros(0))


def contact_model(grasp: Grasp, analysis: Analysis) -> ContactModel:
    """Build the load model of a preloaded grasp (spherical tips and flat pads on planar faces:
    their exact overlaps; clamps by their roles, docs/theory.md §21).

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp`` (its preload overlaps and length scale).

    Returns
    -------
    ContactModel
    """
    for i, f in enumerate(grasp.fingers):
        if f.shape not in ("sphere", "flat"):
            raise InvalidInput(f"contact {i}: the load solve needs spherical tips or flat pads "
                               f"(their exact overlaps), got finger shape '{f.shape}'")
    flat = grasp.flat
    radii = np.array([0.0 if f.shape == "flat" else f.radius for f in grasp.fingers], float)
    a0 = np.array([f.radius if f.shape == "flat" else np.nan for f in grasp.fingers], float)
    delta0 = np.array([c.overlap for c in analysis.contacts])
    centres = grasp.points - (radii - delta0)[:, None] * grasp.normals
    law = normal_law(grasp, analysis)
    # a flat pad sits on a plane: its osculating surface is the plane whatever its tiny κ
    surf = osculating(grasp.points, grasp.normals,
                      np.where(flat[:, None], 0.0, grasp.part_curvatures),
                      grasp.part_directions, np.where(flat, a0, radii))
    L = radii + np.linalg.norm(grasp.points - grasp.origin, axis=1)
    L[surf.curved] += np.linalg.norm(surf.T0 - surf.x[surf.curved], axis=1)
    noise = ROUNDOFF * float(np.sum(law.stiffness(delta0) * L))
    psi0 = np.stack([c.hessian for c in analysis.contacts])
    k_rock = np.array([c.rocking_stiffness or 0.0 for c in analysis.contacts], dtype=float)
    clamps = np.flatnonzero(grasp.ideal_clamps)
    return ContactModel(grasp, surf, centres, radii, delta0, law, psi0, analysis.length, noise,
                        friction_model(grasp, analysis), np.where(flat, a0, radii),
                        k_rock if np.any(flat) else None, a0, clamps,
                        np.asarray(grasp.forces, float)[clamps],
                        np.asarray(grasp.actuator_stiffness, float)[clamps])


def overlaps(model: ContactModel, t, R, tip_shift=None):
    """Exact overlaps of the tips with the part displaced by (t, R), and their gradients.

    Parameters
    ----------
    model : ContactModel
    t : (3,) float, m
    R : (3, 3) float
    tip_shift : (m,) float, m, optional
        Tip displacement along its normal, into the part (the locating error of §11).

    Returns
    -------
    delta : (m,) float, m
    gradients : (m, 6) float
        ∇δ about the displaced origin o + t (Eq. 9 at q).
    """
    g = model.grasp
    c = model.centres
    if tip_shift is not None:
        c = c + np.asarray(tip_shift, float)[:, None] * g.normals
    o = g.origin
    y = o + (c - o - t) @ R                                 # Rᵀ (c − o − t), rows
    s, nc = surface_distance(y, model.surface)
    nw = nc @ R.T
    grad = -np.concatenate([nw, _cross(c - o - t, nw)], axis=1)
    return model.radii - s, grad


def slide(model: ContactModel, t, R) -> float:
    """Largest tangential shift of a tip centre relative to the part, over its tip radius.

    Parameters
    ----------
    model : ContactModel
    t : (3,) float, m
        Translation of the part's pose.
    R : (3, 3) float
        Rotation of the part's pose.

    Returns
    -------
    float, 1
    """
    g = model.grasp
    y = g.origin + (model.centres - g.origin - t) @ R
    e = y - model.centres
    e = e - _dot(e, g.normals)[:, None] * g.normals
    scale = model.radii if model.scale is None else model.scale
    return float(np.max(np.sqrt(_dot(e, e)) / scale))


def rotation_matrix(theta):
    """exp(θ^) by Rodrigues' formula (docs/theory.md §1).

    A series is used below 1e-8 rad, where the closed form's 1 − cos θ loses all digits.

    Parameters
    ----------
    theta : (3,) float, rad
        Rotation vector.

    Returns
    -------
    (3, 3) float
    """
    theta = np.asarray(theta, dtype=float)
    a2 = float(theta @ theta)
    K = skew(theta)
    if a2 < 1e-16:
        return np.eye(3) + K + 0.5 * K @ K
    a = math.sqrt(a2)
    return np.eye(3) + (math.sin(a) / a) * K + ((1 - math.cos(a)) / a2) * (K @ K)
