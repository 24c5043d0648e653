"""Planning a fixture: 3-2-1 locators, the clamps opposing them and their least clamping forces
(issue 29 items 5–6, docs/theory.md §26).

The method is deliberately plain (a machinist's 3-2-1, made quantitative):

1. **Faces.** The part's planar regions (``part_geometry(part).regions()``) with enough
   candidate points for an element: a point qualifies where the element's head fits inside the
   region (``boundary_distance`` >= its radius + ``edge_margin``), the element can come in along
   the normal (:func:`hertzfix.geometry.reach.reachable`, a sphere of the head's radius) and it
   keeps ``tool_clearance`` + its radius from every load point (a tool works there). The
   primary face is the largest such region, the secondary the largest ⟂ to it, the tertiary
   the largest ⟂ to both (⟂ within ``PERPENDICULAR_COS``). Faces within ``AREA_TIE`` of the
   largest area tie; ties go to the face the loads press the part onto most,
   Σ_k max(0, −F_k · n) (n the locator's normal into the part, F_k each case's force).
2. **Locators.** 3 on the primary, 2 on the secondary, 1 on the tertiary. The candidate
   layouts: the triangles of the primary's points (their convex hull's vertices) with area >=
   ``SPREAD_KEEP`` of the largest, the pairs on the secondary with spread along t = n₁ × n₂ >=
   ``SPREAD_KEEP`` of the largest, and up to ``TERTIARY_POINTS`` points on the tertiary. Of
   all combinations the planner keeps the one of least rigid locating error at the tool points
   (Eq. 26.1: q = G⁻¹ ε for the 6 locators' normal wrench rows G, the RSS displacement of the
   load points and the centre of mass for 1 µm errors at each locator).
3. **Clamps.** Clamp 1 presses on a planar face opposite the primary (normal within
   ``PERPENDICULAR_COS`` of −n₁), at the point whose projection along n₁ is nearest the
   triangle's centroid and inside it (so its force does not tip the part); clamp 2 likewise
   opposite the secondary, nearest the pair's midpoint and projecting onto their segment's
   neighbourhood; clamp 3 (``clamps`` = 3) opposite the tertiary locator.
4. **Elements.** Locators are flat rest buttons on planar faces (crowned ones elsewhere, not
   used by this planner: its faces are planar), the smallest catalogue diameter >=
   ``MIN_BUTTON`` that verifies; each clamp the catalogue clamp of least maximum force that
   gives the force it needs (flat-faced or crowned pads; all are on planar faces).
5. **Forces.** :func:`hertzfix.mechanics.preload.clamps.clamp_forces_for_loads` (the least
   total that holds every case at the margin, in the elastic statics, Eq. 22.10–22.13), every
   locator kept at >= a reserve floor in every case; each choice is checked by
   :func:`verify_fixture` on the grasp as written to plan.json (read back, analyzed and loaded
   as ``hertzfix analyze plan.json --loads L`` does: the nonlinear load analysis), and where a
   case falls short the floor grows (Eq. 26.3). A fixture that fails is refused
   (PlanningError, one line naming the case and why), never reported.

Arrays: rows over contacts; points (m, 3) m in the part frame (the mesh's, scaled to metres);
normals (m, 3) unit into the part.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from hertzfix.errors import InvalidInput, PlanningError

__all__ = ["FixtureSettings", "FixturePlan", "plan_fixture", "locating_rss", "face_choice",
           "best_triangles", "best_pairs", "verify_fixture", "fixture_to_dict",
           "SUPPORTED_LOCATORS", "SUPPORTED_CLAMPS", "DEFAULT_FRICTION"]

#: Locator counts planned: 6 (3-2-1).
SUPPORTED_LOCATORS = (6,)
#: Clamp counts planned: 1 (on the primary), 2 (+ the secondary), 3 (+ the tertiary).
SUPPORTED_CLAMPS = (1, 2, 3)
#: μ when none is given: dry hardened steel on aluminium (docs/theory.md §26).
DEFAULT_FRICTION = 0.3
#: Two planar faces are ⟂ where |n_a · n_b| <= this (cos 85°), opposite where n_a · n_b <= −(1 −
#: this) ... see :func:`_opposite`.
PERPENDICULAR_COS = math.cos(math.radians(85.0))
#: Faces whose area is within this fraction of the largest tie (the loads decide).
AREA_TIE = 0.05
#: Layouts kept: triangle area / pair spread at least this fraction of the largest.
SPREAD_KEEP = 0.8
#: The most layouts kept per face (the best by spread).
MAX_LAYOUTS = 40
#: The most tertiary points tried (spread over the face by farthest-point sampling).
TERTIARY_POINTS = 25
#: The reserve floor's growth per failed check: its shortfall, times 1 + this, clipped to
#: [FLOOR_STEP_MIN, FLOOR_STEP_MAX] (the lift-off multipliers grow about in proportion).
FLOOR_OVERSHOOT = 0.25
FLOOR_STEP_MIN = 1.5
FLOOR_STEP_MAX = 30.0
#: The floor stops growing when the least failing multiplier gains less than this factor.
FLOOR_PROGRESS = 1.01
#: The most floors tried.
FLOOR_ROUNDS = 6
#: A load point within this distance (m) of the surface is where a tool works: elements keep
#: tool_clearance from it.
TOOL_ON_SURFACE = 1e-3
#: The smallest rest-button diameter tried, m.
MIN_BUTTON = 0.010
#: A clamp's projection must lie inside the locators' triangle by this fraction of the
#: triangle's inradius (0: on its edge).
INSIDE_FRACTION = 0.25


@dataclass(frozen=True)
class FixtureSettings:
    """What :func:`plan_fixture` plans with (SI units).

    locators : 6; clamps : 1, 2 or 3; friction : μ at every contact; load_margin : M >= 1 (each
    case must hold at M ×); part_material : Material; candidates : points sampled on the part;
    seed; edge_margin : m kept between an element's head and its face's boundary;
    tool_clearance : m kept between an element's head and every load point; criterion,
    safety_factor : the stress limits (docs/theory.md §6b); locator_element, clamp_element :
    catalogue names forcing one element (None: chosen); statics : the clamp-force program's
    statics, "elastic" (Eq. 22.10–22.13: the contacts' springs share each case's load) or
    "rigid" (Eq. 22.1–22.6).
    """

    part_material: object
    locators: int = 6
    clamps: int = 2
    friction: float = DEFAULT_FRICTION
    load_margin: float = 1.0
    candidates: int = 4000
    seed: int = 0
    edge_margin: float = 0.001
    tool_clearance: float = 0.010
    criterion: str = "tresca"
    safety_factor: float = 1.5
    locator_element: str | None = None
    clamp_element: str | None = None
    statics: str = "elastic"

    def __post_init__(self):
        if self.statics not in ("elastic", "rigid"):
            raise InvalidInput(f"statics must be 'elastic' or 'rigid', got {self.statics!r}")
        if self.locators not in SUPPORTED_LOCATORS:
            raise InvalidInput(f"--locators {self.locators}: the fixture planner plans 3-2-1 "
                               f"(6 locators) only")
        if self.clamps not in SUPPORTED_CLAMPS:
            raise InvalidInput(f"--clamps {self.clamps}: the fixture planner plans 1, 2 or 3 "
                               "clamps (opposite the primary, secondary and tertiary locators)")
        if not (math.isfinite(self.friction) and self.friction > 0):
            raise InvalidInput(f"--friction {self.friction:g}: a fixture holds tangential loads "
                               "by friction; give μ > 0")
        if not (math.isfinite(self.load_margin) and self.load_margin > 0):
            raise InvalidInput(f"--load-margin {self.load_margin:g}: must be a number > 0")
        for name in ("edge_margin", "tool_clearance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidInput(f"{name} must be a length >= 0 m, got {v!r}")


# ------------------------------------------------------------------------------ pure geometry

def locating_rss(normals, points, origin, targets, eps=1e-6):
    """Rigid locating error of 6 locators at target points (docs/theory.md Eq. 26.1).

    The locators' gaps δ_i = n_i · (t + θ × (r_i − o)) = g_i · q; locator errors ε (m) move the
    part by q = G⁻¹ ε (G the (6, 6) rows g_i), a target x by u = t + θ × (x − o). Each ε_i
    independent with σ = ``eps``: the RSS of |u| is σ ‖B(x) G⁻¹‖_F, B(x) = [I, −[x − o]×].

    Parameters
    ----------
    normals : (..., 6, 3) float, unit, into the part
    points : (..., 6, 3) float, m
    origin : (3,) float, m
    targets : (t, 3) float, m
    eps : float, m, the error per locator

    Returns
    -------
    (...,) float, m: the largest RSS displacement over the targets; inf where G is singular
    (the 6 locators do not locate the part: a motion none of them stops).
    """
    n = np.asarray(normals, dtype=float)
    r = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float)
    G = np.concatenate([n, np.cross(r, n)], axis=-1)             # (..., 6, 6)
    det_ok = np.abs(np.linalg.det(G)) > 1e-18
    Gs = np.where(det_ok[..., None, None], G, np.eye(6))
    Ginv = np.linalg.inv(Gs)                                     # (..., 6, 6)
    worst = np.zeros(G.shape[:-2])
    for x in np.asarray(targets, dtype=float).reshape(-1, 3):
        d = x - np.asarray(origin, dtype=float)
        B = np.zeros((3, 6))
        B[:, :3] = np.eye(3)
        B[:, 3:] = -np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
        U = np.einsum("ij,...jk->...ik", B, Ginv)
        worst = np.maximum(worst, eps * np.sqrt(np.sum(U * U, axis=(-2, -1))))
    return np.where(det_ok, worst, np.inf)


def _plane_frame(n):
    """Two unit tangents (2, 3) ⟂ the unit normal ``n``."""
    n = np.asarray(n, dtype=float)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u)])


def _hull_vertices(xy):
    """Indices of the 2-D convex hull's vertices of ``xy`` (n, 2) (all when n < 4)."""
    if len(xy) < 4:
        return np.arange(len(xy))
    from scipy.spatial import ConvexHull

    try:
        return np.asarray(ConvexHull(xy).vertices)
    except Exception:        # noqa: BLE001 - degenerate (collinear) points: every point
        return np.arange(len(xy))


def best_triangles(points, normal, keep=SPREAD_KEEP, most=MAX_LAYOUTS):
    """The triangles of points on a plane of area >= ``keep`` × the largest (Eq. 26.2).

    Parameters
    ----------
    points : (n, 3) float, m, on the plane
    normal : (3,) unit
    keep : float, fraction
    most : int

    Returns
    -------
    tri : (k, 3) int, rows into ``points``, largest area first
    area : (k,) float, m²
    """
    P = np.asarray(points, dtype=float)
    if len(P) < 3:
        return np.zeros((0, 3), int), np.zeros(0)
    xy = P @ _plane_frame(normal).T
    h = _hull_vertices(xy)
    if len(h) > 60:                          # a finely sampled round face: every 2nd vertex
        h = h[:: int(math.ceil(len(h) / 60))]
    tri = np.array(list(itertools.combinations(h, 3)), dtype=int)
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    order = np.argsort(-area, kind="stable")
    order = order[area[order] >= keep * area[order[0]]][:most]
    return tri[order], area[order]


def best_pairs(points, direction, keep=SPREAD_KEEP, most=MAX_LAYOUTS):
    """Pairs of points of spread |(p_a − p_b) · t| >= ``keep`` × the largest (Eq. 26.2).

    Parameters
    ----------
    points : (n, 3) float, m
    direction : (3,) unit t
    keep : float
    most : int

    Returns
    -------
    pairs : (k, 2) int, largest spread first
    spread : (k,) float, m
    """
    P = np.asarray(points, dtype=float)
    if len(P) < 2:
        return np.zeros((0, 2), int), np.zeros(0)
    s = P @ np.asarray(direction, dtype=float)
    # the extreme tenth at each end: the pairs of largest spread are among them
    k = max(2, min(len(P), 30))
    lo, hi = np.argsort(s)[:k], np.argsort(-s)[:k]
    pairs = np.array([(i, j) for i in lo for j in hi if i != j], dtype=int)
    spread = np.abs(s[pairs[:, 0]] - s[pairs[:, 1]])
    order = np.argsort(-spread, kind="stable")
    order = order[spread[order] >= keep * spread[order[0]]][:most]
    return pairs[order], spread[order]


def _spread_points(P, k):
    """Up to ``k`` rows of P (n, 3) by farthest-point sampling from its centroid's nearest."""
    if len(P) <= k:
        return np.arange(len(P))
    first = int(np.argmin(np.linalg.norm(P - P.mean(axis=0), axis=1)))
    chosen = [first]
    d = np.linalg.norm(P - P[first], axis=1)
    while len(chosen) < k:
        j = int(np.argmax(d))
        chosen.append(j)
        d = np.minimum(d, np.linalg.norm(P - P[j], axis=1))
    return np.array(chosen)


def _barycentric(tri_xy, xy):
    """Barycentric coordinates (n, 3) of points xy (n, 2) in the triangle tri_xy (3, 2)."""
    A = np.vstack([tri_xy.T, np.ones(3)])
    rhs = np.vstack([np.asarray(xy, float).T, np.ones(len(xy))])
    return np.linalg.solve(A, rhs).T


def face_choice(faces, push, tie=AREA_TIE):
    """The face of largest area, ties (within ``tie`` of it) broken by the push onto it.

    Parameters
    ----------
    faces : list of int, the eligible region indices
    push : dict int -> (area m², push N): the load pushing the part onto the face,
        Σ_k max(0, −F_k · n)

    Returns
    -------
    int or None
    """
    if not faces:
        return None
    amax = max(push[f][0] for f in faces)
    tied = [f for f in faces if push[f][0] >= (1 - tie) * amax]
    return max(tied, key=lambda f: (push[f][1], push[f][0], -f))


# ----------------------------------------------------------------------------------- the plan

@dataclass
class FixturePlan:
    """A planned, verified fixture.

    part : the Part; loads : the Loads (SI); settings : FixtureSettings; grasp : the Grasp
    preloaded with the verified forces; analysis : its Analysis; results : list of CaseResult
    at 1× (the verification); checks : per case dicts (clamps.case_checks); clamp_forces :
    ClampForces (the program); holding : Holding (the forces set, the floor); elements : per
    contact the catalogue name; faces : per contact the region; roles : per contact "locator"
    | "clamp"; group : per contact "primary" | "secondary" | "tertiary"; locating :
    LocatingReport; locating_rss_m : the rigid locating error (Eq. 26.1) of the chosen layout;
    verification : :func:`verify_fixture`; face_areas : region -> m²; tried : per rest button
    tried, the refusal or None; timings : s.
    """

    part: object
    loads: object
    settings: FixtureSettings
    grasp: object
    analysis: object
    results: list
    checks: list
    clamp_forces: object
    holding: object
    elements: list
    faces: list
    roles: list
    group: list
    locating: object
    locating_rss_m: float
    verification: dict
    face_areas: dict = field(default_factory=dict)
    tried: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)


def _case_forces(loads, grasp):
    """(n, 3) N: each case's force on the part (its wrench's force part)."""
    from hertzfix.mechanics.loads.reader import case_wrench

    return np.array([case_wrench(c, grasp)[:3] for c in loads.cases]).reshape(-1, 3)


def _load_points(loads, mesh=None):
    """(t, 3) m: the loads' named points and every case's force points that lie on the part's
    surface (within TOOL_ON_SURFACE of it: where tools work; a point inside the part, such as
    the centre of mass, is not one)."""
    pts = [np.asarray(v, float).reshape(3) for v in loads.points.values()]
    for c in loads.cases:
        pts.extend(np.asarray(c.points, float).reshape(-1, 3))
    P = np.array(pts).reshape(-1, 3)
    if mesh is not None and len(P):
        _, dist, _ = mesh.nearest.on_surface(P)
        P = P[np.asarray(dist) <= TOOL_ON_SURFACE]
    return P


def _eligible(part, cands, region, radius, s: FixtureSettings, tool_pts, approach):
    """Rows of ``cands`` on ``region`` where an element of head ``radius`` fits, reaches and
    keeps clear of the tools."""
    from hertzfix.geometry.reach import reachable

    rows = np.flatnonzero((cands.region == region)
                          & (cands.boundary_distance >= radius + s.edge_margin))
    if tool_pts.size and rows.size:
        d = np.linalg.norm(cands.points[rows, None, :] - tool_pts[None], axis=2).min(axis=1)
        rows = rows[d >= radius + s.tool_clearance]
    if rows.size:
        rows = rows[reachable(part, cands.select(rows), radius, approach)]
    return rows


def _grasp(part, points, normals, roles, mats, mu, mass_props, elements):
    """The hertzfix.grasp/1 dict of the fixture (clamps with a placeholder force 1 N)."""
    from hertzfix.mechanics.catalogue import resolve_contact

    mass, com, inertia = mass_props
    contacts = []
    for i in range(len(points)):
        c = {"point": np.asarray(points[i], float).tolist(),
             "normal": np.asarray(normals[i], float).tolist(),
             "part_curvature": {"principal": [0.0, 0.0]},
             "finger": {"element": elements[i]}, "friction": float(mu)}
        if roles[i] == "clamp":
            c["role"] = "clamp"
            c["force"] = 1.0
        contacts.append(resolve_contact(c, f"contact {i}"))
    return {"format": "hertzfix.grasp/1", "origin": np.asarray(com, float).tolist(),
            "part": mats.to_dict(),
            "mass_properties": {"mass": float(mass), "center_of_mass": np.asarray(com).tolist(),
                                "inertia": np.asarray(inertia).tolist()},
            "contacts": contacts}


def _clamp_catalogue():
    """Catalogue clamps by maximum force (ascending)."""
    from hertzfix.mechanics.catalogue import load_catalogue

    cat = load_catalogue()
    return sorted((e for e in cat.elements.values() if e.kind == "clamp"),
                  key=lambda e: (e.max_force, e.name))


def _buttons(face="flat", min_diameter=MIN_BUTTON):
    from hertzfix.mechanics.catalogue import load_catalogue

    cat = load_catalogue()
    return sorted((e for e in cat.elements.values() if e.kind == "rest_button" and e.face == face
                   and e.diameter >= min_diameter - 1e-12), key=lambda e: e.diameter)


def verify_fixture(grasp_dict, loads, margin, criterion="tresca", safety_factor=1.5):
    """The nonlinear load analysis of a written fixture, independent of the search (§26).

    The grasp is read back from its ``hertzfix.grasp/1`` dict (as ``hertzfix analyze plan.json
    --loads L`` reads plan.json), analyzed and every case solved at 1×
    (:func:`hertzfix.mechanics.loads.analyze_loads`, the stress limits of
    :func:`~hertzfix.mechanics.loads.contact_force_limits`); each case passes where it holds
    and its lift-off, stress and slip multipliers reach (1 − VERIFY_RTOL) M.

    Returns
    -------
    dict
        ``verified`` (bool), ``cases``: per case ``name``, ``holds``, the multipliers,
        ``least_multiplier``, ``verified``; ``failed``: the first failing case's one-line
        reason, or None.
    """
    from hertzfix.mechanics.formats import grasp_from_dict
    from hertzfix.mechanics.grasp import analyze
    from hertzfix.mechanics.loads import analyze_loads, contact_force_limits
    from hertzfix.mechanics.preload.clamps import case_checks

    g = grasp_from_dict(grasp_dict)
    a = analyze(g, criterion=criterion, safety_factor=safety_factor)
    if not a.stable:
        return {"verified": False, "cases": [], "stable": False,
                "failed": "the fixture does not hold the part (K is not positive definite)"}
    res = analyze_loads(g, a, loads, contact_force_limits(g, criterion, safety_factor))
    checks = case_checks(res, margin)
    failed = None
    for c in checks:
        if not c["verified"]:
            failed = f"case '{c['name']}': " + _why(c, margin)
            break
    return {"verified": failed is None, "stable": True, "cases": checks, "failed": failed,
            "results": res, "analysis": a}


def _why(check, margin):
    if not check["holds"]:
        return "the part is not held at 1× (a locator lifts off, a contact passes its stress " \
               "limit or the part slides)"
    names = {"lift_off_multiplier": "a locator lifts off", "stress_multiplier":
             "a contact reaches its stress limit", "slip_multiplier": "the part slides"}
    k = min((k for k in names if check[k] is not None), key=lambda k: check[k])
    return f"{names[k]} at {check[k]:.4g}× the load, below the margin {margin:g}"


def _clamp_point(cands, rows, along, target_xy, frame, inside=None):
    """The row of ``rows`` whose projection along ``along`` (onto ``frame``'s plane) is
    nearest ``target_xy``; ``inside`` (xy -> bool mask) restricts to acceptable projections."""
    xy = cands.points[rows] @ frame.T
    ok = np.ones(len(rows), bool) if inside is None else inside(xy)
    if not ok.any():
        return None
    d = np.linalg.norm(xy - target_xy, axis=1)
    d[~ok] = np.inf
    return int(rows[int(np.argmin(d))])


def plan_fixture(part, loads, settings: FixtureSettings, progress=None) -> FixturePlan:
    """Plan a 3-2-1 fixture with its clamps and clamping forces (module docstring, §26).

    Parameters
    ----------
    part : hertzfix.geometry.part.Part (SI)
    loads : hertzfix.mechanics.loads.Loads (SI, the part frame)
    settings : FixtureSettings
    progress : callable(str), optional

    Returns
    -------
    FixturePlan

    Raises
    ------
    PlanningError
        No faces for 3-2-1 (naming which), no clamp position, a case no fixture of the chosen
        faces holds (naming the case and why, from the clamp-force program or the
        verification).
    """
    import time

    from hertzfix.geometry.part import part_geometry, sample_candidates
    from hertzfix.mechanics.catalogue import element
    from hertzfix.mechanics.formats import grasp_from_dict

    s = settings
    t0 = time.perf_counter()
    say = progress or (lambda _m: None)
    say("regions and candidates")
    geo = part_geometry(part)
    regions = {r.index: r for r in geo.regions() if r.surface == "plane" and r.normal is not None}
    if not regions:
        raise PlanningError("the part has no planar face: the fixture planner seats a part on "
                            "flat rest buttons (3-2-1 on planar faces)")
    cands = sample_candidates(part, n=s.candidates, seed=s.seed)
    mass_props = part.mass_properties(s.part_material)
    extent = float(np.linalg.norm(part.mesh.extents))
    approach = 0.25 * extent
    tool_pts = _load_points(loads, part.mesh)

    # a preliminary grasp only for the case forces (gravity needs the mass)
    probe = grasp_from_dict(_grasp(part, [mass_props[1] + [0, 0, 1e-3]], [[0, 0, 1.0]],
                                   ["locator"], s.part_material, s.friction, mass_props,
                                   ["rest-button-flat-10"]), require_preload=False)
    F = _case_forces(loads, probe)

    buttons = [element(s.locator_element)] if s.locator_element else _buttons("flat")
    first_error = None
    tried = []
    for button in buttons:
        try:
            plan = _plan_with_button(part, loads, s, regions, cands, mass_props, approach,
                                     tool_pts, F, button, say)
        except PlanningError as exc:
            tried.append({"locator_element": button.name, "refused": str(exc)})
            # a stress limit may be met by a larger button; any other refusal, or a larger
            # button that no longer fits, ends the trial with the first button's reason
            if first_error is None:
                first_error = exc
            if s.locator_element or "stress" not in str(exc):
                raise first_error from None
            continue
        plan.tried = tried + [{"locator_element": button.name, "refused": None}]
        plan.timings["total"] = time.perf_counter() - t0
        return plan
    assert first_error is not None
    raise first_error


def _plan_with_button(part, loads, s, regions, cands, mass_props, approach, tool_pts, F, button,
                      say):
    from hertzfix.mechanics.catalogue import element

    r_loc = button.diameter / 2
    elig = {}
    push = {}
    for k, reg in regions.items():
        rows = _eligible(part, cands, k, r_loc, s, tool_pts, approach)
        elig[k] = rows
        n_in = -np.asarray(reg.normal, float)
        push[k] = (float(reg.area), float(np.sum(np.maximum(0.0, -(F @ n_in)))))
    need = {1: 3, 2: 2, 3: 1}

    def ok(k, count):
        return len(elig[k]) >= count

    prim = face_choice([k for k in regions if ok(k, 3)], push)
    if prim is None:
        raise PlanningError(f"no planar face holds 3 rest buttons of ⌀{button.diameter * 1e3:g} "
                            "mm (the primary locators) within the edge margin, clear of the "
                            "tools and reachable")
    n1 = -np.asarray(regions[prim].normal, float)
    sec = face_choice([k for k in regions if ok(k, need[2]) and
                       abs(np.dot(regions[k].normal, n1)) <= PERPENDICULAR_COS], push)
    if sec is None:
        raise PlanningError(f"no planar face ⟂ the primary face {prim} holds 2 rest buttons "
                            "(the secondary locators): 3-2-1 needs three mutually ⟂ faces")
    n2 = -np.asarray(regions[sec].normal, float)
    ter = face_choice([k for k in regions if ok(k, 1)
                       and abs(np.dot(regions[k].normal, n1)) <= PERPENDICULAR_COS
                       and abs(np.dot(regions[k].normal, n2)) <= PERPENDICULAR_COS], push)
    if ter is None:
        raise PlanningError(f"no planar face ⟂ both faces {prim} and {sec} holds a rest button "
                            "(the tertiary locator): 3-2-1 needs three mutually ⟂ faces")
    n3 = -np.asarray(regions[ter].normal, float)

    say("locator layouts")
    P1, P2 = cands.points[elig[prim]], cands.points[elig[sec]]
    tri, _ = best_triangles(P1, n1)
    t12 = np.cross(n1, n2)
    t12 /= np.linalg.norm(t12)
    pairs, _ = best_pairs(P2, t12)
    third = elig[ter][_spread_points(cands.points[elig[ter]], TERTIARY_POINTS)]
    com = np.asarray(mass_props[1], float)
    targets = np.vstack([tool_pts, com[None]])
    # every combination (triangle, pair, tertiary point): (T, Q, R, 6, 3)
    T, Q, R = len(tri), len(pairs), len(third)
    pts = np.empty((T, Q, R, 6, 3))
    pts[:, :, :, 0:3] = P1[tri][:, None, None]
    pts[:, :, :, 3:5] = P2[pairs][None, :, None]
    pts[:, :, :, 5] = cands.points[third][None, None, :]
    nrm = np.broadcast_to(np.array([n1, n1, n1, n2, n2, n3]), pts.shape)
    err = locating_rss(nrm, pts, com, targets)
    i, j, k = np.unravel_index(int(np.argmin(err)), err.shape)
    if not np.isfinite(err[i, j, k]):
        raise PlanningError(f"the locators on faces {prim}, {sec}, {ter} do not locate the part "
                            "(their normal wrenches have rank < 6)")
    loc_pts = pts[i, j, k]
    loc_nrm = np.array([n1, n1, n1, n2, n2, n3])
    rss = float(err[i, j, k])

    say("clamps")
    clamp_els = [element(s.clamp_element)] if s.clamp_element else _clamp_catalogue()
    # the clamp positions for the smallest pad; each clamp then takes the elements whose pad
    # fits there (inside the face by the edge margin, clear of the tools)
    r_cl = min(e.diameter for e in clamp_els) / 2
    groups = [("primary", n1, loc_pts[0:3]), ("secondary", n2, loc_pts[3:5]),
              ("tertiary", n3, loc_pts[5:6])][:s.clamps]
    cl_pts, cl_nrm, cl_face, cl_fit = [], [], [], []
    for name, n, lp in groups:
        opp = [k for k, reg in regions.items() if np.dot(reg.normal, n) >= 1 - PERPENDICULAR_COS]
        frame = _plane_frame(n)
        target = lp.mean(axis=0) @ frame.T
        best = None
        for k in opp:
            rows = _eligible(part, cands, k, r_cl, s, tool_pts, approach)
            if not rows.size:
                continue
            inside = None
            if len(lp) == 3:
                txy = lp @ frame.T
                a, b, c = txy
                area2 = abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
                per = sum(np.linalg.norm(x - y) for x, y in ((a, b), (b, c), (c, a)))
                inr = area2 / per
                # barycentric λ_i >= f · r_in / h_i (h_i the height onto edge i)
                heights = np.array([area2 / np.linalg.norm(c - b), area2 / np.linalg.norm(a - c),
                                    area2 / np.linalg.norm(b - a)])
                floor = INSIDE_FRACTION * inr / heights

                def inside(xy, txy=txy, floor=floor):
                    return np.all(_barycentric(txy, xy) >= floor, axis=1)
            elif len(lp) == 2:
                sxy = lp @ frame.T
                d = sxy[1] - sxy[0]
                L2 = float(d @ d)

                def inside(xy, sxy=sxy, d=d, L2=L2):
                    u = (xy - sxy[0]) @ d / L2
                    return (u >= 0.25) & (u <= 0.75)
            row = _clamp_point(cands, rows, n, target, frame, inside)
            if row is None:
                continue
            dist = float(np.linalg.norm(cands.points[row] @ frame.T - target))
            if best is None or dist < best[0]:
                best = (dist, row, k)
        if best is None:
            raise PlanningError(f"no clamp position opposite the {name} locators: no planar "
                                f"face facing them has a point over their support (inside "
                                f"their {'triangle' if len(lp) == 3 else 'span'}) where a "
                                f"clamp pad of ⌀{2 * r_cl * 1e3:g} mm fits and reaches")
        cl_pts.append(cands.points[best[1]])
        cl_nrm.append(-n)
        cl_face.append(best[2])
        room = float(cands.boundary_distance[best[1]]) - s.edge_margin
        if tool_pts.size:
            room = min(room, float(np.min(np.linalg.norm(tool_pts - cands.points[best[1]],
                                                          axis=1))) - s.tool_clearance)
        cl_fit.append([e for e in clamp_els if e.diameter / 2 <= room + 1e-12])

    points = np.vstack([loc_pts, np.array(cl_pts)])
    normals = np.vstack([loc_nrm, np.array(cl_nrm)])
    faces = [prim] * 3 + [sec] * 2 + [ter] + cl_face
    roles = ["locator"] * 6 + ["clamp"] * len(cl_pts)
    group = ["primary"] * 3 + ["secondary"] * 2 + ["tertiary"] + \
        [g[0] for g in groups]
    plan = _forces(part, loads, s, points, normals, roles, button, cl_fit, mass_props, say)
    plan.faces, plan.group = faces, group
    plan.locating_rss_m = rss
    plan.face_areas = {int(k): float(regions[k].area) for k in set(faces)}
    return plan


@dataclass(frozen=True)
class Holding:
    """The clamp forces set and how they were found (Eq. 26.3).

    forces : (k,) N, each clamp's force to set (the program's at the kept floor); floor : N,
    the reserve every locator keeps in every case in the statics; floors : the floors tried;
    rounds : nonlinear checks run.
    """

    forces: np.ndarray
    floor: float
    floors: tuple
    rounds: int


def _forces(part, loads, s, points, normals, roles, button, clamp_els, mass_props, say):
    """Clamp elements and forces (Eq. 26.3): the least forces with a reserve floor, each
    checked by the nonlinear analysis of the grasp as written (:func:`verify_fixture`), the
    clamps bumped to the catalogue clamp of least maximum force that gives their force."""
    from hertzfix.mechanics.catalogue import element_max_force
    from hertzfix.mechanics.formats import grasp_from_dict
    from hertzfix.mechanics.loads import contact_force_limits
    from hertzfix.mechanics.locating import locating_report

    m = len(points)
    cl = [i for i in range(m) if roles[i] == "clamp"]
    fits = dict(zip(cl, clamp_els, strict=True))   # per clamp its fitting elements, ascending
    for i in cl:
        if not fits[i]:
            raise PlanningError(f"contact {i}: no catalogue clamp's pad fits there")
    choice = {i: 0 for i in cl}
    for _round in range(max(len(v) for v in fits.values()) + 1):
        elements = [button.name if roles[i] == "locator" else fits[i][choice[i]].name
                    for i in range(m)]
        gd = _grasp(part, points, normals, roles, s.part_material, s.friction, mass_props,
                    elements)
        grasp = grasp_from_dict(gd, require_preload=False)
        f_limit = contact_force_limits(grasp, s.criterion, s.safety_factor)
        cf, holding, held, ver = _holding(grasp, loads, s, f_limit, say)
        bumped = False
        for j, i in enumerate(cl):
            f = float(holding.forces[j])
            cap = element_max_force({"finger": {"element": elements[i]}})
            if f > cap * (1 + 1e-9):
                nxt = [q for q in range(choice[i] + 1, len(fits[i]))
                       if fits[i][q].max_force >= f]
                if not nxt:
                    biggest = max(e.max_force for e in fits[i])
                    raise PlanningError(
                        f"case '{_binding_case(cf, j)}': the clamp on contact {i} needs "
                        f"{f:.4g} N, above the largest catalogue clamp that fits there "
                        f"({biggest:.4g} N)")
                choice[i] = nxt[0]
                bumped = True
        if not bumped:
            break
    loc = locating_report(held, ver["analysis"], dict(loads.points))
    return FixturePlan(part=part, loads=loads, settings=s, grasp=held, analysis=ver["analysis"],
                       results=ver["results"], checks=ver["cases"], clamp_forces=cf,
                       holding=holding, elements=elements, faces=[], roles=roles, group=[],
                       locating=loc, locating_rss_m=float("nan"),
                       verification={k: v for k, v in ver.items()
                                     if k not in ("results", "analysis")})


def _holding(grasp, loads, s, f_limit, say):
    """The least clamp forces with a reserve floor that the nonlinear analysis verifies
    (Eq. 26.3).

    The rigid statics (Eq. 22.1–22.6) keeps every locator at >= floor in every case; the
    default floor (1 N) leaves a flat pad nanometres of overlap (its stiffness 2 a0 E* ~ 1e9
    N/m), which the part's compliant motion under a real load takes away (a locator lifts off
    at a small fraction of the load). Each round solves the program at the floor and checks the
    grasp, as written to plan.json, by :func:`verify_fixture`; where a case falls short, the
    floor grows by its shortfall M / least multiplier (× (1 + FLOOR_OVERSHOOT), clipped to
    [FLOOR_STEP_MIN, FLOOR_STEP_MAX]), at most FLOOR_ROUNDS rounds. The first floor that
    verifies is kept: at the default floor the forces are the program's least.

    Returns
    -------
    cf : ClampForces; holding : Holding; grasp : the preloaded Grasp (read back from its JSON);
    ver : :func:`verify_fixture`'s dict, with ``analysis``.
    """
    from hertzfix.mechanics.formats import grasp_to_dict
    from hertzfix.mechanics.preload.clamps import LIFT_OFF_FLOOR, clamp_forces_for_loads

    floor = LIFT_OFF_FLOOR
    floors = []
    last = None
    for _r in range(FLOOR_ROUNDS):
        say(f"least clamp forces (reserve {floor:.3g} N)")
        try:
            cf = clamp_forces_for_loads(grasp, loads, margin=s.load_margin, floor=floor,
                                        f_limit=f_limit, statics=s.statics)
        except (PlanningError, InvalidInput):
            if last is None:
                raise
            break           # the reserve no longer fits the stress limits: the last failure
        floors.append(floor)
        say("nonlinear check of the clamp forces")
        g = grasp.with_forces(cf.preload, cf.preload_tangential)
        ver = verify_fixture(grasp_to_dict(g), loads, s.load_margin, s.criterion,
                             s.safety_factor)
        if ver["verified"]:
            from hertzfix.mechanics.formats import grasp_from_dict

            held = grasp_from_dict(grasp_to_dict(g))
            return cf, Holding(cf.forces.copy(), floor, tuple(floors), len(floors)), held, ver
        say(f"not verified: {ver['failed']}")
        least = [c["least_multiplier"] for c in ver["cases"]
                 if not c["verified"] and c["least_multiplier"]]
        worst = min(least, default=0.0)
        if last is not None and worst <= FLOOR_PROGRESS * last["worst"]:
            last = {**ver, "worst": worst}
            break           # a larger reserve does not help (the layout, not the preload)
        last = {**ver, "worst": worst}
        step = max((s.load_margin / x for x in least), default=FLOOR_STEP_MAX)
        floor *= min(max(step * (1 + FLOOR_OVERSHOOT), FLOOR_STEP_MIN), FLOOR_STEP_MAX)
    assert last is not None
    raise PlanningError(f"{last['failed']}, with the least clamp forces at a reserve of up to "
                        f"{floors[-1]:.3g} N per locator (the nonlinear load analysis)")


def _binding_case(cf, j):
    """The case that needs the most of clamp j (its largest case force at the clamp)."""
    i = int(cf.clamps[j])
    k = int(np.argmax([f[i] for f in cf.case_forces[1:]])) if len(cf.case_forces) > 1 else 0
    return cf.case_names[k]


def fixture_to_dict(plan: FixturePlan) -> dict:
    """The plan.json ``fixture`` block: the bill of materials and the verification per case
    (docs/formats.md).

    Returns
    -------
    dict
    """
    from hertzfix.mechanics.catalogue import element

    g = plan.grasp
    bom = []
    for i in range(g.m):
        e = element(plan.elements[i])
        row = {"contact": i, "element": e.name, "role": plan.roles[i], "group": plan.group[i],
               "face": int(plan.faces[i]), "position": g.points[i].tolist(),
               # the element moves in along n (the contact normal, into the part)
               "approach": g.normals[i].tolist(),
               "normal_force": float(g.forces[i]) if np.isfinite(g.forces[i]) else None}
        if plan.roles[i] == "clamp":
            j = int(np.flatnonzero(plan.clamp_forces.clamps == i)[0])
            # the force set is the verified grasp's (the program's c_j and its preload agree
            # to the solver's round-off, ~1e-10)
            row.update(clamp_force=float(g.forces[i]), program_force=float(plan.holding.forces[j]),
                       max_force=e.max_force, type=e.type, actuation=e.actuation,
                       locked=bool(e.locked), actuator_stiffness=e.actuator_stiffness)
        else:
            row.update(clamp_force=None)
        bom.append(row)
    cases = []
    for c, r in zip(plan.checks, plan.results, strict=True):
        defl = {k: (None if v is None else float(np.linalg.norm(v)))
                for k, v in r.points.items()}
        cases.append({**{k: c[k] for k in ("name", "holds", "lift_off_multiplier",
                                             "stress_multiplier", "slip_multiplier",
                                             "first_slip_multiplier", "least_multiplier",
                                             "verified")},
                      "deflection_m": defl,
                      "lifted_off": list(r.lifted_off), "slipping": list(r.slipping)})
    a = plan.analysis
    return {
        "scheme": "3-2-1",
        "locators": int(sum(r == "locator" for r in plan.roles)),
        "clamps": int(sum(r == "clamp" for r in plan.roles)),
        "friction": plan.settings.friction, "load_margin": plan.settings.load_margin,
        "faces": {"primary": int(plan.faces[0]), "secondary": int(plan.faces[3]),
                  "tertiary": int(plan.faces[5])},
        "face_areas_m2": {str(k): v for k, v in sorted(plan.face_areas.items())},
        "bill_of_materials": bom,
        "total_clamp_force": float(np.sum(g.forces[np.asarray(plan.roles) == "clamp"])),
        "reserve_floor_n": float(plan.holding.floor),
        "reserve_floors_tried_n": list(plan.holding.floors),
        "locating_rss_rigid_m": plan.locating_rss_m,
        "locating_condition_number": plan.locating.condition_number,
        "lambda_min": float(np.min(a.eigenvalues)),
        "stable": bool(a.stable),
        "verification": {"method": "grasp read back from plan.json, nonlinear load analysis "
                                   "at 1x (hertzfix analyze plan.json --loads L)",
                         "verified": plan.verification["verified"], "cases": cases},
        "elements_tried": plan.tried,
    }
