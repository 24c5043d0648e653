"""The fixture under load (issue 12; docs/theory.md §11): exact overlap, nonlinear equilibrium,
margins.

Every check here trusts no formula of the code under test: the overlap's derivatives are
finite differences of the exact sphere-surface distance, the nonlinear solve is compared with
Hertz's closed form on a symmetric plate, the linear model with a finite-difference equilibrium.
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from hertzfix.app.cli import main
from hertzfix.errors import InvalidInput
from hertzfix.geometry.surface import tangent_basis
from hertzfix.materials import parse_material
from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import Finger, Grasp, MassProperties, analyze, hessians_at
from hertzfix.mechanics.loads import (
    analyze_loads,
    case_wrench,
    contact_force_limits,
    contact_model,
    load_loads,
    loads_from_dict,
    overlaps,
    reference_pose,
    rotation_matrix,
    solve_equilibrium,
)
from hertzfix.tol import tol

EX = Path(__file__).resolve().parents[1] / "examples"
BLOCK = EX / "grasps" / "block_321.json"
BLOCK_LOADS = EX / "loads" / "block_321_milling.json"


def _grasp(points, normals, k, d, radius, forces, origin=(0, 0, 0), mp=None, part="steel"):
    m = len(points)
    tip = Finger("sphere", parse_material("steel"), radius=radius)
    return Grasp(np.asarray(points, float), np.asarray(normals, float), np.asarray(k, float),
                 np.asarray(d, float), (tip,) * m, parse_material(part), np.full(m, np.nan),
                 np.asarray(forces, float), np.asarray(origin, float), mp)


# ------------------------------------------------------------------------------------------
# the overlap δ(q) of the displaced part: gradient and Hessian against Eq. 9 and Prop. 4.1
# ------------------------------------------------------------------------------------------

SURFACES = {                       # principal curvatures (1/m), + convex
    "plane": (0.0, 0.0),
    "sphere": (40.0, 40.0),
    "concave sphere": (-25.0, -25.0),
    "cylinder": (60.0, 0.0),
    "concave cylinder": (0.0, -30.0),
    "ellipsoid-like": (70.0, 20.0),
    "saddle": (35.0, -15.0),
    "torus, nearly flat way": (50.0, 1e-5),     # its axis 100 km away: no cancellation
}


@pytest.mark.parametrize("name", list(SURFACES))
def test_overlap_derivatives_match_eq9_and_prop41(name):
    rng = np.random.default_rng(7)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    t1, t2 = tangent_basis(n)
    ang = rng.uniform(0, np.pi)
    d = np.array([np.cos(ang) * t1 + np.sin(ang) * t2, -np.sin(ang) * t1 + np.cos(ang) * t2])
    x = rng.normal(scale=0.02, size=3)                 # a random lever arm
    g = _grasp([x], [n], [SURFACES[name]], [d], radius=0.01, forces=[40.0])
    a = analyze(g)
    model = contact_model(g, a)
    d0 = a.contacts[0].overlap

    def delta(q):
        return overlaps(model, q[:3], rotation_matrix(q[3:]))[0][0]

    # exact at q = 0 to round-off, also for the torus whose axis is 100 km away
    assert delta(np.zeros(6)) == pytest.approx(d0, rel=1e-12)
    h = 1e-6                                            # m and rad: δ is smooth on this scale
    E = np.eye(6) * h
    grad_fd = np.array([(delta(E[i]) - delta(-E[i])) / (2 * h) for i in range(6)])
    np.testing.assert_allclose(grad_fd, a.contacts[0].gradient, atol=1e-8)
    H = np.array([[(delta(E[i] + E[j]) - delta(E[i] - E[j]) - delta(-E[i] + E[j])
                    + delta(-E[i] - E[j])) / (4 * h * h) for j in range(6)] for i in range(6)])
    psi = hessians_at(g, [d0])[0]
    # central differences of a function of size ~r: error ~ r·ε/h² ≈ 1e-2·1e-16/1e-12 = 1e-6
    np.testing.assert_allclose(H, psi, atol=2e-4 * np.abs(psi).max())
    # and the model's own gradient at a displaced pose is the FD gradient there (Eq. 9 at q)
    q0 = np.array([2e-5, -1e-5, 3e-5, 1e-3, -2e-3, 5e-4])
    grad_q = overlaps(model, q0[:3], rotation_matrix(q0[3:]))[1][0]
    fd_q = []
    for i in range(6):
        # a translation increment adds to t; a rotation increment left-multiplies R and turns
        # about the displaced origin (hybrid coordinates at q0)
        def at(e):
            R = rotation_matrix(e[3:]) @ rotation_matrix(q0[3:])
            return overlaps(model, q0[:3] + e[:3], R)[0][0]
        fd_q.append((at(E[i]) - at(-E[i])) / (2 * h))
    np.testing.assert_allclose(fd_q, grad_q, atol=1e-8)


# ------------------------------------------------------------------------------------------
# closed form: a plate between opposed spheres (Hertz δ ∝ F^(2/3), lift-off of the top)
# ------------------------------------------------------------------------------------------

def _plate(f0=20.0, f_side=15.0, r=0.005):
    a, h, w, b = 0.03, 0.005, 0.05, 0.02
    pts, nrm = [], []
    for x, y in ((a, 0), (-a, 0), (0, a), (0, -a)):
        pts += [(x, y, h), (x, y, -h)]
        nrm += [(0, 0, -1), (0, 0, 1)]
    for s in (1, -1):
        pts += [(w, s * b, 0), (-w, s * b, 0)]
        nrm += [(-1, 0, 0), (1, 0, 0)]
        pts += [(0, s * w, 0)]
        nrm += [(0, -s, 0)]
    nrm = np.array(nrm, float)
    d = np.array([tangent_basis(n) for n in nrm])
    forces = [f0] * 8 + [f_side] * 6
    return _grasp(pts, nrm, np.zeros((14, 2)), d, r, forces)


def test_opposed_spheres_on_a_plate_closed_form():
    f0, r = 20.0, 0.005
    g = _plate(f0=f0, r=r)
    steel = parse_material("steel")
    E_star = 1 / (2 * (1 - steel.nu**2) / steel.E)
    c = 4 / 3 * E_star * np.sqrt(r)                    # Hertz, sphere on a flat (Johnson §4.2)
    d0 = (f0 / c) ** (2 / 3)
    F = 100.0
    loads = loads_from_dict({"format": "hertzfix.loads/1", "points": {"centre": [0, 0, 0]},
                             "cases": [{"name": "press", "force": [0, 0, -F]},
                                       {"name": "hard", "force": [0, 0, -5 * F]}]})
    a = analyze(g)
    res = analyze_loads(g, a, loads)
    # before lift-off: 4 c (δ0 + u)^1.5 − 4 c (δ0 − u)^1.5 = F for the plate's descent u
    u = brentq(lambda u: 4 * c * ((d0 + u) ** 1.5 - (d0 - u) ** 1.5) - F, 0, d0)
    press = res[0]
    np.testing.assert_allclose(press.points["centre"], [0, 0, -u], atol=1e-6 * u)
    np.testing.assert_allclose(press.forces[1::2][:4], c * (d0 + u) ** 1.5, rtol=1e-6)
    # the top side lifts off when u = δ0: F_lift = 4 c (2 δ0)^1.5 = 4·2^1.5 f0
    assert press.lift_off_multiplier == pytest.approx(4 * 2**1.5 * f0 / F, rel=2e-3)
    assert press.holds and press.lifted_off == []
    # beyond lift-off the bottom four carry all of it: δ = (F/4c)^(2/3) (δ ∝ F^(2/3))
    hard = res[1]
    assert sorted(hard.lifted_off) == [0, 2, 4, 6]
    delta = (5 * F / (4 * c)) ** (2 / 3)
    assert hard.points["centre"][2] == pytest.approx(-(delta - d0), rel=1e-6)
    assert not hard.holds
    assert hard.lift_off_multiplier == pytest.approx(press.lift_off_multiplier / 5, rel=2e-3)


# ------------------------------------------------------------------------------------------
# the linear model, gravity, frame invariance, residual
# ------------------------------------------------------------------------------------------

def _block():
    g = load_grasp(BLOCK)
    return g, analyze(g)


def test_linear_model_is_the_derivative_of_the_nonlinear_equilibrium():
    g, a = _block()
    model = contact_model(g, a)
    ref = reference_pose(model)
    F = np.array([[6.0, -3.0, -8.0]])
    p = np.array([[0.04, 0.01, 0.02]])
    T = np.array([0.1, -0.05, 0.2])
    eps = 1e-2
    plus = solve_equilibrium(model, eps * F, p, eps * T, start=ref)
    minus = solve_equilibrium(model, -eps * F, p, -eps * T, start=ref)
    assert plus.converged and minus.converged

    def pose(s):
        from scipy.spatial.transform import Rotation
        return np.concatenate([s.t - ref.t, Rotation.from_matrix(s.R @ ref.R.T).as_rotvec()])

    fd = (pose(plus) - pose(minus)) / (2 * eps)
    w = np.concatenate([F[0], np.cross(p[0], F[0]) + T])
    lin = np.linalg.solve(a.K, w)
    # central difference: O(eps²) nonlinearity and the solves' 1e-6 residual
    np.testing.assert_allclose(fd, lin, rtol=0, atol=1e-4 * np.abs(lin).max())
    # and at the full load the nonlinear answer differs from K⁻¹w (the model is not linear)
    full = solve_equilibrium(model, 10 * F, p, 10 * T, start=ref)
    assert np.abs(pose(full) - 10 * lin).max() > 1e-4 * np.abs(10 * lin).max()


def test_solution_residual_is_a_millionth_of_the_load():
    g, a = _block()
    loads = load_loads(BLOCK_LOADS)
    res = analyze_loads(g, a, loads, contact_force_limits(g))
    for r in res:
        assert r.converged
        assert r.residual <= tol.load_rtol
        # independent check: the forces balance the wrench (small rotation: to 1e-5)
        G = np.array([c.gradient for c in a.contacts])
        np.testing.assert_allclose(r.forces @ G, r.wrench, atol=1e-4 * np.abs(r.wrench).max())


def test_gravity_is_a_force_m_g_at_the_centre_of_mass():
    g0 = load_grasp(BLOCK)
    com = np.array([0.01, -0.004, 0.003])
    g = copy.copy(g0)
    object.__setattr__(g, "mass_properties",
                       MassProperties(g0.mass_properties.mass, com, g0.mass_properties.inertia))
    a = analyze(g)
    mg = g.mass_properties.mass * np.array([0, 0, -9.81])
    loads = loads_from_dict({"format": "hertzfix.loads/1", "points": {"p": [0.03, 0.02, 0.01]},
                             "cases": [{"name": "weight", "gravity": [0, 0, -9.81]},
                                       {"name": "force", "force": mg.tolist(),
                                        "point": com.tolist()}]})
    w_g, w_f = (case_wrench(c, g) for c in loads.cases)
    np.testing.assert_allclose(w_g, np.concatenate([mg, np.cross(com, mg)]), rtol=1e-12)
    r_g, r_f = analyze_loads(g, a, loads)
    np.testing.assert_allclose(r_g.points["p"], r_f.points["p"], rtol=1e-9, atol=1e-15)
    assert r_g.lift_off_multiplier == pytest.approx(r_f.lift_off_multiplier, rel=1e-9)


def test_displacement_at_a_named_point_is_frame_invariant():
    g, a = _block()
    loads = load_loads(BLOCK_LOADS)
    base = analyze_loads(g, a, loads, contact_force_limits(g))
    moved = copy.copy(g)
    object.__setattr__(moved, "origin", np.array([0.02, -0.01, 0.005]))
    am = analyze(moved)
    other = analyze_loads(moved, am, loads, contact_force_limits(moved))
    for r0, r1 in zip(base, other, strict=True):
        for k in r0.points:
            scale = np.abs(r0.points[k]).max()
            np.testing.assert_allclose(r1.points[k], r0.points[k], atol=1e-5 * scale)
            np.testing.assert_allclose(r1.linear_points[k], r0.linear_points[k],
                                       atol=1e-9 * scale)
        assert r1.lift_off_multiplier == pytest.approx(r0.lift_off_multiplier, rel=3e-3)
        assert r1.stress_multiplier == pytest.approx(r0.stress_multiplier, rel=3e-3)
    # and the twist at the origin is not invariant (it is a different point's motion)
    assert np.abs(other[0].displacement[:3] - base[0].displacement[:3]).max() > \
        1e-3 * np.abs(base[0].displacement[:3]).max()


def test_stress_multiplier_is_where_a_force_reaches_its_limit():
    g, a = _block()
    loads = load_loads(BLOCK_LOADS)
    f_lim = contact_force_limits(g)
    # the example's 50 N pads are beyond first yield / 1.5 of the aluminium already: multiplier 0
    assert np.all(g.forces > f_lim)
    assert all(r.stress_multiplier == 0.0 and not r.holds
               for r in analyze_loads(g, a, loads, f_lim))
    # at half the limit (equal forces: still an equilibrium) the multiplier is a real event
    g = g.with_forces(np.full(g.m, 0.5 * float(np.min(f_lim))))
    a = analyze(g)
    model = contact_model(g, a)
    ref = reference_pose(model)
    for case, r in zip(loads.cases, analyze_loads(g, a, loads, f_lim), strict=True):
        lam = r.stress_multiplier
        assert lam is not None
        F = case.forces if case.gravity is None else \
            g.mass_properties.mass * case.gravity[None, :]
        p = case.points if case.gravity is None else g.mass_properties.center_of_mass[None, :]
        at = solve_equilibrium(model, lam * F, p, lam * case.torque, start=ref)
        assert np.max(at.forces / f_lim) == pytest.approx(1.0, abs=3e-3)
        assert r.holds == (lam > 1 and r.lift_off_multiplier > 1)


# ------------------------------------------------------------------------------------------
# the loads file: errors name the case and field
# ------------------------------------------------------------------------------------------

GOOD = {"format": "hertzfix.loads/1", "points": {"tool": [0.0, 0.0, 0.02]},
        "cases": [{"name": "cut", "force": [1.0, 0.0, -2.0], "point": [0.0, 0.0, 0.02]}]}


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(format="x"), "'format' must be"),
    (lambda d: d["cases"][0].pop("name"), "case 0: 'name' must be"),
    (lambda d: d["cases"][0].update(force=[1, 2]), "case 'cut': force must be a list of 3"),
    (lambda d: d["cases"][0].update(point=[0, "a", 0]), "case 'cut': point must be"),
    (lambda d: d["cases"][0].update(torque=[0, float("nan"), 0]), "case 'cut': torque"),
    (lambda d: d["cases"][0].update(speed=3), "case 'cut': unknown field 'speed'"),
    (lambda d: d["cases"].append(dict(d["cases"][0])), "case 'cut': the name is used"),
    (lambda d: d["cases"].append({"name": "empty"}), "case 'empty': needs a 'force'"),
    (lambda d: d["cases"].append({"name": "z", "force": [0, 0, 0]}), "case 'z': the load is zero"),
    (lambda d: d["cases"].append({"name": "fs", "forces": [{"point": [0, 0, 0]}]}),
     r"case 'fs': forces\[0\]: missing field 'force'"),
    (lambda d: d.update(points={"tool": [0, 0]}), "points: 'tool' must be"),
    (lambda d: d.update(cases=[]), "'cases' must be a non-empty list"),
])
def test_bad_loads_are_refused_with_case_and_field(change, message):
    d = copy.deepcopy(GOOD)
    change(d)
    with pytest.raises(InvalidInput, match=message):
        loads_from_dict(d)


def test_gravity_without_mass_properties_is_refused():
    g = _plate()
    loads = loads_from_dict({"format": "hertzfix.loads/1",
                             "cases": [{"name": "w", "gravity": [0, 0, -9.81]}]})
    with pytest.raises(InvalidInput, match="case 'w': gravity needs the grasp's"):
        analyze_loads(g, analyze(g), loads)


# ------------------------------------------------------------------------------------------
# the command line
# ------------------------------------------------------------------------------------------

def test_cli_analyze_loads_json_and_table(tmp_path, capsys):
    # the example's 50 N pads are beyond first yield / 1.5 already; at 8 N (about half the
    # limit, all equal: still an equilibrium) the load cases have real margins
    grasp = json.loads(BLOCK.read_text())
    for c in grasp["contacts"]:
        c["force"] = 8.0
    src = tmp_path / "block_8N.json"
    src.write_text(json.dumps(grasp))
    out = tmp_path / "a.json"
    assert main(["analyze", str(src), "--loads", str(BLOCK_LOADS), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "load case 'face_mill'" in text and "locating error" in text
    data = json.loads(out.read_text())
    cases = {c["name"]: c for c in data["loads"]}
    assert set(cases) == {"face_mill", "drill", "two_tools", "weight"}
    for c in cases.values():
        assert len(c["displacement"]) == 6 and len(c["forces"]) == 12
        assert set(c["points"]) == set(c["linear_points"]) == {"tool", "far_corner"}
        assert isinstance(c["holds"], bool)
    assert cases["face_mill"]["holds"] and not cases["drill"]["holds"]
    assert cases["drill"]["stress_multiplier"] < 1 < cases["drill"]["lift_off_multiplier"]
    loc = data["locating"]
    assert loc["rank"] == 6 and set(loc["points"]) == {"tool", "far_corner", "center_of_mass"}


def test_cli_bad_loads_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    d = copy.deepcopy(GOOD)
    d["cases"][0]["force"] = "lots"
    bad.write_text(json.dumps(d))
    assert main(["analyze", str(BLOCK), "--loads", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "case 'cut': force must be a list of 3" in err
    assert str(bad) in err


# ------------------------------------------------------------------------------------------
# planning under load
# ------------------------------------------------------------------------------------------

PARTS = EX / "parts"
BRACKET_LOADS = EX / "loads" / "l_bracket_drilling.json"
#: small and quick (as tests/test_cli_plan.py): 150 candidates, one restart, 8 s at most
FAST = ["--contacts", "7", "--tip-radius", "10", "--units", "mm", "--candidates", "150",
        "--restarts", "1", "--time-limit", "8", "--quiet"]


@pytest.fixture(scope="module")
def planned_under_load(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "bracket"
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(out), "--loads",
                 str(BRACKET_LOADS), "--objective", "deflection:drill", *FAST])
    return code, out


def test_plan_under_load_holds_every_case(planned_under_load, capsys):
    code, out = planned_under_load
    assert code == 0
    data = json.loads((out / "plan.json").read_text())
    cases = data["analysis"]["loads"]
    assert [c["name"] for c in cases] == ["drill", "side_mill", "weight"]
    for c in cases:
        assert c["holds"] and c["lifted_off"] == []
        for k in ("lift_off_multiplier", "stress_multiplier"):
            assert c[k] is None or c[k] >= 1.0
    assert data["loads"]["rounds"][-1]["holds"] is True
    assert data["settings"]["load_margin"] == 1.0
    # the linear displacement of the point obeys the proven bound sqrt(wᵀW⁻¹w)/λ_min(K, W_x)
    d = data["loads"]["deflection"]
    worst_linear = max(np.linalg.norm(c["linear_points"]["drill"]) for c in cases)
    assert worst_linear <= d["linear_bound_m"] * (1 + 1e-9)
    assert d["worst_m"] == pytest.approx(max(np.linalg.norm(c["points"]["drill"])
                                             for c in cases), rel=1e-12)
    # re-analysing the plan file with the plan's safety factor gives the same margins
    capsys.readouterr()
    again = out / "again.json"
    assert main(["analyze", str(out / "plan.json"), "--loads", str(BRACKET_LOADS),
                 "--safety-factor", "1.5", "--json", str(again)]) == 0
    re = {c["name"]: c for c in json.loads(again.read_text())["loads"]}
    for c in cases:
        for k in ("lift_off_multiplier", "stress_multiplier"):
            if c[k] is None:
                assert re[c["name"]][k] is None
            else:
                assert re[c["name"]][k] == pytest.approx(c[k], rel=3e-3)


def test_plan_refuses_loads_it_cannot_hold(tmp_path, capsys):
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(tmp_path / "o"), "--loads",
                 str(BRACKET_LOADS), "--load-margin", "1000", *FAST])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "cannot hold load case" in err and "Traceback" not in err


def test_plan_deflection_needs_a_known_point(tmp_path, capsys):
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(tmp_path / "o"), "--loads",
                 str(BRACKET_LOADS), "--objective", "deflection:nowhere", *FAST])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "no point 'nowhere'" in err


def test_cubic_roots_bound_the_stress_window():
    from hertzfix.planners.loads import _cubic_roots

    rng = np.random.default_rng(5)
    a, b, d = rng.uniform(0.5, 2, 50), rng.uniform(0, 0.3, 50), rng.uniform(1, 3, 50)
    lo, hi = _cubic_roots(a, b, d)
    ok = np.isfinite(hi)
    assert ok.sum() > 40
    h = lambda x: a[ok] * x**2 + b[ok] / np.where(x > 0, x, np.inf)   # noqa: E731
    np.testing.assert_allclose(h(hi[ok]), d[ok], rtol=1e-9)
    pos = ok & (b > 0)
    np.testing.assert_allclose(a[pos] * lo[pos] ** 2 + b[pos] / lo[pos], d[pos], rtol=1e-9)
    mid = 0.5 * (lo[ok] + hi[ok])
    assert np.all(h(mid) <= d[ok]) and np.all(h(1.01 * hi[ok]) > d[ok])
    # no window where the minimum of a x² + b/x (at x = (b/2a)^(1/3)) exceeds d
    x_min = np.cbrt(b / (2 * a))
    empty = a * x_min**2 + b / np.where(x_min > 0, x_min, np.inf) > d
    assert np.array_equal(~np.isfinite(hi), empty)
