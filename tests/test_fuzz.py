"""Fuzz harness: every case ends in a correct result or one clear line with exit status 2 —
never a traceback, a hang, or a result with NaN in it.

Quick by default (part of `make test`); `make fuzz` sets HERTZFIX_FUZZ_EXAMPLES for a long run.
"""

import copy
import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hertzfix.app.cli import main
from hertzfix.errors import HertzfixError
from hertzfix.geometry.part import load_part

ROOT = Path(__file__).resolve().parents[1]
GRASPS = sorted((ROOT / "examples" / "grasps").glob("*.json"))
PARTS = sorted((ROOT / "examples" / "parts").glob("*.stl"))
EXAMPLES = int(os.environ.get("HERTZFIX_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 60,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

leaf = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.just([]), st.just({}), st.just([0, 0, 0]), st.just([[0, 0, 0], [0, 0, 0]]),
    st.just(-1e-3), st.just(0.0), st.just(1e300), st.just("steel"), st.just("NaN"),
    # fresh objects each draw (st.just of a dict would share one object and could nest it)
    st.fixed_dictionaries({"E": st.just(7e10), "nu": st.just(0.33)}),
    st.fixed_dictionaries({"material": st.just("pom")}),
    st.fixed_dictionaries({"E": st.just(7e10), "nu": st.just(0.33), "density": st.just(2700),
                           "yield_strength": st.just(1e8)}))


def paths(obj, prefix=()):
    """Every path to a value in a JSON object."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from paths(v, prefix + (i,))


@st.composite
def mutated_grasp(draw):
    src = draw(st.sampled_from(GRASPS))
    data = json.loads(src.read_text())
    all_paths = [p for p in paths(data) if p]
    for _ in range(draw(st.integers(1, 3))):
        p = draw(st.sampled_from(all_paths))
        obj = data
        try:
            for k in p[:-1]:
                obj = obj[k]
            action = draw(st.sampled_from(["replace", "delete", "scale"]))
            if action == "delete" and isinstance(obj, dict):
                del obj[p[-1]]
            elif action == "scale" and isinstance(obj[p[-1]], (int, float)) \
                    and not isinstance(obj[p[-1]], bool):
                obj[p[-1]] = obj[p[-1]] * draw(st.sampled_from([-1, 0, 1e-12, 1e12, 1.0001]))
            else:
                obj[p[-1]] = copy.deepcopy(draw(leaf))   # st.just objects are shared
        except (KeyError, IndexError, TypeError):
            continue
    return data


def no_nan(obj):
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(no_nan(v) for v in obj)
    return True


def run_cli(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    assert code in (0, 2), captured.err
    assert "Traceback" not in captured.err
    if code == 2:
        assert captured.err.startswith("hertzfix: error: ") and captured.err.count("\n") == 1
    return code, captured


@FUZZ
@given(data=mutated_grasp(), preload=st.sampled_from([None, "stiffest", "nearest"]))
def test_fuzz_grasp_json(data, preload, tmp_path_factory, capsys):
    d = tmp_path_factory.mktemp("g")
    src = d / "g.json"
    text = json.dumps(data)          # Python writes NaN/Infinity literals: they must be refused
    src.write_text(text)
    out = d / "out.json"
    argv = ["analyze", str(src), "--json", str(out)]
    if preload:
        argv += ["--preload", preload, "--safety-factor", "2"]
    code, _ = run_cli(argv, capsys)
    assert src.read_text() == text   # the input is never modified
    if code == 0:
        result = json.loads(out.read_text())
        assert no_nan(result)
    else:
        assert not out.exists()


def mutations(raw: bytes, rng):
    """Byte-level mutations of a binary STL: truncation, flipped bytes, huge counts, NaN
    coordinates, empty, garbage with an STL header."""
    n_tri = struct.unpack("<I", raw[80:84])[0]
    out = {"empty": b"", "header only": raw[:84], "truncated": raw[: len(raw) // 2],
           "truncated mid-triangle": raw[: 84 + 50 * (n_tri // 3) + 17],
           "huge count": raw[:80] + struct.pack("<I", 2**31 - 1) + raw[84:],
           "zero count": raw[:80] + struct.pack("<I", 0) + raw[84:],
           "garbage with header": raw[:84] + rng.bytes(len(raw) - 84),
           "ascii garbage": b"solid x\n" + rng.bytes(2000) + b"\nendsolid x\n"}
    flipped = bytearray(raw)
    for i in rng.integers(84, len(raw), 40):
        flipped[i] ^= 0xFF
    out["flipped bytes"] = bytes(flipped)
    nan = bytearray(raw)
    for t in rng.integers(0, n_tri, 5):
        off = 84 + 50 * int(t) + 12
        nan[off:off + 4] = struct.pack("<f", float("nan"))
    out["nan vertices"] = bytes(nan)
    inf = bytearray(raw)
    off = 84 + 12
    inf[off:off + 4] = struct.pack("<f", float("inf"))
    out["inf vertex"] = bytes(inf)
    return out


@pytest.mark.parametrize("part", PARTS, ids=lambda p: p.name)
def test_fuzz_mesh_bytes(part, tmp_path):
    rng = np.random.default_rng(0)
    raw = part.read_bytes()
    for name, data in mutations(raw, rng).items():
        f = tmp_path / f"{name.replace(' ', '_')}.stl"
        f.write_bytes(data)
        try:
            p = load_part(f)
        except HertzfixError as exc:
            msg = str(exc)
            assert str(f) in msg and "\n" not in msg, (name, msg)
            continue
        # accepted: it must be a valid, finite, watertight part with positive volume
        assert np.all(np.isfinite(p.mesh.vertices)), name
        assert p.mesh.is_watertight and p.mesh.volume > 0, name


@FUZZ
@given(seed=st.integers(0, 2**32 - 1), n_flips=st.integers(1, 200))
def test_fuzz_mesh_random_flips(seed, n_flips, tmp_path_factory):
    rng = np.random.default_rng(seed)
    part = PARTS[seed % len(PARTS)]
    raw = bytearray(part.read_bytes())
    for i in rng.integers(0, len(raw), n_flips):
        raw[i] = int(rng.integers(0, 256))
    f = tmp_path_factory.mktemp("m") / "p.stl"
    f.write_bytes(bytes(raw))
    try:
        p = load_part(f)
    except HertzfixError as exc:
        assert str(f) in str(exc)
        return
    assert np.all(np.isfinite(p.mesh.vertices))
    assert p.mesh.is_watertight and p.mesh.volume > 0




def test_batch_output_names_stay_inside_out():
    from hertzfix.app.library import output_names

    names = output_names(["/x/...stl", "/y/..stl", "/z/a b;rm -rf.stl", "/w/.hidden.stl",
                          "/v/ok.stl"])
    assert names[2:] == ["a_b_rm_-rf", "hidden", "ok"]
    assert len(set(names)) == len(names)                # the two "part"s got distinct suffixes
    assert all(n and not n.startswith(".") and "/" not in n and "\\" not in n for n in names)
