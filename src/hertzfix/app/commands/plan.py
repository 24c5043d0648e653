"""``hertzfix plan PART``: plan contacts and preloads on a part (STL/OBJ/PLY or STEP) and write
its folder: plan.json, then plan.png, convergence.png and plan.html.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from hertzfix.app.commands.faces import _load_step_part
from hertzfix.app.commands.options import (
    _add_plan_options,
    _part_cache,
    checked_output,
    plan_settings,
)
from hertzfix.app.render import PLAN_FACES

#: Seconds ``plan`` keeps from its time limit to draw plan.png and convergence.png and to write
#: plan.html and plan.json (the part is decimated to render.PLAN_FACES faces for the
#: pictures, 20k when these were measured), on the
#: reference machine (hertzfix.processes.PACE_REFERENCE; a slower one keeps more,
#: machine_slowdown): RENDER_RESERVE + RENDER_PER_FACE × min(faces, PLAN_FACES) in one process, with
#: matplotlib's import (DRAW_IMPORT_RESERVE) unless it is imported already. With two jobs or
#: more, half of plan.png is drawn in a second process beside the rest, and the _PARALLEL
#: constants apply. Measured there (5 runs each, the import included in one process): one
#: process 0.97–1.42 s for 1k faces, 1.08–1.59 s for 2.8k, 1.08–1.81 s for 20k and 1.24–1.96 s
#: for 96k; two jobs 0.49–0.71, 0.53–0.77, 0.66–0.76 and 0.84–1.01 s. The constants exceed the
#: slowest of each by 12–24 % in one process and by 14–51 % with two jobs.
RENDER_RESERVE = 1.7


RENDER_PER_FACE = 0.55 / 20_000


RENDER_RESERVE_PARALLEL = 0.85


RENDER_PER_FACE_PARALLEL = 0.3 / 20_000


#: Seconds kept as well when the search runs in one process and matplotlib is not imported yet:
#: its import (measured 0.32–0.33 s, included in the one-process figures above). With two jobs
#: or more it is imported while the part is prepared or during the search.
DRAW_IMPORT_RESERVE = 0.35


#: Seconds kept for the pictures when a painter (render.Painter: matplotlib imported at the
#: command's start) draws them, PAINTER_RESERVE + PAINTER_PER_FACE × min(faces, PLAN_FACES),
#: times the slowdown: the painter has drawn the part's own ink (render._Background) while the
#: part was prepared, so that a plan's picture draws only its contacts, table and titles — the
#: isometric half there, the orthographic one in a child, convergence.png in another — while
#: this process writes plan.html. Measured (load ~1, 2 cores): 0.45–0.59 s from the request
#: to the painter's answer on l_bracket (1k faces) and 0.50–0.52 s at 95k faces (10k display
#: faces; plan.html's mesh is the larger part of the difference), where the whole picture took
#: 0.58 s and ~0.75 s before.
PAINTER_RESERVE = 0.5


PAINTER_PER_FACE = 0.05 / 10_000

#: Seconds ``plan`` keeps, at the end of its --time-limit, for what follows the plan's files:
#: the summary, the painter left to finish pictures that did not fit (render.Painter.detach),
#: the exit handlers. Measured: from the painter's answer to the process's exit 0.03 s (the
#: demo and a 95k-face part, 2-core machine).
EXIT_SECONDS = 0.05
#: The share of --time-limit past it that ``plan`` still waits for its pictures (drawn beside
#: plan.html by the painter) before it leaves them to be written after it ends: a picture a
#: little later than its reserve (render_reserve) is still written inside the command, and a
#: run whose plan.json was written in time ends at most ~3 % past its limit when its pictures
#: are late (a run whose preparation alone outlasted the limit ends when plan.json is written).
LATE_GRACE = 0.03


def render_reserve(faces: int, parallel: bool, slowdown: float = 1.0,
                   painter: bool = False) -> float:
    """Seconds ``plan`` keeps for the pictures of a part with ``faces`` faces (see
    RENDER_RESERVE) on a machine ``slowdown`` times slower than the one they were measured on
    (hertzfix.processes.machine_slowdown), drawn by a ``painter`` (PAINTER_RESERVE), else in two
    processes when the search runs in parallel (with matplotlib's import when it does not and
    it is not imported yet)."""
    n = min(int(faces), PLAN_FACES)
    if painter:
        return slowdown * (PAINTER_RESERVE + PAINTER_PER_FACE * n)
    if parallel:
        return slowdown * (RENDER_RESERVE_PARALLEL + RENDER_PER_FACE_PARALLEL * n)
    seconds = RENDER_RESERVE - DRAW_IMPORT_RESERVE + RENDER_PER_FACE * n
    if "matplotlib.figure" not in sys.modules:
        seconds += DRAW_IMPORT_RESERVE
    return slowdown * seconds


def cmd_plan(args) -> int:
    from hertzfix.app.commands.fixture_options import cmd_fixture, wants_fixture

    if wants_fixture(args):          # [issue 29] --locators / --clamps: plan a fixture
        return cmd_fixture(args)
    from hertzfix.app.render import Painter
    from hertzfix.processes import resolve_jobs

    # with two cores or more, the pictures' painter is forked first: it imports matplotlib
    # while this process imports the planners (the core that is idle then), and it draws
    # plan.png and convergence.png while this process writes plan.html
    two = args.jobs is None or args.jobs >= 2
    parallel = two and resolve_jobs(args.jobs, 2) >= 2
    # [issue 31] the machine's pace (the time reserves follow it), measured before this
    # command's own child processes share the cores
    from hertzfix.processes import machine_pace

    pace = machine_pace() if parallel else None
    painter = Painter.start(_large_part(args.part)) if parallel else None
    early = _start_early_preparation(args, painter) if parallel else None
    try:
        code = _plan(args, painter, early, pace)
    except BaseException:
        if early is not None:
            early.close(now=True)
        if painter is not None:
            painter.close(now=True)
        raise
    if painter is not None:
        painter.close()
    return code


def _large_part(path) -> bool:
    """Whether the part file is larger than render.LARGE_PART_BYTES (its picture will need
    decimating: the painter imports trimesh at its start)."""
    import os

    from hertzfix.app.render import LARGE_PART_BYTES

    try:
        return os.path.getsize(path) > LARGE_PART_BYTES
    except (OSError, TypeError, ValueError):
        return False


def _start_early_preparation(args, painter=None):
    """[issue 31] A mesh part's preparation, started in a child process as soon as this process
    has imported what it needs (planners.prepare: the problem and the geometry, ~0.8 s of the
    ~1.1 s of imports), so that it runs beside the rest of this process's imports and
    warm-ups (the finish, the file formats, cvxpy's preload program) instead of after them;
    None for a STEP file (loaded here) or where no child process can be forked. The child hands
    the loaded mesh to the ``painter`` (render.Painter.early_part), which draws the part's
    pictures while the problem is built."""
    import multiprocessing
    from pathlib import Path

    from hertzfix.geometry.step import is_step
    from hertzfix.processes import ForkedCall, fork_available, let_streams_go

    try:
        if is_step(args.part) or not Path(args.part).is_file() or not fork_available():
            return None
    except (OSError, TypeError, ValueError):
        return None
    from hertzfix.app.commands.options import _part_cache, plan_settings
    from hertzfix.planners.prepare import prepare_early, store_early

    def make():
        return (Path(args.part), plan_settings(args), args.units, args.max_faces,
                getattr(args, "largest_body", False), _part_cache(args))

    state: dict = {}        # the child's: the cache it stores its result in, once sent
    send = None if painter is None else painter.early_part()
    # the loaded part's face count, which the child writes here (-1 until then): plan_part
    # sizes the time it must leave after the preparation by it (must_end)
    faces = multiprocessing.get_context("fork").Value("q", -1, lock=False)

    def loaded(part):
        faces.value = len(part.mesh.faces)
        if send is not None:
            send(part)

    def run():
        # it prints nothing (its warnings come back with its result), and it may outlive
        # the command (let go at the time limit, it stores the part in the cache)
        let_streams_go(flush=False)
        return prepare_early(make, state, loaded=loaded)

    try:
        call = ForkedCall(run, name="hertzfix-prepare", after=lambda data: store_early(state, data))
        call.faces = faces
        return call
    finally:
        if send is not None:
            send.close()            # the child's now: the painter sees its end with the child's


def _plan(args, painter, early=None, pace=None) -> int:
    from pathlib import Path

    from hertzfix.app.plan_files import PICTURES, PicturesAhead, write_plan
    from hertzfix.app.progress import Progress
    from hertzfix.app.render import warm_up
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.parallel import resolve_jobs, searches_in_parallel

    settings = plan_settings(args)
    cache = _part_cache(args)
    path, sha = checked_output(args)
    from hertzfix.geometry.step import is_step

    parallel = searches_in_parallel(settings)
    t_load = time.perf_counter()
    part = _load_step_part(args) if is_step(path) else path      # [issue 13]
    t_load = time.perf_counter() - t_load
    bar = Progress(enabled=False if args.quiet else None)
    # with parallel restarts, plan.png is drawn for the best set so far while the last
    # restarts run (and kept if the plan's picture is the same)
    pictures = PicturesAhead(painter) if parallel else None

    def reserve(loaded, slow):
        """The pictures' seconds (render_reserve); the painter gets the part's mesh now, to
        make its display mesh while the search runs."""
        if painter is not None:
            painter.part(loaded.mesh)
        return render_reserve(len(loaded.mesh.faces), parallel, slow, painter is not None)

    # [issue 31] the plan is reported by the limit (with its grace, less the exit), or the
    # command ends there without one (OutOfTime: the part could not be prepared in time)
    must_end = (args.started + settings.time_limit * (1 + LATE_GRACE) - EXIT_SECONDS
                if painter is not None else None)
    try:
        result = plan_part(part, settings, units=args.units, progress=bar,
                           max_faces=args.max_faces, started=args.started, reserve=reserve,
                           largest_body=getattr(args, "largest_body", False),
                           while_idle=None if painter is not None else warm_up,
                           ahead=pictures, cache=cache, early=early, pace=pace,
                           must_end=must_end)
    finally:
        bar.close()
    if part is not path:              # [issue 13] the STEP file was loaded here, not in plan_part
        result.timings["load"] = t_load
        result.timings["total"] += t_load
    # the pictures are drawn in two processes when the command was given two cores or more
    # [issue 31] pictures that are not drawn when the limit comes are left to the painter,
    # which writes them into the plan's folder after this command has ended (said below)
    deadline = must_end
    after: list[str] = []           # files written into --out after this command ends
    write_plan(result, args.out, html=not args.no_html, jobs=resolve_jobs(settings.jobs, 2),
               ahead=pictures, painter=painter, deadline=deadline, late=after)
    if painter is not None and set(PICTURES) & set(after):
        painter.detach()
    if after:
        names = ", ".join(after[:-1]) + (" and " if len(after) > 1 else "") + after[-1]
        print(f"hertzfix: note: {names} {'is' if len(after) == 1 else 'are'} still being "
              f"written at the --time-limit: {'it comes' if len(after) == 1 else 'they come'} "
              f"into {args.out} just after this command ends", file=sys.stderr)
    took = time.perf_counter() - args.started
    if took > settings.time_limit:
        prep = result.timings["load"] + result.timings["candidates"]
        print(f"hertzfix: warning: plan took {took:.1f} s, over --time-limit "
              f"{settings.time_limit:g} s: loading and preparing the part took {prep:.1f} s, "
              f"the search {result.timings['search']:.1f} s", file=sys.stderr)
    a = result.finished.analysis
    if not args.quiet:
        unit = {"frequency": "Hz", "epsilon": "N per N of normal force (Ferrari–Canny ε)"}.get(
            settings.objective, "(scaled λ_min)")
        from hertzfix.planners.evaluate import INFEASIBLE

        spread = [q for q in result.restarts if np.isfinite(q) and q > INFEASIBLE]
        print(f"planned {settings.contacts} contacts on {path.name} in "
              f"{result.timings['total']:.1f} s ({result.evaluations} sets evaluated)")
        pre = result.finished.preload
        rel = pre.gap / abs(pre.lambda_min) if pre.lambda_min else float("nan")
        how = (f"relative duality gap {rel:.1e}" if pre.status != "settled" else
               f"the contacts moved into exact equilibrium, residual {pre.residual:.1e}")
        print(f"  {settings.objective}: {result.quality:.5g} {unit}; stable: "
              f"{'yes' if a.stable else 'no'}; preload {pre.status}, {how}")
        from .analyze import epsilon_line

        print(epsilon_line(result.finished.grasp, result.epsilon))
        print(holding_line(result))
        if len(spread) > 1:
            print(f"  restarts: best {max(spread):.5g}, worst {min(spread):.5g} "
                  f"({min(spread) / max(spread) * 100:.1f}% of best)"
                  + (f"; {len(result.restarts) - len(spread)} found no equilibrium set"
                     + (" before the time limit" if result.cut_by_time_limit else "")
                     if len(spread) < len(result.restarts) else ""))
        if result.loads is not None:
            for case in result.loads["cases"]:
                pts = "; ".join(f"|u_{k}| {np.linalg.norm(v) * 1e6:.4g} µm"
                                for k, v in case["points"].items() if v is not None)
                lift, stress = case["lift_off_multiplier"], case["stress_multiplier"]
                print(f"  load '{case['name']}': {'holds' if case['holds'] else 'DOES NOT HOLD'}"
                      f"; lift-off at {'never' if lift is None else f'{lift:.3g}×'}, stress "
                      f"limit at {'never' if stress is None else f'{stress:.3g}×'}; {pts}")
            d = result.loads.get("deflection")
            if d is not None:
                print(f"  deflection at '{d['point']}': worst {d['worst_m'] * 1e6:.4g} µm "
                      f"(linear bound {d['linear_bound_m'] * 1e6:.4g} µm)")
        for line in _anytime_lines(result):
            print(line)
        for line in _verification_lines(result.verification):
            print(line)
        written = [n for n in PICTURES + (() if args.no_html else ("plan.html",))
                   if n not in after]
        print(f"  wrote {Path(args.out) / 'plan.json'}" + "".join(f", {n}" for n in written)
              + (f"; {', '.join(after)} just after the time limit" if after else ""))
    return 0


def _anytime_lines(result):
    """The summary's line on the search's convergence (plan.json search.anytime): converged, or
    stopped by the time limit with the evidence."""
    a = result.anytime or {"converged": not result.cut_by_time_limit}
    if a["converged"]:
        return [f"  search converged: every restart ended by itself "
                f"({a.get('restarts_started', '?')} of {a.get('restarts_asked', '?')})"]
    text = (f"  search NOT converged: the time limit stopped it "
            f"({a.get('restarts_started', '?')} of {a.get('restarts_asked', '?')} restarts "
            f"started, {a.get('restarts_with_a_set', '?')} with a set in equilibrium")
    if a.get("worst_relative_to_best") is not None:
        text += f", the worst at {a['worst_relative_to_best'] * 100:.1f} % of the best"
    text += ")"
    if a.get("best_gain_in_last_20_percent") is not None:
        text += (f"; the best restart gained {a['best_gain_in_last_20_percent'] * 100:.3g} % in "
                 "the last 20 % of its time")
    known = a.get("converged_at")
    if known:
        text += (f"; on this part the search converged with --time-limit "
                 f"{known['time_limit']:g} ({known['seconds']:.1f} s, {known['quality']:.5g})")
    else:
        text += "; a longer --time-limit may find a better plan"
    return [text]


def _verification_lines(ver):
    """Summary lines of a plan's verification (planners/verify.py)."""
    if not ver:
        return ["  verification: not run"]
    w = ver["worst"]
    curv = w.get("curvature_change_rel")
    standoff = w.get("standoff_m")        # plan.json files of earlier versions lack it
    lines = [f"  verified ({', '.join(ver['checks'])}): worst clearance "
             f"{w['clearance_m'] * 1e6:+.3g} µm"
             + (f", standoff {standoff * 1e6:+.3g} µm" if standoff is not None else "")
             + f", normal change {w['normal_change_deg']:.3g}°, "
             + (f"curvature change {curv * 100:.3g} %, " if curv is not None else "")
             + ("no sharp edge" if w["edge_distance_m"] is None     # null: the part has none
                else f"edge distance {w['edge_distance_m'] * 1e3:.4g} mm")
             + f", a/r {w['a_over_r']:.3g}"]
    surfaces = [c["surface"] for c in ver["contacts"]]
    lines.append("  contacts on: " + ", ".join(f"{surfaces.count(k)} {k}"
                                             for k in dict.fromkeys(surfaces)))
    if ver.get("near_limit"):
        lines.append("  near the Hertz validity limit (a/r > 0.08): contacts "
                     + ", ".join(str(i) for i in ver["near_limit"]))
    for r in ver.get("replaced", []):
        lines.append(f"  replaced after verification: {r}")
    return lines


def holding_line(result) -> str:
    """[issue 30] How the plan holds the part: to first order, or only through curvature (the
    motions the first-order part leaves free and the lowest mode's share from curvature)."""
    from hertzfix.planners.api import holding_report

    p = result.problem
    h = holding_report(result.finished.analysis, p.W, p.length, result.finished.grasp)
    share = h["mode_curvature_share"][0]
    tail = (f"; the lowest mode's stiffness is {round(share * 100) + 0:d} % from curvature"
            if share is not None else "")
    xi = [c["xi"] for c in h["contacts"] if c["xi"] is not None]
    A = [c["A"] for c in h["contacts"] if c["A"] is not None]
    if xi and A:
        tail += f"; per contact ξ <= {max(xi):.3g}, A <= {max(A):.3g} (theory §23)"
    if h["held_to"] == "second order":
        return (f"  held only to second order: curvature (the f Ψ terms) holds "
                f"{len(h['curvature_held_motions'])} motions the contacts' normal"
                + (" and tangential" if h["friction"] else "") + f" springs leave free{tail}")
    return f"  held to {h['held_to']}" + (" (with friction)" if h["friction"] else "") + tail


def add_parser(sub) -> None:
    """Add the subcommand's parser to ``sub`` (argparse subparsers); it runs
    :func:`cmd_plan`."""
    q = sub.add_parser("plan", help="plan contacts and preloads on a part (STL/OBJ/PLY, "
                       "or STEP with the step extra)")
    q.add_argument("part", help="part file: mesh (STL, OBJ or PLY) or STEP (.step/.stp)")
    _add_plan_options(q)
    from hertzfix.app.commands.fixture_options import add_fixture_options

    add_fixture_options(q)           # [issue 29] --locators, --clamps: a fixture
    q.set_defaults(func=cmd_plan)
