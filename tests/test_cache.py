"""The prepared-part cache (hertzfix.planners.cache): a second plan of the same part with the
same shaping settings skips the preparation and gives the same plan; the key follows what shapes
the problem and nothing else; damaged entries are misses; the folder keeps to its size cap; the
command's --cache-dir / --no-cache / --cache-size, plan-batch and hf.plan use it."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.materials import get_material
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part
from hertzfix.planners.cache import PartCache, cache_folder, default_cache, part_key

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"
SHAFT = PARTS / "shaft_flat.stl"
FAST = ["--candidates", "150", "--restarts", "2", "--time-limit", "10", "--quiet"]


def settings(**kw):
    base = dict(contacts=7, tip_radius=0.005, tip_material=get_material("bearing-steel"),
                part_material=get_material("aluminium-6061"), candidates=150, restarts=2,
                time_limit=10.0)
    return PlanSettings(**{**base, **kw})


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    """Each test's default cache is its own folder (never the user's)."""
    monkeypatch.setenv("HERTZFIX_CACHE_DIR", str(tmp_path / "user-cache"))
    monkeypatch.delenv("HERTZFIX_NO_CACHE", raising=False)
    monkeypatch.delenv("HERTZFIX_CACHE_SIZE_MB", raising=False)


def without_timings(result) -> dict:
    """result.to_dict() without what depends on the clock: the timings, the trace's times
    (each restart's sequence of qualities kept) and the limit known to converge."""
    d = result.to_dict()
    d.pop("timings")
    trace = d["search"].pop("trace")
    d["search"]["trace_by_label"] = {
        label: [e["quality"] for e in trace if e["label"] == label]
        for label in sorted({e["label"] for e in trace})}
    d["search"].get("anytime", {}).pop("converged_at", None)
    return d


def test_a_second_plan_hits_the_cache_and_is_the_same_plan_bit_for_bit(tmp_path):
    cache = PartCache(tmp_path / "c")
    s = settings()
    first = plan_part(SHAFT, s, cache=cache)
    second = plan_part(SHAFT, s, cache=cache)
    assert first.timings["cache"] == "miss" and second.timings["cache"] == "hit"
    assert not first.cut_by_time_limit and not second.cut_by_time_limit
    assert second.timings["candidates"] == 0.0
    assert without_timings(second) == without_timings(first)
    # search-only settings may differ: the hit's problem carries the caller's settings, the
    # part its path, and the plan is the one planned without a cache
    third = plan_part(SHAFT, replace(s, time_limit=11.0, restarts=3), cache=cache)
    fourth = plan_part(SHAFT, replace(s, time_limit=11.0, restarts=3), cache=None)
    assert third.timings["cache"] == "hit" and "cache" not in fourth.timings
    assert third.problem.settings.restarts == 3 and third.problem.settings.time_limit == 11
    assert third.problem.part.path == str(SHAFT)
    assert without_timings(third) == without_timings(fourth)
    data = third.to_dict()
    assert data["part"]["file"] == str(SHAFT) and data["settings"]["restarts"] == 3
    assert len(list((tmp_path / "c").glob("*.pickle"))) == 1


def test_a_cached_part_finds_its_facets_again(tmp_path):
    """trimesh's R-tree of the facets comes back empty from a pickle: a hit's part answers the
    tip-clearance queries (reach.tip_clearance) as a freshly prepared one does."""
    from hertzfix.geometry.part import load_part
    from hertzfix.geometry.reach import tip_clearance

    cache = PartCache(tmp_path)
    plan_part(SHAFT, settings(), cache=cache)
    (entry,) = tmp_path.glob("*.pickle")
    key = entry.stem
    got = cache.get(key)
    assert got[0][0].mesh.triangles_tree is not None   # built, as a preparation may leave it
    cache.put(key, got)
    cache.wait()
    hit = plan_part(SHAFT, settings(), cache=cache)
    assert hit.timings["cache"] == "hit"
    fresh = load_part(SHAFT, units="mm")
    mesh = fresh.mesh
    centres = mesh.triangles_center[::40] + 0.004 * mesh.face_normals[::40]   # 1 mm inside
    own = np.arange(len(mesh.faces))[::40]
    ids, _ = hit.problem.part.mesh.triangles_tree.intersection_v(centres - 5e-3, centres + 5e-3)
    want, _ = mesh.triangles_tree.intersection_v(centres - 5e-3, centres + 5e-3)
    assert len(ids) == len(want) > 0
    got = tip_clearance(hit.problem.part, centres, 0.005, own)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, tip_clearance(fresh, centres, 0.005, own), atol=1e-12)


def test_a_damaged_entry_is_ignored_and_written_again(tmp_path):
    cache = PartCache(tmp_path)
    first = plan_part(SHAFT, settings(), cache=cache)
    (entry,) = tmp_path.glob("*.pickle")
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2])             # a write cut short
    again = plan_part(SHAFT, settings(), cache=cache)
    assert again.timings["cache"] == "miss"
    assert without_timings(again) == without_timings(first)
    assert entry.stat().st_size == len(good)                # written whole again
    assert plan_part(SHAFT, settings(), cache=cache).timings["cache"] == "hit"


def test_under_pytest_the_users_folder_is_not_the_default(monkeypatch):
    monkeypatch.delenv("HERTZFIX_CACHE_DIR")
    assert os.environ.get("PYTEST_CURRENT_TEST")
    assert default_cache() is None


def test_the_key_follows_what_shapes_the_problem():
    s = settings()
    k = part_key("ab" * 32, s, "mm", 5_000_000, False)
    for same in (dict(time_limit=3.0), dict(restarts=9), dict(planner="greedy"), dict(jobs=1)):
        assert part_key("ab" * 32, replace(s, **same), "mm", 5_000_000, False) == k, same
    for other in (dict(seed=1), dict(tip_radius=0.004), dict(candidates=151),
                  dict(part_material=get_material("steel")), dict(edge_margin=2e-3)):
        assert part_key("ab" * 32, replace(s, **other), "mm", 5_000_000, False) != k, other
    assert part_key("cd" * 32, s, "mm", 5_000_000, False) != k
    assert part_key("ab" * 32, s, "in", 5_000_000, False) != k
    assert part_key("ab" * 32, s, "mm", 5_000_000, True) != k


def test_damaged_or_foreign_entries_are_misses(tmp_path):
    cache = PartCache(tmp_path)
    cache.put("k1", {"a": 1})
    cache.wait()
    assert cache.get("k1") == {"a": 1}
    assert cache.get("nothing") is None
    (tmp_path / "k2.pickle").write_bytes(b"not a pickle")
    assert cache.get("k2") is None
    os.replace(tmp_path / "k1.pickle", tmp_path / "k3.pickle")   # stored under another key
    assert cache.get("k3") is None
    assert not list(tmp_path.glob("*.tmp"))


def test_the_folder_keeps_to_its_size_cap_least_recently_used_first(tmp_path):
    cache = PartCache(tmp_path, max_mb=0.25)
    blob = np.zeros(100_000, np.uint8)        # ~0.1 MB pickled
    for i, key in enumerate(("a", "b")):
        cache.put(key, blob)
        cache.wait()
        os.utime(tmp_path / f"{key}.pickle", (1000 + i, 1000 + i))
    assert cache.get("a") is not None          # a is now the most recently used
    cache.put("c", blob)
    cache.wait()
    assert sorted(p.stem for p in tmp_path.glob("*.pickle")) == ["a", "c"]
    PartCache(tmp_path / "none", max_mb=0).put("d", blob)          # a cap of 0 writes nothing
    assert not (tmp_path / "none").exists()


def test_runs_tell_the_limit_that_converged(tmp_path):
    cache = PartCache(tmp_path)
    search = {"planner": "swap", "restarts": 4, "jobs": 2}
    assert cache.converged_limit("k", search) is None
    cache.record_run("k", search, 3.0, False, 2.9, 1400.0)
    cache.record_run("k", search, 20.0, True, 8.1, 1558.8)
    cache.record_run("k", search, 60.0, True, 8.3, 1558.8)
    cache.record_run("k", {**search, "jobs": 1}, 10.0, True, 9.0, 1558.8)
    assert cache.converged_limit("k", search) == {"time_limit": 20.0, "seconds": 8.1,
                                                  "quality": 1558.8}


def test_the_environment_names_the_default_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HERTZFIX_CACHE_DIR", str(tmp_path / "x"))
    monkeypatch.setenv("HERTZFIX_CACHE_SIZE_MB", "12")
    c = default_cache()
    assert c is not None and c.folder == tmp_path / "x" and c.max_bytes == 12_000_000
    monkeypatch.delenv("HERTZFIX_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "xdg" / "hertzfix"       # (not the default here:
    assert default_cache() is None                                 # pytest runs this test)
    monkeypatch.setenv("HERTZFIX_CACHE_DIR", str(tmp_path / "x"))
    monkeypatch.setenv("HERTZFIX_NO_CACHE", "1")
    assert default_cache() is None


def test_the_command_uses_cache_dir_and_no_cache(tmp_path, capsys):
    args = ["plan", str(SHAFT), "--contacts", "7", "--tip-radius", "5", *FAST]
    assert main([*args, "--out", str(tmp_path / "a"), "--cache-dir", str(tmp_path / "c")]) == 0
    assert main([*args, "--out", str(tmp_path / "b"), "--cache-dir", str(tmp_path / "c")]) == 0
    a = json.loads((tmp_path / "a" / "plan.json").read_text())
    b = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert (a["timings"]["cache"], b["timings"]["cache"]) == ("miss", "hit")
    assert a["grasp"] == b["grasp"]
    assert main([*args, "--out", str(tmp_path / "n"), "--no-cache"]) == 0
    assert "cache" not in json.loads((tmp_path / "n" / "plan.json").read_text())["timings"]
    assert not (tmp_path / "user-cache").exists()
    (tmp_path / "file").write_text("x")
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "f"), "--cache-dir", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cache-dir" in err[0] and not (tmp_path / "f").exists()


def test_plan_batch_and_hf_plan_use_the_cache(tmp_path):
    import hertzfix as hf

    assert main(["plan-batch", str(SHAFT), "--out", str(tmp_path / "lib"), "--tip-radius", "5",
                 "--workers", "1", "--cache-dir", str(tmp_path / "c"), *FAST]) == 0
    assert len(list((tmp_path / "c").glob("*.pickle"))) == 1
    p = hf.plan(SHAFT, tip_radius=5, candidates=150, restarts=2, time_limit=10, seed=0,
                cache=tmp_path / "c")
    assert p.result.timings["cache"] == "hit"
    assert hf.plan(SHAFT, tip_radius=5, candidates=150, restarts=2, time_limit=10, seed=0,
                   cache=False).result.timings.get("cache") is None


def test_a_cut_plan_names_the_limit_that_converged_on_this_part(tmp_path):
    cache = PartCache(tmp_path)
    s = settings(restarts=6)
    done = plan_part(SHAFT, replace(s, time_limit=30.0), cache=cache)
    assert not done.cut_by_time_limit and done.anytime["converged_at"] is None
    cut = plan_part(SHAFT, replace(s, time_limit=0.4), cache=cache)
    assert cut.cut_by_time_limit and not cut.anytime["converged"]
    known = cut.anytime["converged_at"]
    assert known["time_limit"] == 30.0 and known["quality"] == float(done.quality)
    assert cut.to_dict()["search"]["anytime"]["converged_at"] == known
    other = plan_part(SHAFT, replace(s, time_limit=0.4, restarts=7), cache=cache)
    assert other.cut_by_time_limit and other.anytime["converged_at"] is None   # another search
