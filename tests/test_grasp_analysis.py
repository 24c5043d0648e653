"""grasp/analysis.py: the stiffness of a grasp (Eq. 10) against the Hessian of the exact potential,
its invariances, line contacts (Eq. 6) and the edge cases of the contact mechanics."""

import copy
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hertzfix import contact as hertz
from hertzfix.errors import ConformingContact, InfeasiblePreload, InvalidGrasp
from hertzfix.materials import get_material
from hertzfix.mechanics.formats import grasp_from_dict
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.preload import stiffest_preload
from hertzfix.mechanics.quality import adjoint

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"
ALU, TIP = get_material("aluminium-6061"), get_material("bearing-steel")
R, LENGTH = 0.01, 0.02          # the line_grasp finger of conftest.py: radius, length (m)
E_STAR = 207e9 / (2 * (1 - 0.09))


def fd_hessian(fun, h):
    H = np.zeros((6, 6))
    E = np.eye(6) * h
    for i in range(6):
        for j in range(i, 6):
            H[i, j] = H[j, i] = (fun(E[i] + E[j]) - fun(E[i] - E[j]) - fun(-E[i] + E[j])
                                 + fun(-E[i] - E[j])) / (4 * h[i] * h[j])
    return H


def test_block_K_equals_hessian_of_exact_potential(examples):
    """K (Eq. 10) against a finite-difference Hessian of U(q) = Σ ∫₀^δ_i f = Σ (2/5) c_i δ_i^{5/2},
    with δ_i the exact overlap of a spherical tip on a flat face: δ = r − dist(y, plane),
    y = R(θ)ᵀ(c − d). Trusts neither Eq. 9/10 nor Prop. 4.1."""
    data = examples("block_321.json")
    grasp = grasp_from_dict(data)
    a = analyze(grasp)
    rho, grads, L_A, L_B, E_star, law, allow = grasp.contact_geometry()
    delta0 = np.array([c.overlap for c in a.contacts])
    r = np.array([f.radius for f in grasp.fingers])
    centres = grasp.points - (r - delta0)[:, None] * grasp.normals

    def potential(q):
        v, th = q[:3], q[3:]
        R = Rotation.from_rotvec(th).as_matrix()
        y = (centres - v) @ R          # rows: Rᵀ (c − d)
        dist = -np.sum(grasp.normals * (y - grasp.points), axis=1)
        d = r - dist
        return np.sum(0.4 * law.c * d ** 2.5)

    # Steps: overlaps are ~3 µm, so translations of 2e-8 m keep δ > 0 and the Taylor error
    # (~h²·δ^{-1/2} terms) ~1e-5 relative; rotations 2e-7 rad move points by < 1e-8 m.
    H = fd_hessian(potential, np.array([2e-8] * 3 + [2e-7] * 3))
    scale = np.abs(a.K).max()
    np.testing.assert_allclose(a.K, H, atol=1e-4 * scale)


def test_shaft_K_equals_hessian_of_exact_potential_on_cylinder(examples):
    """The same check on the curved shaft (convex cylinder contacts, second-order term non-zero)."""
    data = examples("shaft_vblock.json")
    grasp = grasp_from_dict(data)
    a = analyze(grasp)
    *_, law, _ = grasp.contact_geometry()
    delta0 = np.array([c.overlap for c in a.contacts])
    r = np.array([f.radius for f in grasp.fingers])
    centres = grasp.points - (r - delta0)[:, None] * grasp.normals
    R_shaft, half = 0.010, 0.030
    on_side = np.abs(grasp.normals[:, 0]) < 0.5

    def potential(q):
        R = Rotation.from_rotvec(q[3:]).as_matrix()
        y = (centres - q[:3]) @ R
        dist = np.where(on_side, np.hypot(y[:, 1], y[:, 2]) - R_shaft, np.abs(y[:, 0]) - half)
        return np.sum(0.4 * law.c * (r - dist) ** 2.5)

    H = fd_hessian(potential, np.array([5e-9] * 3 + [5e-8] * 3))
    scale = np.abs(a.K).max()
    np.testing.assert_allclose(a.K, H, atol=2e-4 * scale)
    assert not a.stable and not a.stable_first_order   # free rotation about the axis


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.json")))
def test_examples_symmetric_and_in_equilibrium(name, examples):
    a = analyze(grasp_from_dict(examples(name)))
    np.testing.assert_allclose(a.K, a.K.T, rtol=0, atol=1e-9 * np.abs(a.K).max())
    np.testing.assert_allclose(a.K, a.K_first_order + a.K_second_order, rtol=1e-12)
    assert np.linalg.eigvalsh(a.K_scaled - (a.K_scaled - a.K_scaled)).size == 6
    assert a.equilibrium_relative < 1e-12   # forces chosen by hand to balance exactly
    w1 = np.linalg.eigvalsh(a.K_first_order)
    assert w1[0] > -1e-9 * w1[-1]           # first-order term is PSD (f' > 0)


def transformed(data, Q, s):
    """The same physical grasp described in a rotated and translated world frame."""
    d = copy.deepcopy(data)
    d["origin"] = (Q @ np.array(data["origin"]) + s).tolist()
    for c in d["contacts"]:
        c["point"] = (Q @ np.array(c["point"]) + s).tolist()
        c["normal"] = (Q @ np.array(c["normal"])).tolist()
        c["part_curvature"]["directions"] = (np.array(c["part_curvature"]["directions"])
                                             @ Q.T).tolist()
    mp = d["mass_properties"]
    mp["center_of_mass"] = (Q @ np.array(mp["center_of_mass"]) + s).tolist()
    mp["inertia"] = (Q @ np.array(mp["inertia"]) @ Q.T).tolist()
    return d


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["block_321.json", "shaft_vblock.json"]))
def test_frame_invariance(examples, seed, name):
    """Rigid change of frame: K' = Adᵀ K Ad (at equilibrium K is a tensor, docs/theory.md §2) and
    the
    natural frequencies do not change; moving the reference origin alone likewise."""
    rng = np.random.default_rng(seed)
    data = examples(name)
    a = analyze(grasp_from_dict(data))
    Q = Rotation.random(random_state=rng).as_matrix()
    s = rng.normal(scale=0.05, size=3)
    b = analyze(grasp_from_dict(transformed(data, Q, s)))
    Ad = adjoint(Q, np.zeros(3))
    scale = np.abs(a.K).max()
    np.testing.assert_allclose(b.K, Ad.T @ a.K @ Ad, atol=1e-9 * scale)
    # a new reference origin o + t, same axes
    t = rng.normal(scale=0.05, size=3)
    d2 = copy.deepcopy(data)
    d2["origin"] = (np.array(data["origin"]) + t).tolist()
    c = analyze(grasp_from_dict(d2))
    Ad = adjoint(np.eye(3), t)
    np.testing.assert_allclose(c.K, Ad.T @ a.K @ Ad, atol=1e-9 * scale)
    fa = a.natural_frequencies
    for other in (b, c):
        # 1e-6 Hz on kHz frequencies; the shaft's zero mode is ~1e-13 Hz in either frame.
        np.testing.assert_allclose(other.natural_frequencies, fa, atol=1e-6 * fa[-1])


@pytest.mark.parametrize("s", [1e-3, 0.5, 40.0])
def test_unit_scaling(s, examples):
    """All lengths times s at the same relative overlap: F ~ s², f' ~ s, K_vv ~ s, K_ωω ~ s³;
    with mass ~ s³ and inertia ~ s⁵ the natural frequencies scale as 1/s."""
    data = examples("block_321.json")
    a = analyze(grasp_from_dict(data))
    d = copy.deepcopy(data)
    for i, cc in enumerate(d["contacts"]):
        cc["point"] = (np.array(cc["point"]) * s).tolist()
        cc["finger"]["radius"] *= s
        del cc["force"]
        cc["overlap"] = a.contacts[i].overlap * s
    mp = d["mass_properties"]
    mp["mass"] *= s**3
    mp["inertia"] = (np.array(mp["inertia"]) * s**5).tolist()
    b = analyze(grasp_from_dict(d))
    assert b.contacts[0].force == pytest.approx(a.contacts[0].force * s**2, rel=1e-12)
    np.testing.assert_allclose(b.K[:3, :3], a.K[:3, :3] * s, rtol=1e-9, atol=1e-9 * s * 1e8)
    np.testing.assert_allclose(b.K[3:, 3:], a.K[3:, 3:] * s**3, rtol=1e-9,
                               atol=1e-9 * s**3 * np.abs(a.K[3:, 3:]).max())
    np.testing.assert_allclose(b.natural_frequencies, a.natural_frequencies / s, rtol=1e-9)
    assert b.scaled_lambda_min == pytest.approx(a.scaled_lambda_min, rel=1e-9)


def line_args(r_rel=R, depth_part=R):
    return (TIP.E, TIP.nu, ALU.E, ALU.nu, r_rel, R, depth_part)


def test_cylinder_on_flat_is_an_eq6_line_contact(line_grasp):
    a = analyze(grasp_from_dict(line_grasp(force=200.0)))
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


def test_line_stiffness_and_tilt_resistance(line_grasp):
    """First-order K of a line contact: f' along n and f' ℓ²/12 against tilting about the axis
    across the line (the distributed load, ∫ s² ds/ℓ); f' is the derivative of the force."""
    g = grasp_from_dict(line_grasp(overlap=1e-6))
    a = analyze(g)
    fp = a.contacts[0].stiffness
    K1 = a.K_first_order
    assert K1[2, 2] == pytest.approx(fp, rel=1e-14)
    assert K1[4, 4] == pytest.approx(fp * LENGTH**2 / 12, rel=1e-14)
    assert K1[3, 3] == 0 and K1[5, 5] == 0     # rolling and spinning: no first-order resistance
    h = 1e-10
    fd = [analyze(grasp_from_dict(line_grasp(overlap=1e-6 + s * h))).contacts[0].force
          for s in (1, -1)]
    # central difference: truncation (h/δ)² ~ 1e-8, rounding ~ 1e-16 δ/h ~ 1e-12
    assert (fd[0] - fd[1]) / (2 * h) == pytest.approx(fp, rel=1e-6)


def test_force_limits_of_a_line_contact(line_grasp):
    c = analyze(grasp_from_dict(line_grasp(force=200.0))).contacts[0]
    assert c.limit == "stress"
    at = analyze(grasp_from_dict(line_grasp(force=c.force_limit))).contacts[0]
    assert at.stress_ratio == pytest.approx(1.0, rel=1e-9)
    # in a groove of radius 1.05 R: r_rel = 21 R, and the half-width b <= 0.1 R (the finger's
    # radius) governs before yield (docs/theory.md §6)
    groove = (0.0, -1 / (1.05 * R))
    c = analyze(grasp_from_dict(line_grasp(principal=groove, force=1.0))).contacts[0]
    assert c.limit == "validity" and c.r_rel[1] == pytest.approx(21 * R, rel=1e-9)
    at = analyze(grasp_from_dict(line_grasp(principal=groove, force=c.force_limit))).contacts[0]
    assert at.a_over_r == pytest.approx(0.1, rel=1e-9) and at.stress_ratio < 1


def test_parallel_and_crossed_cylinders(line_grasp):
    """On a shaft of radius 2R: parallel axes make a line contact with 1/r = 1/R + 1/(2R) and
    the part's radius as depth; crossed axes a point contact with r_rel = (2R, R)."""
    par = analyze(grasp_from_dict(line_grasp(principal=(1 / (2 * R), 0.0)))).contacts[0]
    # the shaft's curvature 1/(2R) is along x: the finger's axis must be along y to be parallel
    assert par.law == "point"
    assert par.r_rel == pytest.approx((2 * R, R), rel=1e-12)
    d = line_grasp(principal=(0.0, 1 / (2 * R)))
    line = analyze(grasp_from_dict(d)).contacts[0]
    assert line.law == "line" and line.r_rel[1] == pytest.approx(1 / (1 / R + 1 / (2 * R)))
    assert line.line["depth_part"] == pytest.approx(2 * R) and \
        line.line["depth_part_source"] == "part radius"


def test_line_contact_messages(line_grasp):
    flat_general = {"shape": "general", "principal": [0.0, 100.0],
                    "directions": [[1, 0, 0], [0, 1, 0]], "material": "bearing-steel"}
    with pytest.raises(InvalidGrasp, match="line contact .* needs the contact length"):
        analyze(grasp_from_dict(line_grasp(finger=flat_general)))
    tilted = {"shape": "cylinder", "radius": R, "length": LENGTH, "axis": [0, 0.6, 0.8],
              "material": "bearing-steel"}
    with pytest.raises(InvalidGrasp, match="axis must be perpendicular"):
        grasp_from_dict(line_grasp(finger=tilted))
    sphere = {"shape": "sphere", "radius": 2 * R, "material": "bearing-steel"}
    with pytest.raises(ConformingContact, match="neither a point nor a line contact"):
        analyze(grasp_from_dict(line_grasp(finger=sphere, principal=(-1 / R, -1 / R))))


def test_nearly_conforming_contact_is_finite_and_circular(grasp_of, point_contact):
    """A tip just smaller than a concave spherical seat: r_rel = 1/(1/(R(1−ε)) − 1/R) ≈ R/ε,
    circular contact, F = (4/3) E* sqrt(r_rel) δ^{3/2} exactly."""
    R, eps, delta = 0.01, 1e-6, 1e-9
    r = R * (1 - eps)
    g = grasp_of(point_contact(principal=(-1 / R, -1 / R), overlap=delta,
                          finger={"shape": "sphere", "radius": r, "material": "steel"}))
    c = analyze(grasp_from_dict(g)).contacts[0]
    r_rel = 1 / (1 / r - 1 / R)
    assert c.eccentricity == 0.0
    assert c.r_rel[0] == pytest.approx(r_rel, rel=1e-6)  # 1/r − 1/R loses ~6 digits at ε = 1e-6
    assert c.force == pytest.approx(4 / 3 * E_STAR * np.sqrt(r_rel) * delta**1.5, rel=1e-6)
    assert not c.hertz_valid   # a ≈ sqrt(r_rel δ) is not small against the bodies: flagged


def test_exactly_conforming_is_refused(grasp_of, point_contact):
    R = 0.01
    g = grasp_of(point_contact(principal=(-1 / R, -1 / R),
                          finger={"shape": "sphere", "radius": R, "material": "steel"}))
    with pytest.raises(ConformingContact, match="contact 0: conforming contact"):
        analyze(grasp_from_dict(g))


def test_one_and_two_contacts_are_unstable_and_have_no_preload(grasp_of, point_contact):
    g1 = grasp_of(point_contact())
    a = analyze(grasp_from_dict(g1))
    assert np.all(np.isfinite(a.K)) and not a.stable and not a.stable_first_order
    assert np.linalg.matrix_rank(a.K_first_order, tol=1e-9 * np.abs(a.K).max()) == 1
    g2 = grasp_of(point_contact(), point_contact(point=(0, 0, 0.02), normal=(0, 0, -1)))
    a2 = analyze(grasp_from_dict(g2))
    assert a2.equilibrium_relative < 1e-12 and not a2.stable    # a pinch holds, but not in x, y
    G = np.array([c.gradient for c in a.contacts])
    with pytest.raises(InfeasiblePreload, match="escape") as info:
        stiffest_preload(G, np.array([1e9]), np.eye(6), f_max=10.0, f_min=1.0)
    xi = info.value.escape_twist
    assert (G @ xi)[0] < 0                                     # it separates the one contact


def test_coplanar_contacts_are_unstable_out_of_plane(grasp_of, point_contact):
    """All normals in the x–y plane through the z = 0 plane: nothing restrains z."""
    contacts = []
    for k in range(4):
        phi = k * np.pi / 2
        n = [-np.cos(phi), -np.sin(phi), 0.0]
        contacts.append(point_contact(point=(0.01 * np.cos(phi), 0.01 * np.sin(phi), 0), normal=n))
        contacts[-1]["part_curvature"]["directions"] = [[0, 0, 1], [np.sin(phi), -np.cos(phi), 0]]
    a = analyze(grasp_from_dict(grasp_of(*contacts)))
    assert np.all(np.isfinite(a.K)) and not a.stable
    assert abs(a.K[2, 2]) < 1e-9 * np.abs(a.K).max()


def test_duplicated_contacts_add(block_grasp):
    d1 = copy.deepcopy(block_grasp)
    d2 = copy.deepcopy(block_grasp)
    d2["contacts"].append(copy.deepcopy(d2["contacts"][0]))
    d2["contacts"].append(copy.deepcopy(d2["contacts"][1]))   # keep equilibrium
    K1 = analyze(grasp_from_dict(d1)).K
    a2 = analyze(grasp_from_dict(d2))
    single = analyze(grasp_from_dict({**d1, "contacts": d1["contacts"][:2]})).K
    np.testing.assert_allclose(a2.K, K1 + single, rtol=0, atol=1e-12 * np.abs(K1).max())
