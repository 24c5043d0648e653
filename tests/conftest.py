"""Shared fixtures: the bundled example grasps and parts (tests read examples/ only)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_GRASPS = ROOT / "examples" / "grasps"
EXAMPLE_PARTS = ROOT / "examples" / "parts"

_GRASPS: dict[str, dict] = {}


def example_grasp(name: str) -> dict:
    """A fresh copy of an example grasp file's JSON object (safe to modify)."""
    if name not in _GRASPS:
        _GRASPS[name] = json.loads((EXAMPLE_GRASPS / name).read_text())
    return copy.deepcopy(_GRASPS[name])


@pytest.fixture
def block_grasp() -> dict:
    """examples/grasps/block_321.json as a dict (a fresh copy for each test)."""
    return example_grasp("block_321.json")


@pytest.fixture
def shaft_grasp() -> dict:
    """examples/grasps/shaft_vblock.json as a dict (a fresh copy for each test)."""
    return example_grasp("shaft_vblock.json")


@pytest.fixture(scope="session")
def shaft_stl() -> Path:
    """The small bundled part examples/parts/shaft_flat.stl (millimetres)."""
    return EXAMPLE_PARTS / "shaft_flat.stl"


# --- grasp builders shared by the formats, analysis, Hertz and subsurface tests ------------------
#: Cylinder finger of the line-contact grasps: radius and length, m.
LINE_FINGER_RADIUS, LINE_FINGER_LENGTH = 0.01, 0.02


def _point_contact(principal=(0.0, 0.0), finger=None, overlap=1e-6, point=(0, 0, 0),
                   normal=(0, 0, 1)) -> dict:
    """One contact of a grasp/1 file: a 5 mm steel sphere (default) on a part face with the
    given principal curvatures (1/m), preloaded by an overlap (m)."""
    return {"point": list(point), "normal": list(normal),
            "part_curvature": {"principal": list(principal),
                               "directions": [[1, 0, 0], [0, 1, 0]]},
            "finger": finger or {"shape": "sphere", "radius": 0.005, "material": "steel"},
            "overlap": overlap}


def _grasp_of(*contacts) -> dict:
    """A grasp/1 object of a steel part with the given contacts."""
    return {"format": "hertzfix.grasp/1", "part": {"material": "steel"},
            "contacts": list(contacts)}


def _line_grasp(finger=None, principal=(0.0, 0.0), **load) -> dict:
    """A grasp/1 object with one line contact: a bearing-steel cylinder (radius
    LINE_FINGER_RADIUS, length LINE_FINGER_LENGTH, axis x) on an aluminium-6061 face with the
    given principal curvatures (1/m); ``load`` is ``force=`` N or ``overlap=`` m (200 N)."""
    finger = finger or {"shape": "cylinder", "radius": LINE_FINGER_RADIUS,
                        "length": LINE_FINGER_LENGTH, "axis": [1, 0, 0],
                        "material": "bearing-steel"}
    c = {"point": [0, 0, 0], "normal": [0, 0, 1],
         "part_curvature": {"principal": list(principal), "directions": [[1, 0, 0], [0, 1, 0]]},
         "finger": finger}
    c.update(load or {"force": 200.0})
    return {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
            "contacts": [c]}


@pytest.fixture(scope="session")   # a pure function: safe to share
def point_contact():
    """Builder of one point contact of a grasp/1 file (see :func:`_point_contact`)."""
    return _point_contact


@pytest.fixture(scope="session")   # a pure function: safe to share
def grasp_of():
    """Builder of a grasp/1 object of a steel part from contacts (see :func:`_grasp_of`)."""
    return _grasp_of


@pytest.fixture(scope="session")   # a pure function: safe to share
def line_grasp():
    """Builder of a one-line-contact grasp/1 object (see :func:`_line_grasp`)."""
    return _line_grasp


@pytest.fixture(scope="session")   # a pure function: safe to share
def examples():
    """``examples(name)``: a fresh copy of examples/grasps/<name> as a dict."""
    return example_grasp
