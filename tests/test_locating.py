"""Locating error (issue 12 item 3; docs/theory.md §11): the formula against moving a tip in the
nonlinear solve, the worst case against brute force, conditioning."""

import itertools
from pathlib import Path

import numpy as np
import pytest

from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.loads import contact_model, reference_pose, solve_equilibrium
from hertzfix.mechanics.locating import (
    locating_report,
    point_sensitivity,
    pose_sensitivity,
    rss_error,
    worst_error,
)

EX = Path(__file__).resolve().parents[1] / "examples" / "grasps"


@pytest.mark.parametrize("j", [0, 6, 10])
def test_formula_matches_moving_one_tip_in_the_nonlinear_solve(j):
    g = load_grasp(EX / "block_321.json")
    a = analyze(g)
    model = contact_model(g, a)
    ref = reference_pose(model)
    eps = 1e-8                      # 10 nm: well inside the linear range (δ0 ≈ 2.8 µm)
    shift = np.zeros(g.m)
    shift[j] = eps
    f0 = float(np.sum(model.law.force(model.delta0)))
    moved = solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3),
                              start=ref, tip_shift=shift, atol=1e-12 * f0)
    assert moved.converged
    from scipy.spatial.transform import Rotation
    q = np.concatenate([moved.t - ref.t, Rotation.from_matrix(moved.R @ ref.R.T).as_rotvec()])
    G = np.array([c.gradient for c in a.contacts])
    fp = np.array([c.stiffness for c in a.contacts])
    S = pose_sensitivity(a.K, G, fp)
    # docs/theory.md §11 reports 1e-3 agreement for this check
    np.testing.assert_allclose(q, S[:, j] * eps, atol=1e-3 * np.abs(S[:, j] * eps).max())


def test_worst_case_is_the_brute_force_maximum_and_rss_the_frobenius_norm():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(3, 9))
    worst, exact = worst_error(B, eps=1.0)
    brute = max(np.linalg.norm(B @ np.array(s)) for s in itertools.product((-1, 1), repeat=9))
    assert exact and worst == pytest.approx(brute, rel=1e-12)
    # random interior points never beat it
    e = rng.uniform(-1, 1, size=(2000, 9))
    assert np.linalg.norm(e @ B.T, axis=1).max() <= worst
    # parallel columns add up: worst = Σ |b_i|
    P = np.outer([1.0, 2.0, -2.0], rng.normal(size=6))
    assert worst_error(P, eps=1.0)[0] == pytest.approx(3 * np.abs(P[0]).sum(), rel=1e-12)
    # RSS of independent unit errors: E|Bε|² = ‖B‖_F² (checked by sampling ±1 errors)
    s = rng.choice([-1.0, 1.0], size=(200000, 9))
    mc = np.sqrt(np.mean(np.sum((s @ B.T) ** 2, axis=1)))
    assert rss_error(B, eps=1.0) == pytest.approx(mc, rel=1e-2)


def test_report_of_block_and_shaft():
    g = load_grasp(EX / "block_321.json")
    a = analyze(g)
    rep = locating_report(g, a, {"corner": [0.05, 0.03, 0.02]})
    assert rep.rank == 6 and rep.condition_number is not None and rep.condition_number >= 1
    rss, worst, exact = rep.points["corner"]
    # E|Bε|² = ‖B‖_F² for ±1 errors <= the max; and |Bε| <= Σ|b_i| <= sqrt(m) ‖B‖_F
    assert exact and rss <= worst <= 12 ** 0.5 * rss * (1 + 1e-12)
    # point sensitivity = pose sensitivity moved to the point (u = t + θ × (x − o))
    B = point_sensitivity(rep.sensitivity, g.origin, np.array([0.05, 0.03, 0.02]))
    q = rep.sensitivity[:, 3]
    np.testing.assert_allclose(B[:, 3], q[:3] + np.cross(q[3:], [0.05, 0.03, 0.02]))
    # the shaft in its V-block spins freely about its axis: not deterministic
    s = load_grasp(EX / "shaft_vblock.json")
    rs = locating_report(s, analyze(s), {})
    assert rs.rank == 5 and rs.condition_number is None
