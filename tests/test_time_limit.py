"""--time-limit is honoured: the search stops in time and returns the best plan so far."""

import time
from pathlib import Path

import pytest

from hertzfix.errors import OutOfTime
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
    # (~0.3–1 s, kept as finish_reserve()) is not interruptible and this machine is shared.
    assert res.cut_by_time_limit
    assert elapsed <= limit * 1.3
    assert res.finished.analysis.stable and res.quality > 0
    assert len(res.restarts) < 1000


def test_the_command_counts_its_imports_and_pictures_and_says_when_it_ran_over(tmp_path,
                                                                               capsys):
    """``hertzfix plan --time-limit`` bounds the whole command: with a limit of 12 s and 1000
    restarts it ends within it (1.3x margin for this shared machine), with its pictures or
    with a note that they are still being written (they then come); with
    0.3 s, which loading and preparing the part alone exceed, it ends without a plan (exit
    status 3) and says why, in one line."""
    from hertzfix.app.cli import main

    bracket = PART.with_name("l_bracket.stl")
    t0 = time.perf_counter()
    code = main(["plan", str(bracket), "--out", str(tmp_path / "a"), "--restarts", "1000",
                 "--candidates", "300", "--time-limit", "12", "--quiet"])
    took = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 0 and (tmp_path / "a" / "plan.json").exists()
    assert took <= 12 * 1.3, err
    # the pictures are there, or the note says they are still being written (their reserve
    # was short on this busy machine: LATE_GRACE passed), and they come
    if not (tmp_path / "a" / "plan.png").exists():
        assert "plan.png" in err and "still being written" in err, err
        waited = time.perf_counter()
        while not (tmp_path / "a" / "plan.png").exists():
            assert time.perf_counter() - waited < 120, "plan.png did not come"
            time.sleep(0.05)
    code = main(["plan", str(bracket), "--out", str(tmp_path / "b"), "--candidates", "300",
                 "--time-limit", "0.3", "--quiet", "--no-cache"])
    err = capsys.readouterr().err
    # [issue 31] 0.3 s leave no time to prepare the part and search: the command ends at its
    # limit without a plan, in one line, with exit status 3, and writes nothing
    assert code == OutOfTime.exit_status == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hertzfix: error: no plan within "
                                                   "--time-limit 0.3 s: l_bracket.stl"), err
    assert "cache" not in lines[0] and "longer --time-limit" in lines[0]
    assert not (tmp_path / "b").exists()


def test_the_time_kept_after_the_search_follows_the_machine(monkeypatch):
    """The reserves for the stages after the search are seconds measured on a reference machine
    times its slowdown here (hertzfix.processes.machine_slowdown: the pace of a fixed workload
    over the reference's, at least 1). A machine measured 30x slower keeps 30x as much, which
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
    for factor in (30.0, 0.5):
        monkeypatch.setattr(api, "machine_pace", lambda f=factor: f * PACE_REFERENCE)
        t0 = time.perf_counter()
        res = api.plan_part(PART.with_name("l_bracket.stl"), s, started=t0,
                            reserve=lambda part, slow, f=factor: given.setdefault(f, slow) * 0.2)
        assert res.timings["slowdown"] == given[factor]
        assert given[factor] == pytest.approx(max(1.0, factor), rel=1e-12)
        searched[factor] = res.timings["search"]
        assert time.perf_counter() - t0 <= 6.0 * 1.3
    # slow: 6 s - (0.1 + 0.2) x 30 (+ 0.3 x 30 if cvxpy was not imported yet) leaves nothing:
    # the minimum search (0.2 s, x 0.75)
    assert searched[30.0] < 0.6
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


# --- honest anytime output (issue 31) ---------------------------------------------------------


def test_the_anytime_evidence_is_computed_from_the_trace():
    """anytime_evidence: the best restart by its best quality, its relative gain in the last 20 %
    of its time (first set to the search's end), the restarts' spread; a restart that had no set
    before the last 20 % counts as still gaining everything (1)."""
    from hertzfix.planners.api import anytime_evidence
    from hertzfix.planners.base import Trace

    trace = Trace()
    trace.events = [(1.0, "restart 0", 100.0), (2.0, "restart 1", 50.0), (3.0, "restart 0", 150.0),
                    (8.0, "restart 1", 80.0), (9.5, "restart 0", 160.0)]
    a = anytime_evidence(trace, [160.0, 80.0], cut=True, search_end=10.0, asked=4)
    # restart 0: first set at 1 s, end 10 s: the last 20 % starts at 8.2 s; best before 150
    assert a == {"converged": False, "restarts_asked": 4, "restarts_started": 2,
                 "restarts_with_a_set": 2, "best_restart": 0,
                 "best_gain_in_last_20_percent": (160.0 - 150.0) / 160.0,
                 "worst_relative_to_best": 0.5}
    trace.events = [(9.9, "restart 2", 10.0)]
    late = anytime_evidence(trace, [-1e12, 10.0], cut=True, search_end=10.0, asked=3)
    assert late["best_restart"] == 2 and late["best_gain_in_last_20_percent"] == 0.0
    assert late["restarts_started"] == 2 and late["restarts_with_a_set"] == 1
    trace.events = [(9.0, "restart 2", 10.0), (9.9, "restart 2", 12.0)]
    late = anytime_evidence(trace, [12.0], cut=False, search_end=10.0, asked=1)
    assert late["converged"] and late["best_gain_in_last_20_percent"] == (12.0 - 10.0) / 12.0
    none = anytime_evidence(Trace(), [], cut=True, search_end=1.0, asked=4)
    assert none["restarts_started"] == 0 and none["best_restart"] is None


def test_a_cut_search_says_so_with_its_evidence_and_a_converged_one_too(tmp_path, capsys,
                                                                        monkeypatch):
    """plan.json search.anytime and the summary line tell a search the limit stopped from one
    that converged, with the numbers of the trace; with the cache, a cut plan names the limit at
    which the same search converged on this part before."""
    import json

    from hertzfix.app.cli import main

    monkeypatch.setenv("HERTZFIX_CACHE_DIR", str(tmp_path / "cache"))
    shaft = PART.with_name("shaft_flat.stl")
    base = ["plan", str(shaft), "--contacts", "7", "--tip-radius", "5", "--candidates", "150",
            "--restarts", "2", "--jobs", "1"]
    assert main([*base, "--out", str(tmp_path / "a"), "--time-limit", "20"]) == 0
    out = capsys.readouterr().out
    a = json.loads((tmp_path / "a" / "plan.json").read_text())["search"]
    assert a["converged"] and a["anytime"]["converged"] and a["anytime"]["converged_at"] is None
    assert a["anytime"]["restarts_started"] == a["anytime"]["restarts_asked"] == 2
    assert a["anytime"]["restarts_with_a_set"] == 2
    assert "search converged: every restart ended by itself (2 of 2)" in out
    # a search that cannot end in time: restarts without end, through the search clock
    assert main([*base[:-4], "--restarts", "100000", "--jobs", "1", "--out", str(tmp_path / "b"),
                 "--time-limit", "6"]) == 0
    out = capsys.readouterr().out
    b = json.loads((tmp_path / "b" / "plan.json").read_text())["search"]
    ev = b["anytime"]
    assert not b["converged"] and b["cut_by_time_limit"] and not ev["converged"]
    # (one restart only when a busy machine's slowdown left the search its minimum)
    assert 1 <= ev["restarts_started"] < 100000 and ev["restarts_asked"] == 100000
    assert ev["restarts_with_a_set"] == len([q for q in b["spread"]["restarts"] if q is not None])
    finite = [q for q in b["spread"]["restarts"] if q is not None]
    assert ev["worst_relative_to_best"] == min(finite) / max(finite)
    assert 0.0 <= ev["best_gain_in_last_20_percent"] <= 1.0
    line = next(x for x in out.splitlines() if "search NOT converged" in x)
    assert (f"{ev['restarts_started']} of 100000 restarts started, "
            f"{ev['restarts_with_a_set']} with a set in equilibrium") in line
    assert "the best restart gained" in line
    # 100000 restarts never converged here: no limit is known for them
    assert ev["converged_at"] is None and "a longer --time-limit may find" in line


# --- the whole command within a short limit (issue 31) --------------------------------------


def _bracket_plan():
    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), candidates=150, restarts=2,
                     jobs=1, time_limit=30.0)
    return plan_part(PART.with_name("l_bracket.stl"), s, cache=None)


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}


def test_the_mesh_handed_early_from_another_process_draws_the_serial_pictures(tmp_path):
    """hertzfix plan's preparing child hands the loaded mesh to the painter
    (Painter.early_part), which draws the part's backgrounds while the problem is built; the
    command hands it the same mesh again later (drawn once: _same_part). The pictures are the
    serial run's, byte for byte; a sender is given out once."""
    import numpy as np

    from hertzfix.app import plan_files, render
    from hertzfix.app.render import Painter
    from hertzfix.processes import ForkedCall

    result = _bracket_plan()
    plan_files.write_plan(result, tmp_path / "serial")
    serial = _files(tmp_path / "serial")
    painter = Painter.start()
    try:
        send = painter.early_part()
        assert send is not None and painter.early_part() is None
        part = result.problem.part

        def child():
            send(part)
            send.thread.join(30.0)         # (the preparing child goes on working meanwhile)
            return True
        call = ForkedCall(child, name="test-early-part")
        send.close()                       # this process's end: the child has its own
        assert call.result() is True
        call.close()
        painter.part(part.mesh)            # the same mesh once more, as plan_part does
        plan_files.write_plan(result, tmp_path / "painted", painter=painter)
        assert painter.alive
        assert _files(tmp_path / "painted") == serial
    finally:
        painter.close()
    mesh = part.mesh
    message = ("part", np.asarray(mesh.vertices, float), np.asarray(mesh.faces), "mm",
               render.PLAN_FACES)
    assert render._same_part(message, ("part", message[1].copy(), message[2].copy(), "mm",
                                       render.PLAN_FACES))
    moved = message[1].copy()
    moved[0, 0] += 1e-9
    assert not render._same_part(message, ("part", moved, message[2], "mm", render.PLAN_FACES))
    assert not render._same_part(message, message[:3] + ("m", render.PLAN_FACES))
    assert not render._same_part(message, None)


def test_the_painter_draws_the_serial_pictures_and_what_it_cannot_is_drawn_here(tmp_path):
    """render.Painter (forked before the planners are imported, matplotlib imported there):
    write_plan with it writes the same four files as without it, byte for byte — with the
    part's display mesh made ahead from the mesh's arrays, with plan.png and convergence.png
    drawn ahead under their keys, and with a painter that has died (everything drawn here)."""
    from hertzfix.app import plan_files
    from hertzfix.app.render import Painter

    result = _bracket_plan()
    plan_files.write_plan(result, tmp_path / "serial")
    serial = _files(tmp_path / "serial")
    assert set(serial) == {"plan.json", "plan.png", "convergence.png", "plan.html"}
    # the part first (as plan does once it is loaded), then the plan's pictures
    painter = Painter.start()
    try:
        painter.part(result.problem.part.mesh)
        plan_files.write_plan(result, tmp_path / "painted", painter=painter)
        assert painter.alive
        assert _files(tmp_path / "painted") == serial
        # drawn ahead under the plan's keys (the painter draws nothing more for the plan)
        inputs = plan_files.picture_inputs(result.problem, result.finished,
                                           result.contact_rows)
        labels = plan_files.convergence_inputs(result.problem, result.trace.curves())
        ahead = plan_files.PicturesAhead(painter)
        assert ahead(result.problem, result.finished, result.contact_rows, None, 0)
        assert not ahead(result.problem, result.finished, result.contact_rows, None, 0)
        # convergence.png: not ahead through PicturesAhead (its hook comes as the search ends,
        # and would delay plan.png), but the painter draws it ahead when asked to
        assert not ahead.convergence(result.problem, result.trace.curves(), None, 0)
        assert painter.ahead_curves(plan_files.convergence_key(labels), labels)
        assert not painter.ahead(plan_files.picture_key(inputs), inputs)     # asked already
        assert not painter.ahead_curves(plan_files.convergence_key(labels), labels)
        plan_files.write_plan(result, tmp_path / "ahead", ahead=ahead)
        assert _files(tmp_path / "ahead") == serial
    finally:
        painter.close()
    assert not painter._process.is_alive()
    # a painter that is gone: write_plan draws every picture here, the same bytes
    gone = Painter.start()
    gone._process.terminate()
    gone._process.join()
    plan_files.write_plan(result, tmp_path / "gone", painter=gone)
    gone.close()
    assert _files(tmp_path / "gone") == serial


def test_a_picture_the_painter_fails_is_drawn_here_raising_as_serially(tmp_path, monkeypatch):
    """A request the painter cannot draw is its answer, not its end: write_plan draws that
    picture itself (the serial bytes), or raises its error as a serial run does (the folder
    left as it was), and the painter still draws the next plan. The failures are made before
    the painter is forked, so that it has them."""
    import pytest

    from hertzfix.app import plan_files, render
    from hertzfix.app.render import Painter

    result = _bracket_plan()
    plan_files.write_plan(result, tmp_path / "serial")
    serial = _files(tmp_path / "serial")

    def fails(*a, **k):
        raise RuntimeError("the painter's plan.png failed")

    monkeypatch.setattr(render, "plan_png", fails)       # the painter's, not write_plan's
    painter = Painter.start()
    monkeypatch.undo()
    try:
        wrote = []
        real_wait = painter.wait
        monkeypatch.setattr(painter, "wait", lambda: wrote.append(real_wait()) or wrote[-1])
        plan_files.write_plan(result, tmp_path / "redrawn", painter=painter)
        assert wrote == [{"convergence.png"}] and painter.alive
        assert _files(tmp_path / "redrawn") == serial
    finally:
        painter.close()

    def refuses(*a, **k):
        raise render.InvalidInput("render: half refused")

    monkeypatch.setattr(render, "draw_plan_half", refuses)
    monkeypatch.setattr(plan_files, "draw_plan_half", refuses)
    painter = Painter.start()
    try:
        with pytest.raises(render.InvalidInput, match="half refused"):
            plan_files.write_plan(result, tmp_path / "broken", painter=painter)
        assert not (tmp_path / "broken").exists() and painter.alive
    finally:
        painter.close()


def test_a_short_search_makes_fewer_greedy_starts_and_the_same_ones_for_one_deadline():
    """planners.swap.greedy_starts: START_GREEDY randomized greedy sets in a restart's start,
    START_GREEDY_SHORT when less than SHORT_START_SECONDS are left to the deadline (its first
    descent starts sooner); a restart is the same for the same regime of its deadline."""
    import numpy as np

    from hertzfix.planners import swap
    from hertzfix.planners.base import Evaluator, Trace

    problem = _bracket_plan().problem
    assert swap.START_GREEDY_SHORT < swap.START_GREEDY
    assert swap.greedy_starts(Evaluator(problem, Trace())) == swap.START_GREEDY
    assert swap.greedy_starts(Evaluator(problem, Trace(), deadline=60.0)) == swap.START_GREEDY
    short = Evaluator(problem, Trace(), deadline=0.5 * swap.SHORT_START_SECONDS)
    assert swap.greedy_starts(short) == swap.START_GREEDY_SHORT
    calls = []
    real = swap.greedy_logdet

    def counted(*a, **k):
        calls.append(k.get("rng") is not None)
        return real(*a, **k)

    import pytest

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(swap, "greedy_logdet", counted)
        for deadline, greedy in ((None, swap.START_GREEDY), (0.0, swap.START_GREEDY_SHORT)):
            calls.clear()
            ev = Evaluator(problem, Trace(), deadline=deadline)
            swap._start(problem, ev, np.random.default_rng(1), 7, greedy=False,
                        n_greedy=swap.greedy_starts(ev))
            assert sum(calls) == greedy
    # the same restart twice under the same (past) deadline: the same set
    a = swap.run_restart(problem, Evaluator(problem, Trace(), deadline=0.0), 0,
                         np.random.default_rng(3))
    b = swap.run_restart(problem, Evaluator(problem, Trace(), deadline=0.0), 0,
                         np.random.default_rng(3))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]


def test_the_least_search_is_restart_0s_first_descent_to_a_set_that_holds_the_part():
    """With its deadline already past, restart 0 still descends to a local optimum that holds
    the part (no single swap improves it, by the screen itself), and one that started without a
    set in equilibrium gets fresh descents past the deadline until one holds it; a later
    restart (r > 0) does not run past the deadline."""
    import numpy as np

    from hertzfix.planners import swap
    from hertzfix.planners.base import Evaluator, Trace

    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), candidates=1500)
    from hertzfix.geometry.part import load_part
    from hertzfix.planners import build_problem

    problem = build_problem(load_part(PART.with_name("l_bracket.stl")), s)
    starts = []
    real = swap._start

    def counted(*a, **k):
        starts.append(k.get("n_greedy"))
        return real(*a, **k)

    import pytest

    rescued = 0
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(swap, "_start", counted)
        for seed in range(12):
            starts.clear()
            ev = Evaluator(problem, Trace(), deadline=0.0)
            idx, q = swap.run_restart(problem, ev, 0, np.random.default_rng(seed))
            assert q > 0 and ev.deadline == 0.0            # the deadline is given back
            rescued += len(starts) > 1
            # a local optimum: the best single swaps of the closed-form neighbourhood, screened
            # by the evaluator itself (swap_search's rule), are no better
            free = Evaluator(problem, Trace())
            sets, qs = free.swaps(np.sort(idx), floor=q)
            best = sets[np.argsort(qs)[-8:]]
            assert free(best).max() <= q * (1 + swap.MIN_GAIN)
            assert free(np.sort(idx)[None])[0] == pytest.approx(q, rel=1e-12)
    # l_bracket at 1500 candidates: about one random 7-set in 2000 holds the part, so some
    # seeds start without one (measured: 2 of these 12)
    assert rescued >= 1
    ev = Evaluator(problem, Trace(), deadline=0.0)
    swap.run_restart(problem, ev, 1, np.random.default_rng(0))
    assert ev.trace.elapsed() < 5.0


def test_a_failed_plan_ends_its_painter_at_once_with_one_line(tmp_path, capsys, monkeypatch):
    """The painter forked at the command's start ends with the command: after an error (one
    line, exit status 2) it is ended at once (close(now=True): a picture drawn ahead is not
    waited for) and no painter process is left; after a plan, it is asked to end."""
    import multiprocessing as mp

    from hertzfix.app import render
    from hertzfix.app.cli import main

    closed = []
    real = render.Painter.close
    monkeypatch.setattr(render.Painter, "close",
                        lambda self, now=False: closed.append(now) or real(self, now))
    bad = tmp_path / "empty.stl"
    bad.write_bytes(b"solid empty\nendsolid empty\n")
    code = main(["plan", str(bad), "--out", str(tmp_path / "out"), "--jobs", "2", "--no-cache"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("hertzfix: error:"), err
    assert closed == [True]
    assert not [p for p in mp.active_children() if p.name == "hertzfix-painter"]
    assert not (tmp_path / "out").exists()
    code = main(["plan", str(PART.with_name("l_bracket.stl")), "--out", str(tmp_path / "ok"),
                 "--jobs", "2", "--no-cache", "--candidates", "150", "--restarts", "2",
                 "--quiet"])
    assert code == 0 and closed == [True, False] and (tmp_path / "ok" / "plan.png").exists()
    assert not [p for p in mp.active_children() if p.name == "hertzfix-painter"]


def test_in_parallel_the_least_search_is_one_descent_per_worker():
    """With two workers and a deadline already past, the restarts that start together (0 and
    1) both descend (restart 1 with ``least``), each to the set a lone run_restart makes with
    the same seed and deadline; the later restarts are not run."""
    import numpy as np

    from hertzfix.planners import get_planner, swap
    from hertzfix.planners.base import Evaluator, Trace
    from hertzfix.planners.parallel import restart_seeds, run_restarts

    problem = _bracket_plan().problem
    plan = run_restarts(get_planner("swap"), problem,
                        Evaluator(problem, Trace(), deadline=0.0), np.random.default_rng(5),
                        jobs=2)
    seeds = restart_seeds(np.random.default_rng(5), 2)
    alone = [swap.run_restart(problem, Evaluator(problem, Trace(), deadline=0.0), r,
                              np.random.default_rng(seeds[r]), least=True)[1] for r in (0, 1)]
    assert plan.restarts == alone
    # without least, a restart other than 0 stops at its start (here below its descent's end)
    cut = swap.run_restart(problem, Evaluator(problem, Trace(), deadline=0.0), 1,
                           np.random.default_rng(seeds[1]))[1]
    assert cut < alone[1]


def test_pictures_past_the_deadline_are_written_by_the_detached_painter(tmp_path):
    """[issue 31] write_plan with a deadline already past: the folder is moved into place
    with plan.json, ``late`` names the pictures and the page, and the painter, detached (the
    exit does not wait for it), and a child of this process write them into the folder in
    place — the serial run's bytes. A deadline still ahead leaves nothing late. The painter
    writes into that folder only: not into another one put at its path, nor after the folder
    was removed."""
    import multiprocessing
    import os

    from hertzfix import files
    from hertzfix.app import plan_files, render
    from hertzfix.app.render import Painter

    result = _bracket_plan()
    plan_files.write_plan(result, tmp_path / "serial")
    serial = _files(tmp_path / "serial")
    painter = Painter.start()
    try:
        out = tmp_path / "late"
        late: list = []
        plan_files.write_plan(result, out, painter=painter, deadline=time.perf_counter() - 1,
                              late=late)
        # the deadline had passed before the page too: a child of this process writes it
        assert late == ["plan.png", "convergence.png", "plan.html"]
        assert _files(out)["plan.json"] == serial["plan.json"]
        pid = painter.detach()
        assert pid not in [p.pid for p in multiprocessing.active_children()]
        assert not painter.alive
        waited = time.perf_counter()
        while set(_files(out)) != set(serial) and time.perf_counter() - waited < 120:
            time.sleep(0.05)
        time.sleep(0.2)                     # its last file renamed: no temporary one is left
        assert _files(out) == serial
    finally:
        painter.close()                     # detached: nothing to end here
    painter = Painter.start()
    try:
        late = []
        plan_files.write_plan(result, tmp_path / "inside", painter=painter,
                              deadline=time.perf_counter() + 600, late=late)
        assert late == [] and _files(tmp_path / "inside") == serial
    finally:
        painter.close()
    # the folder the painter was given, found at neither path
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    st = os.stat(a)
    ident = (st.st_dev, st.st_ino)
    fd = files.open_folder(str(a), str(b), ident)
    assert fd is not None and os.fstat(fd).st_ino == st.st_ino
    os.close(fd)
    a.rename(b)                             # moved into place: found at its new path
    fd = files.open_folder(str(a), str(b), ident)
    assert fd is not None and os.fstat(fd).st_ino == st.st_ino
    os.close(fd)
    b.rename(tmp_path / "gone")
    b.mkdir()                               # another folder at the path: not that one
    assert files.open_folder(str(a), str(b), ident) is None
    assert render._paint_files((str(a), str(b), ident), None, None, None, {}) == []
    assert list(b.iterdir()) == []


def test_the_command_leaves_late_pictures_to_the_painter_and_says_so(tmp_path, capsys,
                                                                    monkeypatch):
    """``hertzfix plan`` with a limit its pictures cannot fit in (0.5 s, 0.4 s of which are
    gone at the start, with the plan made however late: the give-up moment of
    planners.api._give_up_at moved past any time) ends without waiting for them: plan.json is
    in place at its exit, a note names the files still being written (the pictures, and
    plan.html when the limit had passed before it), the summary says they come after the
    limit, and those files arrive."""
    import json

    import hertzfix.planners.api as api
    from hertzfix.app.cli import main

    monkeypatch.setattr(api, "_give_up_at", lambda *a: float("inf"))
    out = tmp_path / "o"
    code = main(["plan", str(PART.with_name("l_bracket.stl")), "--out", str(out),
                 "--time-limit", "0.5", "--no-cache", "--candidates", "150"],
                started=time.perf_counter() - 0.4)
    captured = capsys.readouterr()

    class proc:
        stdout, stderr = captured.out, captured.err

    assert code == 0, proc.stderr
    here = {p.name for p in out.iterdir()}
    assert "plan.json" in here
    notes = [x for x in proc.stderr.splitlines() if "still being written" in x]
    missing = [n for n in ("plan.png", "convergence.png", "plan.html") if n not in here]
    if missing:                       # what was not there at the exit was named in the note
        assert len(notes) == 1 and all(n in notes[0] for n in missing), proc.stderr
    if notes:
        assert "just after the time limit" in proc.stdout
    assert json.loads((out / "plan.json").read_text())["quality"]["value"] > 0
    waited = time.perf_counter()
    while not {"plan.png", "convergence.png", "plan.html"} <= {p.name for p in out.iterdir()}:
        assert time.perf_counter() - waited < 120, "the pictures did not come"
        time.sleep(0.05)
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_out_of_time_the_command_ends_at_its_limit_and_its_part_comes_into_the_cache(tmp_path):
    """[issue 31] ``hertzfix plan`` at a limit its part cannot be prepared in (0.5 s: the
    imports alone take longer), in a fresh process: it ends without a plan, exit status 3, with
    one line naming the limit, the part and the cache, writes no --out folder, and its output
    streams end with it (subprocess.run returns while the preparation goes on); the
    preparation then stores the part in the cache, where the next plan of it (same settings)
    finds it: a cache hit."""
    import json
    import subprocess
    import sys

    from hertzfix.app.cli import main

    exe = str(Path(sys.executable).with_name("hertzfix"))
    cache = tmp_path / "cache"
    part = str(PART.with_name("l_bracket.stl"))
    args = ["--cache-dir", str(cache), "--candidates", "150", "--seed", "3"]
    proc = subprocess.run([exe, "plan", part, "--out", str(tmp_path / "o"),
                           "--time-limit", "0.5", *args], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 3, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("hertzfix: error: no plan within --time-limit 0.5 s: "
                               "l_bracket.stl"), proc.stderr
    assert str(cache) in lines[0] and "--seed" in lines[0]
    assert not (tmp_path / "o").exists() and proc.stdout == ""
    waited = time.perf_counter()
    while not list(cache.glob("*.pickle")):
        assert time.perf_counter() - waited < 120, "the prepared part did not come into the cache"
        time.sleep(0.05)
    time.sleep(0.2)                       # (its run record, written just after it)
    assert main(["plan", part, "--out", str(tmp_path / "p"), "--time-limit", "30", "--quiet",
                 *args]) == 0
    data = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert data["timings"]["cache"] == "hit" and data["quality"]["value"] > 0


class _NeverReady:
    """A stand-in for the child preparing a part that does not end (planners.api's waits)."""

    def __init__(self, faces):
        from types import SimpleNamespace

        self.faces = SimpleNamespace(value=faces)
        self.let = self.closed = False

    def ready(self, timeout=0.0):
        time.sleep(max(timeout, 0.0))
        return False

    def let_go(self):
        self.let = True

    def close(self, now=False):
        self.closed = True


def test_the_wait_for_a_part_in_preparation_gives_up_when_only_the_least_search_fits():
    """planners.api._give_up_at is the limit less the least search, the final stages and the
    result's transfer for the part's face count (times the slowdown); _wait_or_give_up raises
    OutOfTime then, not before, letting the child go (to store the part in the cache) or
    ending it; a child that is ready is not waited for."""
    import hertzfix.planners.api as api

    s = PlanSettings(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                     part_material=get_material("aluminium-6061"), time_limit=2.0)
    child = _NeverReady(20_000)
    for slow in (1.0, 2.5):
        assert api._give_up_at(10.0, s, child, slow) == pytest.approx(
            10.0 - slow * (api.LEAST_SEARCH_WALL + api.finish_reserve(s, 20_000)
                           + api.TRANSFER_PER_FACE * 20_000))
    assert api._give_up_at(10.0, s, _NeverReady(-1), 1.0) == pytest.approx(
        10.0 - api.LEAST_SEARCH_WALL - api.finish_reserve(s, 0))
    margin = api.LEAST_SEARCH_WALL + api.finish_reserve(s, 20_000) + api.TRANSFER_PER_FACE * 20_000
    from types import SimpleNamespace

    for cache in (SimpleNamespace(folder="/the/cache", max_bytes=10**9), None,
                  SimpleNamespace(folder="/the/cache", max_bytes=0)):   # a cap of 0: no cache
        child = _NeverReady(20_000)
        t0 = time.perf_counter()
        with pytest.raises(OutOfTime, match=r"--time-limit 2 s: part\.stl \(20,000 faces\)") \
                as err:
            api._wait_or_give_up(child, t0 + margin + 0.3, s, 1.0, "part.stl", cache)
        took = time.perf_counter() - t0
        assert 0.3 - 1e-3 <= took <= 0.3 + 0.25
        keep = cache is not None and cache.max_bytes > 0
        assert (child.let, child.closed) == (keep, not keep)
        assert ("stored in the cache (/the/cache)" in str(err.value)) == keep

    class Ready(_NeverReady):
        def ready(self, timeout=0.0):
            return True

    t0 = time.perf_counter()
    api._wait_or_give_up(Ready(5), t0 - 100.0, s, 1.0, "part.stl", None)
    assert time.perf_counter() - t0 < 0.05


def _store_atomically(target, data):
    tmp = target.with_suffix(".part")
    tmp.write_bytes(data)
    tmp.replace(target)


def _sleep_then(seconds, value):
    time.sleep(seconds)
    return value


def test_a_forked_call_let_go_finishes_on_its_own_and_still_stores_its_result(tmp_path):
    """processes.ForkedCall.let_go: the child is off the list of children the exit joins, close()
    no longer ends it, and its ``after`` still runs with its result's pickled bytes although
    nobody reads them."""
    import functools
    import multiprocessing.process as mp_process
    import pickle

    from hertzfix.processes import ForkedCall

    target = tmp_path / "result.pickle"
    call = ForkedCall(functools.partial(_sleep_then, 0.5, {"x": 42}),
                      after=functools.partial(_store_atomically, target))
    child = call._process
    call.let_go()
    assert child not in getattr(mp_process, "_children", set())
    call.close(now=True)
    assert child.is_alive()
    waited = time.perf_counter()
    while not target.exists():
        assert time.perf_counter() - waited < 60, "the let-go child did not store its result"
        time.sleep(0.02)
    assert pickle.loads(target.read_bytes()) == {"x": 42}
    child.join(timeout=30)
    assert child.exitcode == 0
