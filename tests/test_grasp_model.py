"""grasp/model.py: a Grasp, its fingers and mass properties built in Python are validated where
they are made."""

from __future__ import annotations

import numpy as np
import pytest

from hertzfix.errors import InvalidGrasp
from hertzfix.mechanics.formats import grasp_from_dict


def test_grasp_finger_and_mass_properties_compare_without_raising(block_grasp):
    a, b = grasp_from_dict(block_grasp), grasp_from_dict(block_grasp)
    assert (a == a) and not (a == b) and (a != b)          # identity: arrays are not compared
    assert a.mass_properties == a.mass_properties and a.mass_properties != b.mass_properties
    assert a.fingers[0] == a.fingers[0] and a.fingers[0] != b.fingers[0]
    assert len({a, b, a.fingers[0], a.mass_properties}) == 4   # hashable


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
    from hertzfix.mechanics.grasp import Grasp

    fields = _grasp_fields(block_grasp)
    assert len(fields["points"]) == 12                  # block_321: 12 contacts
    Grasp(**fields)                                     # the file's grasp is fine
    fields["points"] = fields["points"].copy()
    change(fields)
    with pytest.raises(InvalidGrasp, match=match):
        Grasp(**fields)


def test_effective_moduli_are_the_pairs_e_star(block_grasp):
    """E* of finger i on the part: 1/E* = (1 − ν_A²)/E_A + (1 − ν_B²)/E_B (docs/theory.md §6)."""
    g = grasp_from_dict(block_grasp)
    part = g.part_material
    want = [1.0 / ((1 - f.material.nu**2) / f.material.E + (1 - part.nu**2) / part.E)
            for f in g.fingers]
    np.testing.assert_allclose(g.effective_moduli(), want, rtol=1e-15)
