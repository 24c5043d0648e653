"""Smoke tests of benchmark scripts in --quick mode: they run and print the figures they claim
(finite, with the documented keys). Timing targets are checked by running the scripts, not here."""

import importlib.util
import json
import math
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def load(name):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_stiffness_quick(capsys):
    res = load("bench_stiffness").main(["--quick", "--json"])
    printed = json.loads(capsys.readouterr().out)
    for key in ("us_per_fixture", "eigvalsh_floor_us", "loop_us_per_fixture"):
        assert math.isfinite(printed[key]) and printed[key] > 0
    assert printed == res


def test_bench_part_scaling_quick(capsys):
    res = load("bench_part_scaling").main(["--quick", "--json"])
    rows = res["rows"]
    assert [r["target_faces"] for r in rows] == [3000, 10000]
    assert all(r["faces"] > 1000 and r["total_s"] > 0 and r["maxrss_mib"] > 0 for r in rows)
    assert rows[1]["faces"] > rows[0]["faces"]
    assert math.isfinite(res["time_exponent"])


def test_bench_loads_quick(capsys):
    res = load("bench_loads").main(["--quick", "--json", "--no-plan"])
    printed = json.loads(capsys.readouterr().out)
    assert set(printed["analysis"]) == {"block_321", "shaft_vblock"}
    for row in res["analysis"].values():
        assert row["cases"] == 10 and row["median_s"] > 0 and row["max_residual"] <= 1e-6
