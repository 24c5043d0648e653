"""Processes on the local machine: how many cores this process may use, and one call run in a
forked child process while this one goes on (``hertzfix plan --jobs N`` prepares the part and
draws half of plan.png that way).

Light on purpose (the standard library and numpy only): the command imports it before the
planners, so that the child can start before their ~1.5 s of imports.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import sys

__all__ = ["ForkedCall", "default_jobs", "fork_available", "resolve_jobs"]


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
    (a ``with`` block does)."""

    def __init__(self, fn, name="hertzfix-child"):
        ctx = mp.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_call_into, args=(fn, send), name=name)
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

    def close(self):
        self._recv.close()
        self._process.join(timeout=5.0)
        if self._process.is_alive():          # this process failed first: do not wait
            self._process.terminate()
            self._process.join()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _call_into(fn, conn):
    """In a ForkedCall's child: send fn()'s result pickled; on any error exit quietly."""
    try:
        conn.send_bytes(pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL))
        conn.close()
    except BaseException:
        sys.exit(1)
