"""Numerical edge cases: where the physics is defined the answer is finite and matches a closed
form; where it is not, hertzfix says so."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hertzfix import hertz
from hertzfix.errors import ConformingContact, InfeasiblePreload, InvalidGrasp
from hertzfix.formats import grasp_from_dict
from hertzfix.grasp import analyze
from hertzfix.materials import get_material
from hertzfix.part import load_part, sample_candidates
from hertzfix.preload import stiffest_preload

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"
BLOCK = json.loads((EXAMPLES / "block_321.json").read_text())
STEEL = get_material("steel")
E_STAR = 207e9 / (2 * (1 - 0.09))


def one_contact(principal=(0.0, 0.0), finger=None, overlap=1e-6, point=(0, 0, 0),
                normal=(0, 0, 1)):
    return {"point": list(point), "normal": list(normal),
            "part_curvature": {"principal": list(principal),
                               "directions": [[1, 0, 0], [0, 1, 0]]},
            "finger": finger or {"shape": "sphere", "radius": 0.005, "material": "steel"},
            "overlap": overlap}


def grasp(*contacts):
    return {"format": "hertzfix.grasp/1", "part": {"material": "steel"},
            "contacts": list(contacts)}


def test_nearly_conforming_contact_is_finite_and_circular():
    """A tip just smaller than a concave spherical seat: r_rel = 1/(1/(R(1−ε)) − 1/R) ≈ R/ε,
    circular contact, F = (4/3) E* sqrt(r_rel) δ^{3/2} exactly."""
    R, eps, delta = 0.01, 1e-6, 1e-9
    r = R * (1 - eps)
    g = grasp(one_contact(principal=(-1 / R, -1 / R), overlap=delta,
                          finger={"shape": "sphere", "radius": r, "material": "steel"}))
    c = analyze(grasp_from_dict(g)).contacts[0]
    r_rel = 1 / (1 / r - 1 / R)
    assert c.eccentricity == 0.0
    assert c.r_rel[0] == pytest.approx(r_rel, rel=1e-6)  # 1/r − 1/R loses ~6 digits at ε = 1e-6
    assert c.force == pytest.approx(4 / 3 * E_STAR * np.sqrt(r_rel) * delta**1.5, rel=1e-6)
    assert not c.hertz_valid   # a ≈ sqrt(r_rel δ) is not small against the bodies: flagged


def test_exactly_conforming_is_refused():
    R = 0.01
    g = grasp(one_contact(principal=(-1 / R, -1 / R),
                          finger={"shape": "sphere", "radius": R, "material": "steel"}))
    with pytest.raises(ConformingContact, match="contact 0: conforming contact"):
        analyze(grasp_from_dict(g))


@pytest.mark.parametrize("ratio", [1e4, 1e6])
def test_eccentricity_near_one(ratio):
    """A general tip with relative radii r1/r2 = 1e4 and 1e6 on a flat face: finite answers,
    b/a = sqrt(1 − e²), and Eq. 2 satisfied."""
    k2 = 100.0
    finger = {"shape": "general", "principal": [k2, k2 / ratio],
              "directions": [[1, 0, 0], [0, 1, 0]], "material": "steel"}
    c = analyze(grasp_from_dict(grasp(one_contact(finger=finger, overlap=1e-7)))).contacts[0]
    assert c.r_rel[0] / c.r_rel[1] == pytest.approx(ratio, rel=1e-9)
    assert 0.99 < c.eccentricity < 1 and np.isfinite(c.force) and c.force > 0
    a, b = c.semi_axes
    m1 = (b / a) ** 2
    assert hertz.eq2_ratio(np.array([m1]))[0] == pytest.approx(ratio, rel=1e-8)


def test_one_and_two_contacts_are_unstable_and_have_no_preload():
    g1 = grasp(one_contact())
    a = analyze(grasp_from_dict(g1))
    assert np.all(np.isfinite(a.K)) and not a.stable and not a.stable_first_order
    assert np.linalg.matrix_rank(a.K_first_order, tol=1e-9 * np.abs(a.K).max()) == 1
    g2 = grasp(one_contact(), one_contact(point=(0, 0, 0.02), normal=(0, 0, -1)))
    a2 = analyze(grasp_from_dict(g2))
    assert a2.equilibrium_relative < 1e-12 and not a2.stable    # a pinch holds, but not in x, y
    G = np.array([c.gradient for c in a.contacts])
    with pytest.raises(InfeasiblePreload, match="escape") as info:
        stiffest_preload(G, np.array([1e9]), np.eye(6), f_max=10.0, f_min=1.0)
    xi = info.value.escape_twist
    assert (G @ xi)[0] < 0                                     # it separates the one contact


def test_coplanar_contacts_are_unstable_out_of_plane():
    """All normals in the x–y plane through the z = 0 plane: nothing restrains z."""
    contacts = []
    for k in range(4):
        phi = k * np.pi / 2
        n = [-np.cos(phi), -np.sin(phi), 0.0]
        contacts.append(one_contact(point=(0.01 * np.cos(phi), 0.01 * np.sin(phi), 0), normal=n))
        contacts[-1]["part_curvature"]["directions"] = [[0, 0, 1], [np.sin(phi), -np.cos(phi), 0]]
    a = analyze(grasp_from_dict(grasp(*contacts)))
    assert np.all(np.isfinite(a.K)) and not a.stable
    assert abs(a.K[2, 2]) < 1e-9 * np.abs(a.K).max()


def test_duplicated_contacts_add():
    d1 = copy.deepcopy(BLOCK)
    d2 = copy.deepcopy(BLOCK)
    d2["contacts"].append(copy.deepcopy(d2["contacts"][0]))
    d2["contacts"].append(copy.deepcopy(d2["contacts"][1]))   # keep equilibrium
    K1 = analyze(grasp_from_dict(d1)).K
    a2 = analyze(grasp_from_dict(d2))
    single = analyze(grasp_from_dict({**d1, "contacts": d1["contacts"][:2]})).K
    np.testing.assert_allclose(a2.K, K1 + single, rtol=0, atol=1e-12 * np.abs(K1).max())


def test_same_point_opposite_normals_refused():
    g = grasp(one_contact(), one_contact(normal=(0, 0, -1)))
    with pytest.raises(InvalidGrasp, match="contacts 0 and 1 are at the same point"):
        grasp_from_dict(g)


def test_zero_preload_refused_with_reason():
    with pytest.raises(InvalidGrasp, match="zero stiffness"):
        grasp_from_dict(grasp(one_contact(overlap=0.0)))


@pytest.mark.parametrize("size_m", [0.002, 2.0])
def test_unit_scales_consistent(size_m, tmp_path):
    """A 2 mm and a 2 m cube written in mm, m and in load to the same SI part."""
    results = []
    for unit, factor in [("mm", 1e3), ("m", 1.0), ("in", 1 / 0.0254)]:
        box = trimesh.creation.box(extents=[size_m * factor] * 3)
        f = tmp_path / f"cube_{unit}.stl"
        box.export(f)
        p = load_part(f, units=unit)
        mass, com, inertia = p.mass_properties(STEEL)
        cands = sample_candidates(p, n=200, seed=1)
        results.append((p.mesh.extents, mass, inertia, cands))
    ref = results[0]
    for ext, mass, inertia, cands in results[1:]:
        # STL stores float32: ~1e-7 relative
        np.testing.assert_allclose(ext, ref[0], rtol=1e-6)
        assert mass == pytest.approx(ref[1], rel=1e-6)
        assert mass == pytest.approx(7850 * size_m**3, rel=1e-6)
        np.testing.assert_allclose(inertia, ref[2], rtol=1e-5, atol=1e-9 * np.abs(ref[2]).max())
        assert np.all(cands.k1 == 0) and np.all(cands.k2 == 0)   # flat faces: exactly zero
