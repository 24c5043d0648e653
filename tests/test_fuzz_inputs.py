"""Property-based suite over inputs the way users make them (tests/fuzz_inputs.py builds them).

Each property runs a command in-process and asserts what a user can rely on:
- the exit status is 0, or 2 with one clear line (``hertzfix: error: ...``), never a traceback;
- every JSON file written is strict (no NaN, no Infinity);
- an output folder is complete (every file the command promises) or absent;
- the inputs are not modified;
- a plan re-analysed by ``hertzfix analyze`` reproduces its numbers;
- load multipliers scale with the load (m(s w) = m(w) / s).

Quick by default (part of ``make test``); ``make fuzz`` sets HERTZFIX_FUZZ_EXAMPLES (3000) for a
long run. A plan costs ~1-2 s, so the plan property runs one example for every 20 asked (at
least 6), the analysis properties all of them.
"""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest
from fuzz_inputs import (
    KINDS,
    MM_PER_UNIT,
    REVOLUTION,
    make_grasp,
    make_loads,
    make_part,
    strict_loads,
    write_part,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hertzfix.app.cli import main

EXAMPLES = int(os.environ.get("HERTZFIX_FUZZ_EXAMPLES", "60"))
QUICK = EXAMPLES <= 60
COMMON = dict(deadline=None, derandomize=QUICK, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
PLAN_EXAMPLES = max(6, EXAMPLES // 20)
PLAN_FILES = ("plan.json", "plan.png", "convergence.png")


def run(argv, capsys):
    """Run the CLI in-process; check the exit status and the error line."""
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "Traceback" not in out.out, out.err
    assert code in (0, 2), (code, out.err)
    if code == 2:
        lines = out.err.strip().splitlines()
        # ours: "hertzfix: error: ..."; argparse's: usage, then "hertzfix plan: error: ..."
        assert lines and re.match(r"hertzfix( [a-z-]+)?: error: .{10,}", lines[-1]), out.err
    return code, out


def read_strict(path):
    """A JSON file, parsed strictly: NaN or Infinity anywhere fails the test."""
    return strict_loads(path.read_text())


def close(a, b, rtol=1e-6, atol=0.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=atol)


@settings(max_examples=PLAN_EXAMPLES, **COMMON)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(KINDS),
       unit=st.sampled_from(sorted(MM_PER_UNIT)), fmt=st.sampled_from(["stl", "obj", "ply"]),
       contacts=st.one_of(st.integers(7, 9), st.integers(1, 12)),
       tip_mm=st.sampled_from([1.0, 2.5, 5.0, 10.0, 20.0]), html=st.booleans())
def test_plan_generated_parts(seed, kind, unit, fmt, contacts, tip_mm, html, tmp_path_factory,
                              capsys):
    rng = np.random.default_rng(seed)
    d = tmp_path_factory.mktemp("p")
    part = d / f"part.{fmt}"
    write_part(make_part(kind, rng), unit, part)
    raw = part.read_bytes()
    out = d / "out"
    argv = ["plan", part, "--contacts", contacts, "--units", unit,
            "--tip-radius", repr(tip_mm / MM_PER_UNIT[unit]), "--out", out,
            "--restarts", 1, "--candidates", 250, "--jobs", 1, "--time-limit", 8, "--quiet",
            "--seed", seed % 1000]
    if not html:
        argv.append("--no-html")
    code, _ = run(argv, capsys)
    assert part.read_bytes() == raw                         # the input is never modified
    leftovers = [p.name for p in d.iterdir() if p.name not in (part.name, "out")]
    assert not leftovers, leftovers                         # no temporary folder left beside
    if code == 2:
        assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())
        return
    assert kind not in REVOLUTION, f"a {kind} cannot be held by frictionless contacts"
    names = {p.name for p in out.iterdir()}
    want = set(PLAN_FILES) | ({"plan.html"} if html else set())
    assert want <= names, (want - names)
    plan = read_strict(out / "plan.json")
    assert plan["verification"]["passed"] is True
    q = plan["analysis"]["quality"]
    assert q["lowest_frequency_hz"] > 0 and plan["analysis"]["stable"] is True
    assert np.all(np.asarray(plan["analysis"]["eigenvalues"]) > 0)
    # re-analysis of the plan file reproduces its numbers
    again = d / "again.json"
    code2, _ = run(["analyze", out / "plan.json", "--json", again], capsys)
    assert code2 == 0
    a = read_strict(again)
    assert close(a["quality"]["natural_frequencies_hz"], q["natural_frequencies_hz"], 1e-6)
    assert close(a["eigenvalues"], plan["analysis"]["eigenvalues"], 1e-6,
                 1e-9 * max(abs(x) for x in a["eigenvalues"]))
    assert close([c["force"] for c in a["contacts"]],
                 [c["force"] for c in plan["analysis"]["contacts"]], 1e-6)


@settings(max_examples=EXAMPLES, **COMMON)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 12),
       preload=st.sampled_from([None, None, "nearest", "stiffest"]),
       n_cases=st.integers(0, 3))
def test_analyze_generated_grasps(seed, m, preload, n_cases, tmp_path_factory, capsys):
    rng = np.random.default_rng(seed)
    g = make_grasp(rng, m)
    d = tmp_path_factory.mktemp("a")
    src = d / "g.json"
    src.write_text(json.dumps(g, allow_nan=False))
    text = src.read_text()
    out = d / "out.json"
    argv = ["analyze", src, "--json", out]
    if preload:
        argv += ["--preload", preload]
    if n_cases:
        loads = d / "loads.json"
        size = max(np.ptp(np.array([c["point"] for c in g["contacts"]]), axis=0).max(), 1e-3)
        loads.write_text(json.dumps(make_loads(rng, size, n_cases), allow_nan=False))
        argv += ["--loads", loads]
    code, cap = run(argv, capsys)
    assert src.read_text() == text
    if code == 2:
        assert not out.exists()
        return
    a = read_strict(out)
    ev = np.asarray(a["eigenvalues"])
    if a["stable"]:
        assert np.all(ev > 0), ev                    # "stable" only for a positive definite K
    if m < 6:
        assert a["stable_first_order"] is False      # fewer than 6 normals cannot span 6 dof
    for case in (a.get("loads") or []):
        for key in ("lift_off_multiplier", "stress_multiplier"):
            v = case.get(key)
            assert v is None or v >= 0.0, (key, v)


@settings(max_examples=max(10, EXAMPLES // 4), **COMMON)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(7, 12),
       scale=st.sampled_from([1e-3, 0.1, 10.0, 300.0]))
def test_load_multipliers_scale_with_the_load(seed, m, scale, tmp_path_factory, capsys):
    """Multipliers of a load scaled by s are the small load's divided by s."""
    rng = np.random.default_rng(seed)
    g = make_grasp(rng, m)
    for c in g["contacts"]:                          # preloads from the stiffest program
        c.pop("overlap", None)
        c.setdefault("force", 1.0)
    d = tmp_path_factory.mktemp("s")
    src = d / "g.json"
    src.write_text(json.dumps(g))
    size = float(np.ptp(np.array([c["point"] for c in g["contacts"]]), axis=0).max())
    base = make_loads(rng, size, 1)
    base["cases"] = base["cases"][:1]
    big = json.loads(json.dumps(base))
    big["cases"][0]["force"] = [scale * x for x in base["cases"][0]["force"]]
    if "torque" in base["cases"][0]:
        big["cases"][0]["torque"] = [scale * x for x in base["cases"][0]["torque"]]
    res = []
    for name, loads in (("w", base), ("sw", big)):
        lf = d / f"{name}.json"
        lf.write_text(json.dumps(loads))
        out = d / f"out_{name}.json"
        code, _ = run(["analyze", src, "--preload", "nearest", "--loads", lf, "--json", out],
                      capsys)
        if code == 2:
            return
        res.append(read_strict(out))
    if not res[0]["stable"]:
        return
    c0, c1 = res[0]["loads"][0], res[1]["loads"][0]
    for key in ("lift_off_multiplier", "stress_multiplier"):
        m0, m1 = c0.get(key), c1.get(key)
        if m0 is not None and m1 is not None and m0 > 0:
            assert m1 == pytest.approx(m0 / scale, rel=1e-5), (key, m0, m1)
        # null means "not reached below 1e3" and nothing else
        if m0 is not None and m0 / scale < 1e3 * (1 - 1e-9):
            assert m1 is not None, (key, m0, scale)
        if m1 is not None and m1 * scale < 1e3 * (1 - 1e-9):
            assert m0 is not None, (key, m1, scale)
