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
