"""Planning a library of parts, and a wide multistart, on Dask (DESIGN: "Scale beyond one machine").

``plan_batch(parts, settings, out_dir)`` plans every part with the same settings. Each part is one
task that plans AND writes ``OUT/<name>/plan.json`` (+ plan.png, convergence.png) where it runs and
returns a small :class:`PartRecord`; the caller rewrites ``OUT/summary.json`` and
``OUT/summary.csv`` atomically as records arrive, so an interruption loses no finished result.

Executors: a plain in-process loop (one worker), a pool of local worker processes
(``concurrent.futures``, no Dask needed; each part planned with one process, ``jobs=1``, unless
the settings ask otherwise), or any ``dask.distributed.Client`` (e.g.
``Client("tcp://host:8786")``, or one of a ``LocalCluster``). With a
remote cluster, OUT must be a folder the workers see under the same path (they write there),
and so must the part files.

Failure isolation: a task catches every error of its part (HertzfixError messages as they are,
anything else as ``internal error: ...``); a worker that dies is retried by Dask on another
worker up to ``distributed.scheduler.allowed-failures`` times (default 3), then recorded as failed;
in the local pool, the parts a dying process took down are re-run one by one (``_run_local``).

Resume: a part whose ``plan.json`` is complete (it is written last) and matches the file's sha256,
the settings hash and the units is not planned again (status ``skipped``, previous values).

``plan_part_distributed(path, settings, client)`` fans the restarts of ONE plan out over a cluster
(see its docstring for how it relates to the single-process result).

Dask is imported lazily: nothing here needs it for the in-process loop.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import multiprocessing as mp
import operator
import os
import re
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from hertzfix.app.plan_files import write_plan
from hertzfix.errors import HertzfixError, InvalidInput, InvalidPart, PlanningError
from hertzfix.files import check_output_folder, write_bytes_atomic, write_json_atomic
from hertzfix.geometry.part import load_part
from hertzfix.planners.api import PLAN_FORMAT, PlanResult, plan_part, search_time, settings_hash
from hertzfix.planners.base import Evaluator, Trace, get_planner
from hertzfix.planners.evaluate import INFEASIBLE
from hertzfix.planners.finish import finish
from hertzfix.planners.problem import PlanSettings, build_problem
from hertzfix.planners.refine import refine_contacts
from hertzfix.planners.verify import describe_failures, verify_plan

__all__ = ["PartRecord", "SUMMARY_FORMAT", "PART_SUFFIXES", "DASK_HINT", "find_parts",
           "output_names", "plan_one", "plan_batch", "plan_part_distributed", "connect",
           "require_distributed"]

SUMMARY_FORMAT = "hertzfix.batch/1"
PART_SUFFIXES = (".stl", ".obj", ".ply", ".step", ".stp")   # STEP: exact B-rep geometry
DASK_HINT = "install the Dask extra: pip install hertzfix[dask]"
#: Columns of summary.csv (the fields of PartRecord, warnings joined by " | ").
FIELDS = ("file", "name", "sha256", "status", "message", "contacts", "quality", "quality_unit",
          "lowest_frequency_hz", "wall_time_s", "warnings")


@dataclass(frozen=True)
class PartRecord:
    """The outcome for one part: small, so it is what a task ships back.

    file (as given); name (its folder under OUT); sha256 of the file's bytes (None if unreadable);
    status "ok" | "failed" | "skipped"; message (the error, for failed); contacts; quality (the
    objective's value) and its unit; lowest_frequency_hz; wall_time_s (of the task; for skipped,
    the previous plan's total time); warnings (distinct warning messages raised while planning).
    """

    file: str
    name: str
    sha256: str | None
    status: str
    message: str = ""
    contacts: int | None = None
    quality: float | None = None
    quality_unit: str | None = None
    lowest_frequency_hz: float | None = None
    wall_time_s: float | None = None
    warnings: tuple = field(default=())

    def to_dict(self) -> dict:
        d = asdict(self)
        d["warnings"] = list(self.warnings)
        return d


def require_distributed():
    """``dask.distributed``, or a HertzfixError naming the extra to install."""
    try:   # an optional extra ([dask]): imported only when the Dask path is asked for
        import distributed
    except ImportError:
        raise HertzfixError(f"running on Dask needs dask.distributed, which is not installed; "
                            f"{DASK_HINT} (or use --workers 1)") from None
    return distributed


def connect(address: str, timeout: float = 20.0):
    """A ``Client`` of the scheduler at ``address``; one clear error line if it cannot connect."""
    distributed = require_distributed()
    try:
        return distributed.Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise HertzfixError(f"--scheduler {address}: cannot connect to a Dask scheduler "
                            f"({type(exc).__name__}: {exc})") from None


def find_parts(paths) -> list[Path]:
    """Part files from files and folders (folders searched recursively for STL/OBJ/PLY/STEP, sorted;
    hidden files skipped). Order: as given, each folder's files sorted; duplicates dropped."""
    found, seen = [], set()
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(f for f in p.rglob("*") if f.suffix.lower() in PART_SUFFIXES
                           and f.is_file()
                           and not any(s.startswith(".") for s in f.relative_to(p).parts))
            if not files:
                raise InvalidInput(f"{p}: no STL, OBJ, PLY or STEP files in this folder")
        elif p.is_file():
            files = [p]
        else:
            raise InvalidInput(f"{p}: no such file or folder")
        for f in files:
            key = f.resolve()
            if key not in seen:
                seen.add(key)
                found.append(f)
    return found


def _safe_name(stem: str) -> str:
    """A folder name that stays inside OUT: no separators, no leading dots ("..", "."), only
    letters, digits, '-', '_' and inner dots."""
    name = re.sub(r"[^A-Za-z0-9._-]", "_", stem).lstrip(".")
    return name or "part"


def output_names(paths) -> list[str]:
    """The folder name under OUT of each part: its stem, or, for stems shared by several parts
    (compared case-insensitively), ``<stem>-<8 hex of sha1 of the resolved path>``."""
    stems = [_safe_name(Path(p).stem) for p in paths]
    counts: dict[str, int] = {}
    for s in stems:
        counts[s.lower()] = counts.get(s.lower(), 0) + 1
    out = []
    for p, s in zip(paths, stems, strict=True):
        if counts[s.lower()] > 1:
            s = f"{s}-{hashlib.sha1(str(Path(p).resolve()).encode()).hexdigest()[:8]}"
        out.append(s)
    return out


def _file_sha256(path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read: {exc.strerror or exc}") from None


def _record_from_plan(file, name, data, status, wall) -> PartRecord:
    q = data["quality"]
    return PartRecord(str(file), name, data["part"]["sha256"], status,
                      contacts=len(data["grasp"]["contacts"]), quality=q["value"],
                      quality_unit=q["unit"],
                      lowest_frequency_hz=data["analysis"]["quality"].get("lowest_frequency_hz"),
                      wall_time_s=wall)


def previous_plan(folder, sha256: str, settings_sha256: str, units: str) -> dict | None:
    """The plan in ``folder`` if it is complete and up to date (same file hash, settings, units)."""
    folder = Path(folder)
    try:
        data = json.loads((folder / "plan.json").read_text())
        part = data["part"]
        ok = (data["format"] == PLAN_FORMAT and part["sha256"] == sha256
              and data["settings_sha256"] == settings_sha256 and part["units"] == units
              and (folder / "plan.png").is_file())
        _ = data["quality"]["value"], data["grasp"]["contacts"], data["analysis"]["quality"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return data if ok else None


def _check_folder(folder: Path, path: Path, sha256: str, force: bool):
    """Refuse to overwrite another file's plan without ``force`` (as ``hertzfix plan`` does);
    a plan of the same file (older version, other settings) is replaced."""
    try:
        old = json.loads((folder / "plan.json").read_text())["part"]
    except (OSError, ValueError, KeyError, TypeError):
        return
    other = old.get("file") if isinstance(old, dict) else None
    same = other is not None and Path(other).resolve() == path.resolve()
    if not force and not same and old.get("sha256") != sha256:
        raise InvalidInput(f"{folder} already holds a plan of another part ({other}); use "
                           "--force to overwrite it or choose another --out")


def plan_one(path, out_dir, name, settings: PlanSettings, units="mm", force=False,
             html=True) -> PartRecord:
    """Plan one part and write ``out_dir/name/`` (the task of a batch; never raises for a part's
    own failure: it returns a record with status "failed"); ``html``: write plan.html."""
    t0 = time.perf_counter()
    path = Path(path)
    sha = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sha = _file_sha256(path)
            folder = Path(out_dir) / name
            _check_folder(folder, path, sha, force)
            data = write_plan(plan_part(path, settings, units=units), folder, html=html)
            rec = _record_from_plan(path, name, data, "ok", None)
        except HertzfixError as exc:
            rec = PartRecord(str(path), name, sha, "failed", str(exc))
        except Exception as exc:  # noqa: BLE001 — isolate the part; the batch goes on
            rec = PartRecord(str(path), name, sha, "failed",
                             f"internal error: {type(exc).__name__}: {exc}")
    msgs = tuple(dict.fromkeys(str(w.message) for w in caught))
    return replace(rec, wall_time_s=time.perf_counter() - t0, warnings=msgs)


class _Summary:
    """OUT/summary.json and OUT/summary.csv, rewritten atomically on every record."""

    def __init__(self, out_dir: Path, total: int, settings, units):
        self.out = out_dir
        self.head = {"format": SUMMARY_FORMAT, "settings": settings.to_dict(),
                     "settings_sha256": settings_hash(settings), "units": units, "total": total}
        self.records: dict[int, PartRecord] = {}

    def add(self, i: int, rec: PartRecord):
        self.records[i] = rec
        recs = [self.records[k] for k in sorted(self.records)]
        counts = {s: sum(r.status == s for r in recs) for s in ("ok", "skipped", "failed")}
        data = dict(self.head, finished=len(recs), complete=len(recs) == self.head["total"],
                    counts=counts, parts=[r.to_dict() for r in recs])
        # strict (files.dumps_strict) and first: a NaN or an infinity in a record is a bug that
        # raises here, naming the field, before it could reach summary.csv as "inf"
        write_json_atomic(self.out / "summary.json", data)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(FIELDS)
        for r in recs:
            d = r.to_dict()
            d["warnings"] = " | ".join(r.warnings)
            w.writerow(["" if d[f] is None else d[f] for f in FIELDS])
        write_bytes_atomic(self.out / "summary.csv", buf.getvalue().encode("utf-8"))


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def plan_batch(parts, settings: PlanSettings, out_dir, client=None, workers=None, progress=None,
               *, units: str = "mm", force: bool = False,
               html: bool = True) -> list[PartRecord]:
    """Plan every part (files, or folders searched for STL/OBJ/PLY) with the same settings.

    parts : paths; settings : PlanSettings; out_dir : OUT (created); client : a
    ``dask.distributed.Client`` to run on (not closed here); workers : without a client, the
    number of local worker processes (default: the usable cores; 1, or a single part to plan:
    an in-process loop; no Dask needed either way); progress : ``progress(stage, fraction)`` (e.g.
    :class:`hertzfix.app.progress.Progress`); units : of the part files; force : overwrite plans of
    other files found in a part's folder; html : write each part's plan.html.

    Returns the records in the order of the parts. On KeyboardInterrupt the tasks are cancelled,
    a cluster started here is closed, and the summary holds every finished part.
    """
    paths = find_parts(parts)
    if client is None and workers is not None and workers < 1:
        raise InvalidInput(f"--workers must be a positive integer, got {workers}")
    n_workers = workers if workers is not None else _default_workers()
    if client is not None:
        require_distributed()
    out = check_output_folder(out_dir, "--out")
    out.mkdir(parents=True, exist_ok=True)
    names = output_names(paths)
    shash = settings_hash(settings)
    summary = _Summary(out, len(paths), settings, units)
    n_done = [0]

    def done(i, rec):
        summary.add(i, rec)
        n_done[0] += 1
        if progress:
            failed = sum(r.status == "failed" for r in summary.records.values())
            progress(f"{n_done[0]}/{len(paths)} parts, {failed} failed: {names[i]}",
                     n_done[0] / len(paths))

    todo = []
    for i, (p, name) in enumerate(zip(paths, names, strict=True)):
        try:
            sha = _file_sha256(p)
        except InvalidPart as exc:
            done(i, PartRecord(str(p), name, None, "failed", str(exc)))
            continue
        old = previous_plan(out / name, sha, shash, units)
        if old is not None:
            done(i, _record_from_plan(p, name, old, "skipped", old["timings"].get("total")))
        else:
            todo.append(i)
    if progress:
        progress(f"{n_done[0]}/{len(paths)} parts (planning {len(todo)})",
                 n_done[0] / max(len(paths), 1))

    n_local = min(n_workers, len(todo))
    if (client is not None or n_local > 1) and settings.jobs is None:
        settings = replace(settings, jobs=1)     # parts in parallel: one process per part
    if client is None and n_local <= 1:
        for i in todo:
            done(i, plan_one(paths[i], out, names[i], settings, units, force, html))
    elif client is None:
        _run_local(todo, n_local, paths, names, done,
                   lambda i: (plan_one, paths[i], out, names[i], settings, units, force, html))
    elif todo:
        _run_on(client, todo, paths, names, done,
                lambda i: (plan_one, paths[i], out, names[i], settings, units, force, html))
    return [summary.records[i] for i in sorted(summary.records)]


def _run_local(todo, n_workers, paths, names, done, task):
    """Run ``task(i)`` (a function and its arguments) for each i on a pool of ``n_workers``
    local processes (concurrent.futures, no Dask); hand records to ``done`` as they complete.

    A worker that dies breaks the whole pool, so every part not finished then is suspect: each
    is run again alone in a fresh one-process pool, and only a part whose own process dies
    there too is recorded failed (as the Dask path's KilledWorker retry)."""
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")

    def failed(i, exc):
        return PartRecord(str(paths[i]), names[i], None, "failed",
                          f"internal error: {type(exc).__name__}: {exc}")

    suspects = []
    pool = ProcessPoolExecutor(n_workers, mp_context=ctx)
    try:
        futures = {pool.submit(*task(i)): i for i in todo}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                rec = fut.result()
            except BrokenProcessPool:
                suspects.append(i)
                continue
            except Exception as exc:  # noqa: BLE001 — e.g. an unpicklable result: record, go on
                rec = failed(i, exc)
            done(i, rec)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    for i in sorted(suspects):             # alone, so no other part can take it down
        with ProcessPoolExecutor(1, mp_context=ctx) as lone:
            try:
                rec = lone.submit(*task(i)).result()
            except BrokenProcessPool as exc:
                rec = PartRecord(str(paths[i]), names[i], None, "failed",
                                 f"the process planning this part died, and again when run "
                                 f"alone ({exc})")
            except Exception as exc:  # noqa: BLE001
                rec = failed(i, exc)
        done(i, rec)


def _run_on(client, todo, paths, names, done, task):
    """Submit ``task(i)`` (a function and its arguments) for each i; hand records to ``done``
    as they complete. A task whose workers keep dying ends as a failed record.

    A part whose worker was killed by *another* part's crash (its result was on that worker, or
    it was queued there) is not to blame: every KilledWorker is retried once more at the end,
    alone on the cluster, and only a task that kills its worker then too is recorded failed."""
    distributed = require_distributed()
    futures = {}
    killed = []

    def submit(i):
        fn, *args = task(i)
        key = f"hertzfix-plan-{names[i]}-{os.urandom(4).hex()}"
        return client.submit(fn, *args, pure=False, key=key)

    def outcome(fut, i, last_try):
        try:
            return fut.result()
        except distributed.KilledWorker as exc:
            if not last_try:
                killed.append(i)
                return None
            return PartRecord(str(paths[i]), names[i], None, "failed",
                              f"the worker planning this part died, and again on every retry "
                              f"(KilledWorker: {exc})")
        except Exception as exc:  # noqa: BLE001 — e.g. a lost connection: record, go on
            return PartRecord(str(paths[i]), names[i], None, "failed",
                              f"internal error: {type(exc).__name__}: {exc}")

    try:
        for i in todo:
            futures[submit(i)] = i
        for fut in distributed.as_completed(list(futures)):
            i = futures[fut]
            rec = outcome(fut, i, last_try=False)
            if rec is not None:
                done(i, rec)
        for i in killed:                      # alone, so no other part can take it down
            fut = submit(i)
            futures[fut] = i
            done(i, outcome(fut, i, last_try=True))
    except BaseException:
        try:
            client.cancel(list(futures))
        except Exception:  # noqa: BLE001 — e.g. the scheduler is gone; the original error wins
            pass
        raise


# --- one plan, restarts fanned out -----------------------------------------------------------


def _build_task(path, settings, units):
    t0 = time.perf_counter()
    part = load_part(path, units=units)
    t_load = time.perf_counter() - t0
    problem = build_problem(part, settings)
    return problem, {"load": t_load, "candidates": time.perf_counter() - t0 - t_load}


def _task_rng(seed: int, k: int):
    """Task 0 draws from ``default_rng(seed)``, exactly like ``plan_part``; task k > 0 from an
    independent stream spawned from the same seed."""
    if k == 0:
        return np.random.default_rng(seed)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))


def _search_task(built, k, restarts, deadline):
    """Task k of the search: the configured planner with ``restarts`` restarts and task k's
    random stream. Returns (indices, quality, restart qualities, trace events, evaluations,
    cut by the time limit)."""
    problem, _ = built
    s = problem.settings
    problem = replace(problem, settings=replace(s, restarts=restarts))
    trace = Trace()
    ev = Evaluator(problem, trace, deadline=deadline)
    plan = get_planner(s.planner).plan(problem, ev, _task_rng(s.seed, k))
    events = [(t, f"task {k} {label}", q) for t, label, q in trace.events]
    return plan.indices, plan.quality, list(plan.restarts), events, trace.evaluations, \
        ev.out_of_time()


def _finish_task(built, indices, deadline):
    problem, _ = built
    # A pickled trimesh keeps its cached rtree of triangles but rtree indexes unpickle empty
    # (closest_point then fails): drop the caches, they are rebuilt on first use.
    problem.part.mesh._cache.clear()
    trace = Trace()
    ev = Evaluator(problem, trace, deadline=deadline)
    t = time.perf_counter()
    refined, q_ref = refine_contacts(problem, indices, ev)
    t_refine = time.perf_counter() - t
    contacts = refined if refined is not None else problem.terms.take(indices)
    t = time.perf_counter()
    fin = finish(problem, contacts)
    t_fin = time.perf_counter() - t
    t = time.perf_counter()
    ver = verify_plan(problem, contacts, fin, finish)     # the same checks as plan_part's
    return problem, fin, q_ref, trace.events, trace.evaluations, \
        {"refine": t_refine, "preload_and_analysis": t_fin,
         "verify": time.perf_counter() - t}, ver


def plan_part_distributed(path, settings: PlanSettings, client, units: str = "mm",
                          restarts_per_task: int = 1) -> PlanResult:
    """``plan_part`` with the multistart restarts spread over a Dask cluster.

    One task loads the part and builds the problem (it stays on the cluster); then
    ceil(restarts / restarts_per_task) search tasks each run the configured planner with
    ``restarts_per_task`` restarts (``restarts`` of the settings split into tasks; planners
    other than swap run as one task); the best set (first among equals, in task order) is
    refined and finished in a last task. Only indices and qualities travel until the final
    PlanResult (with its Problem) comes back.

    Determinism: the result depends on (seed, restarts, restarts_per_task), never on the number
    of workers or the order tasks run in. Task 0 draws from ``default_rng(seed)``, exactly like
    the single-process search, so with restarts_per_task >= restarts the plan equals
    ``plan_part``'s; otherwise task 0 reproduces its first restarts_per_task restarts and task
    k > 0 draws from the independent stream ``SeedSequence(seed, spawn_key=(k,))`` (each task's
    first restart also considers the deterministic greedy start of the swap planner, so tasks
    may share that start). As for ``plan_part``, this holds only while the
    time limit cuts neither the search nor the refinement; each search task gets the whole
    search share of the time limit, measured from its own start.
    """
    require_distributed()
    if restarts_per_task < 1:
        raise InvalidInput(f"restarts_per_task must be a positive integer, got {restarts_per_task}")
    t0 = time.perf_counter()
    built = client.submit(_build_task, str(path), settings, units, pure=False)
    timings = client.submit(operator.itemgetter(1), built, pure=False).result()
    budget = max(settings.time_limit - timings["load"] - timings["candidates"], 0.5)
    n_restarts = max(1, settings.restarts)
    per = restarts_per_task
    tasks = [min(per, n_restarts - a) for a in range(0, n_restarts, per)]
    if settings.planner != "swap":     # only the swap planner's restarts are independent
        tasks = [n_restarts]
    t = time.perf_counter()
    futures = [client.submit(_search_task, built, k, n, search_time(budget), pure=False)
               for k, n in enumerate(tasks)]
    outcomes = client.gather(futures)
    timings["search"] = time.perf_counter() - t
    best_k = max(range(len(outcomes)), key=lambda k: (outcomes[k][1], -k))
    indices, q_search = outcomes[best_k][0], outcomes[best_k][1]
    if indices is None or not np.isfinite(q_search) or q_search <= INFEASIBLE:
        raise PlanningError(f"no set of {settings.contacts} candidate contacts admits an "
                            "equilibrium preload on this part; try more contacts or candidates")
    # refinement may use what the search left of the plan's budget (as in plan_part)
    deadline = max(0.95 * budget - timings["search"], 0.05 * budget)
    problem, fin, q_ref, events, evals, t_fin, ver = client.submit(
        _finish_task, built, indices, deadline, pure=False).result()
    if not fin.analysis.stable or not ver["passed"]:
        raise PlanningError("the best plan found "
                            + ("does not hold the part stably" if not fin.analysis.stable
                               else f"fails its verification ({describe_failures(ver)})")
                            + "; no plan is reported (the distributed multistart does not "
                            "replace contacts: plan the part with `hertzfix plan` to do so)")
    trace = Trace()
    offset = timings["load"] + timings["candidates"]
    for o in outcomes:
        trace.events.extend((offset + et, label, q) for et, label, q in o[3])
        trace.evaluations += o[4]
    trace.events.extend((offset + timings["search"] + et, label, q) for et, label, q in events)
    trace.evaluations += evals
    timings.update(t_fin)
    timings["total"] = time.perf_counter() - t0
    restarts = [q for o in outcomes for q in o[2]]
    return PlanResult(problem, q_search, max(q_ref, q_search), fin, trace, restarts,
                      trace.evaluations, timings, any(o[5] for o in outcomes),
                      contact_rows=np.asarray(indices), verification=ver)
