"""hertzfix.planners: certificates of every plan (equilibrium, stress limits, contacts on the
surface, reachable, normals into the part, preload gap and force bounds), the swap planner
against exhaustive search and random search, determinism, the analyze round trip, keep-outs,
clear refusals of impossible requests, and a smoke test of benchmarks/bench_planner.py.

Kept fast (well under a minute): few candidates and short time limits.
"""

from __future__ import annotations

import importlib.util
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hertzfix.app.cli import main
from hertzfix.app.plan_files import write_plan
from hertzfix.errors import PlanningError
from hertzfix.geometry.part import Candidates, load_part
from hertzfix.geometry.reach import reachable
from hertzfix.materials import get_material, parse_material
from hertzfix.planners import PlanSettings, build_problem, get_planner
from hertzfix.planners.api import plan_part
from hertzfix.planners.base import Evaluator, Trace
from hertzfix.planners.evaluate import screen, screen_swaps
from hertzfix.planners.problem import candidate_terms
from hertzfix.planners.swap import _neighbours, distinct_draws, kick_sets

ROOT = Path(__file__).resolve().parents[1]
PARTS = ROOT / "examples" / "parts"
TIP = parse_material("bearing-steel")
ALU = parse_material("aluminium-6061")

#: Relative equilibrium residual of a finished plan: Clarabel solves to ~1e-8; tol.equilibrium_rel
#: (1e-6) is what the core calls "in equilibrium".
EQ_REL = 1e-6
#: Force bounds and stress limits hold to the conic solver's feasibility tolerance (~1e-8
#: relative); 1e-6 leaves margin. Stress goes as F^(1/3), so this is looser still on stress.
SOLVER_REL = 1e-6


def settings(**kw) -> PlanSettings:
    base = dict(contacts=7, tip_radius=5e-3, tip_material=TIP, part_material=ALU,
                candidates=200, restarts=2, time_limit=20.0)
    base.update(kw)
    return PlanSettings(**base)


@pytest.fixture(scope="module")
def bracket():
    return load_part(PARTS / "l_bracket.stl")


@pytest.fixture(scope="module")
def bracket_plan(bracket):
    return plan_part(bracket, settings())


def restricted(problem, idx):
    """The problem with only the candidates ``idx``."""
    idx = np.asarray(idx)
    return replace(problem, terms=problem.terms.take(idx),
                   candidates=problem.candidates.select(idx))


def search(problem, planner, seed=0, deadline=None, max_evaluations=None):
    ev = Evaluator(problem, Trace(), deadline=deadline, max_evaluations=max_evaluations)
    return get_planner(planner).plan(problem, ev, np.random.default_rng(seed))


def check_certificates(result, part=None):
    """Every certificate a finished plan must carry (see the module docstring)."""
    p = result.problem
    s = p.settings
    part = part or p.part
    g, a, pre = result.finished.grasp, result.finished.analysis, result.finished.preload
    assert g.m == s.contacts
    assert a.equilibrium_relative < EQ_REL
    assert a.stable
    assert result.quality > 0
    ratios = np.array([c.stress_ratio for c in a.contacts])
    # first yield / SF at every contact: ratio <= 1 to the solver accuracy (stress ∝ F^(1/3))
    assert np.all(ratios <= 1 + SOLVER_REL)
    # contacts on the surface: refinement projects onto the mesh, so only round-off remains
    closest, dist, face = trimesh.proximity.closest_point(part.mesh, g.points)
    assert np.all(dist < 1e-9 * part.mesh.scale)
    # normals into the part: against the facet normal (curved faces are fitted, coarse
    # tessellations tilt facets by a few degrees, hence 0.9) and by a step inside
    assert np.all(np.einsum("ij,ij->i", g.normals, part.mesh.face_normals[face]) < -0.9)
    assert np.all(part.mesh.contains(g.points + 1e-3 * part.mesh.scale * g.normals))
    # reachable by the tip along its approach
    k = np.asarray(g.part_curvatures)
    cands = Candidates(points=g.points, normals=g.normals, k1=k[:, 0], k2=k[:, 1],
                       d1=g.part_directions[:, 0], d2=g.part_directions[:, 1], face=face,
                       edge_distance=np.full(g.m, np.inf), region=np.zeros(g.m, int),
                       flat=np.zeros(g.m, bool))
    assert reachable(part, cands, s.tip_radius, p.approach_length).all()
    # the stiffest-preload certificate: dual bound above the primal value, forces within bounds
    assert pre.gap >= -SOLVER_REL * abs(pre.lambda_min)
    terms = candidate_terms(g.points, g.normals, k, g.part_directions, s.tip_radius, p.E_star,
                            p.p_allow, p.origin, p.L_inv)
    f_min = s.min_force_fraction * terms.f_max.min()
    assert np.all(g.forces >= f_min * (1 - SOLVER_REL))
    assert np.all(g.forces <= terms.f_max * (1 + SOLVER_REL))
    if s.total_force is not None:
        assert g.forces.sum() <= s.total_force * (1 + SOLVER_REL)


# ------------------------------------------------------------------------------- certificates

def test_bracket_plan_carries_all_certificates(bracket_plan):
    check_certificates(bracket_plan)
    assert not bracket_plan.cut_by_time_limit
    assert bracket_plan.refined_quality >= bracket_plan.search_quality
    assert set(bracket_plan.timings) >= {"load", "candidates", "search", "refine",
                                         "preload_and_analysis", "total"}


def test_scaled_objective_plan_on_the_shaft():
    part = load_part(PARTS / "shaft_flat.stl")
    result = plan_part(part, settings(objective="scaled", time_limit=10.0))
    check_certificates(result)
    assert result.quality == pytest.approx(result.finished.analysis.scaled_lambda_min)


def test_keep_out_box_and_normal_are_respected(bracket):
    lo, hi = bracket.mesh.bounds
    cut = lo[2] + 0.75 * (hi[2] - lo[2])             # the top quarter
    box = ((float(lo[0] - 1.0), float(lo[1] - 1.0), float(cut)), tuple(hi + 1.0))
    fillet = ((0.0, 1.0, 1.0), math.radians(30.0))   # the fillet between the plates faces (0, 1, 1)
    result = plan_part(bracket, settings(keep_out_boxes=(box,), keep_out_normals=(fillet,),
                                         time_limit=10.0, candidates=300))
    check_certificates(result)
    g = result.finished.grasp
    assert np.all(g.points[:, 2] < cut)               # none in the box (z >= cut)
    axis = np.array([0, 1.0, 1.0]) / math.sqrt(2)
    assert np.all(-g.normals @ axis < math.cos(math.radians(30)))
    ex = result.problem.excluded
    assert ex["keep_out_box"] > 0 and ex["keep_out_normal"] > 0


# -------------------------------------------------------------------------- search quality

def load_bench():
    """benchmarks/bench_planner.py as a module (the benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location("bench_planner",
                                                  ROOT / "benchmarks" / "bench_planner.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


def small_instances(problem, size, count, seed):
    """``count`` candidate subsets of ``size`` with an exhaustive optimum worth finding.

    The subsets are the benchmark's (bench_planner.small_instances: one random feasible
    full-rank 7-set planted among size − 7 random others, since random subsets of a prismatic
    part's candidates rarely hold one). Returns [(restricted problem, exhaustive Plan)].
    """
    subsets = load_bench().small_instances(problem, size, count, seed)
    return [(small, search(small, "exhaustive")) for small in subsets]


@pytest.mark.parametrize("name", ["l_bracket", "shaft_flat", "housing"])
def test_swap_finds_the_exhaustive_optimum_on_small_sets(name):
    problem = build_problem(load_part(PARTS / f"{name}.stl"), settings(candidates=150,
                                                                       restarts=4))
    instances = small_instances(problem, 15, 3, seed=1)   # C(15, 7) = 6435 sets each
    assert len(instances) == 3
    for small, best in instances:
        assert best.quality > 0
        plan = search(small, "swap")
        assert plan.quality == pytest.approx(best.quality, rel=1e-9)


def test_swap_neighbourhood_closed_form_matches_screening(bracket):
    problem = build_problem(bracket, settings(candidates=150))
    s = problem.settings
    ev = Evaluator(problem)
    n = len(problem.terms)
    rng = np.random.default_rng(3)
    starts = np.sort(np.argpartition(rng.random((512, n)), 7, axis=1)[:, :7], axis=1)
    current = starts[int(np.argmax(ev(starts)))]
    sets, fast = screen_swaps(problem.terms, current, s.min_force_fraction, s.total_force,
                              problem.quality)
    ref_sets = _neighbours(current, n)
    order, ref_order = np.lexsort(sets.T[::-1]), np.lexsort(ref_sets.T[::-1])
    np.testing.assert_array_equal(sets[order], ref_sets[ref_order])
    ref = screen(problem.terms, ref_sets, s.min_force_fraction, s.total_force,
                 problem.quality).score[ref_order]
    fast = fast[order]
    # the same null vectors by another route: agreement to round-off (λ_min to ~1e-13)
    np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-12)
    # with a floor, the swaps above it keep their exact scores and the best swap is unchanged
    q0 = float(ev(current[None])[0])
    _, bounded = screen_swaps(problem.terms, current, s.min_force_fraction, s.total_force,
                              problem.quality, floor=float(problem.lambda_of_quality(q0)))
    bounded = bounded[order]
    above = ref >= q0
    np.testing.assert_allclose(bounded[above], ref[above], rtol=1e-10)
    assert np.all(bounded[~above] < q0)


def test_swap_beats_random_search_at_equal_evaluations(bracket):
    """At the same number of screened sets (not the same wall time, which depends on the
    machine's load), the swap search finds a better set than random sampling."""
    problem = build_problem(bracket, settings(candidates=300))
    swap = search(problem, "swap", max_evaluations=60_000)
    rand = search(problem, "random", max_evaluations=swap.evaluations)
    assert 0 < swap.evaluations <= 60_000 + len(problem.terms) * 7   # one swap round may finish
    assert rand.evaluations == swap.evaluations
    assert swap.quality > rand.quality


def test_same_seed_gives_the_same_plan(bracket, bracket_plan):
    again = plan_part(bracket, settings())
    assert not again.cut_by_time_limit
    a, b = bracket_plan.finished.grasp, again.finished.grasp
    np.testing.assert_array_equal(a.points, b.points)
    # the same contacts; the forces come from re-solving the conic program, whose cached
    # instance (and, after an "almost solved" first attempt, its retry) may land differently
    # within the solver's accuracy (gaps 1e-8..1e-10: seen 3e-9 relative in the forces)
    np.testing.assert_allclose(a.forces, b.forces, rtol=1e-7)
    assert again.restarts == bracket_plan.restarts


# -------------------------------------------------------------------------------- round trip

def test_plan_file_round_trips_through_analyze(bracket_plan, tmp_path, capsys):
    data = write_plan(bracket_plan, tmp_path / "plan", render=False)
    assert data["format"] == "hertzfix.plan/1"
    out = tmp_path / "analysis.json"
    assert main(["analyze", str(tmp_path / "plan" / "plan.json"), "--json", str(out)]) == 0
    capsys.readouterr()
    K = np.array(json.loads(out.read_text())["K"])
    K0 = np.array(data["analysis"]["K"])
    assert np.abs(K - K0).max() <= 1e-12 * np.abs(K0).max()


# ------------------------------------------------------------------------------- refusals

def test_too_few_contacts_is_refused(bracket):
    with pytest.raises(PlanningError, match="at least 2 contacts"):
        build_problem(bracket, settings(contacts=1))


def test_a_tip_larger_than_the_part_is_refused(bracket):
    with pytest.raises(PlanningError, match="larger than the part"):
        build_problem(bracket, settings(tip_radius=0.2))


def test_no_reachable_candidates_is_refused(bracket):
    lo, hi = bracket.mesh.bounds
    box = (tuple(lo - 1.0), tuple(hi + 1.0))
    with pytest.raises(PlanningError, match="no candidate contacts left"):
        build_problem(bracket, settings(keep_out_boxes=(box,)))


def test_too_few_reachable_candidates_names_the_exclusions(bracket):
    # two boxes leave only the corner strip x, y > max − 10 mm: a couple of candidates
    lo, hi = bracket.mesh.bounds
    boxes = ((tuple(lo - 1), (hi[0] - 0.01, hi[1] + 1, hi[2] + 1)),
             (tuple(lo - 1), (hi[0] + 1, hi[1] - 0.01, hi[2] + 1)))
    with pytest.raises(PlanningError,
                       match=r"only \d+ reachable candidate contacts .*keep_out_box"):
        build_problem(bracket, settings(keep_out_boxes=boxes))


# ------------------------------------------------------------------------------- benchmark

def test_benchmark_quick_runs(tmp_path, capsys):
    bench = load_bench()
    assert bench.main(["--quick", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"large_part", "exhaustive", "versus_random"} <= data.keys()
    assert data["large_part"]["timings"]["total"] > 0
    assert 0 < data["exhaustive"]["found_fraction"] <= 1
    assert all(r["ratio"] > 0 for r in data["versus_random"])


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


def test_an_evaluation_budget_is_met_exactly_by_random_sampling(bracket):
    """Evaluator(max_evaluations=N): random sampling screens exactly N sets (its last batch is
    cut), whatever the wall time; the swap search stops within one swap round of N."""
    problem = build_problem(bracket, settings(candidates=120))
    rand = search(problem, "random", max_evaluations=5000)
    assert rand.evaluations == 5000
    swap = search(problem, "swap", max_evaluations=5000)
    assert 5000 <= swap.evaluations <= 5000 + 7 * (len(problem.terms) - 7) + 2048


def test_plan_files_drawn_in_two_processes_are_the_serial_ones(bracket_plan, tmp_path,
                                                               monkeypatch):
    """write_plan(jobs=2) draws plan.png's orthographic half and convergence.png in two forked
    children (this process draws only the isometric half: the children's work was used, not
    redone here): the same bytes as a serial run, and all four files are written."""
    import hertzfix.app.plan_files as plan_files

    one = tmp_path / "one"
    two = tmp_path / "two"
    write_plan(bracket_plan, one)
    draw = plan_files.draw_plan_half
    converge = plan_files.render_convergence
    calls = []
    monkeypatch.setattr(plan_files, "draw_plan_half",
                        lambda scene, half: (calls.append(half), draw(scene, half))[1])
    monkeypatch.setattr(plan_files, "render_convergence",
                        lambda *a, **k: (calls.append("convergence"), converge(*a, **k))[1])
    write_plan(bracket_plan, two, jobs=2)
    assert calls == ["iso"]
    for name in ("plan.png", "convergence.png", "plan.json", "plan.html"):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name


def test_a_failing_picture_child_raises_its_error_and_writes_no_plan(bracket_plan, tmp_path,
                                                                     monkeypatch):
    """The child's half fails (as the parent's redraw of it then does): its error is raised in
    the parent, and neither plan.png nor plan.json is written."""
    import hertzfix.app.plan_files as plan_files
    from hertzfix.errors import InvalidInput

    draw = plan_files.draw_plan_half
    calls = []

    def broken(scene, half):
        calls.append(half)
        if half == "views":
            raise InvalidInput("render: broken on purpose")
        return draw(scene, half)

    monkeypatch.setattr(plan_files, "draw_plan_half", broken)
    with pytest.raises(InvalidInput, match="broken on purpose"):
        write_plan(bracket_plan, tmp_path / "p", html=False, jobs=2)
    assert calls == ["iso", "views"]       # the parent's own calls: its half, then the redraw
    assert not (tmp_path / "p" / "plan.png").exists()
    assert not (tmp_path / "p" / "plan.json").exists()


def test_a_failing_convergence_child_raises_its_error_and_writes_no_plan(bracket_plan,
                                                                         tmp_path, monkeypatch):
    """convergence.png's child fails (as the parent's redraw of it then does): its error is
    raised in the parent, and plan.json is not written."""
    import hertzfix.app.plan_files as plan_files
    from hertzfix.errors import InvalidInput

    calls = []

    def broken(*args, **kwargs):
        calls.append("convergence")
        raise InvalidInput("render: convergence broken on purpose")

    monkeypatch.setattr(plan_files, "render_convergence", broken)
    with pytest.raises(InvalidInput, match="convergence broken on purpose"):
        write_plan(bracket_plan, tmp_path / "p", html=False, jobs=2)
    assert calls == ["convergence"]        # the parent's redraw only: the child's call failed
    assert not (tmp_path / "p" / "plan.json").exists()


def test_distinct_draws_are_distinct_and_uniform():
    """Each row holds k distinct values of [0, n); over many rows every ordered k-tuple of
    distinct values is equally frequent (n = 5, k = 2: 20 tuples, 10,000 expected each, within
    5 standard deviations), and k = 1 is a plain uniform draw."""
    rng = np.random.default_rng(3)
    n, k, rows = 5, 2, 200_000
    d = distinct_draws(rng, n, k, rows)
    assert d.shape == (rows, k) and d.min() >= 0 and d.max() < n
    assert np.all(d[:, 0] != d[:, 1])
    counts = np.bincount(d[:, 0] * n + d[:, 1], minlength=n * n).reshape(n, n)
    assert np.all(np.diag(counts) == 0)
    off = counts[~np.eye(n, dtype=bool)]
    expected = rows / (n * (n - 1))
    sd = math.sqrt(expected * (1 - 1 / (n * (n - 1))))
    assert np.all(np.abs(off - expected) < 5 * sd), off
    one = distinct_draws(rng, 7, 1, 70_000)[:, 0]
    assert np.all(np.abs(np.bincount(one, minlength=7) - 10_000) < 5 * math.sqrt(10_000 * 6 / 7))


def test_kick_sets_swap_exactly_kick_size_members():
    """A kick replaces ``size`` members of the set by as many candidates from outside it: each
    sorted row shares m − size members with the set, and every position and outside candidate
    is kicked about equally often."""
    rng = np.random.default_rng(4)
    current = np.array([2, 5, 9, 11, 20, 31, 40])
    outside = np.setdiff1d(np.arange(50), current)
    sets = kick_sets(current, outside, rng, batch=20_000, size=2)
    assert np.all(np.diff(sets, axis=1) > 0)                       # sorted, distinct
    kept = np.isin(sets, current).sum(axis=1)
    assert np.all(kept == len(current) - 2)
    new = sets[~np.isin(sets, current)]
    assert np.all(np.isin(new, outside))
    left = np.array([np.setdiff1d(current, row) for row in sets[:2000]])
    out_counts = np.bincount(np.searchsorted(current, left.ravel()), minlength=7)
    assert np.all(np.abs(out_counts - 4000 / 7) < 5 * math.sqrt(4000 / 7))
    in_counts = np.bincount(np.searchsorted(outside, new), minlength=len(outside))
    per = 2 * 20_000 / len(outside)
    assert np.all(np.abs(in_counts - per) < 5 * math.sqrt(per))
