"""The fixture under load: load cases, the nonlinear equilibrium, lift-off and stress margins.

A load case (format ``hertzfix.loads/1``, SI units, the grasp's frame) is a set of forces F_k
applied at material points p_k of the part, a torque T and/or gravity (the weight m·g at the
centre of mass). The part, held by one-sided Hertz contacts with spherical tips, moves by a
finite rigid motion: a point x goes to X = o + t + R (x − o) (o the grasp's origin). Each contact's
overlap is the exact overlap of the fixed tip sphere with the displaced part's osculating
surface, δ_i = r_i − dist(y_i, ∂B) (docs/theory.md §4, §11), and it carries f_i = F_i(max(δ_i, 0))
(Eq. 3). Equilibrium Σ f_i ∇δ_i(q) = w(q) (§11) is solved by Newton's method with a
backtracking line search on the residual, to a residual of ``tol.load_rtol`` of the load.

Load model: forces keep their direction in the world and act at material points (they move
with the part: a dead load, as gravity and a tool's feed force are); the torque is constant in
the world. A solution in which a tip slides along the part by more than ``SLIDE_LIMIT`` of its
radius counts as not held (the part escapes along a motion the contacts do not restrain).

Array convention: rows over the m contacts — points (m, 3), normals (m, 3); twists and wrenches
translation first (m, rad | N, N·m), torques about the grasp's origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from .errors import InvalidInput
from .frames import scaled_wrench
from .grasp import Analysis, Grasp, hessians_at
from .hertz import PointContact
from .limits import force_limits
from .surface import skew
from .tol import tol

__all__ = [
    "LOADS_FORMAT",
    "LoadCase",
    "Loads",
    "loads_from_dict",
    "load_loads",
    "load_loads_dict",
    "case_wrench",
    "ContactModel",
    "contact_model",
    "Osculating",
    "osculating",
    "surface_distance",
    "Solution",
    "solve_equilibrium",
    "CaseResult",
    "analyze_case",
    "find_multiplier",
    "reference_pose",
    "analyze_loads",
    "contact_force_limits",
    "linear_displacement",
    "point_displacement",
    "loads_to_dict",
    "rotation_matrix",
    "MULTIPLIER_MAX",
]

LOADS_FORMAT = "hertzfix.loads/1"
#: Multipliers are searched on (0, MULTIPLIER_MAX]: beyond a thousand times the load the
#: question "at what load does it lift off" has no engineering meaning (the issue's 1e3).
MULTIPLIER_MAX = 1e3
#: Backtracking halvings per Newton step (down to 1/4096 of it): a step that must be cut more
#: means the tangent model is wrong there — the part is escaping along an unrestrained motion.
LINE_SEARCH_HALVINGS = 12
#: A solve stops when 5 accepted steps in a row each reduce the residual by less than this
#: fraction, or are cut below SHORT_STEP of the Newton step (no equilibrium nearby: a load
#: along a free motion creeps instead of converging; near an equilibrium full steps are taken).
STAGNATION = 0.01
SHORT_STEP = 1 / 64
#: The path's next solve is aimed this far past the event extrapolated from the last two, so
#: that it usually lands just beyond it and brentq starts from a bracket a few percent wide.
OVERSHOOT = 1.03
#: A step of the path at most multiplies the load by this: each solve starts near its answer.
MAX_GROWTH = 4.0
#: A solve that finds no equilibrium is retried halfway back this many times (a step 1/256 of
#: the first) before the path believes it: no equilibrium there, the part escapes.
STEP_HALVINGS = 8
#: The path's bracket of an event is narrowed by bisection to this fraction of its upper end
#: before brentq: every solve of the root search then starts within 2 % of its load.
NARROW = 0.02
#: The first step of the path changes some overlap by this fraction of the largest preload
#: overlap in the linear model (scale-free: the same physical load for a scaled case).
FIRST_STEP = 0.25
#: Relative residual of the event search's solves: far below tol.load_rtol, so that the margin
#: brentq sees is smooth to ~1e-10 and the multipliers of a load and of the same load scaled by
#: s agree to tol.multiplier_rtol.
EVENT_RTOL = 1e-11
#: A solution in which some tip centre has slid along the part's surface by more than this
#: fraction of the tip radius (relative to the part) is not a held part: the part escapes along
#: a motion the contacts do not restrain (e.g. a shaft spinning in a frictionless V-block), and
#: the local surface model (exact near the contact only; faces end at edges) no longer holds.
SLIDE_LIMIT = 0.1
#: Newton iterations per solve; a converging solve needs 2–6 (quadratic convergence from a
#: warm start), so 40 only stops a solve that has no equilibrium to find (the part escapes).
MAX_ITERATIONS = 40
#: Round-off of the residual per unit of f′·length: distances are differences of coordinates of
#: size L, accurate to a few ulps (2.2e-16 each).
ROUNDOFF = 8 * 2.2e-16


# --------------------------------------------------------------------------------------------
# The hertzfix.loads/1 format
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LoadCase:
    """One load case: forces (k, 3) N at points (k, 3) m (material points of the part, in the
    grasp's frame), torque (3,) N·m, gravity (3,) m/s² or None."""

    name: str
    forces: np.ndarray
    points: np.ndarray
    torque: np.ndarray
    gravity: np.ndarray | None = None


@dataclass(frozen=True)
class Loads:
    """Named points (name -> (3,) m) to report displacements at, and the load cases."""

    points: dict
    cases: tuple


def _fmt(value):
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _vec3(value, where):
    ok = (isinstance(value, list) and len(value) == 3
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))
    if not ok or not all(math.isfinite(v) for v in value):
        raise InvalidInput(f"{where} must be a list of 3 finite numbers, got {_fmt(value)}")
    return np.array(value, dtype=float)


def _force_entry(obj, where):
    if not isinstance(obj, dict):
        raise InvalidInput(f"{where} must be an object with 'force' and optional 'point', got "
                           f"{_fmt(obj)}")
    unknown = set(obj) - {"force", "point"}
    if unknown:
        raise InvalidInput(f"{where}: unknown field '{sorted(unknown)[0]}' (expected 'force', "
                           "'point')")
    if "force" not in obj:
        raise InvalidInput(f"{where}: missing field 'force'")
    F = _vec3(obj["force"], f"{where}: force")
    p = _vec3(obj["point"], f"{where}: point") if "point" in obj else np.zeros(3)
    return F, p


CASE_FIELDS = {"name", "force", "point", "torque", "forces", "gravity"}


def _case(obj, i, names):
    where = f"case {i}"
    if not isinstance(obj, dict):
        raise InvalidInput(f"{where} must be a JSON object, got {_fmt(obj)}")
    name = obj.get("name")
    if not isinstance(name, str) or not name:
        raise InvalidInput(f"{where}: 'name' must be a non-empty string, got {_fmt(name)}")
    where = f"case '{name}'"
    if name in names:
        raise InvalidInput(f"{where}: the name is used by another case")
    unknown = set(obj) - CASE_FIELDS
    if unknown:
        raise InvalidInput(f"{where}: unknown field '{sorted(unknown)[0]}' (expected "
                           f"{', '.join(sorted(CASE_FIELDS))})")
    if "point" in obj and "force" not in obj:
        raise InvalidInput(f"{where}: 'point' needs a 'force' (use 'forces' for several)")
    Fs, ps = [], []
    if "force" in obj:
        F, p = _force_entry({k: obj[k] for k in ("force", "point") if k in obj}, where)
        Fs.append(F)
        ps.append(p)
    if "forces" in obj:
        lst = obj["forces"]
        if not isinstance(lst, list) or not lst:
            raise InvalidInput(f"{where}: 'forces' must be a non-empty list of "
                               f"{{\"force\": [..], \"point\": [..]}}, got {_fmt(lst)}")
        for j, e in enumerate(lst):
            F, p = _force_entry(e, f"{where}: forces[{j}]")
            Fs.append(F)
            ps.append(p)
    torque = _vec3(obj["torque"], f"{where}: torque") if "torque" in obj else np.zeros(3)
    gravity = _vec3(obj["gravity"], f"{where}: gravity") if "gravity" in obj else None
    if not Fs and gravity is None and "torque" not in obj:
        raise InvalidInput(f"{where}: needs a 'force', 'forces', 'torque' or 'gravity'")
    total = sum(np.linalg.norm(F) for F in Fs) + np.linalg.norm(torque) \
        + (np.linalg.norm(gravity) if gravity is not None else 0.0)
    if total == 0:
        raise InvalidInput(f"{where}: the load is zero")
    return LoadCase(name, np.array(Fs).reshape(-1, 3), np.array(ps).reshape(-1, 3), torque,
                    gravity)


def loads_from_dict(data) -> Loads:
    """Validate a ``hertzfix.loads/1`` object (docs/formats.md).

    Parameters
    ----------
    data : dict
        The parsed JSON object, SI units.

    Returns
    -------
    Loads

    Raises
    ------
    InvalidInput
        One line naming the case and the field.
    """
    if not isinstance(data, dict):
        raise InvalidInput(f"the loads must be a JSON object, got {_fmt(data)}")
    if data.get("format") != LOADS_FORMAT:
        raise InvalidInput(f"'format' must be \"{LOADS_FORMAT}\", got {_fmt(data.get('format'))}")
    unknown = set(data) - {"format", "points", "cases"}
    if unknown:
        raise InvalidInput(f"unknown field '{sorted(unknown)[0]}' (expected format, points, "
                           "cases)")
    pts = data.get("points", {})
    if not isinstance(pts, dict):
        raise InvalidInput(f"'points' must be an object name -> [x, y, z], got {_fmt(pts)}")
    points = {str(k): _vec3(v, f"points: '{k}'") for k, v in pts.items()}
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise InvalidInput(f"'cases' must be a non-empty list, got {_fmt(cases)}")
    out: list[LoadCase] = []
    names: set[str] = set()
    for i, c in enumerate(cases):
        case = _case(c, i, names)
        names.add(case.name)
        out.append(case)
    return Loads(points, tuple(out))


def load_loads(path) -> Loads:
    """Read and validate a ``hertzfix.loads/1`` file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Loads

    Raises
    ------
    InvalidInput
        Prefixed with the file name.
    """
    return loads_from_dict(load_loads_dict(path))


def load_loads_dict(path) -> dict:
    """The validated JSON object of a ``hertzfix.loads/1`` file (for plan settings).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInput(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{path}: not valid JSON: {exc}") from None
    try:
        loads_from_dict(data)
    except InvalidInput as exc:
        raise InvalidInput(f"{path}: {exc}") from None
    return data


def _point_loads(case: LoadCase, grasp: Grasp):
    """All forces of a case as (forces (k, 3) N, points (k, 3) m), gravity included as m·g at
    the centre of mass (docs/theory.md §11)."""
    F, p = case.forces, case.points
    if case.gravity is not None:
        mp = grasp.mass_properties
        if mp is None:
            raise InvalidInput(f"case '{case.name}': gravity needs the grasp's "
                               "'mass_properties'")
        F = np.vstack([F, mp.mass * case.gravity])
        p = np.vstack([p, mp.center_of_mass])
    return F, p


def case_wrench(case: LoadCase, grasp: Grasp):
    """The wrench w = [Σ F_k; Σ (p_k − o) × F_k + T] of a case at the undisplaced part (§11).

    Parameters
    ----------
    case : LoadCase
    grasp : Grasp
        Its origin o is the reference point.

    Returns
    -------
    (6,) float
        N, N·m, about o.
    """
    F, p = _point_loads(case, grasp)
    tau = np.cross(p - grasp.origin, F).sum(axis=0) + case.torque
    return np.concatenate([F.sum(axis=0), tau])


# --------------------------------------------------------------------------------------------
# Exact overlap of a tip sphere with the osculating surface
# --------------------------------------------------------------------------------------------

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
class ContactModel:
    """The contacts of a grasp for the load solve: tip centres fixed in the world.

    centres (m, 3) m (c_i = x_i − (r_i − δ0_i) n_i, at q = 0 the part frame is the world),
    radii (m,) m, points/normals/curvatures/directions of the part surface at the preload,
    delta0 (m,) m, law (hertz.PointContact), psi0 (m, 6, 6) Ψ at the preload (for the Newton
    Jacobian), origin (3,) m, length m (scales torques in the residual norm), noise N: the
    round-off floor of the residual, ``ROUNDOFF`` · Σ f′_i L_i with L_i the largest length in
    contact i's distance computation.
    """

    grasp: Grasp
    surface: Osculating
    centres: np.ndarray
    radii: np.ndarray
    delta0: np.ndarray
    law: PointContact
    psi0: np.ndarray
    length: float
    noise: float


def contact_model(grasp: Grasp, analysis: Analysis) -> ContactModel:
    """Build the load model of a preloaded grasp (spherical tips only: their exact overlap).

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
        if f.shape != "sphere":
            raise InvalidInput(f"contact {i}: the load solve needs spherical tips (the exact "
                               f"overlap of a sphere), got finger shape '{f.shape}'")
    radii = np.array([f.radius for f in grasp.fingers], dtype=float)
    delta0 = np.array([c.overlap for c in analysis.contacts])
    centres = grasp.points - (radii - delta0)[:, None] * grasp.normals
    law = grasp.contact_geometry()[5]
    surf = osculating(grasp.points, grasp.normals, grasp.part_curvatures,
                      grasp.part_directions, radii)
    L = radii + np.linalg.norm(grasp.points - grasp.origin, axis=1)
    L[surf.curved] += np.linalg.norm(surf.T0 - surf.x[surf.curved], axis=1)
    noise = ROUNDOFF * float(np.sum(law.stiffness(delta0) * L))
    return ContactModel(grasp, surf, centres, radii, delta0, law, hessians_at(grasp, delta0),
                        analysis.length, noise)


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
    return float(np.max(np.sqrt(_dot(e, e)) / model.radii))


@dataclass(frozen=True)
class Solution:
    """A solved equilibrium: pose (t (3,) m, R (3, 3)), overlaps (m,) m, forces (m,) N,
    relative residual, Newton iterations, converged flag."""

    t: np.ndarray
    R: np.ndarray
    delta: np.ndarray
    forces: np.ndarray
    residual: float
    iterations: int
    converged: bool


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


def _state(model, t, R, F, p, torque, tip_shift=None):
    """Residual Σ f_i ∇δ_i − w(q) at pose (t, R) with everything the Jacobian needs:
    (r (6,), δ (m,), ∇δ (m, 6), f (m,), load points about o + t (k, 3), w (6,))."""
    delta, grad = overlaps(model, t, R, tip_shift)
    f = model.law.force(delta)
    a = (p - model.grasp.origin) @ R.T
    w = np.concatenate([F.sum(0), _cross(a, F).sum(0) + torque])
    return f @ grad - w, delta, grad, f, a, w


def _tangent(model, delta, grad, f, F, a):
    """∂r/∂q: Σ f′ ∇δ ∇δᵀ + f Ψ_i (Eq. 10, Ψ at the preload) minus the load's own stiffness
    (a force at a moving point: ∂τ/∂θ = F^ a^)."""
    m = len(delta)
    J = (grad.T * model.law.stiffness(delta)) @ grad \
        + (f @ model.psi0.reshape(m, 36)).reshape(6, 6)
    if len(F):
        J[3:, 3:] -= np.einsum("kij,kjl->il", skew(F), skew(a))
    return J


def _step_pose(t, R, step):
    return t + step[:3], rotation_matrix(step[3:]) @ R


def solve_equilibrium(model: ContactModel, F, p, torque, start=None, tip_shift=None,
                      atol=None, rtol=None) -> Solution:
    """Σ f_i(δ_i(q)) ∇δ_i(q) = w(q) under a load, by Newton with backtracking (§11).

    The Jacobian is the tangent stiffness (:func:`_tangent`; exact at q = 0, so convergence is
    quadratic near the preload and fast beyond). Converged when the residual, with torques over
    the length ℓ, is at most ``tol.load_rtol`` of the load's norm (or ``atol``, N, for no load),
    and never below the round-off floor ``model.noise``. With ``rtol`` below ``tol.load_rtol``
    the iteration goes on to that tighter residual (the event search's solves,
    ``EVENT_RTOL``) while ``converged`` keeps meaning the ``tol.load_rtol`` acceptance.

    Parameters
    ----------
    model : ContactModel
    F : (k, 3) float, N
        Forces ...
    p : (k, 3) float, m
        ... at these material points.
    torque : (3,) float, N·m
    start : Solution, optional
        Warm start (default the preload pose).
    tip_shift : (m,) float, m, optional
        Tip position errors along the normals.
    atol : float, N, optional
        Absolute residual target when there is no load.
    rtol : float, optional
        Relative residual to iterate to (default ``tol.load_rtol``).

    Returns
    -------
    Solution
        ``converged`` False when the part escapes or the solve stagnates.
    """
    ell = model.length
    t, R = (np.zeros(3), np.eye(3)) if start is None else (start.t.copy(), start.R.copy())
    F = np.asarray(F, float).reshape(-1, 3)
    p = np.asarray(p, float).reshape(-1, 3)
    torque = np.asarray(torque, float)
    load_norm = np.linalg.norm(scaled_wrench(np.concatenate([F.sum(0), torque]), ell))
    accept = max(tol.load_rtol * load_norm, atol or 0.0, model.noise)
    target = accept if rtol is None else min(accept, max(rtol * load_norm, atol or 0.0,
                                                         model.noise))
    st = _state(model, t, R, F, p, torque, tip_shift)
    norm = np.linalg.norm(scaled_wrench(st[0], ell))
    it = slow = 0
    while norm > target and it < MAX_ITERATIONS:
        it += 1
        r, delta, grad, f, a, _ = st
        # the tangent is checked by its outcome: a singular one raises, a nearly singular one
        # gives a step the line search cannot accept (the residual must fall) — either way the
        # solve ends unconverged instead of returning a step it did not verify
        try:
            step = -np.linalg.solve(_tangent(model, delta, grad, f, F, a), r)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        lam, accepted = 1.0, False
        for _ in range(LINE_SEARCH_HALVINGS):
            t1, R1 = _step_pose(t, R, lam * step)
            st1 = _state(model, t1, R1, F, p, torque, tip_shift)
            n1 = np.linalg.norm(scaled_wrench(st1[0], ell))
            if n1 < norm:
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            break
        slow = slow + 1 if n1 > (1 - STAGNATION) * norm or lam < SHORT_STEP else 0
        t, R, st, norm = t1, R1, st1, n1
        if slow >= 5 or slide(model, t, R) \
                > 10 * SLIDE_LIMIT:
            break                          # creeping, or escaping along a free motion
    rel = norm / load_norm if load_norm > 0 else norm
    sol = Solution(t, R, st[1], st[3], float(rel), it, bool(norm <= accept))
    if sol.converged and slide(model, sol.t, sol.R) > SLIDE_LIMIT:   # escaped: not held
        sol = Solution(t, R, st[1], st[3], float(rel), it, False)
    return sol


# --------------------------------------------------------------------------------------------
# Displacements, linear model, margins
# --------------------------------------------------------------------------------------------

def point_displacement(sol: Solution, ref: Solution, origin, x):
    """Exact displacement of material points from pose ``ref`` to ``sol``.

    Parameters
    ----------
    sol, ref : Solution
    origin : (3,) float, m
    x : (k, 3) float, m

    Returns
    -------
    (k, 3) float, m
    """
    x = np.asarray(x, float).reshape(-1, 3) - origin
    return (sol.t - ref.t) + x @ (sol.R - ref.R).T


def twist_between(sol: Solution, ref: Solution):
    """The displacement from ``ref`` to ``sol`` as (t, θ).

    Parameters
    ----------
    sol, ref : Solution

    Returns
    -------
    (6,) float
        Translation of the origin (m) and rotation vector (rad).
    """
    rot = Rotation.from_matrix(sol.R @ ref.R.T).as_rotvec()
    return np.concatenate([sol.t - ref.t, rot])


def linear_displacement(K, w, origin, x, stable=True):
    """The linear model (docs/theory.md §11): q = K⁻¹ w and u = t + θ × (x − o).

    K is never inverted unchecked: when it does not hold the part (``stable`` False: a free or
    unstable motion) the linear model has no answer and (None, None) is returned, whatever the
    load (an equilibrium along an unstable motion is not a held part).

    Parameters
    ----------
    K : (6, 6) float
    w : (6,) float, N, N·m
    origin : (3,) float, m
    x : (k, 3) float, m
    stable : bool
        K is positive definite (``Analysis.stable``).

    Returns
    -------
    q : (6,) float or None
        m, rad.
    u : (k, 3) float, m, or None
    """
    if not stable:
        return None, None
    q = np.linalg.solve(np.asarray(K, float), np.asarray(w, float))
    x = np.asarray(x, float).reshape(-1, 3) - origin
    return q, q[:3] + np.cross(q[3:], x)


@dataclass(frozen=True)
class CaseResult:
    """The result of one load case (interfaces D / the analysis JSON's ``loads`` entry)."""

    name: str
    wrench: np.ndarray
    displacement: np.ndarray | None
    points: dict
    linear_displacement: np.ndarray
    linear_points: dict
    forces: np.ndarray | None
    lifted_off: list
    lift_off_multiplier: float | None
    stress_multiplier: float | None
    stress_ratios: np.ndarray | None
    holds: bool
    converged: bool
    residual: float
    iterations: int
    #: K holds the part (positive definite); False: the part is free to move along the
    #: analysis' free_motions, and any load with a component along them has no equilibrium
    held: bool = True


def _margin_value(model, sol: Solution, which: str, d_limit):
    """> 0 while safe, <= 0 at the event: the smallest overlap over the largest preload overlap
    ("lift"), or the smallest remaining overlap to the stress-limited overlap, relative
    ("stress"; f <= f_limit ⇔ δ <= δ_limit at fixed geometry, Eq. 3–4). A solve that found no
    equilibrium counts as past the event."""
    if not sol.converged:
        return -1.0
    if which == "lift":
        return float(np.min(sol.delta)) / float(np.max(model.delta0))
    return float(np.min((d_limit - sol.delta) / d_limit))


def _next_multiplier(model, a, b, which, d_limit):
    """The event multiplier extrapolated along the path from two safe solutions a = (λa, sa),
    b = (λb, sb), λa < λb: each contact's overlap by its secant, the first to reach its event
    (0 for "lift", δ_lim for "stress"); inf when none approaches it."""
    (la, sa), (lb, sb) = a, b
    rate = (sb.delta - sa.delta) / (lb - la)
    with np.errstate(divide="ignore", invalid="ignore"):
        if which == "lift":
            cand = np.where(rate < 0, sb.delta / -rate, np.inf)
        else:
            cand = np.where(rate > 0, (d_limit - sb.delta) / rate, np.inf)
    return lb + float(np.min(cand))


def _path_to_event(model, solve, ref: Solution, which: str, d_limit, first: float):
    """Follow the equilibrium path λ ↦ q(λ) up from the unloaded pose until the event ``which``
    (docs/theory.md §11).

    Each solve is warm-started from the last safe one, and aimed ``OVERSHOOT`` past the event
    extrapolated from the last two (at most ``MAX_GROWTH`` times the last λ); a solve that finds
    no equilibrium is retried halfway back, ``STEP_HALVINGS`` times, before the failure is
    believed. The bracket is then narrowed by bisection along the path to ``NARROW`` of its
    upper end, so that brentq's solves all start close to their answer.

    Returns
    -------
    (lo, s_lo, hi, hit) or None
        The event lies in (lo, hi]; s_lo is the safe solution at lo; hit tells whether the upper
        end is past the event in equilibrium (True) or has no equilibrium (False). None: the
        path reaches MULTIPLIER_MAX safely.
    """
    def value(s):
        return _margin_value(model, s, which, d_limit)

    lo, s_lo, prev = 0.0, ref, None
    lam = min(first, MULTIPLIER_MAX)
    hi, hit = None, False
    while hi is None:
        s = solve(lam, s_lo)
        halvings = 0
        while not s.converged and halvings < STEP_HALVINGS:
            halvings += 1
            lam = lo + 0.5 * (lam - lo)
            s = solve(lam, s_lo)
        if not s.converged:
            hi = lam                               # no equilibrium just above lo: it escapes
            break
        if value(s) <= 0:
            hi, hit = lam, True
            break
        prev, lo, s_lo = (lo, s_lo), lam, s
        if lo >= MULTIPLIER_MAX:
            return None
        nxt = _next_multiplier(model, prev, (lo, s_lo), which, d_limit)
        lam = lo + OVERSHOOT * (nxt - lo) if np.isfinite(nxt) else MAX_GROWTH * lo
        lam = float(np.clip(lam, lo * (1 + NARROW), MAX_GROWTH * lo))
        lam = min(lam, MULTIPLIER_MAX)
    while hi - lo > NARROW * hi:                   # bisect along the path
        mid = 0.5 * (lo + hi)
        s = solve(mid, s_lo)
        if s.converged and value(s) > 0:
            lo, s_lo = mid, s
        else:
            hi, hit = mid, s.converged
    return lo, s_lo, hi, hit


def find_multiplier(model, solve, ref: Solution, which: str, d_limit=None, first=1.0):
    """The smallest λ in (0, MULTIPLIER_MAX] at which the event ``which`` happens on the loading
    path, or None when it is not reached below MULTIPLIER_MAX (and only then).

    "lift": some overlap reaches 0, or the part escapes (no equilibrium); "stress": some force
    reaches its limit, i.e. its overlap reaches δ_lim, while the part is held (an escape before
    it: None). The path is followed from λ = 0 (:func:`_path_to_event`), never jumped to: the
    answer is a property of the load's direction, so a load scaled by s has its multipliers
    divided by s, whether or not the full load has an equilibrium. The event is then located by
    brentq on the margin (:func:`_margin_value`) to ``tol.multiplier_rtol``, every solve warm-
    started from the safe end of the bracket and converged to ``EVENT_RTOL``.

    Parameters
    ----------
    model : ContactModel
    solve : callable
        ``solve(lam, start) -> Solution`` under λ times the case.
    ref : Solution
        The unloaded pose.
    which : {"lift", "stress"}
    d_limit : (m,) float, m, optional
        Stress-limited overlaps (for "stress").
    first : float
        The first multiplier tried (the path's scale: see :func:`analyze_case`).

    Returns
    -------
    float or None
    """
    def value(s):
        return _margin_value(model, s, which, d_limit)

    if value(ref) <= 0:
        return 0.0
    got = _path_to_event(model, solve, ref, which, d_limit, first)
    if got is None:
        return None
    lo, s_lo, hi, hit = got
    if not hit and which == "stress":
        return None                   # the part escapes before any contact reaches its limit
    if lo == 0.0 and value(solve(tol.tiny_multiplier * hi, ref)) <= 0:
        return 0.0          # not even a millionth of the way is held (a free motion)
    v_lo = value(s_lo)
    try:
        lam = float(brentq(lambda x: value(solve(x, s_lo)) if x > lo else v_lo, lo, hi,
                           rtol=tol.multiplier_rtol, xtol=tol.multiplier_rtol * hi))
    except ValueError:        # hi re-solved from s_lo is safe after all: the bracket's end
        lam = hi
    return None if lam > MULTIPLIER_MAX else lam


def _first_multiplier(model, K, w, stable: bool) -> float:
    """The path's first step: the multiplier at which the linear model K⁻¹w changes some overlap
    by ``FIRST_STEP`` of the largest preload overlap (1 when K does not hold the part or the
    load does not move it). Scale-free: a load scaled by s gets a first step divided by s."""
    if not stable or not np.any(w):
        return 1.0
    _, grad = overlaps(model, np.zeros(3), np.eye(3))
    q = np.linalg.solve(K, w)
    rate = float(np.max(np.abs(grad @ q)))
    if not np.isfinite(rate) or rate <= 0:
        return 1.0
    return FIRST_STEP * float(np.max(model.delta0)) / rate


def analyze_case(model: ContactModel, K, case: LoadCase, points: dict, ref: Solution,
                 f_limit=None, stable=True) -> CaseResult:
    """Solve one case at multiplier 1 and find its lift-off and stress multipliers.

    p_max grows monotonically with f at fixed geometry (Eq. 3–4), so "some f_i reaches its force
    limit" is the stress event (:func:`find_multiplier`).

    Parameters
    ----------
    model : ContactModel
    K : (6, 6) float
        The stiffness at the preload.
    case : LoadCase
    points : dict
        name -> (3,) m points whose displacements are reported.
    ref : Solution
        The unloaded pose.
    f_limit : (m,) float, N, optional
        Stress-limited forces (without: no stress multiplier or ratios).
    stable : bool
        K is positive definite (else the linear model has no answer and its fields are None).

    Returns
    -------
    CaseResult
    """
    g = model.grasp
    F, p = _point_loads(case, g)
    T = case.torque
    w = case_wrench(case, g)
    names = list(points)
    X = np.array([points[k] for k in names]).reshape(-1, 3)

    def solve(lam, start):
        return solve_equilibrium(model, lam * F, p, lam * T, start=start)

    one = solve(1.0, ref)
    if not one.converged:                 # continuation from below for a hard case
        prev = ref
        for lam in (0.25, 0.5, 0.75, 1.0):
            prev = solve(lam, prev)
            if not prev.converged:
                break
        one = prev if prev.converged else one
    def solve_tight(lam, start):
        return solve_equilibrium(model, lam * F, p, lam * T, start=start, rtol=EVENT_RTOL)

    stress_mult = None
    d_limit = None if f_limit is None else model.law.overlap(f_limit)
    if not stable:
        # K does not hold the part: it escapes along a free or unstable motion under any
        # fraction of a load (the solves above may still balance a load that does no work on
        # them, but that equilibrium is not a held part) — lift-off at 0, no stress event
        lift_mult = 0.0
    else:
        first = _first_multiplier(model, K, w, stable)
        lift_mult = find_multiplier(model, solve_tight, ref, "lift", first=first)
        if d_limit is not None:
            stress_mult = find_multiplier(model, solve_tight, ref, "stress", d_limit,
                                          first=first)
    q_lin, u_lin = linear_displacement(K, w, g.origin, X, stable)
    if u_lin is None:
        u_lin = [None] * len(names)
    if one.converged:
        disp = twist_between(one, ref)
        u = point_displacement(one, ref, g.origin, X)
        lifted = [int(i) for i in np.flatnonzero(one.delta <= 0)]
        ratios = None if f_limit is None else np.cbrt(one.forces / f_limit)
        within = f_limit is None or bool(np.all(one.forces <= f_limit))
        holds = not lifted and within and bool(stable)
        forces = one.forces
    else:
        disp, u, lifted, ratios, holds, forces = None, None, [], None, False, None
    return CaseResult(
        name=case.name, wrench=w, displacement=disp,
        points={k: (None if u is None else u[j]) for j, k in enumerate(names)},
        linear_displacement=q_lin, linear_points={k: u_lin[j] for j, k in enumerate(names)},
        forces=forces, lifted_off=lifted, lift_off_multiplier=lift_mult,
        stress_multiplier=stress_mult, stress_ratios=ratios, holds=bool(holds),
        converged=one.converged, residual=one.residual, iterations=one.iterations,
        held=bool(stable))


def reference_pose(model: ContactModel) -> Solution:
    """The unloaded equilibrium, from which displacements are reported.

    The preload may be off equilibrium by the preload solver's ~1e-8.

    Parameters
    ----------
    model : ContactModel

    Returns
    -------
    Solution
    """
    f0 = model.law.force(model.delta0)
    return solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3),
                             atol=1e-10 * float(np.sum(f0)))


def contact_force_limits(grasp: Grasp, criterion: str = "tresca", safety_factor: float = 1.5):
    """Each contact's force limit, the ONE place the load analysis gets its force limits.

    First yield of either body divided by the safety factor, or Hertz validity (a <= 0.1 r) where
    that is lower (docs/theory.md §6b), via :func:`hertzfix.limits.force_limits`.

    Parameters
    ----------
    grasp : Grasp
    criterion : {"tresca", "von-mises"}
    safety_factor : float

    Returns
    -------
    (m,) float, N, or None
        None when a body's yield strength is unknown.
    """
    f_max, *_, lim = force_limits(grasp, criterion, safety_factor, need_stress=False)
    if not np.all(np.isfinite(lim.force_limit)):
        return None
    return np.asarray(f_max, dtype=float)


def analyze_loads(grasp: Grasp, analysis: Analysis, loads: Loads, f_limit=None):
    """Every case of ``loads`` on the preloaded grasp (docs/theory.md §11).

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp``.
    loads : Loads
    f_limit : (m,) float, N, optional
        Each contact's stress-limited force (without it the stress multiplier and ratios are
        None).

    Returns
    -------
    list of CaseResult
    """
    model = contact_model(grasp, analysis)
    ref = reference_pose(model)
    return [analyze_case(model, analysis.K, c, loads.points, ref, f_limit, analysis.stable)
            for c in loads.cases]


def _lst(x):
    return None if x is None else np.asarray(x, float).tolist()


def loads_to_dict(results) -> list:
    """The analysis JSON's ``loads`` list (docs/formats.md).

    Parameters
    ----------
    results : list of CaseResult

    Returns
    -------
    list of dict
    """
    return [{
        "name": r.name, "wrench": _lst(r.wrench), "displacement": _lst(r.displacement),
        "points": {k: _lst(v) for k, v in r.points.items()},
        "linear_displacement": _lst(r.linear_displacement),
        "linear_points": {k: _lst(v) for k, v in r.linear_points.items()},
        "forces": _lst(r.forces), "lifted_off": list(r.lifted_off),
        "lift_off_multiplier": r.lift_off_multiplier, "stress_multiplier": r.stress_multiplier,
        "holds": r.holds, "held": r.held, "stress_ratios": _lst(r.stress_ratios),
        "converged": r.converged, "residual_relative": r.residual, "iterations": r.iterations,
    } for r in results]
