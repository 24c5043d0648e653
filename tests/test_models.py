"""Search models (planners.problem.MODELS): the classic linear-spring and first-order-only
models used to measure what the usual practice loses."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hertzfix.materials import get_material
from hertzfix.part import load_part
from hertzfix.planners import PlanSettings, build_problem
from hertzfix.planners.api import plan_part
from hertzfix.planners.evaluate import screen

PART = Path(__file__).resolve().parents[1] / "examples" / "parts" / "housing.stl"
SETTINGS = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                        part_material=get_material("aluminium-6061"), candidates=300,
                        restarts=1, time_limit=20)


@pytest.fixture(scope="module")
def problems():
    part = load_part(PART)
    return {m: build_problem(part, replace(SETTINGS, model=m))
            for m in ("hertz", "first-order", "linear")}


def feasible_set(problem):
    rng = np.random.default_rng(0)
    n = len(problem.terms)
    sets = np.sort(np.argsort(rng.random((4000, n)), axis=1)[:, :7], axis=1)
    r = screen(problem.terms, sets, 0.05, None)
    return sets[np.argmax(np.where(r.feasible, r.lam, -np.inf))]


def test_models_screen_as_defined(problems):
    """For one feasible set: first order = Hertz without Σ f Ψ̃; linear = Σ k g̃ g̃ᵀ with k the
    Hertz f' at the stress-limited force, whatever the preload."""
    h, fo, lin = problems["hertz"], problems["first-order"], problems["linear"]
    idx = feasible_set(h)
    rh = screen(h.terms, idx[None], 0.05, None)
    f = rh.forces[0]
    t = h.terms.take(idx)
    fp = 1.5 * np.cbrt(t.c**2 * f)
    K1 = (t.Gw * fp[:, None]).T @ t.Gw
    K = K1 + np.einsum("i,ijk->jk", f, t.Psiw)
    assert rh.lam[0] == pytest.approx(np.linalg.eigvalsh(K)[0], rel=1e-10)
    assert screen(fo.terms, idx[None], 0.05, None).lam[0] == pytest.approx(
        np.linalg.eigvalsh(K1)[0], rel=1e-10)
    k = 1.5 * np.cbrt(t.c**2 * t.f_max)
    K_lin = (t.Gw * k[:, None]).T @ t.Gw
    assert screen(lin.terms, idx[None], 0.05, None).lam[0] == pytest.approx(
        np.linalg.eigvalsh(K_lin)[0], rel=1e-10)
    assert np.all(lin.terms.Psi == 0) and np.all(fo.terms.Psi == 0)


def test_linear_model_plan_is_finished_with_full_hertz():
    res = plan_part(PART, replace(SETTINGS, model="linear"))
    a = res.finished.analysis
    assert res.to_dict()["settings"]["model"] == "linear"
    assert np.abs(a.K_second_order).max() > 0          # the analysis has the curvature term
    assert a.equilibrium_relative < 1e-6 and a.stable


def test_plan_analysis_uses_the_plan_s_criterion_and_safety_factor():
    """The finished plan's analysis reports stress ratios with the settings' SF and criterion,
    and the preload keeps every contact at or below first yield / SF (ratio <= 1)."""

    s = replace(SETTINGS, safety_factor=2.5, criterion="von-mises", candidates=150,
                restarts=1, time_limit=15.0)
    a = plan_part(PART, s).finished.analysis
    assert all(c.safety_factor == 2.5 and c.criterion == "von-mises" for c in a.contacts)
    assert max(c.stress_ratio for c in a.contacts) <= 1 + 1e-6     # solver accuracy ~1e-8
