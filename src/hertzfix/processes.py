"""Processes on the local machine: how many cores this process may use, how fast it runs now
(:func:`machine_slowdown`: ``hertzfix plan --time-limit`` scales its time reserves by it), and
one call run in a forked child process while this one goes on (``hertzfix plan --jobs N``
prepares the part and draws half of plan.png that way).

Light on purpose (the standard library and numpy only): the command imports it before the
planners, so that the child can start before their ~1.5 s of imports.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import statistics
import sys
import time

import numpy as np

__all__ = ["ForkedCall", "default_jobs", "fork_available", "resolve_jobs", "machine_pace",
           "machine_slowdown", "PACE_REPEATS", "PACE_REFERENCE"]

#: Runs of the pace workload whose median :func:`machine_pace` gives.
PACE_REPEATS = 5
#: Seconds of the pace workload on the machine where the time reserves of ``hertzfix plan``
#: were measured (a shared 2-core AMD EPYC): the slow end of its spread there. On 2026-12-19,
#: 40 measurements within an hour ranged 1.8–3.4 ms; on 2026-12-25, idle, the pace of 22 fresh
#: processes ranged 2.7–7.7 ms (each process steady within ~1.5 ms: whichever share of the
#: shared cores it got), while a bulk workload of ~0.5 s timed in the same processes varied
#: only 1.6x (0.43–0.71 s) and did not follow the pace. A reference at the fast end doubled the
#: reserves of one run in three, leaving a 3 s plan its minimum search; so a pace below this one
#: is not taken as a slower machine, a pace above it is (:func:`machine_slowdown`): a machine
#: loaded by other work, where time-slicing stretches the pace too.
PACE_REFERENCE = 6.5e-3


def _pace_work() -> float:
    """Seconds one run of a fixed workload takes here now: 300 rounds of an eigenvalue solve of a
    6x6 matrix and a short Python loop — small numpy calls between interpreted code, the mix of
    the stages that follow a search (the preload program, the analysis, the pictures)."""
    a = np.arange(36.0).reshape(6, 6)
    a = a + a.T
    t = time.perf_counter()
    for _ in range(300):
        np.linalg.eigvalsh(a)
        sum(range(100))
    return time.perf_counter() - t


def machine_pace(repeats: int = PACE_REPEATS) -> float:
    """How fast this process runs now: the median seconds of ``repeats`` runs of a fixed workload
    (:func:`_pace_work`); ~10 ms in all."""
    _pace_work()                               # first run: caches, the eigensolver's set-up
    return statistics.median(_pace_work() for _ in range(max(1, int(repeats))))


def machine_slowdown(pace: float | None = None) -> float:
    """How many times slower than the reference machine this one runs now (at least 1):
    ``pace`` (default: :func:`machine_pace` now) over PACE_REFERENCE. ``hertzfix plan
    --time-limit`` multiplies the time it keeps for the stages after the search (measured on the
    reference machine) by it, so that a slower or busier machine keeps more."""
    if pace is None:
        pace = machine_pace()
    return max(1.0, float(pace) / PACE_REFERENCE)


def default_jobs() -> int:
    """The usable cores of this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def resolve_jobs(jobs, restarts: int) -> int:
    """Worker processes for ``restarts`` restarts: ``jobs`` (None: all cores), at most one per
    restart; 1 inside a daemonic process (e.g. a Dask worker: it may not have children)."""
    n = default_jobs() if jobs is None else int(jobs)
    if n < 1:
        from hertzfix.errors import InvalidInput

        raise InvalidInput(f"--jobs must be a positive integer, got {jobs}")
    if mp.current_process().daemon:
        return 1
    return max(1, min(n, restarts))


def fork_available() -> bool:
    """Whether a child process can be forked here (not on Windows/macOS-spawn, not inside a
    daemonic process such as a Dask worker, which may not have children)."""
    return "fork" in mp.get_all_start_methods() and not mp.current_process().daemon


class ForkedCall:
    """``fn()`` run in a forked child process (check :func:`fork_available` first) while this one
    goes on; its result comes back pickled through a pipe. ``result()`` is None if the child
    failed or ``fn`` raised: the caller then calls ``fn()`` itself, which raises its error as a
    serial run does (the child exits quietly). ``fn`` must not return None; ``close()`` always
    (a ``with`` block does). ``after(data)``, if given, runs in the child once the result is
    sent, with its pickled bytes (e.g. to store them too: they are not pickled again), or once
    the caller has let the child go (:meth:`let_go`) and the result cannot be sent."""

    def __init__(self, fn, name="hertzfix-child", after=None):
        ctx = mp.get_context("fork")
        self._gone = False
        #: what the caller shares with the child, if anything (``hertzfix plan``'s preparing
        #: child: a multiprocessing.Value of the loaded part's face count)
        self.faces: object = None
        self._recv, send = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_call_into, args=(fn, send, self._recv, after),
                                    name=name)
        self._process.start()
        send.close()          # the child's end: EOF here once it has ended

    def ready(self, timeout=0.0) -> bool:
        """Whether the result (or the child's end) has arrived, waiting up to ``timeout`` s:
        result() will not wait."""
        return self._recv.poll(timeout)

    def result(self):
        """Wait for fn's result; None if the child failed."""
        try:
            return pickle.loads(self._recv.recv_bytes())
        except (EOFError, OSError):
            return None

    def let_go(self) -> None:
        """Stop waiting for the result and let the child finish on its own, past this process's
        exit if need be (:func:`forget_child`): its result is not sent, but its ``after`` still
        runs with the result's bytes (``hertzfix plan`` out of time: the part's preparation
        goes on into the cache). :meth:`close` does nothing after it."""
        if not self._gone:
            self._gone = True
            self._recv.close()
            forget_child(self._process)

    def close(self, now: bool = False):
        """Close; the child is waited for up to 5 s, or ended at once when ``now`` (its
        result is not wanted). Nothing after :meth:`let_go`."""
        if self._gone:
            return
        self._recv.close()
        self._process.join(timeout=0.0 if now else 5.0)
        if self._process.is_alive():          # this process failed first: do not wait
            self._process.terminate()
            self._process.join()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _call_into(fn, conn, parent_end=None, after=None):
    """In a ForkedCall's child: send fn()'s result pickled; on any error exit quietly. The
    parent's end of the pipe, inherited by the fork, is closed first: were the parent to end
    before reading (a command that failed, a painter ended at once), the child's write of a
    result larger than the pipe's buffer would otherwise wait forever on a reader that is the
    child itself, and keep the command's output streams open."""
    if parent_end is not None:
        parent_end.close()
    try:
        data = pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL)
    except BaseException:
        sys.exit(1)
    try:
        conn.send_bytes(data)
        conn.close()
    except BaseException:           # noqa: BLE001 - the caller let the child go (or failed)
        if after is None:
            sys.exit(1)
    if after is not None:
        try:
            after(data)
        except BaseException:       # noqa: BLE001 - the result is sent: nothing else matters
            pass


def forget_child(process) -> None:
    """Let a multiprocessing child outlive this process: multiprocessing's exit handler joins
    the children it knows of (a private set of multiprocessing.process; where it is not there,
    the exit waits for the child as before) — the child is taken off that list."""
    import multiprocessing.process as mp_process

    children = getattr(mp_process, "_children", None)
    if isinstance(children, set):
        children.discard(process)


def let_streams_go(flush: bool = True) -> None:
    """In a child that may outlive the command (render.Painter once its imports are done,
    :func:`start_detached`'s): its standard output and error become /dev/null (all it writes
    after that is files), so that it does not hold the command's output streams open after the
    command has ended — a caller reading them to their end (a pipe, subprocess.run) would
    otherwise wait for it. ``flush``: write out what the child itself printed first (False
    in a child just forked: its buffers hold the parent's unwritten output, which the
    parent writes)."""
    try:
        for stream in (sys.stdout, sys.stderr) if flush else ():
            if stream is not None:
                stream.flush()
        null = os.open(os.devnull, os.O_WRONLY)
        for fd in (1, 2):
            os.dup2(null, fd)
        os.close(null)
    except (OSError, ValueError):
        pass


def start_detached(fn, *args, name="hertzfix-child") -> None:
    """``fn(*args)`` in a forked child (check :func:`fork_available` first) that this process
    does not wait for, at its exit or ever: its output streams are let go first
    (:func:`let_streams_go`) and it is off multiprocessing's list of children
    (:func:`forget_child`). For work that may finish after the command has ended (a plan's
    files past its --time-limit); ``fn`` reports nothing back, and its errors end it quietly."""
    child = mp.get_context("fork").Process(target=_run_detached, args=(fn, args), name=name)
    child.start()
    forget_child(child)


def _run_detached(fn, args) -> None:
    """In :func:`start_detached`'s child (just forked: its output buffers are the parent's)."""
    let_streams_go(flush=False)
    try:
        fn(*args)
    except Exception:       # noqa: BLE001 - nobody is left to tell
        pass
