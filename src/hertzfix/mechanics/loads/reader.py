"""The ``hertzfix.loads/1`` format: load cases read and checked, and the wrench of a case
(docs/theory.md §11, docs/formats.md).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.mechanics.grasp import Grasp

__all__ = [
    "LOADS_FORMAT",
    "LoadCase",
    "Loads",
    "loads_from_dict",
    "load_loads",
    "load_loads_dict",
    "case_wrench",
]


LOADS_FORMAT = "hertzfix.loads/1"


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
