"""The planning problem: candidate contacts on a part with everything the search needs.

For each candidate contact i (a spherical tip touching the part at a sampled surface point) this
precomputes, once, in the frame of the part's centre of mass:

- g_i = ∇δ_i (6,) (Eq. 9) and Ψ_i (6, 6) (Prop. 4.1, at the stress-limited overlap),
- the Hertz law F = c_i δ^{3/2} (Eq. 3) and the force limit f_max,i: first yield of the weaker
  body / SF or Hertz validity a <= 0.1 r, whichever is smaller (docs/theory.md §6, §6b),
- the same terms "whitened" by the weight W of the objective (W = M, the spatial inertia, for
  natural frequencies; W = k0 S² for the scaled K̄): with W = L Lᵀ, g̃ = L⁻¹ g, Ψ̃ = L⁻¹ Ψ L⁻ᵀ,
  so that λ_min(K, W) is the plain λ_min of Σ f'(f) g̃ g̃ᵀ + f Ψ̃ (docs/theory.md §10).

Units: SI inside. Arrays are rows over candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from hertzfix import contact as hertz
from hertzfix.contact.limits import BODIES, YieldLimit
from hertzfix.contact.point import point_stiffness_of_force
from hertzfix.errors import PlanningError
from hertzfix.geometry.curvature import Segmentation
from hertzfix.geometry.part import (
    Candidates,
    Part,
    keep_out_box,
    keep_out_normal,
    part_geometry,
    sample_candidates,
)
from hertzfix.geometry.reach import reachable
from hertzfix.geometry.regions import SHARP_ANGLE
from hertzfix.geometry.spin import NEAR_ANGLE, nearly_unresisted, unresisted_motions
from hertzfix.materials import Material, effective_modulus
from hertzfix.mechanics.batch import StiffnessFactors, contact_terms
from hertzfix.mechanics.frames import scaling_matrix
from hertzfix.mechanics.quality import radius_of_gyration, spatial_inertia

__all__ = ["PlanSettings", "Problem", "ContactSet", "build_problem", "candidate_terms",
           "apply_model", "MODELS", "MIN_CONTACTS", "check_settings", "contacts_problem",
           "repeated_sites"]

#: Search models. "hertz": Hertz point contacts with the curvature (second-order) term — the
#: product. "first-order": Hertz without the curvature term. "linear": the classic model, linear
#: springs with the stiffness matched to Hertz at the nominal (stress-limited) preload, no
#: curvature term. The model steers the search only; the final preload and the analysis always
#: use full Hertz with curvature, so that plans made with different models compare fairly.
MODELS = ("hertz", "first-order", "linear")
#: Objectives: the lowest natural frequency (Hz), λ_min of the scaled K̄, or the Ferrari–Canny ε
#: of the contacts' wrenches (docs/theory.md §20; the preload is then the stiffest in Hz).
OBJECTIVES = ("frequency", "scaled", "epsilon")


def apply_model(terms, model):
    """The per-contact terms as the search model sees them (see MODELS)."""
    if model == "hertz":
        return terms
    zero = np.zeros_like(terms.Psi)
    k_lin = point_stiffness_of_force(terms.f_max, terms.c) if model == "linear" else None
    return replace(terms, Psi=zero, Psiw=np.zeros_like(terms.Psiw), k_linear=k_lin)

#: A candidate is refused if its contact ellipse (semi-axis a at the stress-limited force, times
#: this margin) would reach a sharp edge: Hertz assumes a smooth surface all around the contact.
EDGE_MARGIN = 1.5


@dataclass(frozen=True)
class PlanSettings:
    """Everything a plan depends on besides the part file (recorded in plan.json).

    contacts m; tip_radius m (with several ``tip_radii``, m, the largest of them: each contact
    takes any of them that fits, docs/theory.md §25); tip and part materials; objective
    "frequency" (lowest natural frequency, Hz) or "scaled" (λ_min of K̄ with ``length`` m,
    default the radius of gyration);
    safety_factor SF and criterion "tresca" | "von-mises" (every contact below first yield of
    the weaker body / SF, docs/theory.md §6b); total_force N (optional budget);
    min_force_fraction: every contact carries at least this fraction of the smallest stress
    limit among the chosen contacts' limits; candidates asked for; keep-out zones; planner name;
    seed; restarts; time_limit s; jobs: worker processes for the restarts (None: all cores;
    the plan is the same for every value, see planners.parallel).
    """

    contacts: int
    tip_radius: float
    tip_material: Material
    part_material: Material
    objective: str = "frequency"
    length: float | None = None
    safety_factor: float = 1.5
    criterion: str = "tresca"
    total_force: float | None = None
    min_force_fraction: float = 0.05
    candidates: int = 1500
    keep_out_normals: tuple = ()          # ((x, y, z), angle_rad) pairs
    keep_out_boxes: tuple = ()            # ((xmin, ymin, zmin), (xmax, ymax, zmax)) pairs
    planner: str = "swap"
    model: str = "hertz"                  # search model: hertz | first-order | linear
    seed: int = 0
    restarts: int = 4
    time_limit: float = 30.0
    approach_length: float | None = None  # default: a quarter of the part's bounding diagonal
    loads: dict | None = None             # a hertzfix.loads/1 object every plan must hold
    load_margin: float = 1.0              # lift-off and stress multipliers at least this
    deflection_point: str | None = None   # --objective deflection:NAME (a point of the loads)
    faces: tuple = ()                     # [issue 13] only these regions (B-rep faces), if any
    keep_out_faces: tuple = ()            # [issue 13] no contacts on these regions
    edge_margin: float = 1e-3             # m, contact point to any sharp edge
    sharp_angle: float = math.radians(20.0)  # rad, normal jump that makes a region boundary an edge
    jobs: int | None = None               # processes for the restarts (None: all cores); not
    #                                       in to_dict: the plan does not depend on it
    friction: float = 0.0                 # [issue 28] Coulomb μ at every contact (0: frictionless)
    torsion: bool = False                 # [issue 28] soft-finger contacts (torsional springs)
    friction_use: float = 0.5             # [issue 28] preload tangential forces within this
    #                                       fraction of the friction cone (analyze --friction-use)
    tip_radii: tuple = ()                 # [issue 30] m, the tip radii each contact may take
    #                                       (ascending, distinct; tip_radius is the largest);
    #                                       () or one radius: tip_radius alone

    @property
    def radii(self) -> tuple:
        """The tip radii (m, ascending) a contact may take: ``tip_radii``, or ``tip_radius``."""
        return self.tip_radii if self.tip_radii else (float(self.tip_radius),)

    def __post_init__(self):
        """Refuse bad settings where they are made, with the command line's messages; the tip
        radii sorted ascending without repeats, and one radius kept as ``tip_radius`` alone
        (so that its plans and hashes are those of a single radius)."""
        radii = _tip_radii(self.tip_radii)
        if len(radii) == 1 and radii[0] == self.tip_radius:
            radii = ()
        object.__setattr__(self, "tip_radii", radii)
        check_settings(self)

    def to_dict(self) -> dict:
        def mat(m: Material):
            return m.name if m.name != "custom" else {
                "E": m.E, "nu": m.nu, "density": m.density, "yield_strength": m.yield_strength}
        return {"contacts": self.contacts, "tip_radius": self.tip_radius,
                "tip_material": mat(self.tip_material), "part_material": mat(self.part_material),
                "objective": self.objective, "length": self.length,
                "safety_factor": self.safety_factor, "criterion": self.criterion,
                "total_force": self.total_force,
                "min_force_fraction": self.min_force_fraction, "candidates": self.candidates,
                "keep_out_normals": [[list(d), a] for d, a in self.keep_out_normals],
                "keep_out_boxes": [[list(lo), list(hi)] for lo, hi in self.keep_out_boxes],
                "planner": self.planner, "model": self.model, "seed": self.seed,
                "restarts": self.restarts,
                "time_limit": self.time_limit, "approach_length": self.approach_length,
                # only when set, so that the hashes of plans without loads do not change
                **({"loads": self.loads, "load_margin": self.load_margin,
                    "deflection_point": self.deflection_point} if self.loads is not None else {}),
                **({"faces": list(self.faces)} if self.faces else {}),
                **({"keep_out_faces": list(self.keep_out_faces)} if self.keep_out_faces else {}),
                # only with friction, so that the hashes of frictionless plans do not change
                **({"friction": self.friction, "torsion": self.torsion,
                    "friction_use": self.friction_use} if self.friction > 0 else {}),
                # [issue 30] only with several radii: a single radius hashes as before
                **({"tip_radii": list(self.tip_radii)} if self.tip_radii else {}),
                "edge_margin": self.edge_margin, "sharp_angle": self.sharp_angle}


#: Fewest contacts a plan may ask for. Frictionless contacts restrain all six motions to first
#: order only from d + 1 = 7 on (docs/theory.md §2: the m gradients must positively span R^6);
#: fewer can hold a part through curvature (the second-order terms, §4: dimples, grooves, bores)
#: or friction (§16–§18), which the search and the verification decide for the part at hand:
#: a layout that holds in no way is refused naming its free motions.
MIN_CONTACTS = 2
#: Contacts that restrain all six motions to first order without friction.
FIRST_ORDER_CONTACTS = 7


def contacts_problem(n) -> str | None:
    """Why ``n`` is not a valid number of contacts (the message the CLI prints too), or None."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        return f"expected an integer number of contacts, got {n!r}"
    if n < MIN_CONTACTS:
        return (f"a part needs at least {MIN_CONTACTS} contacts to be held (with curvature or "
                f"friction; {FIRST_ORDER_CONTACTS} frictionless ones hold it to first order), "
                f"got {n}")
    return None


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _tip_radii(given) -> tuple:
    """``given`` (PlanSettings.tip_radii) sorted ascending without repeats, as floats; entries
    that are not numbers are left for :func:`check_settings` to refuse."""
    try:
        vals = [float(r) for r in given]
    except (TypeError, ValueError):
        return tuple(given) if isinstance(given, (tuple, list)) else given
    if any(isinstance(r, bool) for r in given):
        return tuple(given)
    return tuple(sorted(set(vals)))


def check_settings(s: PlanSettings) -> None:
    """Validate the settings the search needs before any work (called by PlanSettings itself).

    Raises PlanningError naming the field: contacts (integer >= 7), tip_radius (positive finite,
    m), tip_radii (positive finite, m; tip_radius their largest), objective, model, planner
    (a registered name), seed (integer >= 0), restarts (integer >= 1), time_limit (positive
    finite, s), candidates (integer >= contacts), keep_out_normals
    (((x, y, z), angle) pairs, angle in radians in (0, π]).
    """
    why = contacts_problem(s.contacts)
    if why:
        raise PlanningError(f"contacts: {why}")
    if not (isinstance(s.friction, (int, float, np.floating)) and not isinstance(s.friction, bool)
            and s.friction >= 0 and math.isfinite(s.friction)):
        raise PlanningError(f"friction must be a Coulomb coefficient >= 0, got {s.friction!r}")
    if not isinstance(s.torsion, (bool, np.bool_)):
        raise PlanningError(f"torsion must be true or false, got {s.torsion!r}")
    if s.torsion and not s.friction > 0:
        raise PlanningError("torsion (soft-finger contacts) needs friction > 0 (--friction MU)")
    if not (isinstance(s.friction_use, (int, float, np.floating)) and 0 < s.friction_use <= 1):
        raise PlanningError(f"friction_use must be in (0, 1], got {s.friction_use!r}")
    if not (isinstance(s.tip_radius, (int, float, np.floating)) and not isinstance(
            s.tip_radius, bool) and s.tip_radius > 0 and math.isfinite(s.tip_radius)):
        raise PlanningError(f"tip radius must be a positive length, got {s.tip_radius!r}")
    radii = s.tip_radii
    if not isinstance(radii, tuple) or not all(
            isinstance(r, float) and r > 0 and math.isfinite(r) for r in radii):
        raise PlanningError(f"tip_radii must be positive lengths (m), got {radii!r}")
    if radii and s.tip_radius != radii[-1]:
        raise PlanningError(f"tip_radius must be the largest of tip_radii ({radii[-1]!r} m), got "
                            f"{s.tip_radius!r}")
    if s.objective not in OBJECTIVES:
        raise PlanningError(f"objective must be 'frequency', 'scaled' or 'epsilon', got "
                            f"{s.objective!r}")
    if s.model not in MODELS:
        raise PlanningError(f"model must be one of {', '.join(MODELS)}, got {s.model!r}")
    from .base import PLANNERS  # base imports this module: look the registry up late

    if s.planner not in PLANNERS:
        raise PlanningError(f"unknown planner {s.planner!r}; known: {', '.join(sorted(PLANNERS))}")
    if not _is_int(s.seed) or s.seed < 0:
        raise PlanningError(f"seed must be an integer >= 0, got {s.seed!r}")
    if not _is_int(s.restarts) or s.restarts < 1:
        raise PlanningError(f"restarts must be an integer >= 1, got {s.restarts!r}")
    if not (isinstance(s.time_limit, (int, float, np.floating)) and not isinstance(
            s.time_limit, bool) and s.time_limit > 0 and math.isfinite(s.time_limit)):
        raise PlanningError(f"time limit must be a positive number of seconds, got "
                            f"{s.time_limit!r}")
    if not _is_int(s.candidates) or s.candidates < s.contacts:
        raise PlanningError(f"candidates must be an integer >= contacts ({s.contacts}), got "
                            f"{s.candidates!r}")
    for i, item in enumerate(s.keep_out_normals):
        try:
            direction, angle = item
            ok = len(direction) == 3 and 0 < float(angle) <= math.pi
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise PlanningError(f"keep_out_normals[{i}]: expected ((x, y, z), angle) with the "
                                f"angle in radians in (0, π], got {item!r} (degrees? use "
                                "math.radians)")


@dataclass(frozen=True)
class ContactSet:
    """Per-contact terms, rows over contacts (candidates or chosen contacts).

    points, normals (n, 3); k (n, 2) part curvatures; directions (n, 2, 3); G (n, 6) gradients
    about the centre of mass; Psi (n, 6, 6) at the stress-limited overlap; c (n,) Hertz
    coefficient N/m^1.5; f_max (n,) N; a_max (n,) m semi-axis at f_max; Gw (n, 6) and Psiw
    (n, 6, 6) whitened by the objective's weight; k_linear (n,) N/m constant spring stiffness
    for the classic linear-spring model (None: Hertz).
    """

    points: np.ndarray
    normals: np.ndarray
    k: np.ndarray
    directions: np.ndarray
    G: np.ndarray
    Psi: np.ndarray
    c: np.ndarray
    f_max: np.ndarray
    a_max: np.ndarray
    Gw: np.ndarray
    Psiw: np.ndarray
    k_linear: np.ndarray | None = None
    b_max: np.ndarray | None = None       # (n,) m, the ellipse's minor semi-axis at f_max
    rho: np.ndarray | None = None         # (n, 3) m, point − centre of mass
    tip: np.ndarray | None = None         # (n,) m, the tip radius of each candidate
    # [issue 28] friction (None: frictionless): μ (n,); the world-fixed tangents (n, 2, 3), the
    # ellipse's major then minor axis (docs/theory.md Eq. 17.1); g_ij (n, 2, 6); D²u_ij
    # (n, 2, 6, 6); k_t = kt_coef N^{1/3} (n, 2) N/m per N^{1/3}; k_θ = torsion_coef N (n,)
    # N·m/rad per N (0 without torsion); the whitened g_ij, D²u_ij and e_i = (0; n_i).
    mu: np.ndarray | None = None
    tangents: np.ndarray | None = None
    Gt: np.ndarray | None = None
    D2u: np.ndarray | None = None
    kt_coef: np.ndarray | None = None
    torsion_coef: np.ndarray | None = None
    Gtw: np.ndarray | None = None
    D2uw: np.ndarray | None = None
    Ew: np.ndarray | None = None
    mu_use: np.ndarray | None = None      # (n,) η μ: the cone the search preloads within
    L_inv: np.ndarray | None = None       # (6, 6) the whitening (not a row array: take keeps it)
    # [issue 30] (n,) int: the sampled surface point of each row when contacts may take one of
    # several tip radii (one row per point and radius that fits); a contact set uses each site
    # at most once. None: every row its own site (one tip radius).
    site: np.ndarray | None = None

    @property
    def frictional(self) -> bool:
        return self.mu is not None

    def __len__(self):
        return len(self.points)

    def take(self, idx) -> ContactSet:
        return ContactSet(*(None if getattr(self, f) is None else getattr(self, f)
                            if f == "L_inv" else getattr(self, f)[idx]
                            for f in self.__dataclass_fields__))

    @cached_property
    def factors(self) -> StiffnessFactors:
        """The whitened terms stacked for fast K assembly
        (hertzfix.mechanics.batch.StiffnessFactors),
        built on first use and kept (they do not change during a search)."""
        if self.frictional:
            return StiffnessFactors.from_terms(self.Gw, self.Psiw, self.c, self.k_linear,
                                               self.Gtw, self.D2uw, self.kt_coef,
                                               self.torsion_coef, self.Ew)
        return StiffnessFactors.from_terms(self.Gw, self.Psiw, self.c, self.k_linear)

    def fprime(self, idx, f):
        """Contact stiffness f'_i (N/m) at forces f of the contacts idx: Hertz
        (3/2) c^{2/3} f^{1/3} (Eq. 3), or the constant springs k_linear of the classic model."""
        if self.k_linear is None:
            return point_stiffness_of_force(f, self.c[idx])
        return np.broadcast_to(self.k_linear[idx], np.shape(f))


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem ready for search: the part, settings, candidates and their terms.

    origin (3,) m: the centre of mass, reference point of all twists; W (6, 6) objective weight
    and L_inv (6, 6) its inverse Cholesky factor; quality(λ) converts λ_min(K, W) to the
    reported quality (Hz for "frequency", λ itself for "scaled"); E_star Pa; allowable Pa, the
    smaller yield strength of part and tip; p_allow the limits.YieldLimit of part and tip.
    """

    part: Part
    settings: PlanSettings
    candidates: Candidates
    terms: ContactSet
    origin: np.ndarray
    mass: float
    inertia: np.ndarray
    W: np.ndarray
    L_inv: np.ndarray
    length: float
    k0: float
    E_star: float
    allowable: float
    p_allow: YieldLimit
    approach_length: float
    segmentation: Segmentation | None
    excluded: dict = field(default_factory=dict)
    geometry: object | None = None        # the part's surface model (part.geometry)

    def quality(self, lam):
        """λ_min(K, W) → the objective's value: Hz (−Hz if λ < 0) or λ_min of K̄ (for the ε
        objective the screen's λ in Hz, replaced by ε where a set holds: Evaluator)."""
        lam = np.asarray(lam, dtype=float)
        if self.settings.objective in ("frequency", "epsilon"):
            return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * math.pi)
        return lam

    def lambda_of_quality(self, q):
        q = np.asarray(q, dtype=float)
        if self.settings.objective in ("frequency", "epsilon"):
            return np.sign(q) * (2 * math.pi * q) ** 2
        return q


def candidate_terms(points, normals, k, directions, tip_radius, E_star, p_allow, origin, L_inv):
    """Per-contact terms for spherical tips (see the module docstring). Vectorized over rows.

    tip_radius : m, one radius or (n,) one per row (docs/theory.md §25).
    p_allow : limits.YieldLimit of (part, tip), one row: the force limit is the smaller of first
    yield / SF (with c(b/a, ν) of each candidate's ellipse) and Hertz validity, a <= 0.1 of the
    smaller of r_rel2, the tip radius and the part's smallest radius (docs/theory.md §6, §6b).
    """
    k = np.asarray(k, dtype=float)
    n = len(points)
    tip = (np.full(n, float(tip_radius)) if np.ndim(tip_radius) == 0
           else np.asarray(tip_radius, dtype=float).reshape(n).copy())
    Es = np.full(n, float(E_star))
    # the Hertz law and the stress limit first (Ψ needs the overlap)
    probe = contact_terms(points, normals, k, directions, tip, Es, np.full(n, 1e-12), origin,
                          hessians=False)
    r_rel = np.sqrt(probe.r_rel1 * probe.r_rel2)
    m1 = np.clip(1.0 - probe.eccentricity**2, 0.0, 1.0)
    p0 = np.min(p_allow.pressures(np.sqrt(m1)), axis=-1)
    d_max = hertz.stress_limited_overlap(p0, Es, r_rel, probe.beta2)
    with np.errstate(divide="ignore"):
        r_part = np.where(np.abs(k).max(axis=1) > 0, 1.0 / np.abs(k).max(axis=1), np.inf)
    r_valid = np.minimum(np.minimum(probe.r_rel2, tip), r_part)
    d_valid = hertz.validity_limited_overlap(r_valid, r_rel, probe.beta3, m1)
    d_max = np.minimum(np.minimum(d_max, d_valid), 0.5 * tip)
    t = contact_terms(points, normals, k, directions, tip, Es, d_max, origin)
    a_max, b_max = hertz.semi_axes(d_max, r_rel, probe.eccentricity, probe.beta3)
    Gw = t.gradients @ L_inv.T
    Psiw = L_inv @ t.hessians @ L_inv.T
    return ContactSet(np.asarray(points, float), np.asarray(normals, float), k,
                      np.asarray(directions, float), t.gradients, t.hessians, t.c, t.force,
                      a_max, Gw, Psiw, b_max=np.asarray(b_max, float),
                      rho=np.asarray(points, float) - np.asarray(origin, float), tip=tip,
                      L_inv=np.asarray(L_inv, float))


def repeated_sites(terms: ContactSet, idx) -> np.ndarray:
    """(B,) bool: the sets idx (B, m) of ``terms``' rows that use one site (sampled surface
    point) twice, with two tip radii (docs/theory.md §25); all False without sites."""
    idx = np.atleast_2d(np.asarray(idx))
    if terms.site is None or idx.shape[1] < 2:
        return np.zeros(len(idx), dtype=bool)
    s = np.sort(terms.site[idx], axis=1)
    return (s[:, 1:] == s[:, :-1]).any(axis=1)


def ellipse_tangents(normals, k, directions, tip_radius):
    """The contact ellipse's major then minor axis of spherical tips (n, 2, 3), docs/theory.md
    Eq. 17.1: the eigenvectors of the relative curvature 1/R I + L_B on the tangent plane,
    smallest first (the part's principal directions, ordered), the first principal direction on
    a circular contact; d_2 = n × d_1.

    normals (n, 3) unit; k (n, 2) 1/m part curvatures along ``directions`` (n, 2, 3); tip_radius
    m, one or (n,) (the sphere adds 1/R to both, so only the order of k matters)."""
    k = np.asarray(k, dtype=float)
    d = np.asarray(directions, dtype=float)
    n = np.asarray(normals, dtype=float)
    rel = 1.0 / np.reshape(np.asarray(tip_radius, dtype=float), (-1, 1)) + k
    circular = np.abs(rel[:, 1] - rel[:, 0]) <= 1e-9 * np.abs(rel).max(axis=1)
    d1 = np.where(((rel[:, 0] <= rel[:, 1]) | circular)[:, None], d[:, 0], d[:, 1])
    d1 = d1 - np.einsum("ij,ij->i", d1, n)[:, None] * n
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    return np.stack([d1, np.cross(n, d1)], axis=1)


def with_friction(terms: ContactSet, mu: float, torsion: bool, tip_radius,
                  part_material: Material, tip_material: Material, L_inv,
                  use: float = 1.0) -> ContactSet:
    """``terms`` with the frictional contact model of docs/theory.md §16–§18 at every contact:
    Coulomb μ, the tangents of :func:`ellipse_tangents` (tips of ``tip_radius`` m, one or (n,);
    None: each row's own, ``terms.tip``), g_ij and D²u_ij (Eq. 17.2–17.3) about the
    centre of mass, Mindlin's no-slip springs k_t = κ N^{1/3} (Eq. 16.1–16.3 at the ellipse of
    f_max, a ∝ N^{1/3}) and, with ``torsion``, k_θ = κθ N (Eq. 16.4), all whitened by L_inv."""
    from hertzfix.contact import mindlin
    from hertzfix.mechanics.preload.friction import tangential_hessians, tangential_wrenches

    n = len(terms)
    D = ellipse_tangents(terms.normals, terms.k, terms.directions,
                         terms.tip if tip_radius is None else tip_radius)
    zero = np.zeros(3)
    Gt = tangential_wrenches(terms.rho, D, zero)
    D2u = tangential_hessians(terms.rho, D, zero)
    Gp = mindlin.shear_modulus(part_material.E, part_material.nu)
    Gf = mindlin.shear_modulus(tip_material.E, tip_material.nu)
    a, b = terms.a_max, terms.b_max
    k1, k2 = mindlin.tangential_stiffness(a, b, Gp, part_material.nu, Gf, tip_material.nu)
    f13 = np.cbrt(terms.f_max)
    kt_coef = np.stack([np.asarray(k1, float), np.asarray(k2, float)], axis=1) / f13[:, None]
    tc = np.zeros(n)
    if torsion:
        tc = np.asarray(mindlin.torsional_stiffness(a, b, Gp, Gf), float) / terms.f_max
    E = np.zeros((n, 6))
    E[:, 3:] = terms.normals
    return replace(terms, mu=np.full(n, float(mu)), tangents=D, Gt=Gt, D2u=D2u,
                   kt_coef=kt_coef, torsion_coef=tc, Gtw=Gt @ L_inv.T,
                   D2uw=L_inv @ D2u @ L_inv.T, Ew=E @ L_inv.T, mu_use=np.full(n, use * mu))


def build_problem(part: Part, settings: PlanSettings, progress=None) -> Problem:
    """Sample candidates, filter them and precompute their terms (see the module docstring).

    Refuses with PlanningError: fewer than 7 contacts in 3-D (frictionless equilibrium with
    every contact loaded needs at least d + 1 = 7 contacts to restrain all six motions), a tip
    larger than the part, fewer reachable candidates than contacts.
    """
    s = settings
    why = contacts_problem(s.contacts)
    if why:
        raise PlanningError(f"--contacts {s.contacts}: {why}")
    if not (s.tip_radius > 0 and math.isfinite(s.tip_radius)):
        raise PlanningError(f"tip radius must be a positive length, got {s.tip_radius!r}")
    if not (s.safety_factor > 0 and math.isfinite(s.safety_factor)):
        raise PlanningError(f"safety factor must be a positive number, got {s.safety_factor!r}")
    if s.criterion not in ("tresca", "von-mises"):
        raise PlanningError(f"criterion must be 'tresca' or 'von-mises', got {s.criterion!r}")
    if s.model not in MODELS:
        raise PlanningError(f"model must be one of {', '.join(MODELS)}, got {s.model!r}")
    if s.objective not in OBJECTIVES:
        raise PlanningError(f"objective must be 'frequency', 'scaled' or 'epsilon', got "
                            f"{s.objective!r}")
    mesh = part.mesh
    extent = float(np.linalg.norm(mesh.extents))
    if s.tip_radius > 0.5 * extent:
        raise PlanningError(f"the tip (radius {s.tip_radius * 1e3:.4g} mm) is larger than the part "
                            f"(bounding diagonal {extent * 1e3:.4g} mm)")
    mass, com, inertia = part.mass_properties(s.part_material)
    length = s.length if s.length is not None else radius_of_gyration(mass, inertia)
    E_star = effective_modulus(s.part_material, s.tip_material)
    p_allow = YieldLimit.of(s.part_material, [s.tip_material], s.criterion, s.safety_factor)
    if not np.all(np.isfinite(p_allow.yield_strength)):
        body = BODIES[int(np.flatnonzero(~np.isfinite(p_allow.yield_strength[0]))[0])]
        flag = "--part-material" if body == "part" else "--tip-material"
        raise PlanningError(f"the {body}'s material has no yield strength, so contacts have no "
                            f"stress limit; give yield=... (Pa) in {flag}")
    allowable = float(np.min(p_allow.yield_strength))
    k0 = E_star * length
    if s.objective in ("frequency", "epsilon"):    # ε: the preload still stiffest in Hz
        W = spatial_inertia(mass, np.zeros(3), inertia)
    else:
        W = k0 * scaling_matrix(length) ** 2
    L_inv = np.linalg.inv(np.linalg.cholesky(W))

    if progress:
        progress("regions, surfaces and candidates")
    geometry = part_geometry(part, s.sharp_angle)
    cands = sample_candidates(part, n=s.candidates, seed=s.seed, sharp_angle=s.sharp_angle)
    dense = 0
    if s.contacts < FIRST_ORDER_CONTACTS and not s.friction > 0:
        cands, dense = densify_concave(part, cands, s)
    excluded = {"sampled": len(cands), **({"concave_added": dense} if dense else {})}
    # [issue 13] --faces / --keep-out-face: restrict to / exclude regions (B-rep faces)
    n_regions = len(geometry.regions())
    for name, given in (("--faces", s.faces), ("--keep-out-face", s.keep_out_faces)):
        wrong = [int(f) for f in given if not 0 <= int(f) < n_regions]
        if wrong:
            raise PlanningError(f"{name} {','.join(map(str, wrong))}: the part has {n_regions} "
                                f"faces (0..{n_regions - 1}; `hertzfix faces PART` lists them)")
    region_ok = np.ones(len(cands), dtype=bool)
    if s.faces:
        region_ok &= np.isin(cands.region, list(s.faces))
        excluded["not_in_faces"] = int((~region_ok).sum())
    if s.keep_out_faces:
        bad = np.isin(cands.region, list(s.keep_out_faces)) & region_ok
        excluded["keep_out_face"] = int(bad.sum())
        region_ok &= ~bad
    if not region_ok.all():
        cands = cands.select(region_ok)
    # [issue 30] one row per sampled point (its site) and tip radius, radius-major: each pair
    # passes the checks below with its own radius (docs/theory.md §25)
    radii = s.radii
    site = None
    tip: float | np.ndarray = float(s.tip_radius)
    if len(radii) > 1:
        n_points = len(cands)
        site = np.tile(np.arange(n_points), len(radii))
        tip = np.repeat(np.asarray(radii, dtype=float), n_points)
        cands = cands.select(site)
    ok = hertzian(cands, tip)
    excluded["conforming"] = int((~ok).sum())
    for direction, angle in s.keep_out_normals:
        bad = keep_out_normal(cands, direction, angle)
        excluded["keep_out_normal"] = excluded.get("keep_out_normal", 0) + int((bad & ok).sum())
        ok &= ~bad
    for lo, hi in s.keep_out_boxes:
        bad = keep_out_box(cands, lo, hi)
        excluded["keep_out_box"] = excluded.get("keep_out_box", 0) + int((bad & ok).sum())
        ok &= ~bad
    cands = cands.select(ok)
    if site is not None:
        site, tip = site[ok], np.asarray(tip)[ok]
    if len(cands) == 0:
        raise PlanningError("no candidate contacts left after the keep-out zones and the "
                            "curvature check")
    d = np.stack([cands.d1, cands.d2], axis=1)
    k = np.stack([cands.k1, cands.k2], axis=1)
    terms = candidate_terms(cands.points, cands.normals, k, d, tip, E_star, p_allow,
                            com, L_inv)
    terms = apply_model(terms, s.model)
    near = edge_violation(cands, terms.a_max, s.edge_margin)
    excluded["near_edge"] = int(near.sum())
    keep = ~near
    if progress:
        progress(f"checking reach of {int(keep.sum())} candidates")
    approach = s.approach_length if s.approach_length is not None else 0.25 * extent
    idx = np.flatnonzero(keep)
    reach = reachable(part, cands.select(idx), terms.tip[idx] if site is not None else tip,
                      approach)
    excluded["unreachable"] = int((~reach).sum())
    idx = idx[reach]
    sites = len(idx) if site is None else len(np.unique(site[idx]))
    if sites < s.contacts:
        raise PlanningError(f"only {sites} reachable candidate contacts (of "
                            f"{excluded['sampled']} sampled; excluded: "
                            + ", ".join(f"{k} {v}" for k, v in excluded.items() if k != "sampled")
                            + f") for {s.contacts} contacts; try a smaller tip or fewer keep-outs")
    kept = terms.take(idx)
    if site is not None:
        kept = replace(kept, site=site[idx])
    if s.friction > 0:       # [issue 28] tangential springs resist every rigid motion of a part
        kept = with_friction(kept, s.friction, s.torsion, None, s.part_material,
                             s.tip_material, L_inv, s.friction_use)
    else:
        # (each site once: its rows with other radii are the same point and normal)
        one = idx if site is None else idx[np.unique(site[idx], return_index=True)[1]]
        refuse_unresisted(cands.select(one), kept, com, length, part, s.sharp_angle)
    excluded["kept"] = len(idx)
    return Problem(part, s, cands.select(idx), kept, com, mass, inertia, W, L_inv,
                   length, k0, E_star, allowable, p_allow, approach, None, excluded, geometry)


#: [issue 30] Extra candidates on concave surface (k2 < 0: dimples, grooves, bores, saddles) for
#: frictionless plans of fewer than 7 contacts, as a fraction of --candidates: such plans hold
#: only where curvature does, so the search needs those features densely sampled.
CONCAVE_EXTRA = 0.5
#: Points sampled to find them, as a multiple of --candidates.
CONCAVE_OVERSAMPLE = 10


def densify_concave(part: Part, cands: Candidates, s: PlanSettings):
    """``cands`` with up to CONCAVE_EXTRA × s.candidates more points on concave surface, drawn
    (deterministically for the seed) from a CONCAVE_OVERSAMPLE times denser sampling; returns
    (candidates, how many were added)."""
    extra = sample_candidates(part, n=CONCAVE_OVERSAMPLE * s.candidates, seed=s.seed + 7919,
                              sharp_angle=s.sharp_angle)
    concave = np.flatnonzero(np.asarray(extra.k2) < 0)
    if len(concave) == 0:
        return cands, 0
    want = int(CONCAVE_EXTRA * s.candidates)
    if len(concave) > want:
        concave = np.sort(np.random.default_rng(s.seed).choice(concave, want, replace=False))
    add = extra.select(concave)
    fields = [f for f in Candidates.__dataclass_fields__]
    joined = Candidates(**{f: np.concatenate([np.asarray(getattr(cands, f)),
                                              np.asarray(getattr(add, f))]) for f in fields})
    return joined, len(add)


def hertzian(cands: Candidates, tip_radius) -> np.ndarray:
    """(n,) bool: where a spherical tip of radius ``tip_radius`` (m; one, or (n,) one per
    candidate) is more curved than the
    part (finite curvatures, 1/R + min(k1, k2) > 1e-9/R), so that a Hertz contact exists: Hertz
    needs a tip more curved than any concave face it touches."""
    k1, k2 = np.asarray(cands.k1), np.asarray(cands.k2)
    return (np.isfinite(k1) & np.isfinite(k2)
            & (1.0 / tip_radius + np.minimum(k1, k2) > 1e-9 / tip_radius))


def edge_violation(cands: Candidates, a_max, edge_margin: float) -> np.ndarray:
    """True where a contact is too near an edge (n,) bool: its point closer than
    ``edge_margin`` (m) to a sharp edge, or its contact ellipse (semi-axis a_max times
    EDGE_MARGIN) reaching any region boundary (a curvature jump breaks Hertz theory too)."""
    a = EDGE_MARGIN * np.asarray(a_max, dtype=float)
    return ((np.asarray(cands.edge_distance) < np.maximum(float(edge_margin), a))
            | (np.asarray(cands.boundary_distance) < a))


def refuse_unresisted(cands: Candidates, terms: ContactSet, origin, length, part=None,
                      sharp_angle: float | None = None) -> None:
    """PlanningError when the reachable candidates leave a motion exactly unresisted (a spin
    about an axis of revolution, a sphere's centre, a slide along an extrusion;
    hertzfix.geometry.spin),
    or nearly: every candidate within :data:`hertzfix.geometry.spin.NEAR_ANGLE` of not resisting it
    (on a mesh, a freeform candidate within half its facet's largest bend: a local fit cannot tell
    the facets from the surface more finely)."""
    # no curvature test: a surface all of whose normals are reciprocal to one screw is invariant
    # under that screw motion (surfaces of revolution, cylinders, helicoids), so the first-order
    # null is the exact one (and the contact points lie on the facets, up to the chord error off
    # the recognized surface, which would make tᵀΨt spuriously nonzero)
    free = unresisted_motions(cands.points, cands.normals, origin, length)
    if free:
        what = "; ".join(u.describe() for u in free)
        surfaces = sorted(set(np.asarray(cands.surface, dtype=str).tolist()))
        raise PlanningError(f"the reachable surfaces ({', '.join(surfaces)}) leave the part free "
                            f"to move: {what}; frictionless contacts on them cannot hold it "
                            "(the part can spin/slide there) — make other faces reachable "
                            "(smaller tip, fewer keep-outs) or add a locating feature")
    angle = np.full(len(cands), NEAR_ANGLE)
    if part is not None and getattr(part.geometry, "kind", "") == "mesh":
        free_form = np.asarray(cands.surface, dtype=str) == "freeform"
        angle[free_form] = np.maximum(NEAR_ANGLE, 0.5 * facet_bend(part.mesh, sharp_angle)[
            np.asarray(cands.face)[free_form]])
    near = nearly_unresisted(cands.points, cands.normals, origin, length, angle)
    if near is not None:
        free, angle = near
        surfaces = sorted(set(np.asarray(cands.surface, dtype=str).tolist()))
        raise PlanningError(f"the reachable surfaces ({', '.join(surfaces)}) are within "
                            f"{math.degrees(angle):.2g}° of leaving the part free to move: "
                            f"{free.describe()}; frictionless contacts on them can barely resist "
                            "it (on a mesh, what resists it is the faceting) — make other faces "
                            "reachable (smaller tip, fewer keep-outs) or add a locating feature")


def facet_bend(mesh, sharp_angle: float | None = None) -> np.ndarray:
    """(faces,) float, rad: each facet's largest dihedral angle to a neighbour below the sharp
    angle (0 where it has none): how coarsely the facets there sample a smooth surface."""
    ang = np.asarray(mesh.face_adjacency_angles, dtype=float)
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    smooth = ang < (SHARP_ANGLE if sharp_angle is None else sharp_angle)
    out = np.zeros(len(mesh.faces))
    np.maximum.at(out, adj[smooth, 0], ang[smooth])
    np.maximum.at(out, adj[smooth, 1], ang[smooth])
    return out
