"""Sub-surface stress under Hertz pressure and the factor table (docs/theory.md §6b).

Numbers from outside the code: the circular closed form (Johnson, Contact Mechanics, ch. 3–4),
the line contact's (McEwen 1949) and the checkpoints of docs/theory.md §6b, which
were computed independently (quadrature checked against the circular closed form).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.contact import subsurface
from hertzfix.contact import subsurface as ss
from hertzfix.errors import InvalidInput
from hertzfix.materials import get_material
from hertzfix.mechanics.formats import grasp_from_dict
from hertzfix.mechanics.grasp import analyze


def test_quadrature_matches_circular_closed_form():
    """b/a → 1: the elliptic quadrature against σz = −p0/(1+ζ²) and Johnson's σr, at depths
    0.1a..2a. 2e-5 absolute: the angular rule's error at b/a = 1 − 1e-9 (measured 3e-6)."""
    z = np.array([0.1, 0.3, 0.48, 0.8, 1.2, 2.0])
    quad = ss.elliptic_axis_stresses(1 - 1e-9, z, 0.3)
    np.testing.assert_allclose(quad, ss.circular_axis_stresses(z, 0.3), atol=2e-5)


def test_quadrature_approaches_line_contact():
    """b/a → 0: the elliptic field tends to the plane-strain line contact (x across, y along).
    At b/a = 1e-3 the 3-D correction is O(b/a) ~ 1e-3 relative."""
    z = np.array([0.3, 0.786, 1.5])
    quad = ss.elliptic_axis_stresses(1e-3, z, 0.3)
    line = ss.line_axis_stresses(z, 0.3)
    np.testing.assert_allclose(quad[:, [1, 0, 2]], line, rtol=3e-3, atol=3e-4)


def test_surface_pressure_is_p0():
    """Just below the centre σz → −p0 (the pressure itself): checks the load normalisation."""
    for ratio in (0.2, 0.7):
        s = ss.elliptic_axis_stresses(ratio, np.array([1e-3]), 0.3)
        assert s[0, 2] == pytest.approx(-1.0, abs=2e-3)     # σz = −p0 (1 − O(ζ²)) + quadrature


@pytest.mark.parametrize("ratio,c,depth", [(1.0, 0.310, 0.48), (0.4, 0.325, 0.67),
                                           (0.1, 0.314, 0.77), (0.0, 0.300, 0.78)])
def test_tresca_checkpoints(ratio, c, depth):
    """docs/theory.md §6b, ν = 0.3, to the printed digits (half a unit of the last digit; the
    line contact's depth is printed 0.78 b, as Johnson does, for 0.786 b)."""
    got_c, got_depth = ss.max_over_depth(ratio, 0.3, "tresca")
    assert got_c == pytest.approx(c, abs=5e-4)
    assert got_depth == pytest.approx(depth, abs=7e-3)
    tab_c, tab_depth = ss.stress_factor(ratio, 0.3, "tresca")
    assert float(tab_c) == pytest.approx(got_c, rel=1e-4)        # table interpolation
    assert float(tab_depth) == pytest.approx(got_depth, rel=1e-3)


@pytest.mark.parametrize("ratio,tresca,mises", [(1.0, 1.613, 1.613), (0.4, 1.538, 1.653),
                                                (0.1, 1.590, 1.748)])
def test_first_yield_pressures(ratio, tresca, mises):
    """First yield p0/σY, Tresca and von Mises, ν = 0.3 (docs/theory.md §6b)."""
    for crit, want in (("tresca", tresca), ("von-mises", mises)):
        c, _ = ss.stress_factor(ratio, 0.3, crit)
        p0 = ss.first_yield_pressure(1.0, c, crit, safety_factor=1.0)
        assert float(p0) == pytest.approx(want, abs=1.5e-3)


def test_poisson_dependence_circular():
    """τ1/p0 = 0.322 at ν = 0.25 and 0.299 at ν = 0.35 (docs/theory.md §6b)."""
    assert float(ss.stress_factor(1.0, 0.25)[0]) == pytest.approx(0.322, abs=5e-4)
    assert float(ss.stress_factor(1.0, 0.35)[0]) == pytest.approx(0.299, abs=5e-4)


def test_table_interpolates_between_nodes():
    """Off the grid the interpolated table agrees with a direct quadrature to 1e-3."""
    for ratio, nu, crits in [(0.37, 0.31, ss.CRITERIA), (0.07, 0.27, ("tresca",))]:
        for crit in crits:
            direct = ss.max_over_depth(ratio, nu, crit)[0]
            assert float(ss.stress_factor(ratio, nu, crit)[0]) == pytest.approx(direct, rel=1e-3)


def test_von_mises_is_twice_tresca_when_two_principal_stresses_are_equal():
    s = ss.circular_axis_stresses(np.linspace(0.1, 2, 7), 0.3)       # σr = σθ on the axis
    np.testing.assert_allclose(ss.von_mises_stress(s), 2 * ss.tresca_stress(s), rtol=1e-14)


def test_safety_factor_and_ratio():
    p = ss.first_yield_pressure(300e6, 0.31, "tresca", safety_factor=1.5)
    assert p == pytest.approx(300e6 / (2 * 0.31 * 1.5), rel=1e-15)
    assert ss.stress_ratio(p, 300e6, 0.31, "tresca", 1.5) == pytest.approx(1.0, rel=1e-15)
    assert np.isnan(ss.first_yield_pressure(np.nan, 0.31))          # unknown yield: unknown


def test_bad_inputs():
    with pytest.raises(InvalidInput, match="criterion"):
        ss.stress_factor(0.5, 0.3, "rankine")
    with pytest.raises(InvalidInput, match="Poisson"):
        ss.stress_factor(0.5, -0.2)
    with pytest.raises(InvalidInput, match="b/a"):
        ss.stress_factor(1.5, 0.3)
    with pytest.raises(InvalidInput, match="safety factor"):
        ss.first_yield_pressure(1e8, 0.3, "tresca", 0.0)


# ------------------------------------------------------------------------------------------
# Done when (issue 11): with --safety-factor 1 the stiffest preload loads the critical contact
# to first yield of the weaker body, within 1 %, for circular and elliptical contacts.
# ------------------------------------------------------------------------------------------

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"


def _block(tip_material, elliptical):
    d = json.loads((EXAMPLES / "block_321.json").read_text())
    for c in d["contacts"]:
        del c["force"]
        if elliptical:      # an ellipsoidal tip, radii 20 and 80 mm: r_rel1/r_rel2 = 4
            c["finger"] = {"shape": "general", "principal": [50.0, 12.5],
                           "directions": c["part_curvature"]["directions"],
                           "material": tip_material}
        else:
            c["finger"]["material"] = tip_material
    return d


@pytest.mark.parametrize("tip,elliptical,criterion,body", [
    ("bearing-steel", False, "tresca", "part"),
    ("bearing-steel", True, "tresca", "part"),
    ("bearing-steel", True, "von-mises", "part"),
    ("pom", False, "tresca", "finger"),
])
def test_stiffest_preload_reaches_first_yield(tip, elliptical, criterion, body, tmp_path):
    """The critical contact's p_max times the stress factor computed here afresh by quadrature
    (not the table) equals the weaker body's yield strength within 1 %."""
    src, out = tmp_path / "g.json", tmp_path / "a.json"
    src.write_text(json.dumps(_block(tip, elliptical)))
    assert main(["analyze", str(src), "--preload", "stiffest", "--safety-factor", "1",
                 "--criterion", criterion, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    c = max(data["contacts"], key=lambda c: c["stress_ratio"])
    assert c["governing"] == body and c["limit"] == "stress"
    assert c["stress_ratio"] == pytest.approx(1.0, abs=1e-5)     # solver accuracy ~1e-8
    a, b = c["semi_axes"]
    assert (b / a < 0.6) == elliptical                            # ratio 4: b/a = 0.46
    mat = get_material(tip if body == "finger" else "aluminium-6061")
    factor, _ = ss.max_over_depth(b / a if elliptical else 1.0, mat.nu, criterion)
    stress = (2 if criterion == "tresca" else 1) * factor * c["p_max"]
    assert stress == pytest.approx(mat.yield_strength, rel=0.01)


def test_line_factor_is_the_limit_of_the_table():
    """The table's b/a = 0 row is the plane-strain closed form (ν-independent for Tresca)."""
    for nu in (0.25, 0.3, 0.35):
        c, depth = subsurface.stress_factor(0.0, nu)
        assert float(c) == pytest.approx(0.3003, abs=1e-4)
        assert float(depth) == pytest.approx(0.786, abs=1e-3)


def test_poisson_ratio_outside_the_table_leaves_the_limit_unknown(line_grasp):
    """An auxetic part (ν < 0) is analysed; its stress limit is unknown, not invented."""
    d = line_grasp(force=50.0)
    d["part"] = {"E": 7e10, "nu": -0.2, "yield_strength": 3e8}
    c = analyze(grasp_from_dict(d)).contacts[0]
    assert np.isnan(c.stress_ratio) and np.isnan(c.stress_ratios[0]) and c.governing is None
    assert np.isfinite(c.stress_ratios[1]) and c.limit is None
