"""Refusals and verification of plans (planners/verify.py, hertzfix.geometry.spin, the validity
limit):
a part held only on surfaces of revolution about one axis is refused with the axis named; the
preload keeps a/r <= 0.1; a verified plan's checks are recorded per contact."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from hertzfix.errors import PlanningError
from hertzfix.geometry.part import Part, load_part
from hertzfix.geometry.spin import NEAR_ANGLE, nearly_unresisted, screw_axis, unresisted_motions
from hertzfix.materials import parse_material
from hertzfix.planners import PlanSettings, build_problem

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
        assert abs(c["standoff_m"]) <= 1e-6       # planes: the tip touches the facets
    d = r.to_dict()
    assert d["verification"]["worst"]["a_over_r"] == max(c["a_over_r"] for c in v["contacts"])
    assert d["verification"]["worst"]["standoff_m"] == max(c["standoff_m"]
                                                           for c in v["contacts"])
    assert isinstance(box, Part)


def test_a_tip_that_would_not_touch_the_part_fails_its_clearance(tmp_path, monkeypatch):
    """The clearance check bounds the tip from above too (hertzfix.geometry.reach.tip_standoff):
    were the recognized surface 50 µm off the facets (outward), every tip would stand 50 µm off the
    part. Its clearance is positive, which the lower bound alone let through; the standoff is
    50 µm (to 1e-9 m: planes, exact distances), and every contact fails "clearance"."""
    import hertzfix.planners.verify as verify
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.finish import finish

    box = as_part(trimesh.creation.box((0.04, 0.03, 0.02)), tmp_path, "block.stl")
    r = plan_part(box, settings(candidates=300, time_limit=8.0))
    contacts = r.problem.terms.take(r.contact_rows)
    lift = 50e-6
    real = verify.surface_points
    normals = np.asarray(r.finished.grasp.normals)
    monkeypatch.setattr(verify, "surface_points",
                        lambda part, pts: real(part, pts) - lift * normals)
    v = verify.verify_plan(r.problem, contacts, r.finished, finish)
    assert not v["passed"]
    for c in v["contacts"]:
        assert "clearance" in c["failed"]
        assert c["standoff_m"] == pytest.approx(lift, abs=1e-9)
        assert c["clearance_m"] == pytest.approx(lift, abs=1e-9)


def _ring_candidates(tilt_deg, seed=0, n=400):
    """Points on a ring (R 20 mm, 6 mm thick) about the axis through (5, 0, 0) mm along y, with
    inward normals tilted at random by up to ``tilt_deg``: what local fits of a faceted surface
    of revolution give."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, 2 * np.pi, n)
    y = rng.uniform(-3e-3, 3e-3, n)
    radial = np.column_stack([np.cos(th), np.zeros(n), np.sin(th)])
    pts = np.array([5e-3, 0, 0]) + 0.02 * radial + np.column_stack([0 * y, y, 0 * y])
    nrm = -radial + np.tan(np.radians(tilt_deg)) * rng.uniform(-1, 1, (n, 3))
    top = rng.random(n) < 0.3                       # some on the flat faces, normals ∓y
    nrm[top] = np.column_stack([0 * th[top], -np.sign(y[top]), 0 * th[top]])
    pts[top, 1] = 3e-3 * np.sign(y[top])
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def test_a_faceted_spin_is_nearly_unresisted_and_a_real_feature_resists_it():
    pts, nrm = _ring_candidates(0.5)
    assert unresisted_motions(pts, nrm, np.zeros(3), 0.02) == []     # not exactly free
    free, angle = nearly_unresisted(pts, nrm, np.zeros(3), 0.02)
    assert angle <= math.radians(0.5 * math.sqrt(3)) + 1e-12 and angle < NEAR_ANGLE
    assert free.pitch == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(np.abs(free.direction), [0, 1, 0], atol=2e-2)
    np.testing.assert_allclose(free.point[[0, 2]], [5e-3, 0], atol=5e-4)
    assert "rotation about the axis through [5.0" in free.describe()[:40] or \
        free.describe().startswith("rotation about the axis through [")
    # a flat at 30° to the revolution (a D-flat, a tooth flank): the spin is resisted
    flat_n = np.array([[np.sin(np.radians(30)), 0.0, -np.cos(np.radians(30))]] * 5)
    flat_p = np.array([[5e-3, 0, 0.02]] * 5) + np.linspace(-1e-3, 1e-3, 5)[:, None] * [1, 0, 0]
    assert nearly_unresisted(np.vstack([pts, flat_p]), np.vstack([nrm, flat_n]),
                             np.zeros(3), 0.02) is None
    assert nearly_unresisted(*_ring_candidates(4.0), np.zeros(3), 0.02) is None


def test_a_faceted_vase_held_only_on_its_revolved_faces_is_refused(tmp_path):
    """A body of revolution with a curved (unrecognized) meridian: faceted, its facets would
    resist the spin; the plan is refused naming the axis."""
    z = np.linspace(-0.02, 0.02, 25)
    r = 0.012 + 0.004 * np.cos(np.pi * z / 0.02) + 0.002 * z / 0.02
    profile = np.column_stack([np.concatenate([[0], r, [0]]),
                               np.concatenate([[z[0]], z, [z[-1]]])])
    mesh = trimesh.creation.revolve(profile, sections=64)
    assert mesh.is_watertight
    part = as_part(mesh, tmp_path, "vase.stl")
    with pytest.raises(PlanningError, match=r"rotation about the axis") as err:
        build_problem(part, settings(tip_radius=1e-3))
    import re
    point, direction = (np.array(json.loads(g)) for g in re.search(
        r"axis through (\[[^]]*\]) mm along (\[[^]]*\])", str(err.value)).groups())
    assert abs(direction[2]) > math.cos(math.radians(1.0))        # the z axis, within 1°
    assert np.hypot(point[0], point[1]) < 0.5                      # mm
