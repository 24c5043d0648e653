"""benchmarks/report.py in --quick mode, and smoke runs of bench_anytime.py and bench_classic.py.

The report test runs a reduced set of benchmarks (the slow planning ones are smoke-tested on
one part below instead) so that it stays well under a minute; every section heading must still
be in the report, and every number in results.json must be finite (non-finite ones are stored
as null and counted: there must be none)."""

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
HEADINGS = ("## 1. Stiffness evaluation", "## 2. Preload programs",
            "## 3. Planner quality against time", "## 4. Scaling of part preparation",
            "## 5. Accuracy of the mechanics", "## 6. The classic model's error",
            "### Table 1 of the paper", "## 7. Planner benchmark", "## 8. Batch planning")


def load(name):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def numbers(obj):
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return
    if isinstance(obj, (int, float)):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from numbers(v)


def test_report_quick(tmp_path):
    only = "stiffness,preload,part_scaling,accuracy,paper_table1"
    p = subprocess.run([sys.executable, str(BENCH / "report.py"), "--quick", "--out",
                        str(tmp_path), "--only", only], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    report = (tmp_path / "REPORT.md").read_text()
    for h in HEADINGS:
        assert h in report
    assert f"Machine: {os.cpu_count()} CPUs" in report and "numpy" in report
    assert "FAILED" not in report
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["machine"]["cpus"] >= 1 and res["machine"]["numpy"]
    assert set(res["benchmarks"]) == {"stiffness_m3", "stiffness_m7", "stiffness_m12",
                                      "preload", "part_scaling", "accuracy", "paper_table1"}
    for key, rec in res["benchmarks"].items():
        assert rec["ok"] and rec["wall_s"] > 0 and rec["non_finite"] == 0, key
        nums = list(numbers(rec["data"]))
        assert nums and all(math.isfinite(x) for x in nums), key
    for png in ("stiffness.png", "preload.png", "part_scaling.png", "curvature.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    # sections whose benchmarks did not run say so
    assert "*Not run in this report.*" in report
    # re-rendering from results.json gives the same report up to nothing
    r = load("report")
    assert r.main(["--render-only", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "REPORT.md").read_text() == report


def test_report_survives_a_failing_benchmark(tmp_path):
    r = load("report")
    rec = r.run_job("no_such_benchmark.py", [], False, True, 60)
    assert not rec["ok"] and "exit status" in rec["error"]
    meta = {"date": "2026-01-01 00:00 UTC", "quick": True, "machine": r.machine(),
            "total_s": 1.0, "load_average_end": [0.0]}
    text = r.render_report(meta, {"preload": rec}, tmp_path)
    assert "**FAILED: `preload`**" in text and "| preload |" in text
    for h in HEADINGS:
        assert h in text


def test_update_readme_between_markers(tmp_path, monkeypatch):
    r = load("report")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\nintro\n\n{r.START}\nold\n{r.END}\n\ntail\n")
    monkeypatch.setattr(r, "README", readme)
    meta = {"date": "2026-01-01 00:00 UTC", "quick": True, "machine": r.machine(),
            "total_s": 1.0, "load_average_end": [0.0]}
    stiff = {"ok": True, "wall_s": 1.0, "cmd": "x",
             "data": {"contacts": 7, "n_fixtures": 10, "us_per_fixture": 10.0,
                      "eigvalsh_floor_us": 4.0, "loop_us_per_fixture": 500.0,
                      "ratio_to_floor": 2.5, "speedup_over_loop": 50.0}}
    r.update_readme(meta, {"stiffness_m7": stiff}, r.DEFAULT_OUT)
    text = readme.read_text()
    assert text.startswith("# x\n\nintro\n\n") and text.endswith("\n\ntail\n")
    assert "old" not in text and "## Performance and accuracy" in text
    assert "100,000 fixtures/s" in text and f"on {os.cpu_count()} CPUs" in text
    assert text.count(r.START) == 1 and text.count(r.END) == 1


def test_bench_anytime_quick(capsys):
    res = load("bench_anytime").main(["--quick", "--json", "--parts", "l_bracket"])
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(res))
    (part,) = res["parts"]
    for name in ("swap", "greedy", "random"):
        c = part["curves"][name]
        assert c["evaluations"] >= 1 and len(c["times"]) == len(c["best"])
        assert c["best"] == sorted(c["best"])                     # best so far: non-decreasing
    assert part["curves"]["swap"]["quality"] > 0 and part["curves"]["random"]["quality"] > 0
    # planners compared at equal numbers of screened sets, not equal wall time (machine load)
    # (random sampling may find no feasible set at all in that many: then swap is ahead too)
    eq = part["ratio_at_equal_evaluations"]["swap"]
    assert eq["evaluations"] == part["curves"]["swap"]["evaluations"] > 0
    assert eq["random_quality"] is None or eq["ratio"] >= 1.0
    assert "1.0" in part["ratio_to_random"]["swap"]      # the anytime ratios are still reported
    ex = part["exhaustive_subset"]
    # the exhaustive optimum bounds every planner on the subset (1e-9: same screening numbers)
    assert ex["optimum"] > 0 and ex["swap"] <= ex["optimum"] * (1 + 1e-9)
    assert ex["random"] <= ex["optimum"] * (1 + 1e-9)


def test_bench_classic_quick(capsys):
    res = load("bench_classic").main(["--quick", "--json", "--parts", "shaft_flat"])
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(res))
    (row,) = res["rows"]
    assert set(row["models"]) == {"linear", "first-order", "hertz"}
    assert row["models"]["hertz"]["loss_percent"] == 0.0
    for v in row["models"].values():
        assert v["quality"] > 0 and math.isfinite(v["loss_percent"])
    assert set(res["median_loss_percent"]["shaft_flat"]) == {"linear", "first-order", "hertz"}


def test_bench_cli_anytime_quick_and_its_report(capsys):
    """bench_cli_anytime --quick: the demo part at --time-limit 3, one cold and one warm run
    against a 60 s plan, as plan.json reports them; the report renders its table and targets."""
    res = load("bench_cli_anytime").main(["--quick", "--json"])
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(res))
    demo = res["parts"]["demo"]
    assert demo["reference"]["converged"] and demo["reference"]["quality"] > 0
    rows = {r["cache"]: r for r in demo["rows"]}
    assert set(rows) == {"cold", "warm"} and res["runs"] == 2
    assert rows["cold"]["hits"] == 0 and rows["warm"]["hits"] == 1
    for r in rows.values():
        (run,) = r["runs"]
        assert run["wall_s"] > run["search_start_s"] > 0
        assert 0 < r["median_ratio"] == run["quality"] / demo["reference"]["quality"] <= 1.1
        # every file is there after the exit, or came after it (files_after_exit)
        assert run["files_s"] >= run["wall_s"] - 1e-9
        assert r["files_after_exit"] == int(run["files_after_exit"])
        assert (run["files_s"] > run["wall_s"]) or not run["files_after_exit"]
    (check,) = [c for c in res["checks"] if c["target"].startswith("demo")]
    assert check["met"] == (check["median_wall_s"] <= 3.0 and check["median_ratio"] >= 0.95)
    text = load("report_sections").cli_anytime_text(res)
    assert text.count("| demo (1,008 faces) | 3 |") == 2 and "runs more than 5 %" in text
