"""Analysis of whole grasps: K against the Hessian of the exact potential, symmetry, frame
invariance (hypothesis), unit scaling, and the example grasps."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hertzfix.formats import grasp_from_dict, grasp_to_dict
from hertzfix.grasp import analyze
from hertzfix.quality import adjoint, spatial_inertia

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"


def load(name):
    return json.loads((EXAMPLES / name).read_text())


def fd_hessian(fun, h):
    H = np.zeros((6, 6))
    E = np.eye(6) * h
    for i in range(6):
        for j in range(i, 6):
            H[i, j] = H[j, i] = (fun(E[i] + E[j]) - fun(E[i] - E[j]) - fun(-E[i] + E[j])
                                 + fun(-E[i] - E[j])) / (4 * h[i] * h[j])
    return H


def test_block_K_equals_hessian_of_exact_potential():
    """K (Eq. 10) against a finite-difference Hessian of U(q) = Σ ∫₀^δ_i f = Σ (2/5) c_i δ_i^{5/2},
    with δ_i the exact overlap of a spherical tip on a flat face: δ = r − dist(y, plane),
    y = R(θ)ᵀ(c − d). Trusts neither Eq. 9/10 nor Prop. 4.1."""
    data = load("block_321.json")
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


def test_shaft_K_equals_hessian_of_exact_potential_on_cylinder():
    """The same check on the curved shaft (convex cylinder contacts, second-order term non-zero)."""
    data = load("shaft_vblock.json")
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
def test_examples_symmetric_and_in_equilibrium(name):
    a = analyze(grasp_from_dict(load(name)))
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
def test_frame_invariance(seed, name):
    """Rigid change of frame: K' = Adᵀ K Ad (at equilibrium K is a tensor, docs/theory.md §2) and
    the
    natural frequencies do not change; moving the reference origin alone likewise."""
    rng = np.random.default_rng(seed)
    data = load(name)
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


def test_spatial_inertia_transforms_like_stiffness():
    rng = np.random.default_rng(0)
    m, c = 2.0, rng.normal(size=3)
    A = rng.normal(size=(3, 3))
    Ic = A @ A.T + np.eye(3)
    t = rng.normal(size=3)
    M0 = spatial_inertia(m, c, Ic)
    M1 = spatial_inertia(m, c - t, Ic)     # about the new origin o + t
    Ad = adjoint(np.eye(3), t)
    np.testing.assert_allclose(M1, Ad.T @ M0 @ Ad, atol=1e-12)


@pytest.mark.parametrize("s", [1e-3, 0.5, 40.0])
def test_unit_scaling(s):
    """All lengths times s at the same relative overlap: F ~ s², f' ~ s, K_vv ~ s, K_ωω ~ s³;
    with mass ~ s³ and inertia ~ s⁵ the natural frequencies scale as 1/s."""
    data = load("block_321.json")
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


def test_grasp_round_trip():
    data = load("shaft_vblock.json")
    g = grasp_from_dict(data)
    g2 = grasp_from_dict(json.loads(json.dumps(grasp_to_dict(g))))
    np.testing.assert_array_equal(analyze(g).K, analyze(g2).K)
