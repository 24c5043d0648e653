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
