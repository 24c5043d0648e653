"""Restarts of a multistart planner in parallel processes (``hertzfix plan --jobs N``).

A planner that can run one restart on its own (``planner.run_restart(problem, evaluator, r,
rng)``, e.g. "swap") gets its R restarts spread over N worker processes. Restart r always draws
from the same stream — :func:`restart_seeds`, spawned from the planner's generator — and the
best plan is the best restart (the first of equal ones), so the restarts, their qualities and the
best plan are the same for every N (as long as the time limit cuts no restart). What N changes:
the wall time, the order of the trace's events, and, under a time limit, how many restarts fit.

Time limit: every worker stops its search at the evaluator's deadline (the same instant for all:
the trace's clock is time.perf_counter(), which is system-wide on Linux, macOS and Windows); a
restart other than restart 0 that would start after the deadline is not run, and the first
restarts, one per worker, all do their first descent to its optimum whatever the deadline (the
least search; planners.swap.run_restart's ``least``). Progress: the
workers add their evaluations to one shared counter, which the caller's progress line shows.

Near the end, when fewer restarts run than there are workers, the caller's ``idle`` work (the
refinement of the best set so far on the free worker, its preload and its pictures) follows the
best set of the restarts done and of those still running: each worker publishes its restart's
best set as it finds it (:class:`_Board`), and the last ~30–60 % of a restart is kicks that
find nothing better, so that set is usually final well before its restart ends. Any such work is
kept only for the set that turns out best, so the plan is the serial one.

Workers are forked where the platform allows (the problem is inherited, not pickled), else
spawned with the problem pickled once per worker. The search's linear algebra is on 6x6 and
(k x 36) matrices, where BLAS threads only contend with the worker processes (and with each
other: a 10,000 x 12 by 12 x 36 product took 3x longer with two OpenBLAS threads than with one on
a busy 2-core machine), so every search — in-process or in a worker — runs with one BLAS thread
(threadpoolctl). Planners without ``run_restart`` (greedy,
random, exhaustive) run in-process as before.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

import numpy as np

from hertzfix.processes import ForkedCall, default_jobs, fork_available, resolve_jobs

from .base import Evaluator, Plan, Trace, get_planner

__all__ = ["restart_seeds", "run_restarts", "plan_search", "default_jobs", "resolve_jobs",
           "one_blas_thread", "refine_task", "Extras", "searches_in_parallel", "fork_available",
           "ForkedCall"]

#: Seconds between redraws of the progress line while workers search.
POLL = 0.25
#: Seconds between polls while a core is free near the end (idle() waits on a worker's task).
IDLE_POLL = 0.02


def searches_in_parallel(settings) -> bool:
    """Whether :func:`plan_search` runs these settings' restarts in worker processes: the
    planner runs restarts on their own (``run_restart``) and more than one job is given to them."""
    return (getattr(get_planner(settings.planner), "run_restart", None) is not None
            and resolve_jobs(settings.jobs, max(1, settings.restarts)) > 1)


def restart_seeds(rng: np.random.Generator, restarts: int) -> list[np.random.SeedSequence]:
    """One independent seed per restart, drawn once from ``rng`` (so a seeded plan is
    reproducible and restart r is the same whichever process runs it): the children of
    SeedSequence(e) for e drawn from ``rng``, made as they are needed (a search may ask for
    unlimited restarts), so restart r's seed does not depend on ``restarts``."""
    return _Seeds(int(rng.integers(2**63)), restarts)


class _Seeds:
    """The lazy list SeedSequence(root).spawn(n): item r is SeedSequence(root, spawn_key=(r,))."""

    def __init__(self, root: int, n: int):
        self.root, self.n = root, n

    def __len__(self):
        return self.n

    def __getitem__(self, r):
        if isinstance(r, slice):
            return [self[i] for i in range(*r.indices(self.n))]
        if not 0 <= r < self.n:
            raise IndexError(r)
        return np.random.SeedSequence(self.root, spawn_key=(r,))


def one_blas_thread():
    """A context in which BLAS uses one thread (threadpoolctl; a no-op without it)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


# --- worker side --------------------------------------------------------------------------------

_WORKER: dict = {}


def _init_worker(planner_name, problem, counter, board=None, wanted=None):
    one_blas_thread()                       # for the worker's lifetime
    _WORKER.update(planner=get_planner(planner_name), problem=problem, counter=counter,
                   board=board, wanted=wanted)


class _Board:
    """The best set so far of each running restart, shared between the workers and the main
    process: a lock-guarded array of ``slots`` rows [r, quality, m indices]. The main process
    gives each restart it hands out a row no other handed-out restart holds (:meth:`take`; at
    most ``slots`` are out at once), and reads it near the end of the search, to refine a
    running restart's best on a free core (its last ~30–60 % is kicks that bring nothing:
    planners.swap). A row is tagged with its restart, so a reused row is never read as another
    restart's."""

    def __init__(self, ctx, slots: int, m: int):
        self.slots, self.m = slots, m
        self.array = ctx.Array("d", slots * (m + 2))
        for k in range(slots):
            self.array[k * (m + 2)] = -1.0
        self._free = list(range(slots))

    def take(self) -> int:
        """A free row for a restart being handed out (main process)."""
        return self._free.pop(0)

    def give_back(self, row: int) -> None:
        """The row of a restart that has ended (main process)."""
        self._free.append(row)

    def publish(self, row: int, r: int, indices, quality: float) -> None:
        """Restart r's best set so far (worker), in its row."""
        values = [float(r), float(quality)] + [float(i) for i in np.asarray(indices)]
        if len(values) != self.m + 2 or not np.isfinite(quality):
            return
        at = row * (self.m + 2)
        with self.array.get_lock():
            self.array[at:at + self.m + 2] = values

    def best_of(self, row: int, r: int):
        """(indices (m,) int, quality) restart r published last in its row, or None."""
        at = row * (self.m + 2)
        with self.array.get_lock():
            values = self.array[at:at + self.m + 2]
        if int(values[0]) != r:
            return None
        return np.asarray(values[2:], dtype=np.int64), float(values[1])


def _restart_task(r, seed, t0, deadline, row=None, least=False):
    """Run restart r in a worker: (r, indices, quality, trace events, evaluations), or
    (r, None, None, [], 0) when it would start after the deadline (r > 0, not ``least``). Each
    new best set of the restart is published in row ``row`` of the board (_Board) as it is
    found. ``least``: the restart starts beside restart 0 (one per worker), and its first
    descent runs to its optimum past the deadline as restart 0's does (planners.swap.run_restart)
    — the least search is then the best of one descent per worker."""
    trace = Trace(t0=t0)
    board = _WORKER.get("board")
    ev = Evaluator(_WORKER["problem"], trace, deadline=deadline, counter=_WORKER["counter"],
                   on_improved=None if board is None or row is None else
                   (lambda idx, q: board.publish(row, r, idx, q)))
    if r > 0 and not least and ev.out_of_time():
        return r, None, None, [], 0
    run = _WORKER["planner"].run_restart
    rng = np.random.default_rng(seed)
    if least and r > 0 and _takes_least(run):
        idx, q = run(_WORKER["problem"], ev, r, rng, least=True)
    else:
        idx, q = run(_WORKER["problem"], ev, r, rng)
    return r, idx, q, trace.events, trace.evaluations


def _takes_least(run_restart) -> bool:
    """Whether a planner's ``run_restart`` takes the ``least`` keyword (planners.swap's does;
    the interface is ``run_restart(problem, evaluator, r, rng)``)."""
    import inspect

    try:
        return "least" in inspect.signature(run_restart).parameters
    except (TypeError, ValueError):
        return False


def refine_task(indices, t0, deadline, ticket=None):
    """Refine a set in a worker (planners.refine.refine_contacts, deterministic: the result a
    serial run gets): ((ContactSet or None, quality), its trace, whether it was called off).
    ``ticket``: the refinement stops at its next poll once the caller wants another one
    (:meth:`Extras.call_off`; ``ticket`` is :attr:`Extras.ticket` when it was handed out), and
    its result, cut short, is then not the serial one: the third item is True."""
    from .refine import refine_contacts

    trace = Trace(t0=t0)
    wanted = _WORKER.get("wanted")

    def called_off():
        return ticket is not None and wanted is not None and wanted.value != ticket

    ev = Evaluator(_WORKER["problem"], trace, deadline=deadline, stop=called_off)
    out = refine_contacts(_WORKER["problem"], np.asarray(indices), ev)
    return out, trace, called_off()


class Extras:
    """``submit`` of :func:`run_restarts`' ``idle``: ``submit(fn, *args)`` runs a task on a free
    worker (a concurrent.futures.Future); :attr:`ticket` and :meth:`call_off` let the caller
    stop a :func:`refine_task` it no longer wants (the best set changed while it ran): the
    task, handed out with the ticket current then, stops at its next poll once call_off()
    has been called, and frees its core for the refinement that is wanted. :attr:`running`:
    the restarts still running when idle() was called (0: the search is over)."""

    def __init__(self, pool, wanted):
        self.pool, self.wanted, self.futures = pool, wanted, []
        self.running = 0        # restarts still running (0: the search is over)

    def __call__(self, fn, *args):
        fut = self.pool.submit(fn, *args)
        self.futures.append(fut)
        return fut

    @property
    def ticket(self) -> int:
        return int(self.wanted.value)

    def call_off(self) -> None:
        """Stop every refine_task handed out with a ticket before this call."""
        with self.wanted.get_lock():
            self.wanted.value += 1


# --- caller side --------------------------------------------------------------------------------


def _context():
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


def run_restarts(planner, problem, evaluator: Evaluator, rng, jobs=1, progress=None,
                 idle=None, urgent=None) -> Plan:
    """The planner's ``problem.settings.restarts`` restarts on ``jobs`` processes (see the
    module docstring); events and evaluations land in ``evaluator.trace``.
    ``progress(stage, fraction)`` is told the restarts done and the sets evaluated so far.
    ``idle(best_indices, submit, free)``: called in this process once every restart is handed
    out and fewer run than there are workers, until the last restart and the last task it
    submitted have ended and it has had a call after that, with the best set found so far (of
    the restarts done, and the best yet of those still running, which each worker publishes as
    it finds it), to do one step of work that would otherwise wait for the search;
    ``submit(fn, *args)`` (an :class:`Extras`) runs a task on a free worker (plan_part refines
    that set there, with :func:`refine_task`, when ``free``, the number of workers neither
    restarts nor those tasks occupy, is at least 1, and calls off a refinement of a set that
    is no longer the best, which frees its core). It returns True when it did a step (it is
    called again at once) and False when it has nothing to do now (it is called again after
    IDLE_POLL s, in case the best set changed or a task ended).
    ``urgent(seconds_left)``: called in this process at every poll of a parallel search with a
    deadline (before ``idle``), with the seconds left to it, for work that must be done before
    it (plan_part does its warm-ups at the first call); it returns True when nothing remains."""
    restarts = max(1, problem.settings.restarts)
    seeds = restart_seeds(rng, restarts)
    n_jobs = resolve_jobs(jobs, restarts)
    trace = evaluator.trace
    results: dict[int, tuple] = {}

    def say(done):
        if progress:
            progress(f"searching: {done}/{restarts} restarts, {trace.evaluations:,} sets",
                     done / restarts)

    if n_jobs == 1:
        with one_blas_thread():
            for r in range(restarts):
                if r > 0 and evaluator.out_of_time():
                    break
                results[r] = planner.run_restart(problem, evaluator, r,
                                                 np.random.default_rng(seeds[r]))
                say(len(results))
    else:
        counter = _context().Value("q", 0)
        wanted = _context().Value("q", 0)
        board = _Board(_context(), 2 * n_jobs, problem.settings.contacts)
        base = evals_total = trace.evaluations
        with ProcessPoolExecutor(n_jobs, mp_context=_context(), initializer=_init_worker,
                                 initargs=(planner.name, problem, counter, board,
                                           wanted)) as pool:
            # restarts are handed out as workers free up (at most 2 queued per worker: the
            # board's slots), and none after the deadline: a search may ask for unlimited
            # restarts
            restart_of: dict = {}  # future -> (its restart, its row of the board)

            def submit(r):
                row = board.take()
                # the first restarts, one per worker, start together: each does its first
                # descent whatever the deadline (the least search: the best of them)
                fut = pool.submit(_restart_task, r, seeds[r], trace.t0, evaluator.deadline, row,
                                  r < n_jobs)
                restart_of[fut] = (r, row)
                return fut

            nxt = min(restarts, 2 * n_jobs)
            pending = {submit(r) for r in range(nxt)}
            submit_extra = Extras(pool, wanted)
            extra = submit_extra.futures       # tasks idle() handed to a free worker

            done = 0
            busy = False           # idle() did a step: poll again at once, it may have more
            tail = False           # a core is free: poll idle() often
            seen = 0               # tasks of idle()'s that had ended when it was last called
            # after the last restart, go on while idle() has work: a step just done, a task it
            # handed out still running (its core is taken, the other is this process's), or one
            # that has ended since it was last called (it has yet to take what that made)
            while pending or (tail and (busy or any(not f.done() for f in extra)
                                        or sum(f.done() for f in extra) > seen)):
                running = {f for f in extra if not f.done()}
                finished, _ = wait(pending | running, timeout=0 if busy else
                                   IDLE_POLL if tail else POLL, return_when=FIRST_COMPLETED)
                for fut in finished & pending:
                    pending.discard(fut)
                    board.give_back(restart_of.pop(fut)[1])
                    r, idx, q, events, evals = fut.result()
                    done += 1
                    evals_total += evals
                    if idx is not None:
                        results[r] = (idx, q)
                        trace.events.extend(events)
                    if nxt < restarts and not evaluator.out_of_time():
                        pending.add(submit(nxt))
                        nxt += 1
                if urgent is not None and evaluator.deadline is not None:
                    if urgent(evaluator.deadline - trace.elapsed()):
                        urgent = None
                tail = (idle is not None and bool(results) and len(pending) < n_jobs
                        and nxt >= restarts)
                if tail:
                    # the best set so far: of the restarts done, and of those still running
                    # (their best yet, from the board: typically final well before they end)
                    known = dict(results)
                    for fut in pending:
                        r_running, row = restart_of[fut]
                        got = board.best_of(row, r_running)
                        if got is not None:
                            known[r_running] = got
                    best_so_far = max(sorted(known), key=lambda k: known[k][1])
                    seen = sum(f.done() for f in extra)
                    free = n_jobs - len(pending) - (len(extra) - seen)
                    submit_extra.running = len(pending)
                    busy = bool(idle(np.asarray(known[best_so_far][0]), submit_extra,
                                     max(free, 0)))
                else:
                    busy = False
                if progress:
                    progress(f"searching: {done}/{restarts} restarts, "
                             f"{base + counter.value:,} sets", done / restarts)
        trace.events.sort(key=lambda e: e[0])
        trace.evaluations = evals_total
    best, best_q, qualities = None, -np.inf, []
    for r in sorted(results):
        idx, q = results[r]
        qualities.append(q)
        if q > best_q:
            best, best_q = idx, q
    return Plan(best, best_q, planner.name, trace, qualities, trace.evaluations, trace.elapsed())


def plan_search(problem, evaluator: Evaluator, rng, progress=None, idle=None,
                urgent=None) -> Plan:
    """Run the problem's planner: restarts on ``problem.settings.jobs`` processes when the
    planner has ``run_restart``, else its own ``plan`` in-process (``idle``, ``urgent``: see
    :func:`run_restarts`)."""
    planner = get_planner(problem.settings.planner)
    if getattr(planner, "run_restart", None) is None:
        return planner.plan(problem, evaluator, rng)
    return run_restarts(planner, problem, evaluator, rng,
                        jobs=getattr(problem.settings, "jobs", 1), progress=progress, idle=idle,
                        urgent=urgent)
