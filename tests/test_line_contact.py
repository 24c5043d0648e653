"""Line contacts (docs/theory.md §7, Eq. 6): a cylinder finger on a flat or parallel cylindrical
face, its stiffness (with the tilt resistance of the distributed load), stress and force limits,
and the messages for contacts that are neither point- nor line-like."""

import copy

import numpy as np
import pytest

from hertzfix import hertz, subsurface
from hertzfix.errors import ConformingContact, InvalidGrasp
from hertzfix.formats import grasp_from_dict, grasp_to_dict
from hertzfix.grasp import analyze
from hertzfix.materials import get_material

ALU, TIP = get_material("aluminium-6061"), get_material("bearing-steel")
R, LENGTH = 0.01, 0.02


def one(finger=None, principal=(0.0, 0.0), **load):
    finger = finger or {"shape": "cylinder", "radius": R, "length": LENGTH, "axis": [1, 0, 0],
                        "material": "bearing-steel"}
    c = {"point": [0, 0, 0], "normal": [0, 0, 1],
         "part_curvature": {"principal": list(principal), "directions": [[1, 0, 0], [0, 1, 0]]},
         "finger": finger}
    c.update(load or {"force": 200.0})
    return {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
            "contacts": [c]}


def line_args(r_rel=R, depth_part=R):
    return (TIP.E, TIP.nu, ALU.E, ALU.nu, r_rel, R, depth_part)


def test_cylinder_on_flat_is_an_eq6_line_contact():
    a = analyze(grasp_from_dict(one(force=200.0)))
    c = a.contacts[0]
    assert c.law == "line" and c.line["contact_length"] == LENGTH
    assert c.line["depth_finger"] == R and c.line["depth_part_source"].startswith("finger")
    # Eq. 6 with the load per length; overlap and force consistent to the inversion's accuracy
    load = 200.0 / LENGTH
    np.testing.assert_allclose(c.overlap, hertz.line_overlap(load, *line_args()), rtol=1e-12)
    np.testing.assert_allclose(c.stiffness, LENGTH * hertz.line_stiffness(c.overlap,
                                                                         *line_args()), rtol=1e-12)
    # half-width and peak pressure of the line contact: p0 = 2 F'/(π b)
    E_star = 1 / (ALU.compliance + TIP.compliance)
    b = np.sqrt(4 * load * R / (np.pi * E_star))
    assert c.semi_axes == pytest.approx((LENGTH / 2, b), rel=1e-13)
    assert c.p_max == pytest.approx(2 * load / (np.pi * b), rel=1e-13)
    # the line-contact factor (b/a → 0): τ1 = 0.300 p0 at 0.786 b, the aluminium governs
    assert c.stress_factor == pytest.approx(0.300, abs=5e-4) and c.governing == "part"
    assert c.depth_of_max == pytest.approx(0.786 * b, rel=2e-3)
    assert c.stress_ratio == pytest.approx(2 * c.stress_factor * c.p_max * 1.5
                                           / ALU.yield_strength, rel=1e-12)


def test_line_stiffness_and_tilt_resistance():
    """First-order K of a line contact: f' along n and f' ℓ²/12 against tilting about the axis
    across the line (the distributed load, ∫ s² ds/ℓ); f' is the derivative of the force."""
    g = grasp_from_dict(one(overlap=1e-6))
    a = analyze(g)
    fp = a.contacts[0].stiffness
    K1 = a.K_first_order
    assert K1[2, 2] == pytest.approx(fp, rel=1e-14)
    assert K1[4, 4] == pytest.approx(fp * LENGTH**2 / 12, rel=1e-14)
    assert K1[3, 3] == 0 and K1[5, 5] == 0     # rolling and spinning: no first-order resistance
    h = 1e-10
    fd = [analyze(grasp_from_dict(one(overlap=1e-6 + s * h))).contacts[0].force for s in (1, -1)]
    # central difference: truncation (h/δ)² ~ 1e-8, rounding ~ 1e-16 δ/h ~ 1e-12
    assert (fd[0] - fd[1]) / (2 * h) == pytest.approx(fp, rel=1e-6)


def test_force_limits_of_a_line_contact():
    c = analyze(grasp_from_dict(one(force=200.0))).contacts[0]
    assert c.limit == "stress"
    at = analyze(grasp_from_dict(one(force=c.force_limit))).contacts[0]
    assert at.stress_ratio == pytest.approx(1.0, rel=1e-9)
    # in a groove of radius 1.05 R: r_rel = 21 R, and the half-width b <= 0.1 R (the finger's
    # radius) governs before yield (docs/theory.md §6)
    groove = (0.0, -1 / (1.05 * R))
    c = analyze(grasp_from_dict(one(principal=groove, force=1.0))).contacts[0]
    assert c.limit == "validity" and c.r_rel[1] == pytest.approx(21 * R, rel=1e-9)
    at = analyze(grasp_from_dict(one(principal=groove, force=c.force_limit))).contacts[0]
    assert at.a_over_r == pytest.approx(0.1, rel=1e-9) and at.stress_ratio < 1


def test_parallel_and_crossed_cylinders():
    """On a shaft of radius 2R: parallel axes make a line contact with 1/r = 1/R + 1/(2R) and
    the part's radius as depth; crossed axes a point contact with r_rel = (2R, R)."""
    par = analyze(grasp_from_dict(one(principal=(1 / (2 * R), 0.0)))).contacts[0]
    # the shaft's curvature 1/(2R) is along x: the finger's axis must be along y to be parallel
    assert par.law == "point"
    assert par.r_rel == pytest.approx((2 * R, R), rel=1e-12)
    d = one(principal=(0.0, 1 / (2 * R)))
    line = analyze(grasp_from_dict(d)).contacts[0]
    assert line.law == "line" and line.r_rel[1] == pytest.approx(1 / (1 / R + 1 / (2 * R)))
    assert line.line["depth_part"] == pytest.approx(2 * R) and \
        line.line["depth_part_source"] == "part radius"


def test_line_contact_messages():
    flat_general = {"shape": "general", "principal": [0.0, 100.0],
                    "directions": [[1, 0, 0], [0, 1, 0]], "material": "bearing-steel"}
    with pytest.raises(InvalidGrasp, match="line contact .* needs the contact length"):
        analyze(grasp_from_dict(one(finger=flat_general)))
    tilted = {"shape": "cylinder", "radius": R, "length": LENGTH, "axis": [0, 0.6, 0.8],
              "material": "bearing-steel"}
    with pytest.raises(InvalidGrasp, match="axis must be perpendicular"):
        grasp_from_dict(one(finger=tilted))
    sphere = {"shape": "sphere", "radius": 2 * R, "material": "bearing-steel"}
    with pytest.raises(ConformingContact, match="neither a point nor a line contact"):
        analyze(grasp_from_dict(one(finger=sphere, principal=(-1 / R, -1 / R))))


def test_cylinder_finger_round_trips_and_refuses_preload_programs():
    d = one(force=50.0)
    d["contacts"][0]["finger"]["depth_part"] = 0.03
    g = grasp_from_dict(d)
    g2 = grasp_from_dict(copy.deepcopy(grasp_to_dict(g)))
    for k in vars(g.fingers[0]):             # Finger compares by identity (eq=False): by field
        np.testing.assert_equal(getattr(g2.fingers[0], k), getattr(g.fingers[0], k), err_msg=k)
    assert analyze(g2).contacts[0].line["depth_part"] == 0.03
    with pytest.raises(InvalidGrasp, match="contact 0 is a line contact"):
        g.contact_geometry()


def test_line_factor_is_the_limit_of_the_table():
    """The table's b/a = 0 row is the plane-strain closed form (ν-independent for Tresca)."""
    for nu in (0.25, 0.3, 0.35):
        c, depth = subsurface.stress_factor(0.0, nu)
        assert float(c) == pytest.approx(0.3003, abs=1e-4)
        assert float(depth) == pytest.approx(0.786, abs=1e-3)


def test_poisson_ratio_outside_the_table_leaves_the_limit_unknown():
    """An auxetic part (ν < 0) is analysed; its stress limit is unknown, not invented."""
    d = one(force=50.0)
    d["part"] = {"E": 7e10, "nu": -0.2, "yield_strength": 3e8}
    c = analyze(grasp_from_dict(d)).contacts[0]
    assert np.isnan(c.stress_ratio) and np.isnan(c.stress_ratios[0]) and c.governing is None
    assert np.isfinite(c.stress_ratios[1]) and c.limit is None
