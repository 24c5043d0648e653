"""planners.parallel: restarts in worker processes give the same restarts and the same best plan
as in-process for a seed, whatever the number of jobs; evaluations are summed over workers; the
deadline stops every worker; --jobs is validated. Kept fast: 150 candidates, 3 restarts."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.geometry.part import load_part
from hertzfix.materials import parse_material
from hertzfix.planners import PlanSettings, build_problem, get_planner
from hertzfix.planners.base import Evaluator, Trace
from hertzfix.planners.parallel import resolve_jobs, restart_seeds, run_restarts

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


def settings(**kw):
    base = dict(contacts=7, tip_radius=5e-3, tip_material=parse_material("steel"),
                part_material=parse_material("aluminium-6061"), candidates=150, restarts=3,
                time_limit=30.0)
    base.update(kw)
    return PlanSettings(**base)


@pytest.fixture(scope="module")
def problem():
    return build_problem(load_part(PARTS / "l_bracket.stl"), settings())


def run(problem, jobs, seed=0, deadline=None):
    ev = Evaluator(problem, Trace(), deadline=deadline)
    plan = run_restarts(get_planner("swap"), problem, ev, np.random.default_rng(seed), jobs=jobs)
    return plan, ev


def test_jobs_1_and_2_give_the_same_restarts_and_best_plan(problem):
    one, ev1 = run(problem, 1)
    two, ev2 = run(problem, 2)
    assert len(one.restarts) == len(two.restarts) == 3
    assert one.restarts == two.restarts                     # bit for bit: the same arithmetic
    np.testing.assert_array_equal(one.indices, two.indices)
    assert one.quality == two.quality == max(one.restarts)
    # evaluations summed over the workers: the same work in both
    assert ev1.trace.evaluations == ev2.trace.evaluations > 0
    labels = {label for _, label, _ in ev2.trace.events}
    assert labels == {"restart 0", "restart 1", "restart 2"}
    times = [t for t, _, _ in ev2.trace.events]
    assert times == sorted(times)


def test_the_planner_interface_is_the_one_process_run(problem):
    plan = get_planner("swap").plan(problem, Evaluator(problem), np.random.default_rng(0))
    one, _ = run(problem, 1)
    assert plan.restarts == one.restarts


def test_restart_streams_do_not_depend_on_the_number_of_restarts():
    a = restart_seeds(np.random.default_rng(5), 2)
    b = restart_seeds(np.random.default_rng(5), 6)
    for x, y in zip(a, b[:2], strict=True):
        assert np.random.default_rng(x).random() == np.random.default_rng(y).random()
    assert np.random.default_rng(b[0]).random() != np.random.default_rng(b[1]).random()


def test_deadline_stops_the_workers(problem):
    plan, ev = run(problem, 2, deadline=0.3)
    assert plan.indices is not None and 1 <= len(plan.restarts) <= 3
    # the workers' searches end at the deadline (plus one sweep and the pool's start and stop)
    assert max(t for t, _, _ in ev.trace.events) < 0.3 + 5.0


def test_resolve_jobs_and_the_cli_refusal(tmp_path, capsys):
    assert resolve_jobs(8, 3) == 3 and resolve_jobs(1, 4) == 1 and resolve_jobs(None, 1) == 1
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--out", str(tmp_path / "o"),
                 "--jobs", "0", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--jobs" in err and "\n" not in err


# ------------------------------------------------------------ plan-batch on local processes


def test_plan_batch_local_processes_without_dask(monkeypatch, tmp_path, capsys):
    import json
    import shutil
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)      # import distributed fails
    lib = tmp_path / "lib"
    lib.mkdir()
    shutil.copy(PARTS / "l_bracket.stl", lib / "l_bracket.stl")
    shutil.copy(PARTS / "housing.stl", lib / "housing.stl")
    (lib / "broken.stl").write_bytes(np.random.default_rng(0).bytes(3000))
    out = tmp_path / "out"
    args = ["plan-batch", str(lib), "--out", str(out), "--workers", "2", "--candidates", "150",
            "--restarts", "1", "--time-limit", "600", "--quiet"]
    assert main(args) == 1                              # the broken part fails, alone
    # (a time limit far beyond the run: the refinement, cut by time, would differ)
    summary = json.loads((out / "summary.json").read_text())
    status = {p["name"]: p["status"] for p in summary["parts"]}
    assert status == {"broken": "failed", "housing": "ok", "l_bracket": "ok"}
    # each part planned with one process inside its worker, as plan --jobs 1 would
    plan = json.loads((out / "l_bracket" / "plan.json").read_text())
    assert plan["search"]["jobs"] == 1
    one = tmp_path / "one"
    assert main(["plan", str(lib / "l_bracket.stl"), "--out", str(one), "--candidates", "150",
                 "--restarts", "1", "--time-limit", "600", "--quiet", "--jobs", "1"]) == 0
    ref = json.loads((one / "plan.json").read_text())
    assert [c["point"] for c in plan["grasp"]["contacts"]] == \
        [c["point"] for c in ref["grasp"]["contacts"]]


def _die_on_one(i):
    import os

    from hertzfix.app.library import PartRecord

    if i == 1:
        os._exit(3)
    return PartRecord(f"p{i}", f"p{i}", None, "ok")


def test_a_dying_local_process_fails_only_its_part():
    from hertzfix.app import library as batch

    got = {}
    batch._run_local([0, 1, 2], 2, ["p0", "p1", "p2"], ["p0", "p1", "p2"],
                     lambda i, rec: got.__setitem__(i, rec), lambda i: (_die_on_one, i))
    assert {i: r.status for i, r in got.items()} == {0: "ok", 1: "failed", 2: "ok"}
    assert "died" in got[1].message


# ------------------------------------------------- work done while a core is free (plan_part)


def test_idle_steps_run_at_once_and_see_the_best_set_so_far(problem):
    """run_restarts calls idle() with the best set found so far and a way to run a task on the
    free worker; the restarts and the best plan do not change."""
    calls, tasks = [], []

    def idle(best, submit, free):
        calls.append(np.array(best))
        if len(calls) == 1:                      # a task on the free worker
            tasks.append(submit(sum, [1, 2, 3]))
        return len(calls) < 3                    # three steps, then nothing to do

    ev = Evaluator(problem, Trace())
    plan = run_restarts(get_planner("swap"), problem, ev, np.random.default_rng(0), jobs=2,
                        idle=idle)
    one, _ = run(problem, 1)
    assert plan.restarts == one.restarts
    np.testing.assert_array_equal(plan.indices, one.indices)
    # called only after a restart finished, with the best set so far: a finished restart's
    # final set, or the best yet of one still running (published on the board as it found it)
    assert calls, "with 3 restarts on 2 workers a core is free while the last one runs"
    assert [t.result() for t in tasks] == [6]
    assert all(len(c) == 7 for c in calls)
    found = [q for *_, q in plan.trace.events] + list(one.restarts)
    for best in calls:                # a set some restart reached: its quality on the trace
        q = Evaluator(problem, Trace())(np.sort(best)[None])[0]
        assert q <= max(one.restarts) * (1 + 1e-9)
        assert any(q == pytest.approx(x, rel=1e-9) for x in found)


def _hold_a_restart_until(monkeypatch, serial, marker):
    """Make a restart that is not the best one of ``serial`` (a PlanResult) return only once
    ``marker`` exists (or after 120 s): its worker then runs it last, and the work done while
    it waits is done on the best set (the serial plan's)."""
    slow_r = next(r for r in range(3) if serial.restarts[r] < max(serial.restarts))
    _hold_restart(monkeypatch, slow_r, marker)


def _hold_restart(monkeypatch, held, marker, released=None, timeout=120.0):
    """Make restart ``held`` return only once ``marker`` exists (or after ``timeout`` s), its
    search done; ``released`` (a path) is created if the marker, not the timeout, let it go."""
    import time

    from hertzfix.planners import swap

    real_restart = swap.run_restart

    def run_restart(problem, ev, r, rng):
        out = real_restart(problem, ev, r, rng)
        if r == held:
            t = time.monotonic()
            while not marker.exists() and time.monotonic() - t < timeout:
                time.sleep(0.02)
            if released is not None and marker.exists():
                released.touch()
        return out

    monkeypatch.setattr(swap.SwapPlanner, "run_restart", staticmethod(run_restart))


def test_work_ahead_while_a_core_is_free_gives_the_serial_plan(monkeypatch, tmp_path):
    """plan_part --jobs 2: while the last restart runs, the free worker refines the best set so
    far while the main process does the warm-ups, then the main process solves the refined
    set's stiffest preload. Made deterministic here:
    a restart that is not the best one waits (in its worker) until that preload was solved.
    The plan is the serial one, and the final stage does not solve the preload again."""

    from hertzfix.planners import api

    real_finish = api.finish
    finishes = []

    def finish(problem, contacts, *a, **k):
        out = real_finish(problem, contacts, *a, **k)
        finishes.append(contacts.points.copy())
        marker.touch()
        return out

    monkeypatch.setattr(api, "finish", finish)
    marker = tmp_path / "finished-ahead"
    part = load_part(PARTS / "l_bracket.stl")
    serial = api.plan_part(part, settings(jobs=1))
    serial_finishes, finishes[:] = len(finishes), []
    marker.unlink()
    _hold_a_restart_until(monkeypatch, serial, marker)
    warmed = []
    ahead = api.plan_part(part, settings(jobs=2), while_idle=lambda: warmed.append(True))
    assert warmed == [True]                        # the caller's warm-up ran, once
    assert "ahead_during_search" in ahead.timings and ahead.timings["refine"] < 0.05
    # the slow restart returned only after the first preload was solved, so that one was
    # solved during the search; the final stage did not solve it again (the verification's
    # own solves are the serial run's)
    assert len(finishes) == serial_finishes
    assert ahead.restarts == serial.restarts
    a, b = serial.finished.grasp, ahead.finished.grasp
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(finishes[0], b.points)
    # bit for bit: the preload program's answer does not depend on what was solved before
    np.testing.assert_array_equal(a.forces, b.forces)
    assert ahead.quality == serial.quality
    assert ahead.verification["passed"] == serial.verification["passed"]


def test_a_running_restarts_best_is_refined_and_solved_before_it_ends(monkeypatch, tmp_path):
    """Each worker publishes its restart's best set as it finds it (planners.parallel._Board):
    the best restart of the serial plan, made to wait after its search until the main process
    has solved the preload of the serial plan's refined contacts, is released by that solve
    (so the refinement and the preload were done while it still ran, from its published set),
    and the plan is the serial one, without solving that preload again."""
    from hertzfix.planners import api

    real_finish = api.finish
    finishes = []
    marker = tmp_path / "solved-ahead"
    target: list = []

    def finish(problem, contacts, *a, **k):
        out = real_finish(problem, contacts, *a, **k)
        finishes.append(contacts.points.copy())
        if target and np.array_equal(contacts.points, target[0]):
            marker.touch()
        return out

    monkeypatch.setattr(api, "finish", finish)
    part = load_part(PARTS / "l_bracket.stl")
    serial = api.plan_part(part, settings(jobs=1))
    target.append(np.asarray(serial.finished.grasp.points))
    serial_solves = sum(np.array_equal(f, target[0]) for f in finishes)
    finishes[:] = []
    released = tmp_path / "released-by-the-solve"
    _hold_restart(monkeypatch, int(np.argmax(serial.restarts)), marker, released, timeout=60.0)
    ahead = api.plan_part(part, settings(jobs=2))
    assert released.exists()
    assert "ahead_during_search" in ahead.timings and ahead.timings["refine"] < 0.05
    # that preload was solved as often as serially (the plan's, then the verification's):
    # the final stage took the one solved ahead instead of solving it again
    assert serial_solves >= 1
    assert sum(np.array_equal(f, target[0]) for f in finishes) == serial_solves
    assert ahead.restarts == serial.restarts
    a, b = serial.finished.grasp, ahead.finished.grasp
    np.testing.assert_array_equal(a.points, b.points)
    # bit for bit: the preload program's answer does not depend on what was solved before
    np.testing.assert_array_equal(a.forces, b.forces)
    assert ahead.quality == serial.quality


def test_the_board_keeps_each_running_restarts_last_best():
    """_Board: each restart handed out gets a row no other holds; the row holds what its
    restart published last; a row given back and reused by another restart is not read as the
    first one's; a set of the wrong size or a non-finite quality is ignored."""
    import multiprocessing as mp

    from hertzfix.planners.parallel import _Board

    board = _Board(mp.get_context(), 2, 3)
    a, b = board.take(), board.take()
    assert a != b
    assert board.best_of(a, 1) is None
    board.publish(a, 1, [5, 7, 9], 12.5)
    board.publish(a, 1, [2, 7, 9], 13.0)
    idx, q = board.best_of(a, 1)
    np.testing.assert_array_equal(idx, [2, 7, 9])
    assert q == 13.0 and idx.dtype == np.int64
    assert board.best_of(b, 1) is None
    board.give_back(a)
    c = board.take()                               # restart 5 gets restart 1's row
    assert c == a
    board.publish(c, 5, [1, 2, 3], 1.0)
    assert board.best_of(c, 1) is None and board.best_of(c, 5)[1] == 1.0
    board.publish(b, 2, [1, 2], 3.0)
    board.publish(b, 2, [1, 2, 3], float("nan"))
    assert board.best_of(b, 2) is None


def test_a_refinement_called_off_stops_and_says_so_and_one_wanted_is_the_serial_one(problem):
    """Extras: a refine_task handed out with a ticket that call_off() has since made stale stops
    at its first poll and returns called_off True (no sets evaluated); one handed out with the
    current ticket runs to the end and gives what refine_contacts gives in this process."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from hertzfix.planners.parallel import Extras, _init_worker, refine_task
    from hertzfix.planners.refine import refine_contacts

    one, _ = run(problem, 1)
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    wanted = ctx.Value("q", 0)
    trace = Trace()
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=_init_worker,
                             initargs=("swap", problem, ctx.Value("q", 0), None,
                                       wanted)) as pool:
        extras = Extras(pool, wanted)
        stale = extras.ticket
        extras.call_off()
        assert extras.ticket == stale + 1
        (refined, q), side, called_off = extras(refine_task, one.indices, trace.t0, None,
                                                stale).result()
        assert called_off and side.evaluations == 0
        (refined, q), side, called_off = extras(refine_task, one.indices, trace.t0, None,
                                                extras.ticket).result()
        assert len(extras.futures) == 2
    assert not called_off and side.evaluations > 0
    here = Trace()
    refined_here, q_here = refine_contacts(problem, one.indices, Evaluator(problem, here))
    assert q == q_here and side.evaluations == here.evaluations
    np.testing.assert_array_equal(refined.points, refined_here.points)


def test_urgent_work_is_done_before_the_deadline_even_when_no_core_is_free(problem):
    """With a deadline, run_restarts tells urgent() the seconds left at every poll until it
    says it is done; the restarts cut by the deadline still give a plan."""
    seen = []

    def urgent(left):
        seen.append(left)
        return left <= 0.6                  # "done" once within 0.6 s of the deadline

    from dataclasses import replace

    many = replace(problem, settings=replace(problem.settings, restarts=200))  # cut for sure
    ev = Evaluator(many, Trace(), deadline=1.0)
    plan = run_restarts(get_planner("swap"), many, ev, np.random.default_rng(0), jobs=2,
                        urgent=urgent)
    assert plan.indices is not None
    assert seen and seen == sorted(seen, reverse=True)      # the time left only shrinks
    assert seen[-1] <= 0.6 and all(x > 0.6 for x in seen[:-1])   # not called once done


# ------------------------------------------------- the part prepared in a child process


def _twice(x):
    return {"twice": 2 * x}


def _fails():
    raise ValueError("no")


def test_a_forked_call_returns_its_result_or_none_when_it_fails():
    from hertzfix.planners.parallel import ForkedCall

    with ForkedCall(lambda: _twice(np.arange(3))) as call:
        assert call.ready(30.0)                   # the result has arrived: result() is ready
        got = call.result()
    np.testing.assert_array_equal(got["twice"], [0, 2, 4])
    with ForkedCall(_fails) as call:
        assert call.ready(30.0) and call.result() is None     # ended without a result


def test_a_part_prepared_in_a_child_gives_the_serial_plan_and_warms_up_here():
    """plan_part on a mesh file with --jobs 2: a child process loads the part and builds the
    problem while this process does the warm-ups (the caller's ran once, here); the candidates
    and the plan are the serial ones."""
    from hertzfix.planners import api

    path = PARTS / "l_bracket.stl"
    serial = api.plan_part(path, settings(jobs=1))
    warmed = []
    two = api.plan_part(path, settings(jobs=2), while_idle=lambda: warmed.append(True))
    assert warmed == [True]
    assert "warm_up_while_preparing" in two.timings
    assert "warm_up_while_preparing" not in serial.timings
    np.testing.assert_array_equal(two.problem.candidates.points, serial.problem.candidates.points)
    assert two.problem.part.sha256 == serial.problem.part.sha256
    assert two.restarts == serial.restarts
    np.testing.assert_array_equal(two.finished.grasp.points, serial.finished.grasp.points)
    assert two.quality == serial.quality


def test_a_part_that_fails_to_prepare_in_the_child_raises_the_serial_error(tmp_path):
    from hertzfix.errors import InvalidPart
    from hertzfix.planners import api

    bad = tmp_path / "broken.stl"
    bad.write_text("solid nothing\nendsolid nothing\n")
    errors = []
    for jobs in (1, 2):
        with pytest.raises(InvalidPart) as info:
            api.plan_part(bad, settings(jobs=jobs))
        errors.append(str(info.value))
    assert errors[0] == errors[1] and "broken.stl" in errors[0]


def test_warnings_raised_while_the_child_prepares_the_part_reach_the_caller(monkeypatch):
    """A warning raised while the part is prepared (in the child process with --jobs 2) is
    issued again in this process, once, as a serial run issues it."""
    from hertzfix.planners import api, prepare

    real = prepare.build_problem

    def build_problem(part, s, **kw):
        import warnings

        warnings.warn("a warning from the preparation", UserWarning, stacklevel=1)
        return real(part, s, **kw)

    monkeypatch.setattr(prepare, "build_problem", build_problem)
    for jobs in (1, 2):
        with pytest.warns(UserWarning, match="a warning from the preparation") as got:
            api.plan_part(PARTS / "l_bracket.stl", settings(jobs=jobs, restarts=2))
        assert sum("from the preparation" in str(w.message) for w in got) == 1


def test_plan_png_drawn_ahead_is_the_serial_picture_and_is_used(monkeypatch, tmp_path):
    """hertzfix plan --jobs 2 draws plan.png for the best set so far while the last restart
    runs (PicturesAhead, its orthographic half in the free worker). Made deterministic here: a
    restart that is not the best one waits until that picture was composed. write_plan then
    draws no half itself, and its plan.png is the serial run's, byte for byte; a picture drawn
    ahead for another plan is not used."""

    from hertzfix.app import plan_files
    from hertzfix.planners import api

    part = load_part(PARTS / "l_bracket.stl")
    serial = api.plan_part(part, settings(jobs=1))
    plan_files.write_plan(serial, tmp_path / "serial")
    marker = tmp_path / "drawn-ahead"
    real_call = plan_files.PicturesAhead.__call__

    def call(self, *a):
        out = real_call(self, *a)
        if self.png:
            marker.touch()
        return out

    monkeypatch.setattr(plan_files.PicturesAhead, "__call__", call)
    _hold_a_restart_until(monkeypatch, serial, marker)
    pictures = plan_files.PicturesAhead()
    result = api.plan_part(part, settings(jobs=2), ahead=pictures)
    assert marker.exists() and len(pictures.png) == 1
    drawn = []
    real_draw = plan_files.draw_plan_half

    def draw(scene, half):
        drawn.append(half)
        return real_draw(scene, half)

    monkeypatch.setattr(plan_files, "draw_plan_half", draw)
    plan_files.write_plan(result, tmp_path / "ahead", jobs=2, ahead=pictures)
    assert drawn == []
    assert ((tmp_path / "ahead" / "plan.png").read_bytes()
            == (tmp_path / "serial" / "plan.png").read_bytes())
    # drawn ahead for other contacts (its key differs): not used, the picture is drawn here
    other = plan_files.PicturesAhead()
    other.png = {"0" * 64: b"not this plan's picture"}
    plan_files.write_plan(result, tmp_path / "other", jobs=1, ahead=other)
    assert sorted(drawn) == ["iso", "views"]
    assert ((tmp_path / "other" / "plan.png").read_bytes()
            == (tmp_path / "serial" / "plan.png").read_bytes())


def test_convergence_png_drawn_once_the_search_is_over_is_the_plans_and_is_used(monkeypatch,
                                                                               tmp_path):
    """Once no restart runs, the refinement's trace completes the plan's: PicturesAhead draws
    convergence.png from it on the free worker. Made deterministic here: the refinement done
    ahead waits (in its worker) until the main process saw every restart end. write_plan then
    draws no convergence picture itself, and the bytes it writes are those the plan's own
    trace gives; bytes drawn for another trace are not used."""
    import time

    from hertzfix.app import plan_files, render
    from hertzfix.planners import api, parallel, refine

    over = tmp_path / "search-over"

    class Extras(parallel.Extras):
        @property
        def running(self):
            return self._running

        @running.setter
        def running(self, n):
            if n == 0 and getattr(self, "_running", 0) > 0:     # not the initial 0
                over.touch()
            self._running = n

    real_refine = refine.refine_contacts

    def refine_contacts(*a, **k):
        t = time.monotonic()
        while not over.exists() and time.monotonic() - t < 60.0:
            time.sleep(0.02)
        return real_refine(*a, **k)

    monkeypatch.setattr(parallel, "Extras", Extras)
    monkeypatch.setattr(refine, "refine_contacts", refine_contacts)
    pictures = plan_files.PicturesAhead()
    result = api.plan_part(load_part(PARTS / "l_bracket.stl"), settings(jobs=2),
                           ahead=pictures)
    assert over.exists() and len(pictures.curves_png) == 1
    drawn = []
    monkeypatch.setattr(plan_files, "render_convergence", lambda *a, **k: drawn.append(a))
    plan_files.write_plan(result, tmp_path / "ahead", jobs=2, ahead=pictures)
    assert drawn == []
    inputs = plan_files.convergence_inputs(result.problem, result.trace.curves())
    assert inputs["traces"].keys() >= {"restart 0", "restart 1", "restart 2", "refine"}
    assert ((tmp_path / "ahead" / "convergence.png").read_bytes()
            == render.convergence_png(**inputs))
    # drawn ahead for another trace (its key differs): not used, the picture is drawn here
    monkeypatch.undo()
    other = plan_files.PicturesAhead()
    fake: Future = Future()
    fake.set_result(b"not this plan's picture")
    other.curves_png = {"0" * 64: fake}
    plan_files.write_plan(result, tmp_path / "other", jobs=1, ahead=other)
    assert ((tmp_path / "other" / "convergence.png").read_bytes()
            == render.convergence_png(**inputs))


def test_the_picture_key_changes_with_anything_the_picture_shows():
    from hertzfix.app.plan_files import picture_inputs, picture_key
    from hertzfix.planners import api

    r = api.plan_part(load_part(PARTS / "l_bracket.stl"), settings(jobs=1, restarts=1))
    inputs = picture_inputs(r.problem, r.finished, r.contact_rows)
    key = picture_key(inputs)
    assert picture_key(picture_inputs(r.problem, r.finished, r.contact_rows)) == key
    forces = inputs["forces"].copy()
    forces[0] = np.nextafter(forces[0], np.inf)
    assert picture_key({**inputs, "forces": forces}) != key
    assert picture_key({**inputs, "subtitle": inputs["subtitle"] + "; 2 load cases"}) != key
    assert picture_key({**inputs, "face_labels": inputs["face_labels"][::-1]}) != key
    moved = r.problem.part.mesh.copy()
    moved.vertices[0, 0] += 1e-9
    assert picture_key({**inputs, "mesh": moved}) != key


def test_pictures_ahead_step_by_step_give_up_on_failure_and_stay_idle_when_done(monkeypatch):
    """PicturesAhead's steps, driven by hand: the isometric half here and the orthographic one
    handed to ``submit``, then composed into the picture write_plan would draw; once done (or
    given up after a drawing error) further calls for the same set do nothing — not even its
    key is computed again."""
    from concurrent.futures import Future

    from hertzfix.app import plan_files
    from hertzfix.planners import api

    r = api.plan_part(load_part(PARTS / "l_bracket.stl"), settings(jobs=1, restarts=1))
    submitted = []

    def submit(fn, *args):
        submitted.append(args[1])
        fut: Future = Future()
        fut.set_result(fn(*args))
        return fut

    ahead = plan_files.PicturesAhead()
    assert ahead(r.problem, r.finished, r.contact_rows, submit, 1) is True     # iso + submit
    assert submitted == ["views"] and not ahead.png
    assert ahead(r.problem, r.finished, r.contact_rows, submit, 1) is True     # composed
    key = plan_files.picture_key(plan_files.picture_inputs(r.problem, r.finished,
                                                           r.contact_rows))
    assert list(ahead.png) == [key]
    calls = []
    real_inputs = plan_files.picture_inputs
    monkeypatch.setattr(plan_files, "picture_inputs",
                        lambda *a, **k: calls.append(1) or real_inputs(*a, **k))
    assert ahead(r.problem, r.finished, r.contact_rows, submit, 1) is False
    assert calls == []
    # a drawing error gives the picture up (write_plan draws it and raises there, as serially)
    def broken(scene, half):
        raise RuntimeError("no drawing today")

    monkeypatch.setattr(plan_files, "draw_plan_half", broken)
    failing = plan_files.PicturesAhead()
    assert failing(r.problem, r.finished, r.contact_rows, submit, 0) is True
    assert failing(r.problem, r.finished, r.contact_rows, submit, 0) is False
    assert not failing.png


def test_a_forked_call_whose_parent_ended_unread_exits():
    """A ForkedCall child whose parent ends without reading (a command that failed, a painter
    ended at once) ends too, instead of waiting forever to write a result larger than the pipe
    (it held the pipe's read end itself: `hertzfix plan` then kept its output streams open)."""
    import os
    import time

    from hertzfix.processes import ForkedCall, fork_available

    if not fork_available():
        pytest.skip("no fork here")
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                                   # the parent that ends without reading
        try:
            call = ForkedCall(lambda: (time.sleep(0.2), b"x" * 4_000_000)[1])
            os.write(w, str(call._process.pid).encode())
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    child = int(os.read(r, 64))
    os.close(r)
    os.close(w)
    state = "?"
    for _ in range(100):                           # up to 10 s
        try:
            with open(f"/proc/{child}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            state = "gone"
        if state in ("Z", "X", "gone"):
            break
        time.sleep(0.1)
    assert state in ("Z", "X", "gone"), f"the child is still running (state {state})"
