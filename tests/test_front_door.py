"""The Python front door: ``import hertzfix as hf`` and ``hf.plan`` on a mesh in memory.

``import hertzfix`` must stay light and must not import the planners (the core never does);
``hf.plan`` takes a path or a ``trimesh.Trimesh`` in the given units and returns a frozen Plan
whose ``save`` writes the same files as ``hertzfix plan``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import hertzfix as hf
from hertzfix.app.python_api import make_settings
from hertzfix.errors import InvalidInput, InvalidPart, PlanningError
from hertzfix.geometry.part import load_part, part_from_trimesh

#: Small and quick (the search ends well inside the limit at 150 candidates and one restart).
FAST = dict(tip_material="steel", candidates=150, restarts=1, time_limit=8)


def test_import_hertzfix_does_not_import_the_planners():
    code = (
        "import sys, hertzfix as hf\n"
        "heavy = [m for m in sys.modules if m.startswith(('hertzfix.planners', 'hertzfix.app'))]\n"
        "assert not heavy, heavy\n"
        "assert 'trimesh' not in sys.modules and 'cvxpy' not in sys.modules\n"
        "hf.load_grasp, hf.analyze, hf.load_part, hf.Material, hf.get_material, hf.MATERIALS\n"
        "assert 'hertzfix.planners' not in sys.modules\n"
        "hf.plan\n"
        "assert 'hertzfix.planners' in sys.modules and 'hertzfix.app.python_api' in sys.modules\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_front_door_names_are_the_core_functions():
    from hertzfix import materials
    from hertzfix.app import python_api
    from hertzfix.geometry import part
    from hertzfix.mechanics import formats, grasp

    assert hf.load_grasp is formats.load_grasp and hf.analyze is grasp.analyze
    assert hf.load_part is part.load_part and hf.part_from_trimesh is part.part_from_trimesh
    assert hf.Material is materials.Material and hf.MATERIALS is materials.MATERIALS
    assert hf.get_material("aluminium") is materials.MATERIALS["aluminium-6061"]
    assert hf.plan is python_api.plan and hf.Plan is python_api.Plan
    assert set(hf.__all__) - {"__version__"} == set(hf._EXPORTS) <= set(dir(hf))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hf.nope  # noqa: B018


def test_analyze_from_the_front_door(block_grasp, tmp_path):
    path = tmp_path / "g.json"
    path.write_text(json.dumps(block_grasp))
    a = hf.analyze(hf.load_grasp(path))
    assert a.stable and a.K.shape == (6, 6)
    np.testing.assert_allclose(a.K, a.K.T, rtol=0, atol=1e-9 * np.abs(a.K).max())


# ------------------------------------------------------------------------- settings (no planning)

def test_lengths_are_converted_from_the_units():
    s = make_settings(tip_radius=5, units="mm", tip_material="steel", length=20,
                      keep_out_boxes=[((0, 0, 0), (1, 2, 3))])
    assert s.tip_radius == pytest.approx(0.005, rel=1e-15)
    assert s.length == pytest.approx(0.020, rel=1e-15)
    assert s.keep_out_boxes == ((((0.0, 0.0, 0.0)), (0.001, 0.002, 0.003)),)
    s_in = make_settings(tip_radius=0.25, units="in", tip_material="steel")
    assert s_in.tip_radius == pytest.approx(0.25 * 0.0254, rel=1e-15)
    assert s.seed == 1 and s.time_limit == 20 and s.contacts == 7   # the documented defaults
    assert s.part_material.name == "aluminium-6061"


def test_the_default_tip_is_hardened_bearing_steel():
    if "bearing-steel" not in hf.MATERIALS:
        pytest.skip("the bearing-steel material arrives with issue 11 (materials); until it is "
                    "merged the default tip cannot be resolved")
    assert make_settings().tip_material.name == "bearing-steel"


def test_unknown_options_are_a_type_error_listing_the_valid_ones():
    with pytest.raises(TypeError, match=r"'tip_radius_mm'.*valid options: .*objective.*planner"):
        make_settings(tip_material="steel", tip_radius_mm=5)
    with pytest.raises(TypeError, match="unexpected"):
        make_settings(tip_material="steel", **{"tip_material ": "x"})


@pytest.mark.parametrize("kwargs, match", [
    (dict(contacts=1), "contacts: a part needs at least 2 contacts to be held"),
    (dict(contacts=7.0), "integer number of contacts"),
    (dict(tip_radius=-1), "tip radius must be a positive length"),
    (dict(objective="stiffness"), "objective must be 'frequency', 'scaled' or 'epsilon'"),
    (dict(model="springs"), "model must be one of hertz, first-order, linear"),
    (dict(planner="annealing"), "unknown planner 'annealing'; known: exhaustive"),
    (dict(seed=-1), "seed must be an integer >= 0"),
    (dict(restarts=0), "restarts must be an integer >= 1"),
    (dict(time_limit=math.inf), "time limit must be a positive number of seconds"),
    (dict(candidates=5), r"candidates must be an integer >= contacts \(7\)"),
    (dict(keep_out_normals=[((0, 0, -1), 30)]), r"keep_out_normals\[0\].*radians"),
])
def test_bad_settings_are_refused_where_they_are_made(kwargs, match):
    with pytest.raises(PlanningError, match=match):
        make_settings(**{"tip_material": "steel", **kwargs})


def test_bad_units_and_materials():
    with pytest.raises(InvalidInput, match="units must be one of um, mm, cm, m, in, got 'furlong'"):
        make_settings(units="furlong", tip_material="steel")
    with pytest.raises(InvalidInput, match="unknown material 'cheese'"):
        make_settings(tip_material="cheese")


# --------------------------------------------------------------------------- meshes in memory

def test_part_from_trimesh_equals_the_file(shaft_stl):
    from_file = load_part(shaft_stl, units="mm")
    mesh = trimesh.load(shaft_stl, process=False)
    before = mesh.vertices.copy()
    mm = part_from_trimesh(mesh, units="mm")
    assert np.array_equal(mesh.vertices, before)                  # the caller's mesh is kept
    assert np.array_equal(mm.mesh.faces, from_file.mesh.faces)
    np.testing.assert_allclose(mm.mesh.vertices, from_file.mesh.vertices, rtol=0, atol=1e-15)
    metres = mesh.copy()
    metres.apply_scale(1e-3)
    m = part_from_trimesh(metres, units="m")
    alu = hf.get_material("aluminium-6061")
    for got, want in zip(m.mass_properties(alu), from_file.mass_properties(alu), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert mm.path == "<Trimesh>"
    metres.metadata["file_name"] = "shaft.stl"                  # a name in the metadata is used
    assert part_from_trimesh(metres, "m").path == "shaft.stl"


def test_part_from_trimesh_refuses_like_load_part():
    open_box = trimesh.creation.box((1, 1, 1))
    open_box.update_faces(np.arange(len(open_box.faces)) < 6)   # three sides of a cube
    with pytest.raises(InvalidPart, match=r"^<Trimesh>: the mesh is not watertight") as e:
        part_from_trimesh(open_box, "m")
    assert "mesh.ply" not in str(e.value) and "hertzfix-" not in str(e.value)
    with pytest.raises(InvalidPart, match="expected a trimesh.Trimesh, got str"):
        part_from_trimesh("part.stl", "mm")
    bad = trimesh.creation.box((1, 1, 1))
    bad.vertices[0] = np.nan
    with pytest.raises(InvalidPart, match="1 vertices have NaN"):
        part_from_trimesh(bad, "m")


@pytest.fixture(scope="module")
def planned(shaft_stl):
    """One plan of the shaft given as a Trimesh in METRES (units="m", tip radius 0.005 m)."""
    mesh = trimesh.load(shaft_stl, process=False)
    mesh.apply_scale(1e-3)
    return mesh, hf.plan(mesh, contacts=7, tip_radius=0.005, units="m", **FAST)


def test_plan_on_a_trimesh(planned):
    mesh, p = planned
    assert isinstance(p, hf.Plan) and p.grasp.m == 7 and p.analysis.stable
    assert p.quality == pytest.approx(p.analysis.natural_frequencies[0], rel=1e-12)
    assert p.quality > 0
    assert all(f.radius == pytest.approx(0.005, rel=1e-15) for f in p.grasp.fingers)
    # the contacts lie on the mesh as given (metres): the units were applied once, not twice
    _, dist, _ = trimesh.proximity.closest_point(mesh, p.grasp.points)
    assert dist.max() < 1e-9
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.quality = 0.0
    d = p.to_dict()
    assert d["format"] == "hertzfix.plan/1" and d["part"]["units"] == "m"
    d["quality"]["value"] = -1.0
    assert p.to_dict()["quality"]["value"] == p.quality          # to_dict gives a copy
    assert p.trace and p.trace == tuple(p.to_dict()["search"]["trace"])
    assert p.checks == p.to_dict().get("verification")


def test_plan_save_writes_the_cli_files_and_reanalyzes(planned, tmp_path):
    _, p = planned
    path = p.save(tmp_path / "plan")
    assert path == tmp_path / "plan" / "plan.json"
    assert sorted(x.name for x in path.parent.iterdir()) == ["convergence.png", "plan.html",
                                                            "plan.json", "plan.png"]
    saved = json.loads(path.read_text())
    assert saved == json.loads(json.dumps(p.to_dict()))
    again = hf.analyze(hf.load_grasp(path), length=p.analysis.length)
    assert np.abs(again.K - p.analysis.K).max() <= 1e-12 * np.abs(p.analysis.K).max()
    p.save(tmp_path / "bare", render=False)
    assert [x.name for x in (tmp_path / "bare").iterdir()] == ["plan.json"]
