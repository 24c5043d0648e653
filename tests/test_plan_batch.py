"""`hertzfix plan-batch` and ``plan_batch``: executors, failure isolation, resume, equality with
single ``hertzfix plan`` runs, ``--scheduler``, and the one-process multistart fan-out.

Kept fast: few candidates, one restart, short time limits. Where results are compared with a
single run, the time limit is long enough that it cuts neither the search nor the refinement
(both are deterministic for a seed only then; see planners/api.py)."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from hertzfix.app import library as batch  # noqa: E402
from hertzfix.app.cli import build_parser, main, plan_settings  # noqa: E402
from hertzfix.app.library import plan_batch  # noqa: E402

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"
HOUSING = PARTS / "housing.stl"
DASK = Path(sys.executable).with_name("dask")
FAST = ["--candidates", "250", "--restarts", "1", "--time-limit", "3"]
#: Long enough for housing not to be cut (it plans in about 7 s), so runs are reproducible.
UNCUT = ["--candidates", "250", "--restarts", "2", "--time-limit", "120"]


def settings(opts, *extra):
    return plan_settings(build_parser().parse_args(["plan", "x", "--out", "y", *opts, *extra]))


@pytest.fixture(scope="module")
def client():
    import dask

    # one death per task is enough to show KilledWorker handling (default 3: slow to test)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
        c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


@pytest.fixture
def library(tmp_path):
    """a/housing.stl and b/housing.stl (same stem) and a garbage broken.stl."""
    lib = tmp_path / "lib"
    for sub in ("a", "b"):
        (lib / sub).mkdir(parents=True)
        shutil.copy(HOUSING, lib / sub / "housing.stl")
    (lib / "broken.stl").write_bytes(np.random.default_rng(0).bytes(3000))
    return lib


def read(path):
    return json.loads(Path(path).read_text())


def no_temp_files(folder):
    return not [p for p in Path(folder).rglob("*.tmp")]


def test_find_parts_and_names(library, tmp_path):
    found = batch.find_parts([library, library / "a" / "housing.stl"])
    assert [p.relative_to(library).as_posix() for p in found] == [
        "a/housing.stl", "b/housing.stl", "broken.stl"]          # sorted, duplicate dropped
    names = batch.output_names(found)
    assert names[2] == "broken" and names[0] != names[1]
    assert all(n.startswith("housing-") for n in names[:2])
    assert batch.output_names(found) == names                    # stable across runs
    with pytest.raises(batch.InvalidInput, match="no such file"):
        batch.find_parts([tmp_path / "nope"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(batch.InvalidInput, match="no STL, OBJ, PLY or STEP"):
        batch.find_parts([tmp_path / "empty"])
    # STEP files are parts too (planned with their exact B-rep geometry)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    data = Path(__file__).resolve().parent / "data"
    shutil.copy(data / "wristmount_fusion.step", mixed / "mount.STEP")
    shutil.copy(data / "wristmount_fusion_pair.stl", mixed / "mount.stl")
    (mixed / "notes.txt").write_text("not a part")
    found = batch.find_parts([mixed])
    assert [p.name for p in found] == ["mount.STEP", "mount.stl"]
    assert len(set(batch.output_names(found))) == 2              # one stem, two folders


def test_cluster_batch_isolates_a_broken_part(client, library, tmp_path):
    out = tmp_path / "out"
    recs = plan_batch([library], settings(FAST), out, client=client)
    status = {Path(r.file).relative_to(library).as_posix(): r for r in recs}
    assert status["broken.stl"].status == "failed"
    assert "corrupt" in status["broken.stl"].message
    for key in ("a/housing.stl", "b/housing.stl"):
        r = status[key]
        assert r.status == "ok" and r.contacts == 7 and r.quality > 0
        plan = read(out / r.name / "plan.json")               # the worker wrote it
        assert Path(plan["part"]["file"]).resolve() == (library / key).resolve()
        assert (out / r.name / "plan.png").is_file()
        assert r.lowest_frequency_hz == pytest.approx(plan["analysis"]["quality"][
            "lowest_frequency_hz"])
    assert status["a/housing.stl"].name != status["b/housing.stl"].name    # no overwrite
    summary = read(out / "summary.json")
    assert summary["complete"] and summary["counts"] == {"ok": 2, "skipped": 0, "failed": 1}
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("file,name,sha256,status,message,contacts,quality")
    assert len(rows) == 4
    assert no_temp_files(out)


def test_resume_skips_finished_parts_and_replans_on_new_settings(library, tmp_path, capsys):
    out = tmp_path / "out"
    part = library / "a" / "housing.stl"
    base = ["plan-batch", "--out", str(out), "--workers", "1", *FAST]
    # "interrupted" run: only a subset was planned
    assert main([*base[:1], str(part), *base[1:]]) == 0
    first = read(out / "summary.json")["parts"][0]
    plan_mtime = (out / "housing" / "plan.json").stat().st_mtime_ns
    # full run: the finished part is skipped, the broken one fails (exit 1), nothing else lost
    assert main([*base[:1], str(part), str(library / "broken.stl"), *base[1:]]) == 1
    err = capsys.readouterr().err
    assert "failed: " in err and "broken.stl" in err
    recs = {r["name"]: r for r in read(out / "summary.json")["parts"]}
    assert recs["housing"]["status"] == "skipped"
    assert recs["housing"]["quality"] == first["quality"]
    assert recs["broken"]["status"] == "failed"
    assert (out / "housing" / "plan.json").stat().st_mtime_ns == plan_mtime
    # a changed setting re-plans
    assert main([*base[:1], str(part), *base[1:], "--seed", "3"]) == 0
    rec = read(out / "summary.json")["parts"][0]
    assert rec["status"] == "ok"
    assert read(out / "housing" / "plan.json")["seed"] == 3
    assert no_temp_files(out)


def test_batch_equals_single_plans(client, tmp_path):
    single = tmp_path / "single"
    assert main(["plan", str(HOUSING), "--out", str(single), "--quiet", *UNCUT]) == 0
    ref = read(single / "plan.json")
    assert not ref["search"]["cut_by_time_limit"], (ref["timings"], ref["search"].get("jobs"))
    s = settings(UNCUT)
    recs = plan_batch([HOUSING], s, tmp_path / "batch", client=client)
    assert recs[0].status == "ok"
    got = read(tmp_path / "batch" / "housing" / "plan.json")
    assert got["settings_sha256"] == ref["settings_sha256"]
    # same seed, same machine: the same contacts, and forces equal within the conic solver's
    # accuracy (1e-7: BLAS with one thread on the workers against several here, and Clarabel's
    # retry after an "almost solved" first attempt, move the forces by up to ~3e-9)
    p_ref = [c["point"] for c in ref["grasp"]["contacts"]]
    np.testing.assert_array_equal([c["point"] for c in got["grasp"]["contacts"]], p_ref)
    f_ref = [c["force"] for c in ref["grasp"]["contacts"]]
    f_got = [c["force"] for c in got["grasp"]["contacts"]]
    np.testing.assert_allclose(f_got, f_ref, rtol=1e-7)
    np.testing.assert_allclose(got["analysis"]["K"], ref["analysis"]["K"], rtol=1e-7,
                               atol=1e-7 * np.abs(ref["analysis"]["K"]).max())

    # restarts fanned out: one task of both restarts is the single-process plan ...
    one = batch.plan_part_distributed(HOUSING, s, client, restarts_per_task=2)
    np.testing.assert_allclose(one.finished.grasp.forces, f_ref, rtol=1e-7)
    # ... one task per restart: task 0 is the single run's first restart; task 1 another seed
    two = batch.plan_part_distributed(HOUSING, s, client, restarts_per_task=1)
    assert two.restarts[0] == pytest.approx(ref["search"]["spread"]["restarts"][0], rel=1e-12)
    assert len(two.restarts) == 2
    assert two.to_dict()["format"] == "hertzfix.plan/1"


def test_scheduler_option_runs_on_an_external_cluster(tmp_path, capsys):
    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert time.monotonic() < deadline, "dask scheduler did not start"
            assert procs[0].poll() is None, "dask scheduler exited"
            time.sleep(0.2)
        procs.append(subprocess.Popen(
            [str(DASK), "worker", "--scheduler-file", str(sched_file), "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        address = json.loads(sched_file.read_text())["address"]
        out = tmp_path / "out"
        assert main(["plan-batch", str(HOUSING), "--out", str(out), "--scheduler", address,
                     *FAST]) == 0
        assert read(out / "summary.json")["parts"][0]["status"] == "ok"
        assert (out / "housing" / "plan.json").is_file()
        assert "1 planned" in capsys.readouterr().out
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_without_dask_one_line_naming_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)     # import distributed fails
    code = main(["plan-batch", str(HOUSING), "--out", str(tmp_path / "o"),
                 "--scheduler", "tcp://127.0.0.1:1"])   # local workers need no Dask
    err = capsys.readouterr().err.strip()
    assert code == 2 and "pip install hertzfix[dask]" in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_unexpected_errors_are_internal_errors(monkeypatch, tmp_path):
    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(batch, "plan_part", boom)
    rec, = plan_batch([HOUSING], settings(FAST), tmp_path, workers=1)
    assert rec.status == "failed" and rec.message == "internal error: RuntimeError: boom"


def test_interrupt_keeps_finished_results(monkeypatch, library, tmp_path, capsys):
    calls = []

    def fake(path, out_dir, name, *a):
        if calls:
            raise KeyboardInterrupt
        calls.append(name)
        return batch.PartRecord(str(path), name, "0" * 64, "ok", contacts=7, quality=1.0)

    monkeypatch.setattr(batch, "plan_one", fake)
    out = tmp_path / "out"
    code = main(["plan-batch", str(library), "--out", str(out), "--workers", "1", *FAST])
    err = capsys.readouterr().err.strip()
    assert code == 130 and "interrupted" in err and "\n" not in err
    summary = read(out / "summary.json")
    assert not summary["complete"] and [r["name"] for r in summary["parts"]] == calls
    assert no_temp_files(out)


def _die_on_second(i):
    if i == 1:
        os._exit(1)
    return batch.PartRecord(f"p{i}", f"p{i}", None, "ok")


def test_a_worker_that_keeps_dying_is_a_failed_part(client):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])   # workers cannot import tests
    recs = {}
    batch._run_on(client, [0, 1, 2], ["p0", "p1", "p2"], ["p0", "p1", "p2"],
                  lambda i, r: recs.__setitem__(i, r), lambda i: (_die_on_second, i))
    assert recs[0].status == recs[2].status == "ok"
    assert recs[1].status == "failed" and "worker" in recs[1].message
    client.wait_for_workers(2, timeout=60)      # the nannies restart the dead workers
