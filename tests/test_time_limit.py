"""--time-limit is honoured: the search stops in time and returns the best plan so far."""

import time
from pathlib import Path

from hertzfix.materials import get_material
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part

PART = Path(__file__).resolve().parents[1] / "examples" / "parts" / "housing.stl"


def test_time_limit_cuts_a_long_multistart():
    limit = 5.0
    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), candidates=600,
                     restarts=1000, time_limit=limit)
    t0 = time.perf_counter()
    res = plan_part(PART, s, started=t0)
    elapsed = time.perf_counter() - t0
    # 1000 restarts take minutes; the limit must cut them. Margin: the final preload program
    # (~0.3–1 s, kept as FINISH_RESERVE) is not interruptible and this machine is shared.
    assert res.cut_by_time_limit
    assert elapsed <= limit * 1.3
    assert res.finished.analysis.stable and res.quality > 0
    assert len(res.restarts) < 1000


def test_the_command_counts_its_imports_and_pictures_and_says_when_it_ran_over(tmp_path,
                                                                               capsys):
    """``hertzfix plan --time-limit`` bounds the whole command: with a limit of 12 s and 1000
    restarts it ends within it (pictures included; 1.3x margin for this shared machine); with
    0.3 s, which loading and preparing the part alone exceed, it still plans (the search gets
    its minimum) and warns, in one line, that it ran over and why."""
    from hertzfix.app.cli import main

    bracket = PART.with_name("l_bracket.stl")
    t0 = time.perf_counter()
    code = main(["plan", str(bracket), "--out", str(tmp_path / "a"), "--restarts", "1000",
                 "--candidates", "300", "--time-limit", "12", "--quiet"])
    took = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 0 and (tmp_path / "a" / "plan.png").exists()
    assert took <= 12 * 1.3, err
    code = main(["plan", str(bracket), "--out", str(tmp_path / "b"), "--candidates", "300",
                 "--time-limit", "0.3", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0 and (tmp_path / "b" / "plan.json").exists()
    lines = [x for x in err.splitlines() if "over --time-limit 0.3 s" in x]
    assert len(lines) == 1 and "preparing the part took" in lines[0]


def test_the_time_kept_after_the_search_follows_the_machine(monkeypatch):
    """The reserves for the stages after the search are seconds measured on a reference machine
    times its slowdown here (hertzfix.processes.machine_slowdown: the pace of a fixed workload
    over the reference's, at least 1). A machine measured 10x slower keeps 10x as much, which
    leaves a 6 s search its minimum; one measured faster than the reference keeps the reference's
    seconds, and its search runs until ~5 s."""
    import hertzfix.planners.api as api
    from hertzfix.app.cli import DRAW_IMPORT_RESERVE, render_reserve
    from hertzfix.processes import PACE_REFERENCE, machine_pace, machine_slowdown

    assert machine_slowdown(PACE_REFERENCE / 2) == 1.0
    assert machine_slowdown(2 * PACE_REFERENCE) == 2.0
    assert 0 < machine_pace(3) < 1.0
    for parallel in (True, False):
        assert render_reserve(96_000, parallel, 2.0) == 2 * render_reserve(96_000, parallel, 1.0)
        assert render_reserve(96_000, parallel) == render_reserve(20_000, parallel)
        assert render_reserve(20_000, parallel) > render_reserve(1_000, parallel)
    import sys
    if "matplotlib.figure" not in sys.modules:   # one process: the import is kept for too
        assert render_reserve(1_000, False) > DRAW_IMPORT_RESERVE

    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), candidates=300,
                     restarts=1000, time_limit=6.0, jobs=1)
    searched, given = {}, {}
    for factor in (10.0, 0.5):
        monkeypatch.setattr(api, "machine_pace", lambda f=factor: f * PACE_REFERENCE)
        t0 = time.perf_counter()
        res = api.plan_part(PART.with_name("l_bracket.stl"), s, started=t0,
                            reserve=lambda part, slow, f=factor: given.setdefault(f, slow) * 0.2)
        assert res.timings["slowdown"] == given[factor] == max(1.0, factor)
        searched[factor] = res.timings["search"]
        assert time.perf_counter() - t0 <= 6.0 * 1.3
    # slow: 6 s - (0.45 + 0.3 + 0.2) x 10 leaves nothing: the minimum search (0.2 s, x 0.75)
    assert searched[10.0] < 0.6
    # fast: 6 s - ~1 s kept - the preparation (0.3 s here, up to ~1.5 s on a slow machine):
    # the search gets all but the refinement's 1 s of that
    assert searched[0.5] > 2.0


def test_the_refinement_keeps_a_quarter_of_the_budget_up_to_a_second():
    """search_time: the refinement's share is FINISH_SHARE (1/4) of the search-and-refine
    budget, at most REFINE_RESERVE (1 s) times the machine's slowdown, so that a long time limit
    goes to the search rather than to a refinement that needs well under a second."""
    from hertzfix.planners.api import FINISH_SHARE, REFINE_RESERVE, search_time

    assert FINISH_SHARE == 0.25 and REFINE_RESERVE == 1.0
    assert search_time(2.0) == 1.5               # a quarter: 0.5 s
    assert search_time(8.0) == 7.0               # capped at 1 s
    assert search_time(28.0) == 27.0
    assert search_time(8.0, slowdown=3.0) == 6.0  # 3 s cap on a 3x slower machine: a quarter
