"""planners.parallel: restarts in worker processes give the same restarts and the same best plan
as in-process for a seed, whatever the number of jobs; evaluations are summed over workers; the
deadline stops every worker; --jobs is validated. Kept fast: 150 candidates, 3 restarts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.materials import parse_material
from hertzfix.part import load_part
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
