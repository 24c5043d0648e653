"""`hertzfix plan` end to end: the output folder, one clear line and exit status 2 for every bad
input (with no output written), and the guard against overwriting another part's plan."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import pytest

from hertzfix.app.cli import build_parser, main, plan_settings
from hertzfix.errors import PlanningError

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"
#: Small and quick: 150 candidates, two restarts, a 10 s limit (the search ends well before).
FAST = ["--candidates", "150", "--restarts", "2", "--time-limit", "10", "--quiet"]


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "shaft"
    code = main(["plan", str(PARTS / "shaft_flat.stl"), "--contacts", "7", "--tip-radius", "5",
                 "--units", "mm", "--part-material", "aluminium-6061", "--tip-material",
                 "bearing-steel", "--out", str(out), *FAST])
    return code, out


def test_plan_writes_the_folder(planned):
    code, out = planned
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["convergence.png", "plan.html", "plan.json",
                                                     "plan.png"]
    data = json.loads((out / "plan.json").read_text())
    assert data["format"] == "hertzfix.plan/1"
    assert data["part"]["file"].endswith("shaft_flat.stl")
    assert len(data["grasp"]["contacts"]) == 7
    assert data["quality"]["value"] > 0 and data["analysis"]["stable"] is True
    for name in ("plan.png", "convergence.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_summary_on_stdout(tmp_path, capsys):
    out = tmp_path / "p"
    args = [a for a in FAST if a != "--quiet"]
    assert main(["plan", str(PARTS / "shaft_flat.stl"), "--out", str(out), *args]) == 0
    text = capsys.readouterr().out
    assert "planned 7 contacts on shaft_flat.stl" in text and "wrote" in text


def _bad(tmp_path, capsys, argv):
    out = tmp_path / "out"
    code = main(["plan", *argv, "--out", str(out), *FAST])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) >= 1 and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())
    return lines[-1]


def test_missing_file(tmp_path, capsys):
    line = _bad(tmp_path, capsys, [str(tmp_path / "nope.stl")])
    assert line.startswith("hertzfix: error:") and "nope.stl" in line


def test_garbage_file(tmp_path, capsys):
    path = tmp_path / "junk.stl"
    path.write_bytes(b"this is not a mesh at all, just words" * 10)
    line = _bad(tmp_path, capsys, [str(path)])
    assert "junk.stl" in line


def test_too_few_contacts(tmp_path, capsys):
    # [issue 30] three frictionless contacts on a convex shaft: refused after the search, naming
    # what first order leaves free and the least-held motion (no dimple or groove to hold it)
    line = _bad(tmp_path, capsys, [str(PARTS / "shaft_flat.stl"), "--contacts", "3"])
    assert "no layout of 3 frictionless contacts found holds this part" in line
    assert "of its 6 motions to first order" in line and "--friction" in line


def test_unknown_material(tmp_path, capsys):
    line = _bad(tmp_path, capsys, [str(PARTS / "shaft_flat.stl"), "--part-material", "cheese"])
    assert "cheese" in line


def test_negative_tip_radius(tmp_path, capsys):
    line = _bad(tmp_path, capsys, [str(PARTS / "shaft_flat.stl"), "--tip-radius", "-5"])
    assert "-5" in line


@pytest.mark.parametrize("box", ["1,2,3", "a,b,c,d,e,f", "0,0,0,1,1,nan", "5,5,5,0,0,0"])
def test_bad_keep_out_box(tmp_path, capsys, box):
    line = _bad(tmp_path, capsys, [str(PARTS / "shaft_flat.stl"), "--keep-out-box", box])
    assert "box" in line


def test_another_parts_plan_is_not_overwritten_without_force(planned, tmp_path, capsys):
    _, shaft_out = planned
    out = tmp_path / "folder"
    shutil.copytree(shaft_out, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(out), *FAST])
    err = capsys.readouterr().err
    assert code == 2 and "another part" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # with --force it is replaced by the bracket's plan
    assert main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(out), "--force",
                 *FAST]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["part"]["file"].endswith("l_bracket.stl")


ROOT = Path(__file__).resolve().parents[1]


def test_contacts_below_seven_are_refused_by_the_parser(tmp_path, capsys):
    out = tmp_path / "out"
    part = ROOT / "examples" / "parts" / "shaft_flat.stl"
    assert main(["plan", str(part), "--contacts", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "argument --contacts: a part needs at least 2 contacts to be held" in err
    assert "got 1" in err and "Traceback" not in err and not out.exists()
    assert main(["plan", str(part), "--contacts", "seven", "--out", str(out)]) == 2
    assert "argument --contacts: expected an integer, got 'seven'" in capsys.readouterr().err
    # the same words when the settings are made in Python
    from hertzfix.planners.problem import contacts_problem

    with pytest.raises(PlanningError, match=re.escape(f"contacts: {contacts_problem(1)}")):
        _settings("--contacts", "7", contacts=1)


def _settings(*argv, **changes):
    from dataclasses import replace

    args = build_parser().parse_args(["plan", "p.stl", "--out", "o", *argv])
    return replace(plan_settings(args), **changes)


def test_keep_out_angle_is_degrees_on_the_cli_and_radians_in_the_core():
    s = _settings("--keep-out-normal", "0,0,-1,45", "--keep-out-normal", "1,0,0")
    (d1, a1), (d2, a2) = s.keep_out_normals
    assert d1 == (0.0, 0.0, -1.0) and a1 == pytest.approx(math.pi / 4, rel=1e-15)
    assert a2 == pytest.approx(math.radians(30), rel=1e-15)      # the documented default
    assert s.to_dict()["keep_out_normals"][0][1] == pytest.approx(math.pi / 4)


@pytest.mark.parametrize("angle", ["0", "-5", "181"])
def test_keep_out_angle_out_of_range_is_refused(angle, tmp_path, capsys):
    part = ROOT / "examples" / "parts" / "shaft_flat.stl"
    code = main(["plan", str(part), "--keep-out-normal", f"0,0,1,{angle}", "--out",
                 str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--keep-out-normal: ANGLE must be in (0, 180] degrees" in err


# --- the output folder is complete or untouched (issue 26) ------------------------------------


@pytest.fixture(scope="module")
def shaft_result():
    from hertzfix.materials import get_material
    from hertzfix.planners import PlanSettings
    from hertzfix.planners.api import plan_part

    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), candidates=150, restarts=2,
                     time_limit=10.0)
    return plan_part(PARTS / "shaft_flat.stl", s, cache=None)


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _leftovers(parent: Path, name: str) -> list[str]:
    return [p.name for p in parent.iterdir() if p.name.startswith(f".{name}.")]


def _break_the_pictures(monkeypatch):
    from hertzfix.app import plan_files

    def fail(*args, **kwargs):
        raise RuntimeError("injected: the picture writer failed")
    monkeypatch.setattr(plan_files, "draw_plan_half", fail)


@pytest.mark.parametrize("exchange", [True, False])
def test_a_failure_while_writing_leaves_the_folder_absent_or_as_it_was(shaft_result, tmp_path,
                                                                       monkeypatch, exchange):
    from hertzfix.app import plan_files

    if not exchange:                      # systems without renameat2: two renames
        monkeypatch.setattr(plan_files, "_exchange", lambda a, b: False)
    new = tmp_path / "new"
    with monkeypatch.context() as m:
        _break_the_pictures(m)
        with pytest.raises(RuntimeError, match="injected"):
            plan_files.write_plan(shaft_result, new, jobs=1)
    assert not new.exists() and _leftovers(tmp_path, "new") == []
    old = tmp_path / "old"
    plan_files.write_plan(shaft_result, old, jobs=1, html=False)
    before = _snapshot(old)
    assert sorted(before) == ["convergence.png", "plan.json", "plan.png"]
    with monkeypatch.context() as m:
        _break_the_pictures(m)
        with pytest.raises(RuntimeError, match="injected"):
            plan_files.write_plan(shaft_result, old, jobs=2)
    assert _snapshot(old) == before and _leftovers(tmp_path, "old") == []
    # a success replaces the folder whole and leaves no temporary folder
    plan_files.write_plan(shaft_result, old, jobs=1, render=False)
    assert sorted(_snapshot(old)) == ["plan.json"]      # no stale pictures of the old plan
    assert _leftovers(tmp_path, "old") == [] and sorted(p.name for p in tmp_path.iterdir()) \
        == ["old"]


def test_a_folder_with_files_hertzfix_did_not_write_is_refused_before_planning(tmp_path,
                                                                               capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    code = main(["plan", str(PARTS / "shaft_flat.stl"), "--contacts", "7", "--tip-radius", "5",
                 "--out", str(out), *FAST])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "--out" in err[0] and "notes.txt" in err[0] and "did not write" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_a_plan_replaces_its_own_folder_without_leftovers(planned, tmp_path):
    """Planning again into a folder that holds a plan (of the same part) replaces it whole."""
    _, out = planned
    copy = tmp_path / "again"
    shutil.copytree(out, copy)
    code = main(["plan", str(PARTS / "shaft_flat.stl"), "--contacts", "7", "--tip-radius", "5",
                 "--units", "mm", "--part-material", "aluminium-6061", "--tip-material",
                 "bearing-steel", "--out", str(copy), "--no-html", *FAST])
    assert code == 0
    assert sorted(p.name for p in copy.iterdir()) == ["convergence.png", "plan.json", "plan.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again"]


def test_a_plan_reports_the_ferrari_canny_epsilon_as_analyze_does(planned, tmp_path, capsys):
    """plan.json's analysis carries the ε of its grasp (docs/theory.md §20), the same number a
    re-analysis of the plan file gives; seven frictionless contacts that hold the part are force
    closure, so ε > 0."""
    code, out = planned
    assert code == 0
    eps = json.loads((out / "plan.json").read_text())["analysis"]["epsilon"]
    assert eps["force_closure"] is True and eps["value"] > 0 and eps["edges"] == 8
    again = tmp_path / "a.json"
    assert main(["analyze", str(out / "plan.json"), "--json", str(again)]) == 0
    capsys.readouterr()
    eps2 = json.loads(again.read_text())["epsilon"]
    assert eps2["value"] == pytest.approx(eps["value"], rel=1e-9)
    assert eps2["torque_scale_m"] == pytest.approx(eps["torque_scale_m"], rel=1e-12)
