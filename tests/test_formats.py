"""formats/: the hertzfix.grasp/1 format read and written (round trips, one-line errors naming the
field)."""

from __future__ import annotations

import copy
import json
import re

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.errors import InvalidGrasp
from hertzfix.mechanics.formats import grasp_from_dict, grasp_to_dict, load_grasp
from hertzfix.mechanics.grasp import analyze


def test_grasp_round_trip(examples):
    data = examples("shaft_vblock.json")
    g = grasp_from_dict(data)
    g2 = grasp_from_dict(json.loads(json.dumps(grasp_to_dict(g))))
    np.testing.assert_array_equal(analyze(g).K, analyze(g2).K)


def test_cylinder_finger_round_trips_and_refuses_preload_programs(line_grasp):
    d = line_grasp(force=50.0)
    d["contacts"][0]["finger"]["depth_part"] = 0.03
    g = grasp_from_dict(d)
    g2 = grasp_from_dict(copy.deepcopy(grasp_to_dict(g)))
    for k in vars(g.fingers[0]):             # Finger compares by identity (eq=False): by field
        np.testing.assert_equal(getattr(g2.fingers[0], k), getattr(g.fingers[0], k), err_msg=k)
    assert analyze(g2).contacts[0].line["depth_part"] == 0.03
    with pytest.raises(InvalidGrasp, match="contact 0 is a line contact"):
        g.contact_geometry()


def test_same_point_opposite_normals_refused(grasp_of, point_contact):
    g = grasp_of(point_contact(), point_contact(normal=(0, 0, -1)))
    with pytest.raises(InvalidGrasp, match="contacts 0 and 1 are at the same point"):
        grasp_from_dict(g)


def test_zero_preload_refused_with_reason(grasp_of, point_contact):
    with pytest.raises(InvalidGrasp, match="zero stiffness"):
        grasp_from_dict(grasp_of(point_contact(overlap=0.0)))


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


@pytest.mark.parametrize("radius", [1e300, 1e4])
def test_a_finger_radius_beyond_a_kilometre_is_refused_on_one_line(block_grasp, tmp_path, capsys,
                                                                   radius):
    """Found by the fuzz suite: a tip radius of 1e300 m overflowed inside the contact laws and
    ended in a message that printed an array over three lines."""
    block_grasp["contacts"][6]["finger"]["radius"] = radius
    path = tmp_path / "big.json"
    path.write_text(json.dumps(block_grasp))
    with pytest.raises(InvalidGrasp, match=r"contact 6: finger\.radius must be at most 1000 m"):
        load_grasp(path)
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(path) in err


def test_a_contact_law_names_the_bad_entries_on_one_line():
    from hertzfix.contact.point import point_force

    delta = np.full(40, 1e-6)
    delta[[3, 17]] = [np.inf, np.nan]
    with pytest.raises(Exception, match=r"^overlap delta must be finite, got inf at 3, nan at "
                                        r"17 \(of 40 entries\)$") as info:
        point_force(delta, 1.0e10)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("mass, inertia, message", [
    (1e300, None, r"radius of gyration .* is outside \[1e-06, 1000\] m"),
    (0.648, [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 5e-4]], "not a rigid body's"),
])
def test_mass_properties_that_no_body_has_are_refused(block_grasp, tmp_path, capsys, mass,
                                                      inertia, message):
    """Found by make fuzz: a mass of 1e300 kg with the block's inertia gave ℓ = 1e-152 m and a
    scaled K whose eigenvalues did not converge (a LinAlgError traceback)."""
    block_grasp["mass_properties"]["mass"] = mass
    if inertia is not None:
        block_grasp["mass_properties"]["inertia"] = inertia
    path = tmp_path / "mp.json"
    path.write_text(json.dumps(block_grasp))
    with pytest.raises(InvalidGrasp, match=message):
        load_grasp(path)
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "mass_properties" in err


@pytest.mark.parametrize("edit, field", [
    (lambda d: d["mass_properties"].__setitem__("center_of_mass", [1e300, 0, 0]),
     r"mass_properties\.center_of_mass must be within 1000 m"),
    (lambda d: d["contacts"][3].__setitem__("point", [0.0, 2e3, 0.0]),
     r"contact 3: point must be within 1000 m"),
    (lambda d: d.__setitem__("origin", [0.0, 0.0, -5e3]), r"origin must be within 1000 m"),
])
def test_positions_beyond_a_kilometre_are_refused_on_one_line(block_grasp, tmp_path, capsys,
                                                              edit, field):
    """Found by make fuzz: a centre of mass at 1e300 m overflowed the spatial inertia and ended
    in a LinAlgError from the generalized eigenvalues."""
    edit(block_grasp)
    path = tmp_path / "far.json"
    path.write_text(json.dumps(block_grasp))
    with pytest.raises(InvalidGrasp, match=field):
        load_grasp(path)
    assert main(["analyze", str(path)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
