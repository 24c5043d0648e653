"""The catalogue of standard fixture elements (hertzfix.mechanics.catalogue, issue 29 item 3)."""

from __future__ import annotations

import copy
import fnmatch
import json
import math
from pathlib import Path

import pytest

from hertzfix.errors import InvalidInput
from hertzfix.mechanics import catalogue as cat
from hertzfix.mechanics.formats import grasp_from_dict

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src/hertzfix/mechanics/data/fixture_catalogue.json"


def _raw():
    return json.loads(DATA.read_text(encoding="utf-8"))


def test_packaged_catalogue_loads_with_realistic_ranges():
    c = cat.load_catalogue()
    assert c is cat.load_catalogue()          # read once
    assert "not" in c.source.lower() and "data sheet" in c.source
    buttons = [e for e in c.elements.values() if e.kind == "rest_button"]
    clamps = [e for e in c.elements.values() if e.kind == "clamp"]
    flat = [e for e in buttons if e.face == "flat"]
    crowned = [e for e in buttons if e.face == "crowned"]
    assert len(flat) >= 5 and len(crowned) >= 5
    assert {e.type for e in clamps} == {"swing", "toggle", "hydraulic", "screw"}
    for e in buttons:
        assert 6e-3 <= e.diameter <= 25e-3, e.name
        assert e.material.yield_strength > 1e9, e.name            # hardened
        assert e.hardness_hrc is not None and 55 <= e.hardness_hrc <= 65, e.name
    for e in crowned:
        assert 10e-3 <= e.crown_radius <= 50e-3, e.name
    for e in flat:
        assert 0 < e.edge_radius < e.diameter / 2, e.name
    for e in clamps:
        assert 1e3 <= e.max_force <= 20e3, e.name
        assert e.actuator_stiffness >= 0
        assert not (e.locked and e.actuator_stiffness > 0)
    assert any(e.locked for e in clamps) and any(not e.locked for e in clamps)
    # the numbers the notes derive: the closed hydraulic circuit A² K / V, the air column A² p / V
    closed = c.elements["swing-clamp-hydraulic-closed-10kn"]
    A = math.pi * 0.025 ** 2 / 4
    assert closed.actuator_stiffness == pytest.approx(A ** 2 * 1.5e9 / 5e-6, rel=0.05)
    air = c.elements["swing-clamp-pneumatic-1kn"]
    A = math.pi * 0.050 ** 2 / 4
    assert air.actuator_stiffness == pytest.approx(A ** 2 * 6e5 / 5e-5, rel=0.05)
    assert 6e5 * A >= air.max_force                     # the bore pushes its rated force


def test_catalogue_is_package_data():
    import tomllib

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    globs = conf["tool"]["setuptools"]["package-data"]["hertzfix.mechanics"]
    assert any(fnmatch.fnmatch("data/fixture_catalogue.json", g) for g in globs)


def test_element_lookup_and_near_names():
    e = cat.element("Swing-Clamp-Hydraulic-5kN")
    assert e.name == "swing-clamp-hydraulic-5kn" and e.role == "clamp"
    assert e.max_force == 5e3 and e.actuator_stiffness == 0 and not e.locked
    with pytest.raises(InvalidInput) as exc:
        cat.element("swing-clamp-hydraulic-6kn")
    msg = str(exc.value)
    assert "\n" not in msg and "swing-clamp-hydraulic-6kn" in msg
    assert "nearest: swing-clamp-hydraulic-5kn" in msg
    with pytest.raises(InvalidInput, match="known: rest-button-flat-6"):
        cat.element("zzzz")


def test_resolve_finger_flat_and_crowned():
    f = cat.resolve_finger({"element": "rest-button-flat-12"})
    assert f["shape"] == "flat" and f["radius"] == pytest.approx(6e-3)
    assert f["edge_radius"] == pytest.approx(1e-3)
    assert f["material"]["yield_strength"] == pytest.approx(1.8e9)
    g = cat.resolve_finger({"element": "rest-button-crowned-16-r25"})
    assert g == {"shape": "sphere", "radius": pytest.approx(25e-3),
                 "material": {"E": 210e9, "nu": 0.3, "density": 7850.0,
                              "yield_strength": 1.8e9}}
    with pytest.raises(InvalidInput, match="contact 2: finger: a catalogue element takes no "
                       "other field, got 'radius'"):
        cat.resolve_finger({"element": "rest-button-flat-12", "radius": 1}, "contact 2: finger")
    with pytest.raises(InvalidInput, match="contact 2: finger: unknown fixture element"):
        cat.resolve_finger({"element": "rest-button-flat-13"}, "contact 2: finger")


def _contact(finger, **kw):
    c = {"point": [0, 0, 0], "normal": [0, 0, 1],
         "part_curvature": {"principal": [0, 0]}, "finger": finger}
    c.update(kw)
    return c


def test_resolve_contact_roles_and_clamp_fields():
    c = _contact({"element": "toggle-clamp-vertical-1.5kn"}, force=1000.0)
    r = cat.resolve_contact(c, "contact 0")
    assert r["role"] == "clamp" and r["locked"] is True and r["actuator_stiffness"] == 0
    assert r["finger"]["shape"] == "sphere" and r["finger"]["radius"] == pytest.approx(0.02)
    assert c["finger"] == {"element": "toggle-clamp-vertical-1.5kn"}       # input unchanged
    own = cat.resolve_contact(_contact({"element": "swing-clamp-hydraulic-closed-10kn"},
                                       actuator_stiffness=1e6), "contact 0")
    assert own["actuator_stiffness"] == 1e6 and own["locked"] is False
    assert cat.resolve_contact(_contact({"element": "rest-button-flat-6"}))["role"] == "locator"
    with pytest.raises(InvalidInput, match="contact 1: force 1600 N is above the maximum of "
                       "'toggle-clamp-vertical-1.5kn', 1500 N"):
        cat.resolve_contact(_contact({"element": "toggle-clamp-vertical-1.5kn"}, force=1600.0),
                            "contact 1")
    with pytest.raises(InvalidInput, match="contact 1: 'rest-button-flat-6' is a rest button"):
        cat.resolve_contact(_contact({"element": "rest-button-flat-6"}, role="clamp"),
                            "contact 1")
    plain = _contact({"shape": "sphere", "radius": 0.005, "material": "bearing-steel"})
    assert cat.resolve_contact(plain) is plain
    assert cat.element_max_force(plain) == math.inf
    assert cat.element_max_force(c) == 1.5e3


def test_resolved_crowned_button_reads_as_a_grasp():
    contacts = [cat.resolve_contact(_contact({"element": "rest-button-crowned-10-r16"},
                                             force=100.0), "contact 0")]
    g = grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                         "contacts": contacts})
    f = g.fingers[0]
    assert f.shape == "sphere" and f.radius == pytest.approx(16e-3)
    assert f.material.yield_strength == pytest.approx(1.8e9)
    assert f.material.E == pytest.approx(210e9)


BROKEN = [
    (lambda d: d.update(format="x"), "'format' must be \"hertzfix.catalogue/1\""),
    (lambda d: d.pop("source"), "'source' must say where the numbers come from"),
    (lambda d: d["elements"][0].pop("diameter"), "element 'rest-button-flat-6': missing field "
     "'diameter'"),
    (lambda d: d["elements"][0].update(diameter=-1), "element 'rest-button-flat-6': diameter "
     "must be a number in"),
    (lambda d: d["elements"][0].update(kind="button"), "element 'rest-button-flat-6': kind must "
     "be one of rest_button, clamp"),
    (lambda d: d["elements"][1].update(name="rest-button-flat-6"), "element "
     "'rest-button-flat-6': the name is used by another element"),
    (lambda d: d["elements"][7].update(crown_radius=0.002), "crown_radius 0.002 m must be at "
     "least the head's radius 0.003 m"),
    (lambda d: d["elements"][0].update(max_force=100.0), "'max_force' is a clamp's field"),
    (lambda d: d["elements"][0].update(material="unobtainium"), "element 'rest-button-flat-6': "
     "material: unknown material"),
    (lambda d: d["elements"][0].update(material="steel") or d["elements"][0].update(
        material={"E": 2e11, "nu": 0.3}), "has no yield strength"),
    (lambda d: d["materials"]["case-hardened-steel"].pop("yield_strength"),
     "material 'case-hardened-steel': missing field 'yield_strength'"),
    (lambda d: d["elements"][-1].pop("max_force"), "element 'screw-clamp-m16': missing field "
     "'max_force'"),
    (lambda d: d["elements"][-1].update(actuator_stiffness=1e6), "element 'screw-clamp-m16': "
     "a locked clamp has no actuator_stiffness"),
    (lambda d: d["elements"][-1].update(type="vise"), "type must be one of swing, toggle"),
    (lambda d: d["elements"][-1].update(colour="red"), "unknown field 'colour'"),
]


@pytest.mark.parametrize("edit, message", BROKEN)
def test_broken_copy_is_refused_naming_the_element(tmp_path, edit, message):
    data = _raw()
    broken = copy.deepcopy(data)
    edit(broken)
    path = tmp_path / "cat.json"
    path.write_text(json.dumps(broken), encoding="utf-8")
    with pytest.raises(InvalidInput) as exc:
        cat.load_catalogue(path)
    msg = str(exc.value)
    assert message in msg and "\n" not in msg and str(path) in msg
    # the unbroken copy loads, so the edit is what was refused
    path.write_text(json.dumps(data), encoding="utf-8")
    assert len(cat.load_catalogue(path).elements) == len(data["elements"])


def test_unreadable_files(tmp_path):
    with pytest.raises(InvalidInput, match="no such file"):
        cat.load_catalogue(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    with pytest.raises(InvalidInput, match="not valid JSON"):
        cat.load_catalogue(bad)


def test_resolved_flat_button_and_clamp_read_as_a_grasp():
    contacts = [cat.resolve_contact(_contact({"element": "rest-button-flat-16"}, force=50.0),
                                    "contact 0"),
                cat.resolve_contact(_contact({"element": "swing-clamp-pneumatic-1kn"},
                                             point=[0, 0, 0.01], normal=[0, 0, -1],
                                             force=800.0), "contact 1")]
    g = grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                         "contacts": contacts})
    assert g.fingers[0].shape == "flat" and g.fingers[0].radius == pytest.approx(8e-3)
    assert g.fingers[0].edge_radius == pytest.approx(1e-3)
    assert g.fingers[1].shape == "flat" and g.fingers[1].radius == pytest.approx(6e-3)
    assert g.role.tolist() == ["locator", "clamp"]
    assert g.actuator_stiffness.tolist() == [0.0, 4.6e4] and g.locked.tolist() == [False, False]


def test_element_errors_in_a_grasp_are_invalid_grasp():
    from hertzfix.errors import InvalidGrasp

    with pytest.raises(InvalidGrasp, match="contact 4: finger: unknown fixture element"):
        cat.resolve_contact(_contact({"element": "rest-button-flat-13"}), "contact 4")
    with pytest.raises(InvalidGrasp, match="contact 4: finger must be an object"):
        cat.resolve_finger("rest-button-flat-12", "contact 4: finger")


def test_a_grasp_file_names_its_fingers_by_catalogue_element():
    """The grasp reader resolves {"element": name}: the crowned D12 R20 button becomes a sphere
    of radius 20 mm in the catalogue's hardened steel, a swing clamp a clamp with the element's
    actuation; an unknown name is refused naming the contact and the nearest names."""
    from hertzfix.errors import InvalidGrasp
    from hertzfix.mechanics.catalogue import element
    from hertzfix.mechanics.formats import grasp_from_dict

    flat = {"principal": [0.0, 0.0], "directions": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]}
    button = {"point": [0.0, 0.0, -0.01], "normal": [0.0, 0.0, 1.0], "part_curvature": flat,
              "finger": {"element": "rest-button-crowned-12-r20"}, "force": 50.0}
    clamp = {"point": [0.0, 0.0, 0.01], "normal": [0.0, 0.0, -1.0], "part_curvature": flat,
             "finger": {"element": "swing-clamp-hydraulic-5kn"}, "force": 50.0}
    g = grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                         "contacts": [button, clamp]})
    e = element("rest-button-crowned-12-r20")
    assert g.fingers[0].shape == "sphere"
    assert g.fingers[0].radius == pytest.approx(e.finger_dict()["radius"], rel=1e-15)
    assert g.fingers[0].radius == pytest.approx(0.020, rel=1e-12)
    assert list(g.role) == ["locator", "clamp"]
    bad = dict(button, finger={"element": "rest-button-crowned-12-r21"})
    with pytest.raises(InvalidGrasp, match=r"contact 0.*rest-button-crowned-12-r20"):
        grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                         "contacts": [bad, clamp]})


def test_example_block_is_a_3_2_1_of_catalogue_elements():
    """examples/grasps/block_catalogue_clamped.json (README): six flat D16 buttons, a pneumatic
    swing clamp on its air spring and two hydraulic edge clamps, resolved from the catalogue."""
    import json
    import pathlib

    from hertzfix.mechanics.catalogue import element_max_force, resolve_contact

    path = pathlib.Path(__file__).parents[1] / "examples" / "grasps" / \
        "block_catalogue_clamped.json"
    contacts = json.loads(path.read_text(encoding="utf-8"))["contacts"]
    resolved = [resolve_contact(c) for c in contacts]
    assert [c["role"] for c in resolved] == ["locator"] * 6 + ["clamp"] * 3
    assert all(c["finger"]["shape"] == "flat" for c in resolved)
    assert [c["finger"]["radius"] for c in resolved[:6]] == [0.008] * 6
    assert [element_max_force(c) for c in contacts] == [math.inf] * 6 + [1000.0, 3000.0, 3000.0]
    assert resolved[6]["actuator_stiffness"] == 46000.0
    assert [resolved[i]["actuator_stiffness"] for i in (7, 8)] == [0.0, 0.0]
