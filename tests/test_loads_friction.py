"""Loads with friction (issue 28 item 5; docs/theory.md §19): Mindlin's no-slip springs with
Cattaneo–Mindlin partial slip and Coulomb full slip in the nonlinear load solve.

The figures come from closed forms (../shared/FORMULAS.md §12): a box between four opposed
spheres slides under a tangential load through its centre at 4μN and under a torque about the
faces' normal at 4μNh (+ 4 (3π/16) μNa with torsion); each contact carries P/4, so the box moves
by Cattaneo–Mindlin's slip_displacement(P/4, μ, N, k). The Newton tangent is checked against
finite differences of the residual, the stiffness against finite differences of the potential's
gradient, and a frictionless grasp against figures recorded before friction existed.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.contact import mindlin
from hertzfix.geometry.surface import tangent_basis
from hertzfix.materials import parse_material
from hertzfix.mechanics.formats import grasp_from_dict, load_grasp
from hertzfix.mechanics.grasp import Finger, Grasp, analyze
from hertzfix.mechanics.loads import (
    analyze_loads,
    contact_force_limits,
    contact_model,
    load_loads,
    loads_from_dict,
    loads_to_dict,
    overlaps,
    rotation_matrix,
)
from hertzfix.mechanics.loads.cases import loads_stiffness
from hertzfix.mechanics.loads.equilibrium import _state
from hertzfix.mechanics.loads.friction import (
    SPIN_FACTOR,
    cattaneo_mindlin,
    friction_state,
    tangential_law,
)
from hertzfix.mechanics.stiffness import scaled_stiffness

EX = Path(__file__).resolve().parents[1] / "examples"

MU, N, H, C, R_TIP = 0.3, 50.0, 0.02, 0.01, 0.005


def _box(mu=MU, torsion=False, T0=None, N0=N):
    """The box between four opposed spheres: contacts (±h, 0, ±c) on the faces z = ±c."""
    pts = np.array([[H, 0, C], [-H, 0, C], [H, 0, -C], [-H, 0, -C]], float)
    nrm = np.array([[0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 0, 1]], float)
    tip = Finger("sphere", parse_material("steel"), radius=R_TIP)
    m = 4
    return Grasp(pts, nrm, np.zeros((m, 2)), tangent_basis(nrm), (tip,) * m,
                 parse_material("steel"), np.full(m, np.nan), np.full(m, N0), np.zeros(3),
                 None, np.full(m, float(mu)), np.full(m, bool(torsion)), T0)


def _cases(*cases):
    return loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": name, **body} for name, body in cases]})


def _force(F, p=(0, 0, 0)):
    return {"forces": [{"force": list(map(float, F)), "point": list(map(float, p))}]}


def _k_box():
    g = _box()
    return contact_model(g, analyze(g)).friction.k


# ------------------------------------------------------------------------------------------
# the tangential law and its derivatives
# ------------------------------------------------------------------------------------------

def test_law_is_cattaneo_mindlin_along_the_force():
    rng = np.random.default_rng(3)
    k = np.array([[2.0e7, 2.0e7], [3.1e7, 1.7e7], [1.2e7, 2.6e7]])
    mu, Nn = np.array([0.3, 0.5, 0.2]), np.array([40.0, 25.0, 80.0])
    ds = 1.5 * mu * Nn / k.max(axis=1)
    for frac in (0.05, 0.4, 0.8):
        u = rng.normal(size=(3, 2))
        u *= (frac * ds / np.linalg.norm(u, axis=1))[:, None]
        T, _, _, margin = tangential_law(u, Nn, mu, k, np.zeros((3, 2)))
        e = -T / np.linalg.norm(T, axis=1)[:, None]                # the force direction
        assert np.allclose(e, k * u / np.linalg.norm(k * u, axis=1)[:, None], atol=1e-14)
        k_e = 1.0 / (e[:, 0] ** 2 / k[:, 0] + e[:, 1] ** 2 / k[:, 1])
        Q = mindlin.slip_force(np.sum(e * u, axis=1), mu, Nn, k_e)
        assert np.allclose(np.linalg.norm(T, axis=1), Q, rtol=1e-12)
        assert np.all(margin > 0)
    # small displacements: the no-slip springs −K_t u, exactly
    u = 1e-16 * rng.normal(size=(3, 2))
    T, A, _, _ = tangential_law(u, Nn, mu, k, np.zeros((3, 2)))
    assert np.allclose(T, -k * u, rtol=1e-9)
    assert np.allclose(A, -np.stack([np.diag(r) for r in k]), rtol=1e-9, atol=1e-9 * k.max())
    # the tangent along the force is partial_slip_stiffness
    x = np.array([0.0, 0.3, 0.9])
    phi, s, q_rho, _ = cattaneo_mindlin(x)
    assert np.allclose(q_rho, mindlin.partial_slip_stiffness(phi, 1.0, 1.0, 1.0), rtol=1e-12)
    assert s[0] == 1.0 and np.allclose(s[1:], phi[1:] / (1.5 * x[1:]))


@pytest.mark.parametrize("case", ["partial slip", "full slip", "partial slip with a preload",
                                  "full slip with a preload", "preload beyond the cone",
                                  "lifted off"])
def test_law_derivatives_match_finite_differences(case):
    rng = np.random.default_rng(11)
    k = np.array([[3.1e7, 1.7e7], [2.2e7, 2.2e7]])
    mu, Nn = np.array([0.4, 0.25]), np.array([30.0, 60.0])
    T0 = np.zeros((2, 2))
    ds = 1.5 * mu * Nn / k.min(axis=1)
    scale = {"partial slip": 0.5, "full slip": 1.7, "partial slip with a preload": 0.3,
             "full slip with a preload": 2.5, "preload beyond the cone": 0.3,
             "lifted off": 0.5}[case]
    u = rng.normal(size=(2, 2))
    u *= (scale * ds / np.linalg.norm(u, axis=1))[:, None]
    if "preload" in case:                      # at 50° to the displacement, 0.6 or 1.3 of μN
        c, s_ = np.cos(0.87), np.sin(0.87)
        ku = k * u / np.linalg.norm(k * u, axis=1)[:, None]
        rot = np.stack([c * ku[:, 0] - s_ * ku[:, 1], s_ * ku[:, 0] + c * ku[:, 1]], axis=1)
        T0 = (1.3 if "beyond" in case else 0.6) * (mu * Nn)[:, None] * rot
    if case == "lifted off":
        Nn = np.array([0.0, 60.0])
    T, A, b, margin = tangential_law(u, Nn, mu, k, T0)
    h = 1e-7 * ds
    for j in range(2):
        e = np.zeros((2, 2))
        e[:, j] = h
        fd = (tangential_law(u + e, Nn, mu, k, T0)[0] - tangential_law(u - e, Nn, mu, k, T0)[0]) \
            / (2 * h[:, None])
        assert np.allclose(fd, A[:, :, j], rtol=1e-6, atol=1e-6 * k.max())
    hN = 1e-6 * np.maximum(Nn, 1.0)
    fd = (tangential_law(u, Nn + hN, mu, k, T0)[0]
          - tangential_law(u, np.maximum(Nn - hN, 0.0), mu, k, T0)[0]) \
        / (hN + np.minimum(hN, Nn))[:, None]
    assert np.allclose(fd, b, rtol=1e-5, atol=1e-6)
    assert np.all(np.linalg.norm(T, axis=1) <= mu * Nn * (1 + 1e-12))
    if case.startswith("partial slip"):
        assert np.all((margin > 0) & (margin < 1))
    elif case == "lifted off":
        assert np.all(T[0] == 0) and margin[0] == np.inf
    else:
        assert np.all(margin <= 0)


def _curved_grasp():
    """Three spherical tips on curved faces, μ > 0, torsion on two, tangential preloads."""
    rng = np.random.default_rng(5)
    n = rng.normal(size=(3, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    d = tangent_basis(n)
    pts = rng.normal(scale=0.02, size=(3, 3))
    curv = np.array([[30.0, 10.0], [0.0, 0.0], [25.0, -8.0]])
    tip = Finger("sphere", parse_material("steel"), radius=0.006)
    forces = np.array([40.0, 25.0, 60.0])
    T0 = 0.1 * forces[:, None] * (d[:, 0] - 0.5 * d[:, 1])
    return Grasp(pts, n, curv, d, (tip,) * 3, parse_material("steel"), np.full(3, np.nan),
                 forces, np.array([0.001, -0.002, 0.003]), None, np.array([0.4, 0.3, 0.5]),
                 np.array([True, False, True]), T0)


@pytest.mark.parametrize("reach", [0.4, 2.5])     # partial slip; beyond full slip
def test_newton_tangent_of_the_frictional_forces_is_their_exact_derivative(reach):
    g = _curved_grasp()
    model = contact_model(g, analyze(g))
    fm = model.friction
    N0 = model.law.force(model.delta0)[fm.index]
    ds = float(np.min(1.5 * fm.mu * N0 / fm.k.max(axis=1)))
    t = reach * ds * np.array([0.6, -0.8, 0.1])
    theta = reach * ds / 0.02 * np.array([0.3, 0.5, -0.7])
    R = rotation_matrix(theta)

    def fr(step):
        t1, R1 = t + step[:3], rotation_matrix(step[3:]) @ R
        delta, grad = overlaps(model, t1, R1)
        f, fp = model.law.force(delta), model.law.stiffness(delta)
        return friction_state(fm, t1, R1, delta, f, fp, grad)

    st = fr(np.zeros(6))
    J = st.jacobian
    if reach > 1:
        assert np.any(st.margins <= 0)
    else:
        assert np.all(st.margins > 0)
    ell = 0.02
    fd = np.zeros((6, 6))
    for k in range(6):
        h = 1e-4 * ds * (1.0 if k < 3 else 1.0 / ell)
        e = np.zeros(6)
        e[k] = h
        fd[:, k] = (fr(e).residual - fr(-e).residual) / (2 * h)
    S = np.diag([1, 1, 1, 1 / ell, 1 / ell, 1 / ell])      # torques over ℓ, rotations times ℓ
    assert np.allclose(S @ fd @ S, S @ J @ S, rtol=0, atol=1e-6 * np.abs(S @ J @ S).max())


def test_stiffness_is_the_hessian_of_the_potential():
    """K of the load model (normal + tangential + torsion + tangential preload terms) equals the
    symmetric part of the finite-difference derivative of the unloaded residual ∇U at q = 0.

    Cattaneo–Mindlin's force is ρ − ρ²/(6μN) + … in the displacement: its central difference
    errs by O(h), which Richardson's 2 D(h/2) − D(h) removes."""
    g = _curved_grasp()
    a = analyze(g)
    model = contact_model(g, a)
    K, _ = loads_stiffness(model, a)
    none = np.zeros((0, 3))

    def grad_u(step):
        return _state(model, step[:3], rotation_matrix(step[3:]), none, none, np.zeros(3))[0]

    def central(h):
        fd = np.zeros((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = h if k < 3 else h / a.length
            fd[:, k] = (grad_u(e) - grad_u(-e)) / (2 * e[k])
        return fd

    fd = 2 * central(5e-11) - central(1e-10)
    Ks = scaled_stiffness(K, a.length, a.k0)
    Fs = scaled_stiffness(0.5 * (fd + fd.T), a.length, a.k0)
    assert np.allclose(Ks, Fs, rtol=0, atol=1e-6 * np.abs(Ks).max())
    # and the analysis' own frictional K (docs/theory.md §17, written independently)
    assert np.allclose(K, a.K, rtol=0, atol=1e-12 * np.abs(K).max())


# ------------------------------------------------------------------------------------------
# the box between four opposed spheres: closed forms
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (0.6, -0.8, 0)])
def test_box_slides_at_4_mu_N_under_a_tangential_load_through_its_centre(direction):
    g = _box()
    P = 10.0
    res = analyze_loads(g, analyze(g), _cases(("t", _force(P * np.array(direction)))))[0]
    assert res.slip_multiplier == pytest.approx(4 * MU * N / P, rel=1e-5)
    assert res.first_slip_multiplier == pytest.approx(4 * MU * N / P, rel=1e-5)
    assert res.first_slip_multiplier <= res.slip_multiplier * (1 + 1e-8)
    assert res.holds and res.slipping == []


def test_box_with_internal_tangential_preloads_still_slides_at_4_mu_N():
    """Two contacts on one face pulling towards each other (T0 = ∓μN/2 along x, no net wrench):
    each still carries μN when the box slides — the one loaded against its preload swings
    through the cone (C = μN + μN/2), the other has μN/2 left (C = μN/2) and slips first."""
    t = 0.5 * MU * N
    T0 = np.array([[-t, 0, 0], [t, 0, 0], [0, 0, 0], [0, 0, 0]])
    g = _box(T0=T0)
    a = analyze(g)
    P = 10.0
    res = analyze_loads(g, a, _cases(("t", _force((P, 0, 0)))))[0]
    assert res.slip_multiplier == pytest.approx(4 * MU * N / P, rel=1e-5)
    assert res.first_slip_multiplier < 0.7 * res.slip_multiplier
    near = analyze_loads(g, a, _cases(("n", _force((0.999 * 4 * MU * N, 0, 0)))))[0]
    assert np.allclose(near.tangential_forces[:, 0], -MU * N, rtol=0.02)


@pytest.mark.parametrize("fraction", [0.5, 0.9])
def test_box_displacement_follows_cattaneo_mindlin(fraction):
    g = _box()
    P = fraction * 4 * MU * N
    res = analyze_loads(g, analyze(g), _cases(("t", _force((P, 0, 0)))))[0]
    k = _k_box()[0, 0]
    expected = mindlin.slip_displacement(P / 4, MU, N, k)
    assert res.displacement[0] == pytest.approx(expected, rel=1e-5)
    assert np.allclose(res.displacement[1:], 0, atol=1e-6 * expected)
    # each contact carries P/4, against the load
    assert np.allclose(res.tangential_forces, [[-P / 4, 0, 0]] * 4, rtol=1e-6, atol=1e-9 * P)
    assert np.allclose(res.forces, N, rtol=1e-9)
    assert res.holds and res.slipping == []
    # the linear model is the no-slip stiffness 4k
    assert res.linear_displacement[0] == pytest.approx(P / (4 * k), rel=1e-9)


@pytest.mark.parametrize("torsion", [False, True])
def test_box_spins_at_4_mu_N_h_under_a_torque_about_the_normal(torsion):
    g = _box(torsion=torsion)
    a = analyze(g)
    radius = a.contacts[0].semi_axes[0]
    expected = 4 * MU * N * H + (4 * SPIN_FACTOR * MU * N * radius if torsion else 0.0)
    res = analyze_loads(g, a, _cases(("tz", {"torque": [0, 0, 1.0]})))[0]
    assert res.slip_multiplier == pytest.approx(expected, rel=1e-5)
    assert res.first_slip_multiplier <= res.slip_multiplier * (1 + 1e-8)


def test_slip_multipliers_scale_inversely_with_the_load():
    g = _box()
    a = analyze(g)
    F, p = np.array([3.0, 1.0, 0.5]), (0.004, -0.003, 0.006)
    base, scaled = analyze_loads(g, a, _cases(("a", _force(F, p)), ("b", _force(7.5 * F, p))))
    for name in ("slip_multiplier", "first_slip_multiplier", "lift_off_multiplier"):
        assert getattr(scaled, name) == pytest.approx(getattr(base, name) / 7.5, rel=1e-6)
    # a load off the centre tilts the box: the contacts unloaded by it slip first
    assert base.first_slip_multiplier < 0.999 * base.slip_multiplier


def test_a_contact_in_full_slip_or_a_sliding_part_does_not_hold():
    g = _box()
    a = analyze(g)
    P = 4 * MU * N
    F, p = np.array([1.0, 0, 0]), (0, 0, 0.004)        # tilts the box: unequal normal forces
    probe = analyze_loads(g, a, _cases(("p", _force(F, p))))[0]
    lo, hi = probe.first_slip_multiplier, probe.slip_multiplier
    assert lo < hi
    mid = analyze_loads(g, a, _cases(("m", _force(0.5 * (lo + hi) * F, p))))[0]
    assert mid.converged and mid.slipping and not mid.holds
    # the slipping contacts are at the Coulomb limit with their current normal force
    Tn = np.linalg.norm(mid.tangential_forces, axis=1)
    assert np.allclose(Tn[mid.slipping], MU * mid.forces[mid.slipping], rtol=1e-6)
    over = analyze_loads(g, a, _cases(("o", _force((1.2 * P, 0, 0)))))[0]
    assert not over.converged and not over.holds and over.displacement is None
    assert over.slip_multiplier == pytest.approx(1 / 1.2, rel=1e-3)


# ------------------------------------------------------------------------------------------
# frictionless grasps: today's results, bit for bit
# ------------------------------------------------------------------------------------------

#: Recorded at 67b6ce8 (before friction) with the block example at 8 N per contact:
#: (name, lift-off multiplier, stress multiplier, relative residual, iterations, displacement)
BEFORE = [
    ('face_mill', 2.1543244331127474, 1.493344870699932, 3.976616296598541e-11, 3,
     [2.7217964620227436e-07, 5.1413910523614226e-08, -1.3576570013594622e-07,
      -4.11504281301239e-06, 8.485169045921978e-06, 3.3910189455826365e-06]),
    ('drill', 1.228445202151429, 0.8515444410550508, 2.230463887051859e-09, 3,
     [3.776597523730804e-12, -5.582336393752935e-08, -3.640203138987737e-07,
      -1.3956088719674592e-05, 6.9541547988717434e-06, 7.54880899365245e-06]),
    ('two_tools', 2.388551894674374, 1.6557398415819502, 5.586118827335097e-07, 2,
     [-2.045497661752592e-30, -1.5197519626197942e-08, -2.4696776537036726e-07,
      -3.7994669405085456e-06, -2.914372879627978e-24, 7.635317406999396e-24]),
    ('weight', 7.514939855068913, 5.209321936811498, 5.202695846851742e-10, 2,
     [-2.280287334826223e-31, -4.775141116702177e-09, -7.81443886692098e-08,
      -1.1937940769489115e-06, -1.0754309061331777e-24, 2.3133678174053526e-24]),
]


def _block_8N(tmp_path, mu=None):
    d = json.loads((EX / "grasps" / "block_321.json").read_text())
    for c in d["contacts"]:
        c["force"] = 8.0
        if mu is not None:
            c["friction"] = mu
    p = tmp_path / "block.json"
    p.write_text(json.dumps(d))
    return p


def test_frictionless_grasp_gives_todays_results_bit_for_bit(tmp_path):
    loads = load_loads(EX / "loads" / "block_321_milling.json")
    out = {}
    for mu in (None, 0.0):                       # absent, and explicitly frictionless
        g = load_grasp(_block_8N(tmp_path, mu))
        res = analyze_loads(g, analyze(g), loads, contact_force_limits(g))
        out[mu] = loads_to_dict(res)
    for got in out.values():
        assert [(c["name"], c["lift_off_multiplier"], c["stress_multiplier"],
                 c["residual_relative"], c["iterations"], c["displacement"]) for c in got] \
            == BEFORE
        for c in got:
            assert c["slip_multiplier"] is None and c["first_slip_multiplier"] is None
            assert c["slipping"] == [] and np.all(np.array(c["tangential_forces"]) == 0)
    assert json.dumps(out[None]) == json.dumps(out[0.0])


# ------------------------------------------------------------------------------------------
# the grasp file and the command line
# ------------------------------------------------------------------------------------------

def _box_dict(mu=MU, torsion=False, force=N, material="steel"):
    contacts = []
    for p, n in zip([[H, 0, C], [-H, 0, C], [H, 0, -C], [-H, 0, -C]],
                    [[0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 0, 1]], strict=True):
        d = tangent_basis(np.array(n, float)).tolist()
        contacts.append({"point": p, "normal": n,
                         "part_curvature": {"principal": [0.0, 0.0], "directions": d},
                         "finger": {"shape": "sphere", "radius": R_TIP, "material": material},
                         "force": force, "friction": mu, "torsion": torsion})
    return {"format": "hertzfix.grasp/1", "part": {"material": material}, "contacts": contacts}


def test_grasp_file_friction_field_and_cli(tmp_path, capsys):
    g = grasp_from_dict(_box_dict())
    res = analyze_loads(g, analyze(g), _cases(("t", _force((6.0, 0, 0)))))[0]
    assert res.slip_multiplier == pytest.approx(4 * MU * N / 6.0, rel=1e-3)
    src = tmp_path / "box.json"
    # 10 N per bearing-steel tip: within the stress limit, so only friction decides
    src.write_text(json.dumps(_box_dict(force=10.0, material="bearing-steel")))
    lf = tmp_path / "loads.json"
    lf.write_text(json.dumps({"format": "hertzfix.loads/1", "cases": [
        {"name": "push", "force": [4 * MU * 10.0 / 2.5, 0, 0]}]}))
    out = tmp_path / "a.json"
    assert main(["analyze", str(src), "--loads", str(lf), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "slides at 2.5× the load; first full slip at 2.5×" in text
    assert "tangential forces |T| N" in text and "in full slip: none" in text
    case = json.loads(out.read_text())["loads"][0]
    assert case["slip_multiplier"] == pytest.approx(2.5, rel=1e-3)
    assert case["first_slip_multiplier"] == pytest.approx(2.5, rel=1e-3)
    assert case["slipping"] == [] and case["holds"]
    assert np.allclose(case["tangential_forces"], [[-MU * 10.0 / 2.5, 0, 0]] * 4, rtol=1e-6)


def test_parallel_jaw_example_spins_at_the_spin_limit_and_drops_at_2_mu_N():
    """examples/grasps/parallel_jaw.json (two soft fingers, μ = 0.8, torsion): a torque about
    the jaw axis spins the part at 2 (3π/16) μ N a, its weight slides it out at 2μN."""
    g = load_grasp(EX / "grasps" / "parallel_jaw.json")
    a = analyze(g)
    mu, Nn = float(g.friction[0]), float(g.forces[0])
    radius = a.contacts[0].semi_axes[0]
    weight = g.mass_properties.mass * 9.81
    twist, drop = analyze_loads(g, a, _cases(("twist", {"torque": [1e-3, 0, 0]}),
                                             ("drop", {"gravity": [0, 0, -9.81]})))
    assert twist.slip_multiplier * 1e-3 == pytest.approx(2 * SPIN_FACTOR * mu * Nn * radius,
                                                         rel=1e-5)
    assert drop.slip_multiplier * weight == pytest.approx(2 * mu * Nn, rel=1e-5)
    assert twist.holds and drop.holds and twist.slipping == drop.slipping == []
