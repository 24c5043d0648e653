"""Issue 14, item 5: the small things users tripped over, each pinned by a test."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import build_parser, main, plan_settings
from hertzfix.errors import InvalidGrasp, PlanningError
from hertzfix.formats import grasp_from_dict, load_grasp
from hertzfix.grasp import analyze
from hertzfix.part import Candidates, keep_out_normal

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------ the part's material nested under "material"

def test_part_material_nested_under_material_is_accepted(block_grasp):
    named = analyze(grasp_from_dict(block_grasp))
    block_grasp["part"] = {"material": "aluminium-6061"}                  # the name, nested
    assert grasp_from_dict(block_grasp).part_material.name == "aluminium-6061"
    # the finger's form: an object with E and nu under "material" (6061-T6: 68.9 GPa, 0.33)
    block_grasp["part"] = {"material": {"E": 68.9e9, "nu": 0.33}}
    g = grasp_from_dict(block_grasp)
    assert (g.part_material.E, g.part_material.nu) == (68.9e9, 0.33)
    # K depends on the materials only through E and ν: the same numbers as the named material
    K = analyze(g).K
    assert np.abs(K - named.K).max() <= 1e-12 * np.abs(named.K).max()


def test_a_bad_nested_part_material_names_the_field(block_grasp):
    block_grasp["part"] = {"material": {"E": 68.9e9}}
    with pytest.raises(InvalidGrasp, match=r"^part\.material: .*missing nu"):
        grasp_from_dict(block_grasp)
    block_grasp["part"] = {"material": "cheese"}
    with pytest.raises(InvalidGrasp, match=r"^part\.material: unknown material 'cheese'"):
        grasp_from_dict(block_grasp)


# ---------------------------------------------------- an integer too large for a float

@pytest.mark.parametrize("edit, field", [
    (lambda d: d["contacts"][0]["point"].__setitem__(0, 10**400), r"contact 0: point\[0\]"),
    (lambda d: d["contacts"][2].__setitem__("force", 10**309), "contact 2: force"),
    (lambda d: d["mass_properties"].__setitem__("mass", -(10**400)), r"mass_properties\.mass"),
    (lambda d: d.__setitem__("part", {"E": 10**400, "nu": 0.3}), r"part\.E"),
])
def test_a_huge_json_integer_is_one_line_naming_the_field(block_grasp, tmp_path, capsys, edit,
                                                          field):
    for c in block_grasp["contacts"]:           # force instead of overlap, so "force" can be set
        c.pop("overlap", None)
        c["force"] = 10.0
    edit(block_grasp)
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(block_grasp))    # Python writes the integer digit for digit
    with pytest.raises(InvalidGrasp, match=f"{re.escape(str(path))}: {field} .*float range"):
        load_grasp(path)
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and "float range" in err


def test_integers_within_the_float_range_still_load(block_grasp):
    block_grasp["contacts"][0]["point"] = [int(v * 0) for v in block_grasp["contacts"][0]["point"]]
    assert grasp_from_dict(block_grasp).points[0].tolist() == [0.0, 0.0, 0.0]


# ------------------------------------------------------------ equality must not raise

def test_grasp_finger_and_mass_properties_compare_without_raising(block_grasp):
    a, b = grasp_from_dict(block_grasp), grasp_from_dict(block_grasp)
    assert (a == a) and not (a == b) and (a != b)          # identity: arrays are not compared
    assert a.mass_properties == a.mass_properties and a.mass_properties != b.mass_properties
    assert a.fingers[0] == a.fingers[0] and a.fingers[0] != b.fingers[0]
    assert len({a, b, a.fingers[0], a.mass_properties}) == 4   # hashable


# --------------------------------------------------- --contacts below 7 refused at parsing

def test_contacts_below_seven_are_refused_by_the_parser(tmp_path, capsys):
    out = tmp_path / "out"
    part = ROOT / "examples" / "parts" / "shaft_flat.stl"
    assert main(["plan", str(part), "--contacts", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "argument --contacts: a part held by frictionless contacts needs at least 7" in err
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


# ---------------------------------- keep-out normal: degrees on the CLI, radians in the core

def test_keep_out_angle_is_degrees_on_the_cli_and_radians_in_the_core():
    s = _settings("--keep-out-normal", "0,0,-1,45", "--keep-out-normal", "1,0,0")
    (d1, a1), (d2, a2) = s.keep_out_normals
    assert d1 == (0.0, 0.0, -1.0) and a1 == pytest.approx(math.pi / 4, rel=1e-15)
    assert a2 == pytest.approx(math.radians(30), rel=1e-15)      # the documented default
    assert s.to_dict()["keep_out_normals"][0][1] == pytest.approx(math.pi / 4)


def test_keep_out_normal_takes_radians():
    # outward normals at 0°, 29°, 31° and 90° from +z (candidate normals point INTO the part)
    angles = np.radians([0.0, 29.0, 31.0, 90.0])
    out = np.stack([np.sin(angles), np.zeros(4), np.cos(angles)], axis=1)
    n = len(out)
    c = Candidates(points=np.zeros((n, 3)), normals=-out, k1=np.zeros(n), k2=np.zeros(n),
                   d1=np.tile([0.0, 1, 0], (n, 1)), d2=np.tile([0.0, 1, 0], (n, 1)),
                   face=np.zeros(n, int), edge_distance=np.full(n, np.inf),
                   region=np.zeros(n, int), flat=np.ones(n, bool))
    assert keep_out_normal(c, (0, 0, 2), math.radians(30)).tolist() == [True, True, False, False]


@pytest.mark.parametrize("angle", ["0", "-5", "181"])
def test_keep_out_angle_out_of_range_is_refused(angle, tmp_path, capsys):
    part = ROOT / "examples" / "parts" / "shaft_flat.stl"
    code = main(["plan", str(part), "--keep-out-normal", f"0,0,1,{angle}", "--out",
                 str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--keep-out-normal: ANGLE must be in (0, 180] degrees" in err
# ------------------------------------------------- nothing points outside the repository

def test_readme_and_docs_point_inside_the_repository():
    texts = {p: p.read_text(encoding="utf-8") for p in [ROOT / "README.md",
                                                        *sorted((ROOT / "docs").glob("*.md"))]}
    assert len(texts) >= 4          # README + theory, formats, guide
    for path, text in texts.items():
        assert "../shared" not in text and "FORMULAS.md" not in text, path
    readme = texts[ROOT / "README.md"]
    for doc in ("docs/theory.md", "docs/formats.md", "docs/guide.md"):
        assert doc in readme and (ROOT / doc).exists()
    for path, text in texts.items():                         # every relative link resolves
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text):
            assert (path.parent / target).exists(), f"{path.name}: broken link {target}"


def test_every_cited_section_exists_in_the_theory():
    """Docstrings cite "docs/theory.md §N" (or, until they are all updated, "docs/theory.md §N" with
    the same numbers): each cited section must be a heading of docs/theory.md."""
    theory = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    sections = set(re.findall(r"^#+ §(\d+[a-z]?)\b", theory, flags=re.M))
    cited = {}
    for path in [*(ROOT / "src").rglob("*.py"), *(ROOT / "planners").rglob("*.py")]:
        for sec in re.findall(r"(?:docs/theory\.md|FORMULAS(?:\.md)?)\s*§\s*(\d+[a-z]?)",
                              path.read_text(encoding="utf-8")):
            cited.setdefault(sec, path.name)
    assert cited, "no citation found: the pattern is wrong"
    missing = {s: f for s, f in cited.items() if s not in sections}
    assert not missing, f"sections cited but not in docs/theory.md: {missing}"
    assert {str(i) for i in range(1, 14)} | {"6b"} <= sections


# ------------------------------------------------ a Grasp built in Python is checked at once

def _grasp_fields(block_grasp):
    g = grasp_from_dict(block_grasp)
    return {f: getattr(g, f) for f in ("points", "normals", "part_curvatures", "part_directions",
                                       "fingers", "part_material", "overlaps", "forces",
                                       "origin", "mass_properties")}


@pytest.mark.parametrize("change, match", [
    (lambda f: f.update(points=f["points"][:, :2]), r"grasp\.points must have shape"),
    (lambda f: f.update(normals=f["normals"][:-1]), r"grasp\.normals must have shape \(12, 3\)"),
    (lambda f: f.update(forces=np.ones(3)), r"grasp\.forces must have shape \(12,\) for m = 12"),
    (lambda f: f["points"].__setitem__((2, 1), np.nan), r"grasp\.points must be finite"),
    (lambda f: f.update(normals=2 * f["normals"]), "contact 0: normal must be a unit 3-vector"),
    (lambda f: f.update(fingers=f["fingers"][:2]), "grasp.fingers must be 12 Finger objects"),
    (lambda f: f.update(part_material="steel"), "grasp.part_material must be a Material"),
])
def test_a_grasp_built_in_python_is_validated_where_it_is_made(block_grasp, change, match):
    from hertzfix.grasp import Grasp

    fields = _grasp_fields(block_grasp)
    assert len(fields["points"]) == 12                  # block_321: 12 contacts
    Grasp(**fields)                                     # the file's grasp is fine
    fields["points"] = fields["points"].copy()
    change(fields)
    with pytest.raises(InvalidGrasp, match=match):
        Grasp(**fields)
