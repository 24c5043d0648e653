"""The model of a grasp or fixture: contacts on a part, finger tips, materials, preloads.

A :class:`Grasp` holds row arrays for its m contacts (points (m, 3), normals (m, 3), ...), SI
units, normals into the part, curvatures + where that body is convex (docs/theory.md §1, §3).
Its analysis is :func:`hertzfix.mechanics.grasp.analysis.analyze`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hertzfix import contact as hertz
from hertzfix.contact import limits
from hertzfix.contact.validity import valid_radius
from hertzfix.errors import InvalidGrasp
from hertzfix.geometry.surface import (
    classify_contacts,
    cylinder_weingarten,
    sphere_weingarten,
    weingarten,
)
from hertzfix.materials import Material, effective_modulus
from hertzfix.mechanics.stiffness import overlap_gradient
from hertzfix.tol import tol

__all__ = ["Finger", "MassProperties", "Grasp", "ROLES", "FLAT_PAD_CURVATURE"]

#: The contact roles (docs/theory.md §21): a locator is position-controlled (its force follows
#: its overlap, today's model); a clamp pushes with its set force.
ROLES = ("locator", "clamp")
#: A flat pad needs a planar part face: every part curvature |κ| at its contact within
#: FLAT_PAD_CURVATURE / a0 (the face then departs from the pad's plane by at most
#: FLAT_PAD_CURVATURE · a0 / 2 at the rim, 5 nm for a0 = 10 mm), docs/theory.md §21.
FLAT_PAD_CURVATURE = 1e-6


@dataclass(frozen=True, eq=False)   # arrays inside: == is identity, never raises
class Finger:
    """A finger tip (or fixture locator) as a surface patch at its contact.

    shape : "sphere" (``radius``, m), "cylinder" (``radius`` m, ``length`` m, ``axis`` (3,) unit
    ⟂ the contact normal: a line contact on a flat or parallel cylindrical face) or "general"
    (``curvatures`` (2,) 1/m, + convex, and ``directions`` (2, 3) unit, in the contact's tangent
    plane; ``length`` m if it makes a line contact) or "flat" (a flat-faced pad, a rigid flat
    punch of face radius ``radius`` a0 m, optional ``edge_radius`` m of its rounded rim; on a
    planar part face only, docs/theory.md §21); ``material``. ``depth_finger``, ``depth_part``
    (m, optional): the reference depths ℓ_A, ℓ_B of the line law (Eq. 6).
    """

    shape: str
    material: Material
    radius: float | None = None
    curvatures: tuple[float, float] | None = None
    directions: tuple[tuple[float, ...], ...] | None = None
    length: float | None = None
    axis: tuple[float, float, float] | None = None
    depth_finger: float | None = None
    depth_part: float | None = None
    edge_radius: float | None = None

    def weingarten(self, normal):
        """The tip's Weingarten map at a contact (docs/theory.md §3).

        Parameters
        ----------
        normal : (3,) float
            Unit contact normal, into the part.

        Returns
        -------
        L : (3, 3) float, 1/m
        """
        if self.shape == "sphere":
            return sphere_weingarten(self.radius, normal)
        if self.shape == "cylinder":
            return cylinder_weingarten(self.radius, np.asarray(self.axis, float), normal)
        if self.shape == "flat":
            return np.zeros((3, 3))
        return weingarten(np.asarray(self.curvatures, float), np.asarray(self.directions, float))


@dataclass(frozen=True, eq=False)   # arrays inside: == is identity, never raises
class MassProperties:
    """mass kg; center_of_mass (3,) m in the grasp frame; inertia (3, 3) kg·m² about the COM."""

    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray

@dataclass(frozen=True, eq=False)   # arrays inside: == is identity, never raises
class Grasp:
    """m contacts on a part. Exactly one of ``overlaps`` / ``forces`` per contact is set (NaN in
    the other), or neither when a preload program is to choose the forces.

    points (m, 3) m; normals (m, 3) unit into the part; part_curvatures (m, 2) 1/m;
    part_directions (m, 2, 3); fingers: m Finger; overlaps (m,) m; forces (m,) N;
    origin (3,) m: reference point of twists and torques.
    friction (m,) Coulomb coefficients μ ≥ 0 (0: frictionless, today's model); torsion (m,) bool:
    the contact also carries a torsional spring about its normal; tangential_forces (m, 3) N: the
    tangential preload T0 on the part, ⟂ the normal (docs/theory.md §16, §17). Defaults: zeros,
    False, zeros (a frictionless grasp).
    role (m,) str: "locator" (position-controlled, today's model) or "clamp" (pushes with its
    set ``forces[i]``, N); actuator_stiffness (m,) N/m ≥ 0: a clamp's actuator spring in series
    with its contact (0: ideal force control; ignored for locators); locked (m,) bool: a clamp
    locked after clamping, i.e. a locator preloaded to its force (docs/theory.md §21).
    Defaults: all "locator", zeros, False (today's grasps unchanged). A clamp carries a force,
    never an overlap.
    """

    points: np.ndarray
    normals: np.ndarray
    part_curvatures: np.ndarray
    part_directions: np.ndarray
    fingers: tuple[Finger, ...]
    part_material: Material
    overlaps: np.ndarray
    forces: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mass_properties: MassProperties | None = None
    # None: the default (filled in by __post_init__, so the attributes are always arrays)
    friction: np.ndarray = None              # type: ignore[assignment]
    torsion: np.ndarray = None               # type: ignore[assignment]
    tangential_forces: np.ndarray = None     # type: ignore[assignment]
    role: np.ndarray = None                  # type: ignore[assignment]
    actuator_stiffness: np.ndarray = None    # type: ignore[assignment]
    locked: np.ndarray = None                # type: ignore[assignment]

    def __post_init__(self):
        """Refuse a malformed grasp where it is made (one line naming the field): shapes, finite
        geometry, unit normals, one finger per contact. Preload signs are checked by the file
        reader (io); NaN marks an unset overlap or force."""
        m = len(self.points) if np.ndim(self.points) == 2 else -1
        if m == 0:
            raise InvalidGrasp("a grasp needs at least one contact, got none")
        shapes = {"points": (m, 3), "normals": (m, 3), "part_curvatures": (m, 2),
                  "part_directions": (m, 2, 3), "overlaps": (m,), "forces": (m,), "origin": (3,)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise InvalidGrasp(f"grasp.{name} must have shape {shape} for m = {m} contacts, "
                                   f"got {value.shape}")
            if name not in ("overlaps", "forces") and not np.all(np.isfinite(value)):
                raise InvalidGrasp(f"grasp.{name} must be finite, got {value.tolist()}")
        norms = np.linalg.norm(np.asarray(self.normals, dtype=float), axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > tol.unit_norm)
        if len(bad):
            raise InvalidGrasp(f"contact {bad[0]}: normal must be a unit 3-vector, got "
                               f"{np.asarray(self.normals)[bad[0]].tolist()} (norm "
                               f"{norms[bad[0]]:.6g})")
        if len(self.fingers) != m or not all(isinstance(f, Finger) for f in self.fingers):
            raise InvalidGrasp(f"grasp.fingers must be {m} Finger objects, one per contact, got "
                               f"{len(self.fingers)}")
        if not isinstance(self.part_material, Material):
            raise InvalidGrasp(f"grasp.part_material must be a Material, got "
                               f"{type(self.part_material).__name__}")
        self._check_friction(m)
        self._check_roles(m)
        self._check_flat_pads()

    def _check_roles(self, m):
        """Fill the role fields' defaults and refuse bad ones (one line naming the field): role
        (m,) "locator" | "clamp", actuator_stiffness (m,) finite ≥ 0 N/m, locked (m,) bool; a
        clamp carries a force (N), not an overlap."""
        role = np.full(m, "locator", dtype=object) if self.role is None \
            else np.asarray(self.role, dtype=object)
        if role.shape != (m,):
            raise InvalidGrasp(f"grasp.role must have shape {(m,)} for m = {m} contacts, got "
                               f"{role.shape}")
        for i, r in enumerate(role):
            if r not in ROLES:
                raise InvalidGrasp(f"contact {i}: role must be 'locator' or 'clamp', got {r!r}")
        role = np.array([str(r) for r in role], dtype="<U7")
        k_a = np.zeros(m) if self.actuator_stiffness is None \
            else np.asarray(self.actuator_stiffness, dtype=float)
        if k_a.shape != (m,):
            raise InvalidGrasp(f"grasp.actuator_stiffness must have shape {(m,)} for m = {m} "
                               f"contacts, got {k_a.shape}")
        bad = np.flatnonzero(~np.isfinite(k_a) | (k_a < 0))
        if len(bad):
            raise InvalidGrasp(f"contact {bad[0]}: actuator_stiffness must be a number >= 0 N/m, "
                               f"got {k_a[bad[0]]:g}")
        locked = np.zeros(m, bool) if self.locked is None else np.asarray(self.locked)
        if locked.shape != (m,) or locked.dtype != bool:
            raise InvalidGrasp(f"grasp.locked must be {m} booleans, got {locked.tolist()}")
        clamp = role == "clamp"
        bad = np.flatnonzero(clamp & np.isfinite(np.asarray(self.overlaps, dtype=float)))
        if len(bad):
            raise InvalidGrasp(f"contact {bad[0]}: a clamp is set by its force (N), not an "
                               "overlap")
        for name, value in (("role", role), ("actuator_stiffness", k_a), ("locked", locked)):
            value = np.array(value)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def _check_flat_pads(self):
        """A flat pad (docs/theory.md §21) needs a planar part face: every |κ| a0 within
        FLAT_PAD_CURVATURE, else one line naming the contact and its curvature."""
        k = np.asarray(self.part_curvatures, dtype=float)
        for i, f in enumerate(self.fingers):
            if f.shape != "flat":
                continue
            if f.radius is None or not (np.isfinite(f.radius) and f.radius > 0):
                raise InvalidGrasp(f"contact {i}: a flat pad needs its face radius > 0 m, got "
                                   f"{f.radius}")
            if np.max(np.abs(k[i])) * f.radius > FLAT_PAD_CURVATURE:
                raise InvalidGrasp(f"contact {i}: a flat pad needs a planar part face, got part "
                                   f"curvatures {k[i].tolist()} 1/m (|κ| a0 = "
                                   f"{np.max(np.abs(k[i])) * f.radius:.3g} > "
                                   f"{FLAT_PAD_CURVATURE:g}); use a sphere (crowned button) there")

    @property
    def flat(self) -> np.ndarray:
        """(m,) bool: the contacts made by flat pads (docs/theory.md §21)."""
        return np.array([f.shape == "flat" for f in self.fingers])

    @property
    def carries_torsion(self) -> np.ndarray:
        """(m,) bool: the contacts with a torsional spring when they have friction: ``torsion``,
        and every flat pad (its face resists twisting by friction, docs/theory.md §21)."""
        return self.torsion | self.flat

    @property
    def clamps(self) -> np.ndarray:
        """(m,) bool: the contacts whose role is "clamp" (locked ones too)."""
        return self.role == "clamp"

    @property
    def ideal_clamps(self) -> np.ndarray:
        """(m,) bool: the force-controlled clamps (not locked, §21): their force is constant
        (k_a = 0) or in series with their actuator spring (k_a > 0)."""
        return (self.role == "clamp") & ~self.locked

    def _check_friction(self, m):
        """Fill the friction fields' defaults and refuse bad ones (one line naming the field):
        friction (m,) finite ≥ 0, torsion (m,) bool, tangential_forces (m, 3) finite N ⟂ the
        normal (to tol.orthogonal of its size)."""
        mu = np.zeros(m) if self.friction is None else np.asarray(self.friction, dtype=float)
        if mu.shape != (m,):
            raise InvalidGrasp(f"grasp.friction must have shape {(m,)} for m = {m} contacts, "
                               f"got {mu.shape}")
        bad = np.flatnonzero(~np.isfinite(mu) | (mu < 0))
        if len(bad):
            raise InvalidGrasp(f"contact {bad[0]}: friction must be a number >= 0, got "
                               f"{mu[bad[0]]:g}")
        torsion = np.zeros(m, bool) if self.torsion is None else np.asarray(self.torsion)
        if torsion.shape != (m,) or torsion.dtype != bool:
            raise InvalidGrasp(f"grasp.torsion must be {m} booleans, got {torsion.tolist()}")
        T = np.zeros((m, 3)) if self.tangential_forces is None \
            else np.asarray(self.tangential_forces, dtype=float)
        if T.shape != (m, 3):
            raise InvalidGrasp(f"grasp.tangential_forces must have shape {(m, 3)} for m = {m} "
                               f"contacts, got {T.shape}")
        if not np.all(np.isfinite(T)):
            raise InvalidGrasp(f"grasp.tangential_forces must be finite, got {T.tolist()}")
        normals = np.asarray(self.normals, dtype=float)
        along = np.einsum("ij,ij->i", T, normals)
        size = np.linalg.norm(T, axis=1)
        bad = np.flatnonzero(np.abs(along) > tol.orthogonal * np.maximum(size, 1e-300))
        if len(bad):
            i = bad[0]
            raise InvalidGrasp(f"contact {i}: tangential_force must be perpendicular to the "
                               f"normal, got {T[i].tolist()} (component {along[i]:.6g} N along "
                               "the normal)")
        # Exactly tangential (the input is good to tol.orthogonal only); stored read-only.
        T = T - along[:, None] * normals
        for name, value in (("friction", mu), ("torsion", torsion), ("tangential_forces", T)):
            value = np.array(value)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def has_friction(self) -> bool:
        """True when any contact has μ > 0 (the frictional stiffness of §17 applies)."""
        return bool(np.any(self.friction > 0))

    @property
    def m(self) -> int:
        """Number of contacts."""
        return len(self.points)

    def effective_moduli(self) -> np.ndarray:
        """E* of every contact's pair of bodies (finger i on the part), (m,) Pa (docs/theory.md §6).

        Returns
        -------
        E_star : (m,) float, Pa
        """
        return np.array([effective_modulus(self.part_material, f.material) for f in self.fingers])

    def with_forces(self, forces, tangential_forces=None) -> Grasp:
        """The same grasp preloaded with the given forces (the overlaps become unset).

        Parameters
        ----------
        forces : (m,) float, N
        tangential_forces : (m, 3) float, N, optional
            The new tangential preloads on the part (§17); default: keep the grasp's.

        Returns
        -------
        Grasp
        """
        forces = np.asarray(forces, dtype=float)
        T = self.tangential_forces if tangential_forces is None else tangential_forces
        return Grasp(self.points, self.normals, self.part_curvatures, self.part_directions,
                     self.fingers, self.part_material, np.full(self.m, np.nan), forces,
                     self.origin, self.mass_properties, self.friction, self.torsion, T,
                     self.role, self.actuator_stiffness, self.locked)

    def subset(self, idx) -> Grasp:
        """The grasp of some of the contacts (the same part, origin and mass properties).

        Parameters
        ----------
        idx : int array or bool mask

        Returns
        -------
        Grasp
        """
        idx = np.flatnonzero(np.asarray(idx)) if np.asarray(idx).dtype == bool \
            else np.asarray(idx, dtype=int)
        return Grasp(self.points[idx], self.normals[idx], self.part_curvatures[idx],
                     self.part_directions[idx], tuple(self.fingers[i] for i in idx),
                     self.part_material, self.overlaps[idx], self.forces[idx], self.origin,
                     self.mass_properties, self.friction[idx], self.torsion[idx],
                     self.tangential_forces[idx], self.role[idx],
                     self.actuator_stiffness[idx], self.locked[idx])

    def contact_geometry(self, criterion="tresca", safety_factor=1.5):
        """Per-contact data independent of the preload, for the preload programs (§3, §6, §6b).

        Parameters
        ----------
        criterion : {"tresca", "von-mises"}
        safety_factor : float

        Returns
        -------
        rho : (m, 3) float, m
            Lever arms from the origin.
        gradients : (m, 6) float
            Overlap gradients (Eq. 9).
        L_A, L_B : (m, 3, 3) float, 1/m
            Finger and part Weingarten maps.
        E_star : (m,) float, Pa
        law : hertz.PointContact
            From the real bodies (L_A + L_B).
        yield_limit : limits.YieldLimit
            The bodies' first-yield data.

        Raises
        ------
        InvalidGrasp
            A line contact (no power law for the preload programs), naming it.
        """
        labels = [f"contact {i}" for i in range(self.m)]
        if np.any(self.flat):
            i = int(np.flatnonzero(self.flat)[0])
            raise InvalidGrasp(f"contact {i} is a flat pad (a linear spring, §21): the preload "
                               "programs need Hertz point contacts; give its force and analyze "
                               "without --preload")
        rho = self.points - self.origin
        grads = overlap_gradient(rho, self.normals)
        L_B = weingarten(self.part_curvatures, self.part_directions)
        L_A = np.stack([f.weingarten(n) for f, n in zip(self.fingers, self.normals, strict=True)])
        kinds, _, kr = classify_contacts(L_A, L_B, self.normals, labels)
        if np.any(kinds == "line"):
            i = int(np.flatnonzero(kinds == "line")[0])
            raise InvalidGrasp(f"contact {i} is a line contact (Eq. 6): the preload programs need "
                               "Hertz point contacts; give its force and analyze without --preload")
        E_star = self.effective_moduli()
        law = hertz.point_contact(1.0 / kr[:, 0], 1.0 / kr[:, 1], E_star)
        yl = limits.YieldLimit.of(self.part_material, [f.material for f in self.fingers],
                                  criterion, safety_factor)
        return rho, grads, L_A, L_B, E_star, law, yl

    def force_limits(self, criterion="tresca", safety_factor=1.5):
        """Largest force of every point contact (docs/theory.md §6, §6b).

        First yield over the safety factor or Hertz validity (a ≤ 0.1 r), whichever is smaller.

        Parameters
        ----------
        criterion : {"tresca", "von-mises"}
        safety_factor : float

        Returns
        -------
        limits : limits.PointLimits
            ``force_limit`` (m,) N (NaN where a body's yield strength is unknown) and its parts.
        law : hertz.PointContact
        yield_limit : limits.YieldLimit
        gradients : (m, 6) float
        E_star : (m,) float, Pa
        """
        rho, grads, L_A, L_B, E_star, law, yl = self.contact_geometry(criterion, safety_factor)
        lim = limits.point_limits(law, yl, valid_radius(law.r_rel2, L_A, L_B))
        return lim, law, yl, grads, E_star
