"""The Ferrari–Canny ε (hertzfix.mechanics.epsilon, docs/theory.md §20): against the facets of a
simplex in closed form and an independent convex-combination LP (scipy.optimize.linprog),
monotone in μ, the polygon's bound cos(π/edges), invariance under a rigid motion, degenerate
sets without a qhull traceback, the examples and the CLI's JSON."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from hertzfix.errors import InvalidInput
from hertzfix.mechanics.epsilon import epsilon, grasp_epsilon, primitive_wrenches
from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import analyze

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"

# seven frictionless contacts on the faces of a cube of half-side H (points in units of H)
H = 0.01
CUBE_P = H * np.array([[1.0, 0.6, 0.8], [-1.0, -0.5, 0.1], [-0.2, 1.0, 0.7], [-0.7, -1.0, 0.2],
                       [0.6, 0.4, 1.0], [-0.2, 0.2, -1.0], [0.3, 1.0, -0.4]])
CUBE_N = np.array([[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1],
                   [0, -1, 0]])

# a box between four opposed spheres: contacts (±20, 0, ±10) mm, normals into the box along ∓x
BOX_P = 1e-3 * np.array([[20.0, 0, 10], [20, 0, -10], [-20, 0, 10], [-20, 0, -10]])
BOX_N = np.array([[-1.0, 0, 0], [-1, 0, 0], [1, 0, 0], [1, 0, 0]])
BOX_T = np.tile([0.0, 1.0, 0.0], (4, 1))
BOX_L = 0.02


def wrenches_by_hand(P, N, mu, o, ell, edges, t1):
    """The primitive wrenches written out independently: cone edges n + μ(cos φ t1 + sin φ t2)
    (the normal alone when μ = 0), rows (f, (x − o) × f / ℓ)."""
    rows = []
    for p, n, m_, t in zip(P, N, mu, t1, strict=True):
        t = t - (t @ n) * n
        t = t / np.linalg.norm(t)
        s = np.cross(n, t)
        fs = [n] if m_ == 0 else [n + m_ * (math.cos(2 * math.pi * k / edges) * t
                                            + math.sin(2 * math.pi * k / edges) * s)
                                  for k in range(edges)]
        rows += [np.concatenate([f, np.cross(p - o, f) / ell]) for f in fs]
    return np.array(rows)


def radial_lp(W, u):
    """The largest t with t·u in conv(W): a convex-combination LP (λ >= 0, Σλ = 1, Wᵀλ = t u)."""
    P = len(W)
    A = np.zeros((7, P + 1))
    A[:6, :P], A[:6, P], A[6, :P] = W.T, -u, 1.0
    b = np.zeros(7)
    b[6] = 1.0
    c = np.zeros(P + 1)
    c[P] = -1.0
    res = linprog(c, A_eq=A, b_eq=b, bounds=[(0, None)] * P + [(None, None)],
                  method="highs-ds", options={"primal_feasibility_tolerance": 1e-10,
                                              "dual_feasibility_tolerance": 1e-10})
    assert res.status == 0, res.message
    return res.x[P]


def check_against_lp(W, e, rng, n_dirs=200):
    """ε equals the LP's radial distance along the nearest facet's normal (−weakest_direction)
    to 1e-9, and no random direction reaches the boundary closer than ε − 1e-9."""
    assert radial_lp(W, -e.weakest_direction) == pytest.approx(e.eps, abs=1e-9)
    dirs = rng.normal(size=(n_dirs, 6))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    radial = np.array([radial_lp(W, u) for u in dirs])
    assert radial.min() >= e.eps - 1e-9
    return radial.min()


def test_seven_frictionless_contacts_on_a_cube_simplex_closed_form_and_lp():
    e = epsilon(CUBE_P, CUBE_N, np.zeros(7), np.zeros(3), H)
    W = wrenches_by_hand(CUBE_P, CUBE_N, np.zeros(7), np.zeros(3), H, 8, np.tile([1.0, 1, 1],
                                                                              (7, 1)))
    assert np.allclose(primitive_wrenches(CUBE_P, CUBE_N, np.zeros(7), np.zeros(3), H), W,
                       atol=1e-15)
    # 7 points in general position in 6-D: a simplex, 7 facets; the facet without point j is
    # the hyperplane a_j·w = 1 through the other six, at distance 1/|a_j| from the origin
    dist = [1 / np.linalg.norm(np.linalg.solve(np.delete(W, j, axis=0), np.ones(6)))
            for j in range(7)]
    assert e.force_closure and e.facets == 7 and e.rank == 6 and e.reason == ""
    assert e.eps == pytest.approx(min(dist), rel=1e-12)
    assert e.eps == pytest.approx(0.0774099911902244, rel=1e-12)
    check_against_lp(W, e, np.random.default_rng(0))


@pytest.mark.parametrize("drop", range(7))
def test_six_frictionless_contacts_are_never_force_closure(drop):
    P, N = np.delete(CUBE_P, drop, axis=0), np.delete(CUBE_N, drop, axis=0)
    e = epsilon(P, N, np.zeros(6), np.zeros(3), H)
    assert e.eps == 0.0 and not e.force_closure
    assert "not force closure" in e.reason
    # the weakest direction is a load no contact force resists: Σ λ w = −d has no λ >= 0
    W = primitive_wrenches(P, N, np.zeros(6), np.zeros(3), H)
    res = linprog(np.zeros(6), A_eq=W.T, b_eq=-e.weakest_direction, bounds=[(0, None)] * 6,
                  method="highs")
    assert res.status == 2            # infeasible


def test_degenerate_sets_give_zero_with_a_reason_not_a_traceback():
    # a planar grasp: points and normals in z = 0 span (fx, fy, τz) only
    ang = np.linspace(0, 2 * np.pi, 5, endpoint=False)
    P = 0.01 * np.stack([np.cos(ang), np.sin(ang), np.zeros(5)], axis=1)
    c, s_ = math.cos(0.3), math.sin(0.3)      # normals turned in the plane: torques about z
    N = -P / 0.01 @ np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]])
    e = epsilon(P, N, np.zeros(5), np.zeros(3), 0.01)
    assert (e.eps, e.force_closure, e.rank, e.facets) == (0.0, False, 3, 0)
    assert "span only 3 of 6" in e.reason
    # its weakest direction is orthogonal to every contact wrench (out of the plane)
    W = primitive_wrenches(P, N, np.zeros(5), np.zeros(3), 0.01)
    assert np.abs(W @ e.weakest_direction).max() < 1e-12
    assert np.linalg.norm(e.weakest_direction[[2, 3, 4]]) == pytest.approx(1.0, abs=1e-12)
    # one contact repeated: rank 1
    e = epsilon(np.tile(CUBE_P[0], (9, 1)), np.tile(CUBE_N[0], (9, 1)), np.zeros(9),
                np.zeros(3), H)
    assert (e.eps, e.rank) == (0.0, 1)
    # friction with a single contact: the cone spans 3 force directions and their torques
    e = epsilon(CUBE_P[:1], CUBE_N[:1], [0.5], np.zeros(3), H)
    assert (e.eps, e.rank) == (0.0, 3)


def test_bad_input_is_one_clear_error():
    with pytest.raises(InvalidInput, match="edges"):
        epsilon(BOX_P, BOX_N, np.full(4, 0.3), np.zeros(3), BOX_L, edges=2)
    with pytest.raises(InvalidInput, match="mu"):
        epsilon(BOX_P, BOX_N, [0.3, 0.3, -0.1, 0.3], np.zeros(3), BOX_L)
    with pytest.raises(InvalidInput, match="length"):
        epsilon(BOX_P, BOX_N, np.full(4, 0.3), np.zeros(3), 0.0)
    with pytest.raises(InvalidInput, match="tangent of contact 0"):
        epsilon(BOX_P, BOX_N, np.full(4, 0.3), np.zeros(3), BOX_L, tangent=BOX_N)
    with pytest.raises(InvalidInput, match="torsion_limit"):
        epsilon(BOX_P, BOX_N, np.full(4, 0.3), np.zeros(3), BOX_L, torsion_limit=[1, 1, 1, -1])
    with pytest.raises(InvalidInput, match="points"):
        epsilon(BOX_P[:3], BOX_N, np.full(4, 0.3), np.zeros(3), BOX_L)


def test_box_between_four_spheres_grows_with_mu_and_converges_with_edges():
    assert epsilon(BOX_P, BOX_N, np.zeros(4), np.zeros(3), BOX_L).eps == 0.0
    mus = [0.05, 0.1, 0.2, 0.4, 0.8]
    eps = [epsilon(BOX_P, BOX_N, np.full(4, m), np.zeros(3), BOX_L, tangent=BOX_T).eps
           for m in mus]
    assert all(e > 0 for e in eps) and np.all(np.diff(eps) > 0), eps
    mu = np.full(4, 0.3)
    e8 = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, edges=8, tangent=BOX_T)
    e64 = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, edges=64, tangent=BOX_T)
    # the same 8-gon turned by π/8: not a subset of the 64-gon, still inscribed in the circle
    turn = np.tile([0.0, math.cos(math.pi / 8), math.sin(math.pi / 8)], (4, 1))
    e8t = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, edges=8, tangent=turn)
    c8, c64 = math.cos(math.pi / 8), math.cos(math.pi / 64)
    # (20.4): cos(π/e) ε_exact <= ε_e <= ε_exact, and the 8-gon is a subset of the 64-gon
    assert e8.eps <= e64.eps
    assert e64.eps <= min(e8.eps, e8t.eps) / c8
    assert max(e8.eps, e8t.eps) <= e64.eps / c64
    assert e64.eps / e8.eps - 1 < 1 / c8 - 1          # well inside the bound (0.027 vs 0.082)
    W = wrenches_by_hand(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, 8, BOX_T)
    assert np.allclose(primitive_wrenches(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, 8, BOX_T), W,
                       atol=1e-15)
    check_against_lp(W, e8, np.random.default_rng(1))


def test_torsion_adds_to_the_box_and_soft_fingers_close_a_two_contact_grasp():
    mu = np.full(4, 0.3)
    e0 = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, tangent=BOX_T)
    e1 = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, tangent=BOX_T,
                 torsion_limit=np.full(4, 1e-3))
    e2 = epsilon(BOX_P, BOX_N, mu, np.zeros(3), BOX_L, tangent=BOX_T,
                 torsion_limit=np.full(4, 1e-2))
    # more primitives: a superset hull; the weakest load (mostly the turn about x, held by
    # friction at 10 mm) gains from a spin capacity of 10 mm per N, not from 1 mm
    assert e1.primitives == e0.primitives + 8
    assert e1.eps == pytest.approx(e0.eps, rel=1e-12) and e2.eps > 1.4 * e0.eps
    # two antipodal contacts: the turn about their line is held only by torsion
    P, N = BOX_P[[0, 2]] * [1, 0, 0], BOX_N[[0, 2]]
    assert epsilon(P, N, [0.5, 0.5], np.zeros(3), BOX_L).eps == 0.0
    e = epsilon(P, N, [0.5, 0.5], np.zeros(3), BOX_L, torsion_limit=[1e-3, 1e-3])
    assert e.force_closure
    W = primitive_wrenches(P, N, [0.5, 0.5], np.zeros(3), BOX_L, torsion_limit=[1e-3, 1e-3])
    check_against_lp(W, e, np.random.default_rng(2), n_dirs=50)


def test_rigid_motion_of_the_whole_grasp_leaves_eps_unchanged():
    rng = np.random.default_rng(4)
    mu = np.array([0.3, 0.4, 0.25, 0.5])
    o = np.array([0.001, -0.002, 0.003])
    gamma = np.array([1e-3, 0, 2e-3, 0])
    e = epsilon(BOX_P, BOX_N, mu, o, BOX_L, tangent=BOX_T, torsion_limit=gamma)
    for _ in range(3):
        R = Rotation.random(random_state=rng).as_matrix()
        c = rng.normal(size=3) * 0.05
        r = epsilon(BOX_P @ R.T + c, BOX_N @ R.T, mu, R @ o + c, BOX_L, tangent=BOX_T @ R.T,
                    torsion_limit=gamma)
        assert r.eps == pytest.approx(e.eps, rel=1e-12)
        assert r.facets == e.facets and r.force_closure
        # the weakest direction turns with the grasp, (R f, R τ)
        assert r.weakest_direction @ np.kron(np.eye(2), R) @ e.weakest_direction \
            == pytest.approx(1.0, abs=1e-9)
    # ε depends on the origin (torques about it) and scales with ℓ only through τ/ℓ
    assert epsilon(BOX_P, BOX_N, mu, o + [0, 0, 0.01], BOX_L, tangent=BOX_T,
                   torsion_limit=gamma).eps != pytest.approx(e.eps, rel=1e-6)


def _without(grasp, friction=True, torsion=True):
    m = grasp.m
    return dataclasses.replace(
        grasp, friction=grasp.friction if friction else np.zeros(m),
        torsion=grasp.torsion if torsion and friction else np.zeros(m, dtype=bool),
        tangential_forces=grasp.tangential_forces if friction else np.zeros((m, 3)))


@pytest.mark.parametrize("name, needs_torsion", [("three_finger", False),
                                                  ("parallel_jaw", True)])
def test_examples_force_closure_only_with_friction(name, needs_torsion):
    g = load_grasp(EXAMPLES / f"{name}.json")
    e = grasp_epsilon(g, analyze(g))
    assert e.force_closure and e.eps > 0 and e.length == analyze(g).length
    g0 = _without(g, friction=False)
    e0 = grasp_epsilon(g0, analyze(g0))
    assert e0.eps == 0.0 and not e0.force_closure
    gt = _without(g, torsion=False)
    assert (grasp_epsilon(gt, analyze(gt)).eps == 0.0) == needs_torsion


def test_line_contacts_count_as_their_two_ends():
    # the V-block holds the shaft by line-like contacts except for the spin about its axis
    g = load_grasp(EXAMPLES / "shaft_vblock.json")
    e = grasp_epsilon(g, analyze(g))
    assert e.eps == 0.0 and e.rank == 5
    assert abs(e.weakest_direction[3]) == pytest.approx(1.0, abs=1e-9)   # the turn about x


def _strict(text):
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")
    return json.loads(text, parse_constant=bad)


def test_cli_json_and_summary_report_epsilon(capsys):
    from hertzfix.app.cli import main

    src = EXAMPLES / "three_finger.json"
    assert main(["analyze", str(src), "--json", "-"]) == 0
    out = _strict(capsys.readouterr().out)
    g = load_grasp(src)
    a = analyze(g)
    e = grasp_epsilon(g, a)
    eps = out["epsilon"]
    assert eps["value"] == pytest.approx(e.eps, rel=1e-12) and eps["value"] > 0.1
    assert eps["unit"] == "N per N of total normal force"
    assert eps["torque_scale_m"] == pytest.approx(out["quality"]["length"], rel=1e-15)
    assert eps["edges"] == 8 and eps["force_closure"] is True and eps["reason"] is None
    assert np.linalg.norm(eps["weakest_direction"]) == pytest.approx(1.0, abs=1e-12)
    assert main(["analyze", str(src)]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if "Ferrari–Canny ε" in x]
    assert lines == [f"  Ferrari–Canny ε = {e.eps:.3g} (cones with 8 edges, torques over ℓ = "
                     f"{a.length * 1e3:.4g} mm; force closure: yes)"]
    assert main(["analyze", str(EXAMPLES / "shaft_vblock.json"), "--json", "-"]) == 0
    eps = _strict(capsys.readouterr().out)["epsilon"]
    assert eps["value"] == 0.0 and eps["force_closure"] is False
    assert "span only 5 of 6" in eps["reason"]



def _cube_contact(p, n, finger):
    a = np.eye(3)[np.argmin(np.abs(n))]
    d1 = a - (a @ n) * n
    d1 /= np.linalg.norm(d1)
    return {"point": p.tolist(), "normal": n.tolist(), "force": 10.0, "finger": finger,
            "part_curvature": {"principal": [0, 0], "directions": [d1.tolist(),
                                                                    np.cross(n, d1).tolist()]}}


def test_a_line_contact_counts_as_its_two_ends(tmp_path):
    # six of the cube's frictionless contacts (never force closure as points); contact 3 on the
    # face y = −H made a line contact along z, 10 mm long (ends at z = −3, 7 mm, on the face):
    # its ends make the seventh primitive
    sphere = {"shape": "sphere", "radius": 0.005, "material": "bearing-steel"}
    line = {"shape": "cylinder", "radius": 0.005, "length": 0.01, "axis": [0, 0, 1],
            "material": "bearing-steel"}
    cs = [_cube_contact(CUBE_P[i], CUBE_N[i], line if i == 3 else sphere) for i in range(6)]
    (tmp_path / "line.json").write_text(json.dumps({
        "format": "hertzfix.grasp/1", "origin": [0, 0, 0],
        "part": {"material": "aluminium-6061"}, "contacts": cs}))
    g = load_grasp(tmp_path / "line.json")
    a = analyze(g)
    assert [c.law for c in a.contacts] == ["point"] * 3 + ["line"] + ["point"] * 2
    e = grasp_epsilon(g, a)
    ends = g.points[3] + np.outer([-0.005, 0.005], [0, 0, 1.0])
    P = np.vstack([g.points[:3], ends, g.points[4:]])
    N = g.normals[[0, 1, 2, 3, 3, 4, 5]]
    by_hand = epsilon(P, N, np.zeros(7), g.origin, a.length)
    assert e.force_closure and e.primitives == 7
    assert e.eps == pytest.approx(by_hand.eps, rel=1e-12) and e.eps > 0.01
    assert epsilon(g.points, g.normals, np.zeros(6), g.origin, a.length).eps == 0.0
