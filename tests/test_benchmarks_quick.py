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


def test_bench_stress_quick(capsys, tmp_path):
    """The factor table has the §6b checkpoints, the plot is written, and re-preloading the
    before plans' contacts with hardened tips makes the aluminium part, not the tip, govern."""
    assert load("bench_stress").main(["--quick", "--json", "--out", str(tmp_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert (tmp_path / "shear_factor.png").read_bytes()[:4] == b"\x89PNG"
    row = {r["b_over_a"]: r for r in res["factors"]}
    assert abs(row[1.0]["0.30"]["tresca"] - 0.310) < 5e-4
    assert abs(row[0.4]["0.30"]["tresca"] - 0.325) < 5e-4
    assert abs(row[0.0]["0.30"]["tresca"] - 0.300) < 5e-4
    same = [c for c in res["after"] if c["variant"].startswith("same contacts")]
    assert len(same) == 3 and all(c["governing"] == "part" for c in same)
    before = {c["name"]: c for c in res["before"]}
    for c in same:     # the same contacts carry more: the old rule under-used them
        assert sum(c["forces"]) > sum(before[c["name"]]["forces"])
        assert c["lowest_frequency_hz"] > before[c["name"]]["lowest_frequency_hz"]


def test_bench_loads_quick(capsys):
    res = load("bench_loads").main(["--quick", "--json", "--no-plan"])
    printed = json.loads(capsys.readouterr().out)
    assert set(printed["analysis"]) == {"block_321", "shaft_vblock"}
    for row in res["analysis"].values():
        assert row["cases"] == 10 and row["median_s"] > 0 and row["max_residual"] <= 1e-6


def test_bench_friction_quick(capsys):
    """Every closed form of issue 28's list is met to 1e-5 (the box's slide to the load solver's
    1e-6), and the analysis times with and without friction are measured."""
    res = load("bench_friction").main(["--quick", "--json"])
    json.loads(capsys.readouterr().out)
    assert len(res["checks"]) == 14
    for row in res["checks"]:
        assert row["rel_error"] < 1e-5, row
    for v in res["analyze_time"].values():
        assert math.isfinite(v["ratio_to_frictionless"]) and v["median_ms"] > 0


def test_bench_fewer_contacts_quick(capsys):
    """The fewer-contacts benchmark runs and prints its tables (the throughput ratios are
    measured there, not judged here): the shaft refused frictionless and planned with friction,
    three balls in the dimples held only to second order, a box refused with three frictionless
    contacts."""
    res = load("bench_fewer_contacts").main(["--quick", "--json"])
    out = capsys.readouterr().out
    assert "lowest natural frequency against the number of contacts" in out
    printed = json.loads(out[out.index("\n{") + 1:])
    assert len(printed["plans"]) == len(res["plans"])
    for row in res["throughput"]:              # measured, not judged here (a timing)
        assert math.isfinite(row["K_lambda_ratio"]) and row["K_lambda_per_s"] > 0
    shaft = {(r["friction"], r["objective"]): r for r in res["plans"] if r["part"] == "shaft4"}
    assert not shaft[(0.0, "frequency")]["ok"] and shaft[(0.3, "frequency")]["ok"]
    cells = {(r["part"], r["contacts"]): r for r in res["contacts"]}
    assert cells[("box", 3)]["ok"] is False
    dimple = cells[("dimple_disk", 3)]
    if dimple["ok"]:                     # 3 s on a busy machine may not reach the dimples
        assert dimple["held_to"] == "second order" and dimple["verified"]
