"""Materials: the named table, case-insensitive names, custom specs, and E*."""

import pytest

from hertzfix.errors import InvalidMaterial
from hertzfix.materials import MATERIALS, Material, effective_modulus, get_material, parse_material


def test_named_materials_present_and_sane():
    for name in ["steel", "stainless-steel", "aluminium-6061", "titanium-ti6al4v", "brass", "pom"]:
        m = MATERIALS[name]
        assert 1e9 < m.E < 3e11 and 0.2 < m.nu < 0.5
        assert 1000 < m.density < 9000 and 1e7 < m.allowable_stress < 1e9


@pytest.mark.parametrize("name,key", [("Steel", "steel"), ("ALUMINIUM 6061", "aluminium-6061"),
                                      ("aluminum_6061_t6", "aluminium-6061"),
                                      ("Ti-6Al-4V", "titanium-ti6al4v"), ("Delrin", "pom")])
def test_names_case_insensitive(name, key):
    assert get_material(name) is MATERIALS[key]


def test_spec():
    m = parse_material("E=207e9,nu=0.3,density=7850,allowable=140e6")
    assert (m.E, m.nu, m.density, m.allowable_stress) == (207e9, 0.3, 7850, 140e6)
    assert parse_material({"E": 1e9, "nu": 0.4}).E == 1e9


@pytest.mark.parametrize("spec,msg", [("unobtanium", "unknown material"),
                                      ("E=abc,nu=0.3", "E must be a number"),
                                      ("E=207e9", "missing nu"), ("E=207e9,nu=0.7", "nu must be"),
                                      ("E=-1,nu=0.3", "E must be > 0"), ("foo=1", "cannot read")])
def test_bad_specs(spec, msg):
    with pytest.raises(InvalidMaterial, match=msg):
        parse_material(spec)


def test_effective_modulus_paper_value():
    """Same material for both bodies: E* = E / (2(1 − ν²)) (FORMULAS §9)."""
    s = get_material("steel")
    assert effective_modulus(s, s) == pytest.approx(207e9 / (2 * (1 - 0.3**2)), rel=1e-15)
    soft = Material(1e9, 0.5 - 1e-9)
    assert effective_modulus(soft, s) < 1e9 / (1 - 0.25) * 1.0001
