"""benchmarks/bench_accuracy.py --quick: Hertz vs ContactMechanics' FFT-BEM; curvature errors."""

from __future__ import annotations

import importlib.util
import io
import json
import math
from contextlib import redirect_stdout
from pathlib import Path

import pytest

pytest.importorskip("ContactMechanics", reason="dev extra: pip install -e .[dev]")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_accuracy",
                                                  ROOT / "benchmarks" / "bench_accuracy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def quick(bench):
    return bench.run(quick=True)


def test_json_keys(bench, quick, monkeypatch):
    assert set(quick) == {"hertz", "curvature", "curvature_slopes", "settings"}
    monkeypatch.setattr(bench, "run", lambda quick: quick_result)  # main's printing, not a rerun
    quick_result = quick
    out = io.StringIO()
    with redirect_stdout(out):
        assert bench.main(["--quick", "--json"]) == 0
    parsed = json.loads(out.getvalue())
    assert set(parsed) == set(quick)
    assert set(parsed["hertz"][0]) >= {"ratio", "n", "delta", "F_num", "F_hertz", "F_dev_pct",
                                       "a_num", "a_hertz", "b_num", "b_hertz", "area_dev_pct"}
    assert set(parsed["curvature"][0]) >= {"kind", "mesh", "edge_length", "hertzfix_mean",
                                           "hertzfix_max", "igl_mean", "igl_max"}


def test_hertz_force_matches_bem_at_quick_resolution(quick):
    rows = quick["hertz"]
    assert {r["ratio"] for r in rows} == {1.0, 10.0, 100.0}
    for r in rows:
        assert not r["touches_edge"], r
        # ≥ 5.6 pixels across b: measured |dF| ≤ 0.4 % there; 3 % leaves room for the coarsest
        # grid (2.8 px across b, measured ≤ 1.5 %) and is still far below any formula mistake
        # (a wrong β1 or a swapped axis shifts F by ≥ 10 % at r1/r2 = 10)
        limit = 1.0 if r["px_per_b"] > 5 else 3.0
        assert abs(r["F_dev_pct"]) < limit, r
        # contact-ellipse axes from the pixel contact area converge at first order: ≤ 16 %
        # measured on the coarsest grid; 25 % catches a swapped or missing axis ratio (×21 at 100)
        assert abs(r["a_dev_pct"]) < 25.0 and abs(r["b_dev_pct"]) < 25.0, r


def test_hertz_error_falls_with_resolution(quick):
    rows = quick["hertz"]
    for ratio in (1.0, 10.0, 100.0):
        coarse, fine = sorted({r["n"] for r in rows if r["ratio"] == ratio})
        for delta in {r["delta"] for r in rows}:
            c = next(r for r in rows if (r["ratio"], r["n"], r["delta"]) == (ratio, coarse, delta))
            f = next(r for r in rows if (r["ratio"], r["n"], r["delta"]) == (ratio, fine, delta))
            # more pixels, smaller force error (measured ratio 2–14 on these grids; 5 % slack for
            # errors already at ~1e-4)
            assert abs(f["F_dev_pct"]) <= abs(c["F_dev_pct"]) * 1.05 + 0.02, (c, f)


def test_curvature_errors_small_and_finite(quick):
    rows = quick["curvature"]
    for r in rows:
        for key in ("hertzfix_mean", "hertzfix_max", "igl_mean", "igl_max"):
            assert math.isfinite(r[key]), r
    for r in (r for r in rows if r["kind"] == "sphere"):
        # hertzfix is exact on icospheres (Max's normals; measured ~1e-14 relative): 1e-10 is
        # round-off with a wide margin
        assert r["hertzfix_max"] < 1e-10, r
        # igl's quadric fit: measured 0.51 (subdiv 2) and 0.11 (subdiv 3)
        assert r["igl_mean"] < 1.0, r
    for r in (r for r in rows if r["kind"] == "cylinder"):
        assert r["cap_max_abs_k"] == 0.0, r                # flat facets: exactly 0
        assert r["hertzfix_max"] < 1e-10, r
    torus = [r for r in rows if r["kind"] == "torus"]
    # the surface recognition fits the torus (its curvatures then exact: measured ~1e-17 at
    # 32x16 and 64x32 since the fit's Gauss–Newton polish has its Jacobian in closed form); a
    # mesh where it did not would be read by the local quadric fits, converging (measured
    # 0.015 and 0.0048 then), below 3 % of 1/r
    exact = all(r["hertzfix_max"] < 1e-10 for r in torus)
    assert exact or torus[-1]["hertzfix_mean"] < torus[0]["hertzfix_mean"] < 0.03, torus
