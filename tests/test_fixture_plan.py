"""Planning a fixture (issue 29 items 5–6, planners/fixture.py, docs/theory.md §26): the L-bracket
under a 6 mm drill and side milling, planned, verified and re-analyzed from plan.json; 3-2-1 on
a plain box with the least clamp forces least; a load no fixture of the chosen faces holds,
refused naming the case; the layout rules against brute force."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hertzfix.app.cli import main
from hertzfix.errors import PlanningError
from hertzfix.geometry.part import load_part
from hertzfix.materials import parse_material
from hertzfix.mechanics.formats import grasp_to_dict
from hertzfix.mechanics.loads import loads_from_dict
from hertzfix.planners.fixture import (
    FixtureSettings,
    best_pairs,
    best_triangles,
    locating_rss,
    plan_fixture,
    verify_fixture,
)

ROOT = Path(__file__).resolve().parents[1]
BRACKET = ROOT / "examples" / "parts" / "l_bracket.stl"
MACHINING = ROOT / "examples" / "loads" / "l_bracket_machining.json"
MARGIN = 1.5
MULTS = ("lift_off_multiplier", "stress_multiplier", "slip_multiplier")


@pytest.fixture(scope="module")
def bracket_plan(tmp_path_factory):
    """The README's command: the L-bracket fixture for the drill and the side milling."""
    out = tmp_path_factory.mktemp("fixture") / "plan"
    code = main(["plan", str(BRACKET), "--locators", "6", "--clamps", "2", "--loads",
                 str(MACHINING), "--load-margin", str(MARGIN), "--out", str(out), "--quiet"])
    assert code == 0
    return out, json.loads((out / "plan.json").read_text())


def test_bracket_fixture_holds_both_loads(bracket_plan):
    out, plan = bracket_plan
    assert {p.name for p in out.iterdir()} == {"plan.json", "plan.png", "plan.html"}
    fx = plan["fixture"]
    roles = [r["role"] for r in fx["bill_of_materials"]]
    assert roles == ["locator"] * 6 + ["clamp"] * 2
    assert [c.get("role", "locator") for c in plan["grasp"]["contacts"]] == roles
    cases = {c["name"]: c for c in fx["verification"]["cases"]}
    assert set(cases) == {"drill_6mm", "side_mill"}
    for c in cases.values():
        assert c["holds"] and c["verified"]
        assert c["lifted_off"] == [] and c["slipping"] == []
        for k in MULTS:              # None: not reached below the search's bound
            assert c[k] is None or c[k] >= MARGIN * (1 - 1e-4), (c["name"], k, c[k])
    # the faces: the base's bottom (z = 0), the upright's back (y = 0) and the end x = 0 that
    # side milling (-x) presses the part onto; the clamps press down on the base and on the
    # upright's front
    bom = fx["bill_of_materials"]
    P = np.array([r["position"] for r in bom])
    n = np.array([r["approach"] for r in bom])
    assert np.allclose(n[:3], [0, 0, 1]) and np.allclose(P[:3, 2], 0, atol=1e-12)
    assert np.allclose(n[3:5], [0, 1, 0]) and np.allclose(P[3:5, 1], 0, atol=1e-12)
    assert np.allclose(n[5], [1, 0, 0]) and abs(P[5, 0]) < 1e-12
    assert np.allclose(n[6], [0, 0, -1]) and np.allclose(n[7], [0, -1, 0])
    # every element on the part's surface, flat buttons, each clamp within its maximum
    mesh = load_part(BRACKET, "mm").mesh
    _, dist, _ = mesh.nearest.on_surface(P)
    assert np.max(dist) < 1e-9
    for r, c in zip(bom, plan["grasp"]["contacts"], strict=True):
        assert c["finger"]["shape"] in ("flat", "sphere") and c["element"] == r["element"]
        if r["role"] == "clamp":
            assert 0 < r["clamp_force"] <= r["max_force"]
            assert c["force"] == pytest.approx(r["clamp_force"], rel=1e-12)
        else:
            assert r["element"].startswith("rest-button-flat-")
    # the primary clamp's line of action inside the three primary locators' triangle
    tri = P[:3, :2]
    lam = np.linalg.solve(np.vstack([tri.T, np.ones(3)]), np.append(P[6, :2], 1.0))
    assert np.all(lam > 0)


def test_bracket_reanalyzed_from_plan_json(bracket_plan, tmp_path):
    out, plan = bracket_plan
    js = tmp_path / "analysis.json"
    assert main(["analyze", str(out / "plan.json"), "--loads", str(MACHINING),
                 "--json", str(js)]) == 0
    again = {c["name"]: c for c in json.loads(js.read_text())["loads"]}
    for c in plan["fixture"]["verification"]["cases"]:
        a = again[c["name"]]
        assert a["holds"] is True
        for k in MULTS:
            if c[k] is None:
                assert a[k] is None
            else:
                assert a[k] == pytest.approx(c[k], rel=1e-6), (c["name"], k)
    # plan.json's own analysis.loads is the same analysis
    mine = {c["name"]: c for c in plan["analysis"]["loads"]}
    for name, a in again.items():
        for k in MULTS:
            assert (a[k] is None) == (mine[name][k] is None)
            if a[k] is not None:
                assert a[k] == pytest.approx(mine[name][k], rel=1e-6)


def _box(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(40.0, 30.0, 20.0)).export(path)
    return load_part(path, "mm")


TWIST = {"format": "hertzfix.loads/1",
         "cases": [{"name": "twist", "force": [0, 0, 0], "point": [0, 0, 0],
                    "torque": [0, 0, 5.0]}]}


def test_box_321_and_least_forces(tmp_path):
    part = _box(tmp_path)
    loads = loads_from_dict(TWIST)
    s = FixtureSettings(part_material=parse_material("aluminium-6061"), load_margin=MARGIN,
                        clamp_element="hydraulic-edge-clamp-3kn")
    plan = plan_fixture(part, loads, s)
    g = plan.grasp
    n = g.normals
    # 3 on one face, 2 on a perpendicular face, 1 on the third; clamps opposite the first two
    assert plan.group == ["primary"] * 3 + ["secondary"] * 2 + ["tertiary"] + \
        ["primary", "secondary"]
    assert len(set(plan.faces[:3])) == 1 and len(set(plan.faces[3:5])) == 1
    assert len({plan.faces[0], plan.faces[3], plan.faces[5]}) == 3
    assert np.allclose(n[1:3], n[0]) and np.allclose(n[4], n[3])
    assert abs(n[0] @ n[3]) < 1e-12 and abs(n[0] @ n[5]) < 1e-12 and abs(n[3] @ n[5]) < 1e-12
    assert np.allclose(n[6], -n[0]) and np.allclose(n[7], -n[3])
    assert list(g.role) == ["locator"] * 6 + ["clamp"] * 2
    # the least forces of the program (default reserve), verified by the nonlinear analysis
    assert plan.holding.floor == 1.0
    (c,) = plan.checks
    assert c["verified"] and c["least_multiplier"] >= MARGIN * (1 - 1e-4)
    # ... and least: 0.9x the forces (clamps and preload scaled) no longer hold the margin
    weaker = g.with_forces(0.9 * g.forces, 0.9 * g.tangential_forces)
    v = verify_fixture(grasp_to_dict(weaker), loads, MARGIN)
    assert not v["verified"]
    assert v["cases"][0]["least_multiplier"] < MARGIN
    assert "case 'twist'" in v["failed"]


def test_load_no_fixture_holds_is_refused(tmp_path, capsys):
    part = _box(tmp_path)
    loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "seat", "force": [0, 0, -50.0], "point": [0, 0, 0]},
        {"name": "tear_off", "force": [0, 0, 2.0e5], "point": [0, 0, 0]}]})
    s = FixtureSettings(part_material=parse_material("aluminium-6061"))
    with pytest.raises(PlanningError) as exc:
        plan_fixture(part, loads, s)
    msg = str(exc.value)
    assert "case 'tear_off'" in msg and "\n" not in msg
    # the command: one error line, no traceback, no plan folder
    (tmp_path / "l.json").write_text(json.dumps({"format": "hertzfix.loads/1",
                                                 "cases": [{"name": "tear_off",
                                                            "force": [0, 0, 2.0e5],
                                                            "point": [0, 0, 0]},
                                                           {"name": "seat",
                                                            "force": [0, 0, -50.0],
                                                            "point": [0, 0, 0]}]}))
    code = main(["plan", str(tmp_path / "box.stl"), "--locators", "6", "--loads",
                 str(tmp_path / "l.json"), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code != 0 and not (tmp_path / "out").exists()
    assert err.count("\n") == 1 and "case 'tear_off'" in err and "Traceback" not in err


def test_unsupported_counts_refused(capsys, tmp_path):
    code = main(["plan", str(BRACKET), "--locators", "7", "--loads", str(MACHINING), "--out",
                 str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code != 0 and "--locators 7" in err and err.count("\n") == 1
    code = main(["plan", str(BRACKET), "--locators", "6", "--out", str(tmp_path / "o"),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code != 0 and "--loads" in err


def test_layout_rules_against_brute_force():
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(0, 0.08, 60), rng.uniform(0, 0.05, 60), np.zeros(60)])
    tri, area = best_triangles(P, np.array([0, 0, 1.0]))
    brute = max(0.5 * abs(np.cross(P[j] - P[i], P[k] - P[i])[2])
                for i, j, k in itertools.combinations(range(60), 3))
    assert area[0] == pytest.approx(brute, rel=1e-12)
    assert np.all(area >= 0.8 * brute * (1 - 1e-12))
    t = np.array([1.0, 0, 0])
    pairs, spread = best_pairs(P, t)
    assert spread[0] == pytest.approx(np.ptp(P[:, 0]), rel=1e-12)
    assert np.all(spread >= 0.8 * spread[0] * (1 - 1e-12))


def test_locating_rss_against_moved_locators():
    """(26.1) against the pose solved from the displaced locators' contact conditions, one
    locator at a time (the RSS adds their squares)."""
    n = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0.0]])
    r = np.array([[-0.015, -0.01, -0.01], [0.015, -0.01, -0.01], [0.0, 0.012, -0.01],
                  [-0.015, -0.015, 0.0], [0.015, -0.015, 0.0], [-0.02, 0.0, 0.0]])
    x = np.array([0.03, 0.02, 0.01])
    eps = 1e-6
    sq = 0.0
    for i in range(6):
        # the part's small motion (t, θ) that keeps every locator touching: n_j · u(r_j) = ε δ_ij
        A = np.array([np.concatenate([n[j], np.cross(r[j], n[j])]) for j in range(6)])
        q = np.linalg.lstsq(A, eps * np.eye(6)[i], rcond=None)[0]
        u = q[:3] + np.cross(q[3:], x)
        sq += u @ u
    got = locating_rss(n, r, np.zeros(3), x[None])
    assert got == pytest.approx(np.sqrt(sq), rel=1e-10)
    # six locators on two faces only do not locate the part
    bad = n.copy()
    bad[5] = [0, 1, 0]
    assert locating_rss(bad, r, np.zeros(3), x[None]) == np.inf


def test_python_api_plans_the_same_fixture(bracket_plan, tmp_path):
    import hertzfix as hf

    _, plan = bracket_plan
    got = hf.plan(str(BRACKET), locators=6, clamps=2, loads=str(MACHINING), load_margin=MARGIN,
                  seed=0)                 # the command line's default seed
    assert got.fixture["verification"]["verified"] is True
    mine = got.fixture["bill_of_materials"]
    cli = plan["fixture"]["bill_of_materials"]
    assert [r["element"] for r in mine] == [r["element"] for r in cli]
    assert np.allclose([r["position"] for r in mine], [r["position"] for r in cli], atol=1e-12)
    for a, b in zip(mine, cli, strict=True):
        assert (a["clamp_force"] is None) == (b["clamp_force"] is None)
        if a["clamp_force"] is not None:
            assert a["clamp_force"] == pytest.approx(b["clamp_force"], rel=1e-9)
    path = got.save(tmp_path / "api_plan")
    again = json.loads(path.read_text())
    assert again["fixture"]["bill_of_materials"] == got.to_dict()["fixture"]["bill_of_materials"]


def test_three_clamps_oppose_the_three_groups(tmp_path):
    part = _box(tmp_path)
    s = FixtureSettings(part_material=parse_material("aluminium-6061"), clamps=3,
                        load_margin=MARGIN)
    plan = plan_fixture(part, loads_from_dict(TWIST), s)
    n = plan.grasp.normals
    assert plan.roles == ["locator"] * 6 + ["clamp"] * 3
    assert np.allclose(n[6], -n[0]) and np.allclose(n[7], -n[3]) and np.allclose(n[8], -n[5])
    # the tertiary clamp faces the tertiary locator: the same line of action within the face
    d = plan.grasp.points[8] - plan.grasp.points[5]
    assert np.linalg.norm(d - (d @ n[5]) * n[5]) < 0.01
    assert all(c["verified"] for c in plan.checks)
