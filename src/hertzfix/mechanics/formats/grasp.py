"""The ``hertzfix.grasp/1`` format: a grasp or fixture (input of ``hertzfix analyze``), SI units.

Input is validated once here, at the boundary; every problem raises :class:`InvalidGrasp` with a
message that names the contact and field, e.g. ``contact 3: normal must be a unit 3-vector, got
[0, 0, 0]``. The fields are described in docs/formats.md.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hertzfix.errors import InvalidGrasp, InvalidMaterial
from hertzfix.geometry.surface import tangent_basis
from hertzfix.materials import parse_material
from hertzfix.mechanics.catalogue import resolve_contact
from hertzfix.mechanics.grasp import Finger, Grasp, MassProperties
from hertzfix.tol import tol

__all__ = ["GRASP_FORMAT", "grasp_from_dict", "grasp_to_dict", "load_grasp"]

GRASP_FORMAT = "hertzfix.grasp/1"


def _fmt(value):
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _as_float(value, where):
    """float(value), refusing a JSON integer beyond the float range with a one-line error."""
    try:
        return float(value)
    except OverflowError:
        digits = len(str(abs(value)))
        raise InvalidGrasp(f"{where} must be a number within the float range (about ±1.8e308), "
                           f"got an integer of {digits} digits") from None


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidGrasp(f"{where} must be a number, got {_fmt(value)}")
    value = _as_float(value, where)
    if not math.isfinite(value):
        raise InvalidGrasp(f"{where} must be finite, got {value}")
    return float(value)


def _vector(value, n, where):
    if not isinstance(value, list) or len(value) != n:
        raise InvalidGrasp(f"{where} must be a list of {n} numbers, got {_fmt(value)}")
    return np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(value)])


#: The largest length a grasp file may give a finger (m): a tip or a cylinder a kilometre
#: across is an input error (a unit slip), and its overlap r − dist would be below the
#: resolution of the coordinates it is the difference of.
MAX_LENGTH = 1e3
#: The smallest radius of gyration a part may have (m): 1 µm — a mass and an inertia that give
#: less are a unit slip, and the scaled K (ℓ² on rotations) would lose every digit.
MIN_GYRATION = 1e-6


def _position(value, where):
    """A 3-vector position (m) within MAX_LENGTH of the frame's origin: coordinates beyond a
    kilometre are a unit slip, and lever arms that large overflow K and the inertia."""
    v = _vector(value, 3, where)
    if np.any(np.abs(v) > MAX_LENGTH):
        raise InvalidGrasp(f"{where} must be within {MAX_LENGTH:g} m of the origin (SI units), "
                           f"got {_fmt(value)}")
    return v


def _require(obj, key, where):
    if not isinstance(obj, dict):
        raise InvalidGrasp(f"{where} must be a JSON object, got {_fmt(obj)}")
    if key not in obj:
        raise InvalidGrasp(f"{where}: missing field '{key}'")
    return obj[key]


def _unit(value, where):
    v = _vector(value, 3, where)
    norm = np.linalg.norm(v)
    if abs(norm - 1.0) > tol.unit_norm:
        raise InvalidGrasp(f"{where} must be a unit 3-vector, got {_fmt(value)} (norm {norm:.6g})")
    return v / norm


def _material(value, where):
    if isinstance(value, dict) and isinstance(value.get("material"), (str, dict)):
        # "part": {"material": "steel"} or {"material": {"E": ..}}: the form a finger takes
        return _material(value["material"], f"{where}.material")
    if isinstance(value, dict):
        for key, v in value.items():
            if isinstance(v, int) and not isinstance(v, bool):
                _as_float(v, f"{where}.{key}")
    try:
        if isinstance(value, (str, dict)):
            return parse_material(value)
    except InvalidMaterial as exc:
        raise InvalidGrasp(f"{where}: {exc}") from None
    raise InvalidGrasp(f"{where} must be a material name or an object with E and nu, "
                       f"got {_fmt(value)}")


def _curvature(obj, normal, where):
    """principal (2,) and directions (2, 3) orthonormal in n⊥; directions may be omitted when the
    two curvatures are equal (umbilic point: every direction is principal)."""
    k = _vector(_require(obj, "principal", where), 2, f"{where}.principal")
    if "directions" not in obj:
        if k[0] != k[1]:
            raise InvalidGrasp(f"{where}: missing field 'directions' (needed when the two "
                               "principal curvatures differ)")
        return k, tangent_basis(normal)
    dirs = obj["directions"]
    if not isinstance(dirs, list) or len(dirs) != 2:
        raise InvalidGrasp(f"{where}.directions must be a list of two 3-vectors, got {_fmt(dirs)}")
    d = np.stack([_unit(dirs[j], f"{where}.directions[{j}]") for j in range(2)])
    if abs(d[0] @ normal) > tol.orthogonal or abs(d[1] @ normal) > tol.orthogonal:
        raise InvalidGrasp(f"{where}.directions must be perpendicular to the normal")
    if abs(d[0] @ d[1]) > tol.orthogonal:
        raise InvalidGrasp(f"{where}.directions must be perpendicular to each other")
    # Make them exactly orthonormal in n⊥ (inputs are good to tol.orthogonal only).
    d0 = d[0] - (d[0] @ normal) * normal
    d0 /= np.linalg.norm(d0)
    d1 = np.cross(normal, d0)
    d1 *= np.sign(d1 @ d[1]) or 1.0
    return k, np.stack([d0, d1])




def _positive_length(obj, key, where, required=True):
    if key not in obj and not required:
        return None
    v = _number(_require(obj, key, where), f"{where}.{key}")
    if v <= 0:
        raise InvalidGrasp(f"{where}.{key} must be > 0 m, got {v}")
    if v > MAX_LENGTH:
        raise InvalidGrasp(f"{where}.{key} must be at most {MAX_LENGTH:g} m (SI units), got {v}")
    return v


def _finger(obj, normal, where):
    shape = _require(obj, "shape", where)
    material = _material(_require(obj, "material", where), f"{where}.material")
    depths = {k: _positive_length(obj, k, where, required=False)
              for k in ("depth_finger", "depth_part")}
    if shape == "sphere":
        r = _number(_require(obj, "radius", where), f"{where}.radius")
        if r <= 0:
            raise InvalidGrasp(f"{where}.radius must be > 0 m for a sphere, got {r}")
        if r > MAX_LENGTH:
            raise InvalidGrasp(f"{where}.radius must be at most {MAX_LENGTH:g} m (SI units), "
                               f"got {r}")
        return Finger("sphere", material, radius=r)
    if shape == "cylinder":
        r = _positive_length(obj, "radius", where)
        length = _positive_length(obj, "length", where)
        axis = _unit(_require(obj, "axis", where), f"{where}.axis")
        if abs(axis @ normal) > tol.orthogonal:
            raise InvalidGrasp(f"{where}.axis must be perpendicular to the contact normal (the "
                               f"cylinder's side touches the part), got {_fmt(obj['axis'])}")
        axis = axis - (axis @ normal) * normal
        axis /= np.linalg.norm(axis)
        return Finger("cylinder", material, radius=r, length=length, axis=tuple(axis), **depths)
    if shape == "flat":
        a0 = _positive_length(obj, "radius", where)
        edge = _positive_length(obj, "edge_radius", where, required=False)
        return Finger("flat", material, radius=a0, edge_radius=edge)
    if shape == "general":
        k, d = _curvature(obj, normal, where)
        return Finger("general", material, curvatures=(float(k[0]), float(k[1])),
                      directions=tuple(map(tuple, d)),
                      length=_positive_length(obj, "length", where, required=False), **depths)
    raise InvalidGrasp(f"{where}.shape must be 'sphere', 'cylinder', 'flat' or 'general', got "
                       f"{_fmt(shape)}")


def _mass_properties(obj, where="mass_properties"):
    mass = _number(_require(obj, "mass", where), f"{where}.mass")
    if mass <= 0:
        raise InvalidGrasp(f"{where}.mass must be > 0 kg, got {mass}")
    com = _position(_require(obj, "center_of_mass", where), f"{where}.center_of_mass")
    rows = _require(obj, "inertia", where)
    if not isinstance(rows, list) or len(rows) != 3:
        raise InvalidGrasp(f"{where}.inertia must be a 3x3 list, got {_fmt(rows)}")
    inertia = np.stack([_vector(r, 3, f"{where}.inertia[{i}]") for i, r in enumerate(rows)])
    if not np.allclose(inertia, inertia.T, rtol=tol.same_point_rel,
                       atol=tol.same_point_rel * np.abs(inertia).max()):
        raise InvalidGrasp(f"{where}.inertia must be symmetric")
    principal = np.linalg.eigvalsh(inertia)
    if principal[0] <= 0:
        raise InvalidGrasp(f"{where}.inertia must be positive definite")
    # a rigid body's principal moments obey I3 <= I1 + I2 (equality: a flat plate)
    if principal[2] > (1 + 1e-6) * (principal[0] + principal[1]):
        raise InvalidGrasp(f"{where}.inertia is not a rigid body's: its largest principal moment "
                           f"{principal[2]:.6g} exceeds the sum of the others "
                           f"{principal[0] + principal[1]:.6g} kg·m²")
    gyration = float(np.sqrt(principal.sum() / (2 * mass)))
    if not MIN_GYRATION <= gyration <= MAX_LENGTH:
        raise InvalidGrasp(f"{where}: mass {mass:.6g} kg and inertia disagree: the radius of "
                           f"gyration sqrt(tr I / 2m) = {gyration:.3g} m is outside "
                           f"[{MIN_GYRATION:g}, {MAX_LENGTH:g}] m (SI units: kg, kg·m²)")
    return MassProperties(mass, com, inertia)


def grasp_from_dict(data, require_preload: bool = True, friction: float | None = None) -> Grasp:
    """Validate a ``hertzfix.grasp/1`` object and build a :class:`~hertzfix.mechanics.grasp.Grasp`.

    Parameters
    ----------
    data : dict
        The parsed JSON object (docs/formats.md), SI units.
    require_preload : bool
        True: every contact must carry exactly one of ``overlap`` (m) / ``force`` (N). False (a
        preload program will choose the forces): they may be omitted.
    friction : float, optional
        Coulomb μ >= 0 of every contact without its own ``friction`` (``--friction``); None:
        those are frictionless.

    Returns
    -------
    Grasp

    Raises
    ------
    InvalidGrasp
        One line naming the contact and the field, e.g. ``contact 3: normal must be a unit
        3-vector, got [0, 0, 0]``.
    """
    if not isinstance(data, dict):
        raise InvalidGrasp(f"the grasp must be a JSON object, got {type(data).__name__}")
    fmt = data.get("format")
    if fmt != GRASP_FORMAT:
        raise InvalidGrasp(f"format must be {GRASP_FORMAT!r}, got {_fmt(fmt)}")
    origin = _position(data.get("origin", [0.0, 0.0, 0.0]), "origin")
    part = _require(data, "part", "grasp")
    part_material = _material(part, "part")
    mp = _mass_properties(data["mass_properties"]) if data.get("mass_properties") is not None \
        else None
    contacts = _require(data, "contacts", "grasp")
    if not isinstance(contacts, list) or not contacts:
        raise InvalidGrasp("contacts must be a non-empty list")
    pts: list[np.ndarray] = []      # (3,) m each
    nrm: list[np.ndarray] = []      # (3,) unit each
    ks: list[np.ndarray] = []       # (2,) 1/m each
    ds: list[np.ndarray] = []       # (2, 3) each
    ovl: list[float] = []           # m, NaN where the force is given
    frc: list[float] = []           # N, NaN where the overlap is given
    mus: list[float] = []           # Coulomb μ, 0 where absent (frictionless)
    tor: list[bool] = []
    tan: list[np.ndarray] = []      # (3,) N on the part each
    roles: list[str] = []           # "locator" | "clamp"
    k_act: list[float] = []         # N/m, a clamp's actuator spring (0: ideal)
    lock: list[bool] = []
    fingers = []
    for i, c in enumerate(contacts):
        where = f"contact {i}"
        if not isinstance(c, dict):
            raise InvalidGrasp(f"{where} must be a JSON object, got {_fmt(c)}")
        c = resolve_contact(c, where)       # a finger {"element": name} from the catalogue
        p = _position(_require(c, "point", where), f"{where}: point")
        n = _unit(_require(c, "normal", where), f"{where}: normal")
        pc = _require(c, "part_curvature", where)
        if not isinstance(pc, dict):
            raise InvalidGrasp(f"{where}: part_curvature must be an object, got {_fmt(pc)}")
        k, d = _curvature(pc, n, f"{where}: part_curvature")
        fingers.append(_finger(_require(c, "finger", where), n, f"{where}: finger"))
        has_o, has_f = c.get("overlap") is not None, c.get("force") is not None
        if has_o and has_f:
            raise InvalidGrasp(f"{where}: give 'overlap' or 'force', not both")
        if require_preload and not (has_o or has_f):
            raise InvalidGrasp(f"{where}: missing field 'overlap' or 'force'")
        o = _number(c["overlap"], f"{where}: overlap") if has_o else math.nan
        f = _number(c["force"], f"{where}: force") if has_f else math.nan
        if has_o and o <= 0:
            raise InvalidGrasp(f"{where}: overlap must be > 0 m, got {o} (an unloaded Hertz "
                               "contact has zero stiffness; leave the contact out instead)")
        if has_f and f <= 0:
            raise InvalidGrasp(f"{where}: force must be > 0 N, got {f} (an unloaded Hertz "
                               "contact has zero stiffness; leave the contact out instead)")
        role, k_a, locked = _role_fields(c, where, has_o, has_f)
        roles.append(role)
        k_act.append(k_a)
        lock.append(locked)
        mu, torsion, t0 = _friction_fields(c, n, where, friction)
        mus.append(mu)
        tor.append(torsion)
        tan.append(t0)
        pts.append(p)
        nrm.append(n)
        ks.append(k)
        ds.append(d)
        ovl.append(o)
        frc.append(f)
    points, normals = np.array(pts), np.array(nrm)
    _check_pinched(points, normals)
    return Grasp(points, normals, np.array(ks), np.array(ds), tuple(fingers),
                 part_material, np.array(ovl), np.array(frc), origin, mp,
                 np.array(mus), np.array(tor, dtype=bool), np.array(tan),
                 np.array(roles), np.array(k_act), np.array(lock, dtype=bool))


def _role_fields(c, where, has_overlap, has_force):
    """A contact's ``role`` ("locator", the default, or "clamp"), a clamp's optional
    ``actuator_stiffness`` (N/m >= 0, default 0: ideal force control) and ``locked`` (bool,
    default false), docs/formats.md, docs/theory.md §21. A clamp needs its ``force`` (N) and no
    ``overlap``; a locator takes neither clamp field."""
    role = c.get("role", "locator")
    if role is None:
        role = "locator"
    if role not in ("locator", "clamp"):
        raise InvalidGrasp(f"{where}: role must be 'locator' or 'clamp', got {_fmt(role)}")
    k_a = 0.0
    if c.get("actuator_stiffness") is not None:
        k_a = _number(c["actuator_stiffness"], f"{where}: actuator_stiffness")
        if k_a < 0:
            raise InvalidGrasp(f"{where}: actuator_stiffness must be >= 0 N/m, got {k_a}")
    locked = c.get("locked", False)
    if locked is None:
        locked = False
    if not isinstance(locked, bool):
        raise InvalidGrasp(f"{where}: locked must be true or false, got {_fmt(locked)}")
    if role == "locator":
        if k_a != 0 or locked:
            key = "locked" if locked else "actuator_stiffness"
            raise InvalidGrasp(f"{where}: '{key}' is a clamp's field; give the contact "
                               "\"role\": \"clamp\" or leave it out")
        return role, 0.0, False
    if has_overlap:
        raise InvalidGrasp(f"{where}: a clamp is set by its 'force' (N), not an 'overlap'")
    if not has_force:
        raise InvalidGrasp(f"{where}: a clamp needs its 'force' (N, the clamping force)")
    if locked and k_a != 0:
        raise InvalidGrasp(f"{where}: a locked clamp has no actuator spring (give "
                           "'actuator_stiffness' or 'locked', not both)")
    return role, k_a, locked


def _friction_fields(c, normal, where, default=None):
    """A contact's optional ``friction`` (μ ≥ 0; absent or null: ``default``, else 0,
    frictionless), ``torsion``
    (bool, default false) and ``tangential_force`` ((3,) N on the part, ⟂ the normal; default
    zero), docs/formats.md, docs/theory.md §17."""
    mu = 0.0 if default is None else float(default)
    if c.get("friction") is not None:
        v = c["friction"]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InvalidGrasp(f"{where}: friction must be a number >= 0, got {_fmt(v)}")
        mu = _as_float(v, f"{where}: friction")
        if not math.isfinite(mu) or mu < 0:
            raise InvalidGrasp(f"{where}: friction must be a number >= 0, got {_fmt(v)}")
    torsion = c.get("torsion", False)
    if torsion is None:
        torsion = False
    if not isinstance(torsion, bool):
        raise InvalidGrasp(f"{where}: torsion must be true or false, got {_fmt(torsion)}")
    t0 = np.zeros(3)
    if c.get("tangential_force") is not None:
        t0 = _vector(c["tangential_force"], 3, f"{where}: tangential_force")
        along = float(t0 @ normal)
        if abs(along) > tol.orthogonal * max(float(np.linalg.norm(t0)), 1e-300):
            raise InvalidGrasp(f"{where}: tangential_force must be perpendicular to the normal, "
                               f"got {_fmt(c['tangential_force'])} ({along:.6g} N along it)")
        t0 = t0 - along * normal
    return mu, torsion, t0


def _check_pinched(points, normals):
    """Two contacts at the same point with opposite normals describe a part of zero thickness
    there: no rigid body fits, the overlap model does not apply (docs/theory.md §1)."""
    if len(points) < 2:
        return
    scale = max(float(np.ptp(points, axis=0).max()), 1e-3)
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    c = normals @ normals.T
    bad = np.argwhere(np.triu((d < tol.same_point_rel * scale) & (c < -0.5), 1))
    if len(bad):
        i, j = bad[0]
        raise InvalidGrasp(f"contacts {i} and {j} are at the same point with opposite normals: "
                           "the part would have no thickness there")


def load_grasp(path, require_preload: bool = True, friction: float | None = None) -> Grasp:
    """Read and validate a grasp file, or the grasp inside a ``hertzfix.plan/1`` file.

    Parameters
    ----------
    path : str or Path
        The JSON file.
    require_preload, friction
        As in :func:`grasp_from_dict`.

    Returns
    -------
    Grasp

    Raises
    ------
    InvalidGrasp
        The file is missing, unreadable, not JSON or not a valid grasp; the message starts with
        the file name.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidGrasp(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidGrasp(f"{path}: cannot read: {exc}") from None
    try:
        data = json.loads(text, parse_constant=lambda c: math.nan if c == "NaN" else
                          (math.inf if c == "Infinity" else -math.inf))
    except json.JSONDecodeError as exc:
        raise InvalidGrasp(f"{path}: not valid JSON: {exc}") from None
    if isinstance(data, dict) and data.get("format") == "hertzfix.plan/1":
        data = data.get("grasp")      # a plan holds a complete grasp (DESIGN.md)
    try:
        return grasp_from_dict(data, require_preload, friction)
    except InvalidGrasp as exc:
        raise InvalidGrasp(f"{path}: {exc}") from None



def grasp_to_dict(grasp: Grasp) -> dict:
    """The ``hertzfix.grasp/1`` object of a grasp; it round-trips through :func:`grasp_from_dict`.

    Parameters
    ----------
    grasp : Grasp

    Returns
    -------
    dict
        JSON-ready, SI units; a contact carries its ``force`` (N) if set, else its ``overlap``
        (m), else neither; ``friction``, ``torsion`` and ``tangential_force`` where they differ
        from the frictionless defaults; ``role`` "clamp" with its ``actuator_stiffness`` and
        ``locked`` where set (locators: no role field).
    """
    contacts = []
    for i in range(grasp.m):
        f = grasp.fingers[i]
        fd: dict[str, object] = {"shape": f.shape, "material": f.material.to_dict()}
        if f.shape in ("sphere", "cylinder", "flat"):
            fd["radius"] = f.radius
        if f.shape == "flat" and f.edge_radius is not None:
            fd["edge_radius"] = f.edge_radius
        if f.shape == "cylinder" and f.axis is not None:
            fd["axis"] = list(f.axis)
        if f.shape == "general" and f.curvatures is not None and f.directions is not None:
            fd["principal"] = list(f.curvatures)
            fd["directions"] = [list(d) for d in f.directions]
        for key in ("length", "depth_finger", "depth_part"):
            if getattr(f, key) is not None:
                fd[key] = getattr(f, key)
        c = {"point": grasp.points[i].tolist(), "normal": grasp.normals[i].tolist(),
             "part_curvature": {"principal": grasp.part_curvatures[i].tolist(),
                                "directions": grasp.part_directions[i].tolist()},
             "finger": fd}
        if np.isfinite(grasp.forces[i]):
            c["force"] = float(grasp.forces[i])
        elif np.isfinite(grasp.overlaps[i]):
            c["overlap"] = float(grasp.overlaps[i])
        if grasp.has_friction:      # every contact's μ, a 0 too (it is not a default then)
            c["friction"] = float(grasp.friction[i])
        if grasp.torsion[i]:
            c["torsion"] = True
        if np.any(grasp.tangential_forces[i] != 0):
            c["tangential_force"] = grasp.tangential_forces[i].tolist()
        if grasp.role[i] == "clamp":
            c["role"] = "clamp"
            if grasp.actuator_stiffness[i] != 0:
                c["actuator_stiffness"] = float(grasp.actuator_stiffness[i])
            if grasp.locked[i]:
                c["locked"] = True
        contacts.append(c)
    out = {"format": GRASP_FORMAT, "origin": grasp.origin.tolist(),
           "part": grasp.part_material.to_dict()}
    if grasp.mass_properties is not None:
        mp = grasp.mass_properties
        out["mass_properties"] = {"mass": mp.mass, "center_of_mass": mp.center_of_mass.tolist(),
                                  "inertia": mp.inertia.tolist()}
    out["contacts"] = contacts
    return out
