"""Refusals and verification of plans (planners/verify.py, hertzfix.spin, the validity limit):
a part held only on surfaces of revolution about one axis is refused with the axis named; the
preload keeps a/r <= 0.1; a verified plan's checks are recorded per contact."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from hertzfix.errors import PlanningError
from hertzfix.materials import parse_material
from hertzfix.part import Part, load_part
from hertzfix.planners import PlanSettings, build_problem
from hertzfix.spin import screw_axis, unresisted_motions

STEEL, ALU = parse_material("steel"), parse_material("aluminium-6061")


def settings(**kw):
    base = dict(contacts=7, tip_radius=2e-3, tip_material=STEEL, part_material=ALU,
                candidates=400, restarts=1, time_limit=10.0)
    base.update(kw)
    return PlanSettings(**base)


def as_part(mesh, tmp_path, name):
    path = tmp_path / name
    m = mesh.copy()
    m.apply_scale(1e3)
    m.export(path)
    return load_part(path, units="mm")


def test_screw_axis_of_a_rotation_and_a_translation():
    # rotation about the z axis through (1, 2, 0): v = −ω × p
    w = np.array([0.0, 0.0, 1.0])
    p = np.array([1.0, 2.0, 0.0])
    point, d, pitch = screw_axis(np.concatenate([-np.cross(w, p), w]), np.zeros(3))
    np.testing.assert_allclose(point[:2], p[:2], atol=1e-12)
    np.testing.assert_allclose(d, w)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    _, d, pitch = screw_axis(np.array([0, 3.0, 0, 0, 0, 0]), np.zeros(3))
    assert math.isinf(pitch) and np.allclose(d, [0, 1, 0])


def test_cylinder_held_on_its_side_only_is_refused_naming_the_axis(tmp_path):
    """Caps kept out: every reachable contact is on the (recognized, exact) cylinder; the spin
    about its axis — and the slide along it — are unresisted, whatever the facets say."""
    mesh = trimesh.creation.cylinder(radius=0.01, height=0.04, sections=24)
    mesh.apply_translation((0.003, -0.002, 0.0))
    part = as_part(mesh, tmp_path, "shaft.stl")
    ten = math.radians(10.0)
    s = settings(keep_out_normals=(((0, 0, 1), ten), ((0, 0, -1), ten)))
    with pytest.raises(PlanningError, match=r"rotation about the axis through \[3\.0, -2\.0, "
                                            r"[-0-9.e]+\] mm along \[0\.0, 0\.0, -?1\.0\].*spin"):
        build_problem(part, s)


def test_sphere_is_refused_and_a_box_is_not(tmp_path):
    sphere = as_part(trimesh.creation.icosphere(3, radius=0.02), tmp_path, "ball.stl")
    with pytest.raises(PlanningError, match=r"rotation about the axis through \[0\.0, 0\.0, 0"):
        build_problem(sphere, settings())
    box = as_part(trimesh.creation.box((0.03, 0.02, 0.01)), tmp_path, "box.stl")
    p = build_problem(box, settings())
    assert unresisted_motions(p.candidates.points, p.candidates.normals, p.origin, p.length,
                              p.terms.Psi) == []


def test_plan_on_a_block_is_verified_per_contact(tmp_path):
    from hertzfix.planners.api import plan_part

    box = as_part(trimesh.creation.box((0.04, 0.03, 0.02)), tmp_path, "block.stl")
    r = plan_part(box, settings(candidates=300, time_limit=8.0))
    v = r.verification
    assert v["passed"] and len(v["contacts"]) == 7
    assert v["checks"] == ["geometry", "clearance", "edge_margin", "hertz_validity",
                           "preload_resolve"]
    for c in v["contacts"]:
        assert c["surface"] == "plane" and c["passed"] and c["failed"] == []
        assert c["edge_distance_m"] >= 1e-3 - 1e-12       # the default edge margin
        assert c["clearance_m"] >= -1e-6
        assert c["a_over_r"] <= 0.1
    d = r.to_dict()
    assert d["verification"]["worst"]["a_over_r"] == max(c["a_over_r"] for c in v["contacts"])
    assert isinstance(box, Part)
