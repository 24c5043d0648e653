"""The refinement on the surface (planners.refine): the batched evaluation of moved contact sets
against one set at a time and against the search's own screening, and the compass search's
stopping certificate (no move of its last step improves the quality, or would keep the contacts
reachable), on the bundled L-bracket."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hertzfix.geometry.part import load_part
from hertzfix.geometry.reach import reachable
from hertzfix.materials import parse_material
from hertzfix.planners import PlanSettings, build_problem
from hertzfix.planners.base import Evaluator, Trace
from hertzfix.planners.evaluate import screen
from hertzfix.planners.parallel import plan_search
from hertzfix.planners.refine import (
    LAST_STEP,
    MAX_EVALUATIONS,
    MIN_GAIN,
    SurfaceMoves,
    refine_contacts,
)

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


@pytest.fixture(scope="module")
def searched():
    """(problem, best indices of a seeded two-restart search) on the L-bracket."""
    s = PlanSettings(contacts=7, tip_radius=5e-3, tip_material=parse_material("bearing-steel"),
                     part_material=parse_material("aluminium-6061"), candidates=300, restarts=2)
    problem = build_problem(load_part(PARTS / "l_bracket.stl"), s)
    plan = plan_search(problem, Evaluator(problem, Trace()), np.random.default_rng(3))
    return problem, np.asarray(plan.indices)


def test_batched_moves_score_as_one_set_at_a_time(searched):
    problem, idx = searched
    moves = SurfaceMoves(problem, idx)
    X = np.random.default_rng(0).uniform(-1.0, 1.0, (24, 2 * len(idx)))
    X[0] = 0.0                      # the unmoved set
    X[1] = 0.0
    X[1, 0] = 1e-3                  # one contact moved a little
    scores, made = moves(X)
    for b in range(len(X)):
        one, its = moves(X[b:b + 1])
        assert one[0] == pytest.approx(scores[b], rel=1e-12, abs=0.0) or (
            np.isneginf(one[0]) and np.isneginf(scores[b]))
        assert (its[0] is None) == (made[b] is None)
    # unmoved, the set scores as the search screened it
    s = problem.settings
    q0 = screen(problem.terms.take(idx), np.arange(len(idx))[None], s.min_force_fraction,
                s.total_force, problem.quality).score[0]
    assert scores[0] == pytest.approx(q0, rel=1e-12)
    # an accepted move's contacts are the moved points, on the mesh, in their regions
    terms, cands = SurfaceMoves.contacts(made[1])
    assert len(terms) == len(idx)
    assert np.array_equal(cands.region, problem.candidates.region[idx])
    assert np.linalg.norm(cands.points[0] - problem.candidates.points[idx[0]]) == pytest.approx(
        1e-3 * moves.spacing, rel=1e-3)
    np.testing.assert_allclose(cands.points[1:], problem.candidates.points[idx[1:]], atol=1e-12)
    # a set whose contact left the surface's reach of its region scores -inf, with no contacts
    rejected = [b for b in range(len(X)) if made[b] is None]
    assert all(np.isneginf(scores[b]) for b in rejected)


def test_compass_search_stops_at_a_certified_local_optimum(searched):
    problem, idx = searched
    report: dict = {}
    ev = Evaluator(problem, Trace())
    # a cap far above the planner's (MAX_EVALUATIONS): this seeded set needs ~2.4k sets since
    # the exact clearance of issue 26 changed the search's path; the certificate is what counts
    cap = 10 * MAX_EVALUATIONS
    terms, q = refine_contacts(problem, idx, ev, max_evaluations=cap, report=report)
    assert terms is not None
    assert report["evaluations"] < cap                   # it stopped by itself
    assert ev.trace.evaluations == report["evaluations"]
    s = problem.settings
    q0 = screen(problem.terms.take(idx), np.arange(len(idx))[None], s.min_force_fraction,
                s.total_force, problem.quality).score[0]
    assert q > q0
    moves = SurfaceMoves(problem, idx)
    x = report["x"]
    at_x, made = moves(x[None])
    assert at_x[0] == pytest.approx(q, rel=1e-12)         # the quality reported is the set's
    refined, cands = SurfaceMoves.contacts(made[0])
    np.testing.assert_allclose(refined.points, terms.points, rtol=0, atol=1e-15)
    assert reachable(problem.part, cands, s.tip_radius, problem.approach_length).all()
    # the certificate: the search ended below LAST_STEP after a poll of twice its final step in
    # which no move improved by MIN_GAIN while keeping the moved contact reachable
    last = 2 * report["step"]
    assert last < 2 * LAST_STEP
    poll = np.clip(x + last * np.vstack([np.eye(len(x)), -np.eye(len(x))]), -1, 1)
    scores, made = moves(poll)
    better = np.flatnonzero(scores > q + MIN_GAIN * abs(q))
    for b in better:
        _, c = SurfaceMoves.contacts(made[b])
        assert not reachable(problem.part, c, s.tip_radius, problem.approach_length).all()


def test_refinement_is_deterministic_and_bounded(searched):
    problem, idx = searched
    a = refine_contacts(problem, idx, Evaluator(problem, Trace()))
    b = refine_contacts(problem, idx, Evaluator(problem, Trace()))
    assert a[1] == b[1]
    np.testing.assert_array_equal(a[0].points, b[0].points)
    report: dict = {}
    c = refine_contacts(problem, idx, Evaluator(problem, Trace()), max_evaluations=30,
                        report=report)
    assert report["evaluations"] <= 30
    assert c[1] <= a[1]
