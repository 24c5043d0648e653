"""`hertzfix analyze`: the summary, the analysis JSON, and one clear line for every bad input."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "grasps"
BLOCK = json.loads((EXAMPLES / "block_321.json").read_text())

ANALYSIS_FIELDS = {"K", "K_first_order", "K_second_order", "eigenvalues", "stable_first_order",
                   "stable", "equilibrium_residual", "quality", "contacts"}
CONTACT_FIELDS = {"overlap", "force", "stiffness", "gradient", "hessian", "r_rel", "eccentricity",
                  "semi_axes", "p_max", "stress_ratio", "hertz_valid", "a_over_r_rel2"}


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.json")), ids=lambda p: p.name)
def test_every_example_analyzes(path, tmp_path, capsys):
    out = tmp_path / "a.json"
    assert main(["analyze", str(path), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "natural frequencies" in text and "p_max MPa" in text
    data = json.loads(out.read_text())
    assert data["format"] == "hertzfix.analysis/1"
    assert ANALYSIS_FIELDS <= data.keys()
    assert all(CONTACT_FIELDS <= c.keys() for c in data["contacts"])
    assert np.array(data["K"]).shape == (6, 6)
    assert len(data["quality"]["natural_frequencies_hz"]) == 6


def test_json_to_stdout(capsys):
    assert main(["analyze", str(EXAMPLES / "block_321.json"), "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["stable"] is True and data["stable_first_order"] is True


def test_console_script_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "hertzfix.app.cli", "analyze", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and "not valid JSON" in r.stderr


def mutate(fn):
    d = copy.deepcopy(BLOCK)
    fn(d)
    return d


def set_in(path, value):
    def fn(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        obj[path[-1]] = value
    return fn


def delete(path):
    def fn(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        del obj[path[-1]]
    return fn


def conforming(d):
    # a concave face of radius 20 mm under a tip of radius 20 mm: L_rel = 0 in every direction
    c = d["contacts"][4]
    c["part_curvature"]["principal"] = [-50.0, -50.0]


BAD = [
    ("wrong format", set_in(["format"], "hertzfix.grasp/9"), "format must be"),
    ("missing contacts", delete(["contacts"]), "missing field 'contacts'"),
    ("missing point", delete(["contacts", 3, "point"]), "contact 3: missing field 'point'"),
    ("non-numeric", set_in(["contacts", 2, "point"], [0, "a", 0]), "contact 2: point[1] must be"),
    ("zero normal", set_in(["contacts", 3, "normal"], [0, 0, 0]),
     "contact 3: normal must be a unit 3-vector, got [0, 0, 0]"),
    ("non-unit normal", set_in(["contacts", 1, "normal"], [0, 0, 2]), "contact 1: normal must be"),
    ("NaN force", set_in(["contacts", 5, "force"], float("nan")),
     "contact 5: force must be finite"),
    ("negative radius", set_in(["contacts", 0, "finger", "radius"], -0.002),
     "contact 0: finger.radius must be > 0"),
    ("conforming", conforming, "contact 4: conforming contact (relative curvature zero"),
    ("unknown material", set_in(["part", "material"], "unobtanium"), "unknown material"),
    ("both preloads", set_in(["contacts", 6, "overlap"], 1e-6), "contact 6: give 'overlap' or"),
    ("no preload", delete(["contacts", 7, "force"]), "contact 7: missing field 'overlap' or"),
    ("bad inertia", set_in(["mass_properties", "inertia"], [[1, 0, 0], [0, -1, 0], [0, 0, 1]]),
     "inertia must be positive definite"),
    ("contacts not a list", set_in(["contacts"], {}), "contacts must be a non-empty list"),
]


@pytest.mark.parametrize("name,fn,message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_clear_line(name, fn, message, tmp_path, capsys):
    src = tmp_path / "g.json"
    text = json.dumps(mutate(fn))
    src.write_text(text)
    out = tmp_path / "out.json"
    assert main(["analyze", str(src), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hertzfix: error: ") and err.count("\n") == 1
    assert message in err and str(src) in err
    assert not out.exists()                 # no output file
    assert src.read_text() == text          # the input is untouched


def test_missing_file(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "nope.json")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_preload_stiffest_respects_limits_and_beats_given_forces(tmp_path, capsys):
    out = tmp_path / "a.json"
    src = EXAMPLES / "block_321.json"
    assert main(["analyze", str(src), "--preload", "stiffest", "--safety-factor", "2",
                 "--json", str(out)]) == 0
    assert "stiffest (optimal" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["equilibrium_relative"] < 1e-6          # solver accuracy ~1e-8
    # first yield / SF at most, up to the solver's relative accuracy (1e-6)
    assert max(c["stress_ratio"] for c in data["contacts"]) <= 1 + 1e-6
    assert all(c["safety_factor"] == 2 and c["criterion"] == "tresca" for c in data["contacts"])
    pre = data["preload"]
    assert pre["program"] == "stiffest" and pre["relative_gap"] < 1e-3
    # the certified bound is not below what the forces achieve
    assert pre["dual_bound"] >= pre["lambda_min"] * (1 - 1e-6)
    # the hand-chosen equal forces scaled to the same stress limit are not better
    base = json.loads(src.read_text())
    limits = np.array(pre["force_limits"])
    for c in base["contacts"]:
        c["force"] = float(limits.min())
    (tmp_path / "eq.json").write_text(json.dumps(base))
    assert main(["analyze", str(tmp_path / "eq.json"), "--json", str(tmp_path / "b.json")]) == 0
    f_equal = json.loads((tmp_path / "b.json").read_text())["quality"]["lowest_frequency_hz"]
    assert data["quality"]["lowest_frequency_hz"] >= f_equal * (1 - 1e-9)


def test_preload_nearest_with_budget(tmp_path):
    out = tmp_path / "a.json"
    assert main(["analyze", str(EXAMPLES / "block_321.json"), "--preload", "nearest",
                 "--total-force", "150", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    forces = np.array(data["preload"]["forces"])
    # the stress limits allow 12 x 17.2 N here: a budget of 150 N binds
    assert forces.sum() <= 150 * (1 + 1e-8) and data["preload"]["budget_active"]
    assert data["equilibrium_relative"] < 1e-6


def test_preload_infeasible_names_escape(tmp_path, capsys):
    """All normals pushing the same way: no equilibrium; the error names an escape direction."""
    d = copy.deepcopy(BLOCK)
    d["contacts"] = [c for c in d["contacts"] if c["normal"][2] > 0.5 or c["normal"][0] > 0.5]
    for c in d["contacts"]:
        del c["force"]
    src = tmp_path / "g.json"
    src.write_text(json.dumps(d))
    assert main(["analyze", str(src), "--preload", "stiffest"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "escape" in err


def test_custom_materials_without_yield_strength(tmp_path, capsys):
    """No yield strength known: the stress ratio is reported as unknown (null), not NaN, and a
    preload program that needs the limit refuses naming the body and the field."""
    d = copy.deepcopy(BLOCK)
    d["part"] = {"E": 7e10, "nu": 0.33, "density": 2700}
    for c in d["contacts"]:
        c["finger"]["material"] = {"E": 2e11, "nu": 0.3}
    src = tmp_path / "g.json"
    src.write_text(json.dumps(d))
    out = tmp_path / "a.json"
    assert main(["analyze", str(src), "--json", str(out)]) == 0
    assert "n/a" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert all(c["stress_ratio"] is None for c in data["contacts"])
    assert all(c["stress_ratios"] == {"part": None, "finger": None} for c in data["contacts"])
    assert main(["analyze", str(src), "--preload", "stiffest"]) == 2
    err = capsys.readouterr().err
    assert "part's material has no yield strength" in err and "'yield_strength'" in err


@pytest.mark.parametrize("argv", [
    ["analyze", str(EXAMPLES / "block_321.json"), "--stress-fraction", "0.6"],
    ["analyze", str(EXAMPLES / "block_321.json"), "--preload", "stiffest", "--stress-fraction",
     "0.6"],
    ["plan", str(EXAMPLES.parent / "parts" / "l_bracket.stl"), "--out", "never-written",
     "--stress-fraction", "0.6"],
])
def test_stress_fraction_refused_with_what_to_use(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--stress-fraction is no longer supported" in err
    assert "--safety-factor" in err and "--criterion" in err
    assert not (tmp_path / "never-written").exists()


def test_criterion_and_safety_factor_reach_every_contact(tmp_path, capsys):
    """The ratio scales with the safety factor exactly; on a circular contact σr = σθ on the
    axis, so σ_vM = 2 τ1 and Tresca and von Mises give the same first yield (docs/theory.md
    §6b: p0 = 1.613 σY for both at ν = 0.3)."""
    runs = {}
    for crit, sf in (("tresca", 1.5), ("tresca", 3.0), ("von-mises", 1.5)):
        out = tmp_path / f"{crit}{sf}.json"
        assert main(["analyze", str(EXAMPLES / "block_321.json"), "--criterion", crit,
                     "--safety-factor", str(sf), "--json", str(out)]) == 0
        runs[crit, sf] = json.loads(out.read_text())["contacts"][0]
    capsys.readouterr()
    t, t3, vm = runs["tresca", 1.5], runs["tresca", 3.0], runs["von-mises", 1.5]
    assert t3["stress_ratio"] == pytest.approx(2 * t["stress_ratio"], rel=1e-12)
    assert vm["criterion"] == "von-mises" and t["criterion"] == "tresca"
    assert vm["stress_factor"] == pytest.approx(2 * t["stress_factor"], rel=2e-4)
    assert vm["stress_ratio"] == pytest.approx(t["stress_ratio"], rel=2e-4)   # table interp.
    assert main(["analyze", str(EXAMPLES / "block_321.json"), "--safety-factor", "0"]) == 2


def test_the_console_entry_exits_with_mains_status_and_flushes_its_output(tmp_path):
    """`hertzfix` (cli.entry) skips the interpreter's teardown after main: the exit status, the
    printed summary and the written file are those of main; a bad input exits 2 with one line."""
    out = tmp_path / "a.json"
    cmd = [sys.executable, "-m", "hertzfix.app.cli", "analyze", str(EXAMPLES / "block_321.json")]
    p = subprocess.run([*cmd, "--json", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "natural frequencies" in p.stdout and p.stdout.rstrip().endswith(str(out))
    assert json.loads(out.read_text())["format"] == "hertzfix.analysis/1"
    p = subprocess.run([*cmd[:-1], str(tmp_path / "missing.json")], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "missing.json" in p.stderr


def test_process_age_counts_from_the_start_of_the_process():
    from hertzfix.app.cli import _process_age

    code = ("import time; t = time.perf_counter(); from hertzfix.app.cli import _process_age; "
            "a = _process_age(); time.sleep(0.3); b = _process_age(); print(a, b)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    a, b = map(float, p.stdout.split())
    assert 0.0 <= a < 5.0 and 0.28 <= b - a < 2.0       # 10 ms clock ticks
    assert _process_age() >= 0.0
