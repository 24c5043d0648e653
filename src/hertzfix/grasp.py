"""Grasps and fixtures: contacts on a part, finger tips, materials, preloads — and their analysis.

A :class:`Grasp` holds row arrays for its m contacts (points (m, 3), normals (m, 3), ...), SI
units, normals into the part, curvatures + where that body is convex (FORMULAS §1, §3).
:func:`analyze` evaluates the Hertzian stiffness matrix with its first- and second-order parts
(Eq. 10), the contact mechanics of every contact (FORMULAS §6) and the stability diagnostics
(§8, §10).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import hertz
from .errors import InvalidGrasp
from .materials import Material
from .quality import characteristic_length, natural_frequencies_about_com
from .stiffness import (
    equilibrium_residual,
    is_positive_definite,
    overlap_gradient,
    overlap_hessian,
    overlap_hessian_split,
    scaled_hessian,
    scaled_stiffness,
    stiffness_matrix,
)
from .surface import relative_curvature, shrunk_weingarten, sphere_weingarten, weingarten
from .tol import tol

__all__ = ["Finger", "MassProperties", "Grasp", "ContactReport", "Analysis", "analyze",
           "contact_type"]

#: Largest contact-ellipse semi-axis over the smaller relative radius, a / r_rel2, for which a
#: contact is reported as Hertz-valid. Hertz theory needs a ≪ r_rel2 (FORMULAS §6); 0.1 keeps the
#: neglected terms of the half-space approximation at about a percent (Johnson, Contact
#: Mechanics, §4.2: errors grow like (a/R)²).
HERTZ_VALID_RATIO = 0.1


@dataclass(frozen=True, eq=False)   # arrays inside: == is identity, never raises
class Finger:
    """A finger tip (or fixture locator) as a surface patch at its contact.

    shape : "sphere" (``radius``, m) or "general" (``curvatures`` (2,) 1/m, + convex, and
    ``directions`` (2, 3) unit, in the contact's tangent plane); ``material``.
    """

    shape: str
    material: Material
    radius: float | None = None
    curvatures: tuple[float, float] | None = None
    directions: tuple[tuple[float, ...], ...] | None = None

    def weingarten(self, normal):
        """The tip's Weingarten map at a contact with normal ``normal`` (3,): (3, 3), 1/m."""
        if self.shape == "sphere":
            return sphere_weingarten(self.radius, normal)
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

    @property
    def m(self) -> int:
        return len(self.points)

    def with_forces(self, forces) -> Grasp:
        """The same grasp preloaded with the given forces (m,) N."""
        forces = np.asarray(forces, dtype=float)
        return Grasp(self.points, self.normals, self.part_curvatures, self.part_directions,
                     self.fingers, self.part_material, np.full(self.m, np.nan), forces,
                     self.origin, self.mass_properties)

    def contact_geometry(self):
        """Per-contact arrays independent of the preload: lever arms (m, 3), gradients (m, 6),
        part and finger Weingarten maps (m, 3, 3), E* (m,), the Hertz law ``hertz.PointContact``
        (from the real bodies, L_A + L_B), and the allowable stress of the weaker body (m,)."""
        labels = [f"contact {i}" for i in range(self.m)]
        rho = self.points - self.origin
        grads = overlap_gradient(rho, self.normals)
        L_B = weingarten(self.part_curvatures, self.part_directions)
        L_A = np.stack([f.weingarten(n) for f, n in zip(self.fingers, self.normals, strict=True)])
        _, _, kr, _ = relative_curvature(L_A, L_B, self.normals, labels)
        E_star = np.array([1.0 / (self.part_material.compliance + f.material.compliance)
                           for f in self.fingers])
        law = hertz.point_contact(1.0 / kr[:, 0], 1.0 / kr[:, 1], E_star)
        allow = np.array([np.nanmin([self.part_material.allowable_stress,
                                     f.material.allowable_stress]) for f in self.fingers])
        return rho, grads, L_A, L_B, E_star, law, allow


@dataclass(frozen=True)
class ContactReport:
    """Mechanics of one contact (FORMULAS §6): overlap m, force N, stiffness f' N/m, gradient (6,),
    hessian (6, 6) Ψ, r_rel (r1, r2) m, eccentricity, semi_axes (a, b) m, p_max Pa, stress_ratio
    τ_max/σ_a, validity a/r_rel2 and a/(smallest radius of either body) and the flag (both
    below HERTZ_VALID_RATIO), contact type, Prop. 5.3 indicators δ0‖L_Ã‖ and
    δ0‖L_B‖."""

    overlap: float
    force: float
    stiffness: float
    gradient: np.ndarray
    hessian: np.ndarray
    r_rel: tuple[float, float]
    eccentricity: float
    semi_axes: tuple[float, float]
    p_max: float
    stress_ratio: float
    a_over_r_rel2: float
    a_over_r_body: float
    hertz_valid: bool
    contact_type: str
    delta_L_finger: float
    delta_L_part: float


@dataclass(frozen=True)
class Analysis:
    """The stiffness of a grasp and its diagnostics (DESIGN.md `hertzfix.analysis/1`).

    K, K_first_order, K_second_order (6, 6) in (N/m, N, N·m/rad); eigenvalues (6,) of K;
    scaled K̄ (6, 6) with ``length`` m and ``k0`` N/m; stable flags (from K̄); equilibrium
    residual (6,) (N, N·m); natural_frequencies (6,) Hz or None (an unstable mode, λ < 0, is
    reported as −sqrt(−λ)/2π); scaled_lambda_min; psi_bar_norm (Prop. 5.1 indicator,
    max_i ‖Ψ̄_i‖); destabilizing_lambda, λ_min of the scaled Σ f_i Ψ_b,i (the only part of the
    second-order term that can destabilize, Prop. 5.3); contacts.
    """

    K: np.ndarray
    K_first_order: np.ndarray
    K_second_order: np.ndarray
    eigenvalues: np.ndarray
    K_scaled: np.ndarray
    length: float
    k0: float
    stable_first_order: bool
    stable: bool
    equilibrium_residual: np.ndarray
    equilibrium_relative: float
    natural_frequencies: np.ndarray | None
    scaled_lambda_min: float
    psi_bar_norm: float
    destabilizing_lambda: float
    contacts: tuple[ContactReport, ...]


def contact_type(L_finger, L_part, n):
    """Contact-type reading of FORMULAS §8 from the definiteness of the two maps on T.

    L_finger, L_part : (3, 3) 1/m;  n : (3,)  ->  one of "convex-convex", "convex-concave",
    "convex-saddle", "saddle-saddle", "convex-flat", "other".
    """
    from .surface import tangent_eigen

    def kind(L):
        w, _ = tangent_eigen(L, n)
        scale = max(np.abs(w).max(), 1e-300)
        # 1e-9 relative: curvatures of CAD faces are exact zeros or O(1/size); this only
        # separates true zeros from round-off.
        w = np.where(np.abs(w) < 1e-9 * scale, 0.0, w)
        if np.all(w == 0):
            return "flat"
        if np.all(w >= 0):
            return "convex"
        if np.all(w <= 0):
            return "concave"
        return "saddle"

    a, b = kind(L_finger), kind(L_part)
    pair = {a, b}
    if pair == {"convex"}:
        return "convex-convex"
    if pair == {"convex", "concave"}:
        return "convex-concave"
    if pair == {"convex", "saddle"}:
        return "convex-saddle"
    if pair == {"saddle"}:
        return "saddle-saddle"
    if pair in ({"convex", "flat"}, {"flat"}):
        return "convex-flat"
    return "other"


def analyze(grasp: Grasp, length: float | None = None) -> Analysis:
    """Stiffness matrix and diagnostics of a preloaded grasp (FORMULAS §2–§10).

    Every contact needs an overlap or a force. The Hertz law of each contact uses the real bodies
    (L_A + L_B); the Hessian Ψ uses the imaginary finger Ã shrunk by the preload overlap (§3, §4).
    ``length`` ℓ for the scaled K̄ defaults to the part's radius of gyration when mass properties
    are given, else to the RMS distance of the contacts from their centroid; k0 = mean E* · ℓ.
    """
    rho, grads, L_A, L_B, E_star, law, allow = grasp.contact_geometry()
    delta = np.asarray(grasp.overlaps, dtype=float).copy()
    forces = np.asarray(grasp.forces, dtype=float)
    need = np.isnan(delta)
    if np.any(need & np.isnan(forces)):
        i = int(np.flatnonzero(need & np.isnan(forces))[0])
        raise InvalidGrasp(f"contact {i}: needs an 'overlap' or a 'force' (or choose a preload)")
    if np.any(need):
        delta[need] = hertz.point_overlap(forces[need], law.c[need])
    if np.any(delta <= 0):
        i = int(np.flatnonzero(delta <= 0)[0])
        raise InvalidGrasp(f"contact {i}: overlap must be > 0 for a loaded contact, got "
                           f"{delta[i]:.6g} m")
    f = law.force(delta)
    fp = law.stiffness(delta)
    labels = [f"contact {i}" for i in range(grasp.m)]
    kappa_A = np.abs(np.linalg.eigvalsh(L_A)).max(axis=-1)
    if np.any(delta * kappa_A >= 1):
        i = int(np.flatnonzero(delta * kappa_A >= 1)[0])
        raise InvalidGrasp(f"contact {i}: overlap {delta[i]:.6g} m is not smaller than the tip's "
                           f"radius of curvature {1 / kappa_A[i]:.6g} m")
    L_At = shrunk_weingarten(L_A, delta)
    _, L_inv, _, _ = relative_curvature(L_At, L_B, grasp.normals, labels)
    psi = overlap_hessian(L_At, L_B, L_inv, grasp.normals, rho)
    K, K1, K2 = stiffness_matrix(fp, f, grads, psi)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(f))):
        raise InvalidGrasp(
            f"the stiffness is not finite: an input is out of range (largest force "
            f"{np.max(f):.3g} N, overlap {np.max(delta):.3g} m, lever arm "
            f"{np.max(np.linalg.norm(rho, axis=1)):.3g} m)")

    mp = grasp.mass_properties
    if length is None:
        length = characteristic_length(grasp.points, mp)
    k0 = float(np.mean(E_star)) * length
    Ks, K1s = scaled_stiffness(K, length, k0), scaled_stiffness(K1, length, k0)
    residual = equilibrium_residual(f, grads)
    res_rel = float(np.linalg.norm(np.concatenate([residual[:3], residual[3:] / length]))
                    / np.sum(f))
    freqs = None
    if mp is not None:
        freqs = natural_frequencies_about_com(K, mp.mass, mp.center_of_mass - grasp.origin,
                                              mp.inertia)
    delta_bar = np.sum(f) / k0
    psi_bar = scaled_hessian(psi, length, delta_bar)
    psi_bar_norm = float(np.linalg.norm(psi_bar, ord=2, axis=(-2, -1)).max())
    _, psi_b = overlap_hessian_split(L_At, L_B, L_inv, grasp.normals, rho)
    k_b = scaled_stiffness(np.einsum("i,ijk->jk", f, psi_b), length, k0)

    p_max = law.p_max(delta)
    a, b = law.semi_axes(delta)
    # the contact must also be small against each body's own radii (FORMULAS §6)
    kappa_body = np.maximum(kappa_A, np.abs(np.linalg.eigvalsh(L_B)).max(axis=-1))
    reports = []
    for i in range(grasp.m):
        n = grasp.normals[i]
        reports.append(ContactReport(
            overlap=float(delta[i]), force=float(f[i]), stiffness=float(fp[i]),
            gradient=grads[i], hessian=psi[i],
            r_rel=(float(law.r_rel1[i]), float(law.r_rel2[i])),
            eccentricity=float(law.e[i]), semi_axes=(float(a[i]), float(b[i])),
            p_max=float(p_max[i]), stress_ratio=float(0.31 * p_max[i] / allow[i]),
            a_over_r_rel2=float(a[i] / law.r_rel2[i]),
            a_over_r_body=float(a[i] * kappa_body[i]),
            hertz_valid=bool(a[i] / law.r_rel2[i] < HERTZ_VALID_RATIO
                             and a[i] * kappa_body[i] < HERTZ_VALID_RATIO),
            contact_type=contact_type(L_A[i], L_B[i], n),
            delta_L_finger=float(delta[i] * np.abs(np.linalg.eigvalsh(L_At[i])).max()),
            delta_L_part=float(delta[i] * np.abs(np.linalg.eigvalsh(L_B[i])).max()),
        ))
    return Analysis(
        K=K, K_first_order=K1, K_second_order=K2, eigenvalues=np.linalg.eigvalsh(K),
        K_scaled=Ks, length=float(length), k0=k0,
        stable_first_order=bool(is_positive_definite(K1s)), stable=bool(is_positive_definite(Ks)),
        equilibrium_residual=residual, equilibrium_relative=res_rel,
        natural_frequencies=freqs, scaled_lambda_min=float(np.linalg.eigvalsh(Ks)[0]),
        psi_bar_norm=psi_bar_norm, destabilizing_lambda=float(np.linalg.eigvalsh(k_b)[0]),
        contacts=tuple(reports))


def hessians_at(grasp: Grasp, delta):
    """Ψ_i at overlaps ``delta`` (m,) m: (m, 6, 6). For preload programs that iterate Ψ(δ)."""
    rho = grasp.points - grasp.origin
    L_B = weingarten(grasp.part_curvatures, grasp.part_directions)
    L_A = np.stack([f.weingarten(n) for f, n in zip(grasp.fingers, grasp.normals, strict=True)])
    L_At = shrunk_weingarten(L_A, np.asarray(delta, dtype=float))
    _, L_inv, _, _ = relative_curvature(L_At, L_B, grasp.normals)
    return overlap_hessian(L_At, L_B, L_inv, grasp.normals, rho)

