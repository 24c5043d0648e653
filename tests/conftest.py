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
