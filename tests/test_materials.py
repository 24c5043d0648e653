"""Materials: the named table, case-insensitive names, custom specs, and E*."""

import json
import math

import pytest

from hertzfix.errors import InvalidMaterial
from hertzfix.materials import MATERIALS, Material, effective_modulus, get_material, parse_material


def test_named_materials_present_and_sane():
    for name in ["steel", "stainless-steel", "aluminium-6061", "titanium-ti6al4v", "brass", "pom",
                 "steel-1045", "aluminium-7075", "cast-iron", "bearing-steel", "tool-steel",
                 "carbide"]:
        m = MATERIALS[name]
        assert 1e9 < m.E < 7e11 and 0.2 < m.nu < 0.5
        assert 1000 < m.density < 16000 and 5e7 < m.yield_strength < 5e9


@pytest.mark.parametrize("name,key", [("Steel", "steel"), ("ALUMINIUM 6061", "aluminium-6061"),
                                      ("aluminum_6061_t6", "aluminium-6061"),
                                      ("Ti-6Al-4V", "titanium-ti6al4v"), ("Delrin", "pom")])
def test_names_case_insensitive(name, key):
    assert get_material(name) is MATERIALS[key]


def test_spec():
    m = parse_material("E=207e9,nu=0.3,density=7850,yield=355e6")
    assert (m.E, m.nu, m.density, m.yield_strength) == (207e9, 0.3, 7850, 355e6)
    m = parse_material({"E": 2e11, "nu": 0.3, "yield_strength": 2e9})
    assert m.yield_strength == 2e9
    assert parse_material({"E": 1e9, "nu": 0.4}).E == 1e9


@pytest.mark.parametrize("spec,msg", [("unobtanium", "unknown material"),
                                      ("E=abc,nu=0.3", "E must be a number"),
                                      ("E=207e9", "missing nu"), ("E=207e9,nu=0.7", "nu must be"),
                                      ("E=-1,nu=0.3", "E must be > 0"), ("foo=1", "cannot read")])
def test_bad_specs(spec, msg):
    with pytest.raises(InvalidMaterial, match=msg):
        parse_material(spec)


def test_effective_modulus_paper_value():
    """Same material for both bodies: E* = E / (2(1 − ν²)) (docs/theory.md §9)."""
    s = get_material("steel")
    assert effective_modulus(s, s) == pytest.approx(207e9 / (2 * (1 - 0.3**2)), rel=1e-15)
    soft = Material(1e9, 0.5 - 1e-9)
    assert effective_modulus(soft, s) < 1e9 / (1 - 0.25) * 1.0001


@pytest.mark.parametrize("spec", ["E=207e9,nu=0.3,allowable=140e6", {"E": 2e11, "nu": 0.3,
                                  "allowable_stress": 1e8}, "E=2e11,nu=0.3,sigma_a=1e8"])
def test_allowable_refused_with_what_to_give(spec):
    """The first format's allowable stress is refused, naming the replacement."""
    with pytest.raises(InvalidMaterial, match="no longer used: give the material's yield"):
        parse_material(spec)


def test_hardened_tips_and_the_structural_steel():
    """Tips are an order of magnitude stronger than the structural steel named 'steel', and the
    hardened steels' first-yield pressure 1.6 σY lies below ISO 76's static rating 4.2 GPa
    (permanent set 1e-4 D), as it must."""
    s, tip = get_material("steel"), get_material("bearing-steel")
    assert tip.yield_strength > 5 * s.yield_strength
    for name in ("bearing-steel", "tool-steel"):
        p0 = 1.61 * get_material(name).yield_strength      # docs/theory.md §6b, circular
        assert 3.0e9 < p0 < 4.2e9
    assert get_material("52100") is tip and get_material("D2") is MATERIALS["tool-steel"]
    assert get_material("WC-Co") is MATERIALS["carbide"]


@pytest.mark.parametrize("material", [get_material("bearing-steel"),
                                      Material(70e9, 0.33, name="custom"),
                                      Material(70e9, 0.33, 2700.0, 270e6, "custom")])
def test_to_dict_round_trips_through_parse_material(material):
    d = material.to_dict()
    assert json.loads(json.dumps(d)) == d                  # JSON-ready: no NaN written
    back = parse_material(d)
    assert back == material or (back.name == material.name == "custom" and all(
        getattr(back, k) == getattr(material, k) or (
            math.isnan(getattr(back, k)) and math.isnan(getattr(material, k)))
        for k in ("E", "nu", "density", "yield_strength")))
    if material.name != "custom":
        assert d == {"material": material.name}
