"""Real CAD exports (tests/data, see its README): recognition and verified plans."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hertzfix.geometry.part import load_part, part_geometry
from hertzfix.materials import parse_material
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part

DATA = Path(__file__).resolve().parent / "data"
STEEL, ALU = parse_material("steel"), parse_material("aluminium-6061")


@pytest.mark.parametrize("name, units", [("adapterplate_solidworks.stl", "mm"),
                                         ("wristmount_fusion_pair.stl", "mm"),
                                         ("plate_onshape_metres.stl", "m")])
def test_real_part_plans_pass_their_verification(name, units):
    part = load_part(DATA / name, units=units)
    geo = part_geometry(part)
    kinds = set(geo.region_surface.tolist())
    assert "plane" in kinds and "cylinder" in kinds          # bolt holes, rounds
    assert "torus" not in kinds       # no torus through two circles (the plate's corner rounds)
    # the default settings of `hertzfix plan` but the restarts and time (tests stay fast)
    s = PlanSettings(contacts=7, tip_radius=5e-3, tip_material=STEEL, part_material=ALU,
                     restarts=2, time_limit=15.0)
    r = plan_part(part, s)
    v = r.verification
    assert v["passed"], v
    assert all(c["passed"] for c in v["contacts"])
    assert v["worst"]["clearance_m"] >= -1e-6
    assert v["worst"]["edge_distance_m"] >= 1e-3 - 1e-12
    assert v["worst"]["a_over_r"] <= 0.1
    assert r.finished.analysis.stable and r.quality > 0
    assert np.all(np.isfinite(r.finished.grasp.part_curvatures))
