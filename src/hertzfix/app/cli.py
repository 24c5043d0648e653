"""The ``hertzfix`` command line: ``analyze``, ``plan``, ``plan-batch``, ``faces``.

Every error a user can cause ends in one line on stderr and exit status 2 (3: ``plan`` found no
plan within its --time-limit, hertzfix.errors.OutOfTime), never a traceback; outputs are written
atomically and inputs are never modified.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

from hertzfix.app.commands import analyze, faces, plan, plan_batch
from hertzfix.app.commands.options import plan_settings  # noqa: F401  (re-exported)
from hertzfix.app.commands.plan import (  # noqa: F401  (re-exported)
    DRAW_IMPORT_RESERVE,
    render_reserve,
)
from hertzfix.errors import HertzfixError

__all__ = ["main", "entry", "build_parser", "render_reserve"]


EXIT_USAGE = 2


def _process_age() -> float:
    """Seconds since this process started (from /proc on Linux; 0 where that is not there)."""
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        age = uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0
    return max(age, 0.0)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hertzfix", description="Stiffness of parts held by "
                                "frictionless Hertzian contacts, and fixture planning.")
    sub = p.add_subparsers(dest="command", required=True)
    for command in (analyze, plan, plan_batch, faces):
        command.add_parser(sub)
    return p


#: Warnings not shown to users: numpy's floating-point noise, and cvxpy's generic "inaccurate"
#: warning, which hertzfix's own (with the duality gap) replaces.
_QUIET_WARNINGS = ("encountered in", "Solution may be inaccurate", "divide by zero")


def _print_warnings(caught):
    seen = set()
    for w in caught:
        msg = " ".join(str(w.message).split())
        if msg in seen or any(q in msg for q in _QUIET_WARNINGS):
            continue
        seen.add(msg)
        print(f"hertzfix: warning: {msg}", file=sys.stderr)


def main(argv=None, started: float | None = None) -> int:
    """Run one command; ``plan --time-limit`` counts from ``started`` (a time.perf_counter()
    value; default: now, as for each call when main runs many times in one process, as in the
    tests). Returns the exit status."""
    if started is None:
        started = time.perf_counter()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed a one-line usage error
        return int(exc.code or 0)
    args.started = started
    try:
        # numpy's floating-point warnings are not for users: results are checked for finiteness
        # where they are made; our own warnings are printed once each, one line, after success
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            code = args.func(args)
        _print_warnings(caught)
        return code
    except HertzfixError as exc:
        print(f"hertzfix: error: {exc}", file=sys.stderr)
        return int(getattr(exc, "exit_status", EXIT_USAGE))
    except KeyboardInterrupt:
        print("hertzfix: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:          # e.g. `hertzfix analyze ... | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0


def entry() -> None:
    """The ``hertzfix`` console command: :func:`main` with ``plan --time-limit`` counted from
    the start of the process (the interpreter's start and the first imports included), then an
    exit without the interpreter's teardown — freeing every imported module took ~0.5 s after
    each plan, once every output file was written and closed. The exit handlers still run."""
    import atexit

    code = main(started=time.perf_counter() - _process_age())
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    atexit._run_exitfuncs()     # multiprocessing's and logging's clean-ups, as at a normal exit
    os._exit(code)


if __name__ == "__main__":
    entry()
