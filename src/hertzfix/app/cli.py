"""The ``hertzfix`` command line: ``analyze``, ``plan``, ``plan-batch``, ``faces``.

Every error a user can cause ends in one line on stderr and exit status 2, never a traceback;
outputs are written atomically and inputs are never modified.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings

import numpy as np

from hertzfix.errors import HertzfixError

__all__ = ["main", "entry", "build_parser", "render_reserve"]

EXIT_USAGE = 2
#: Seconds ``plan`` keeps from its time limit to draw plan.png and convergence.png and to write
#: plan.html and plan.json (the part is decimated to 20k faces for the pictures), on the
#: reference machine (hertzfix.processes.PACE_REFERENCE; a slower one keeps more,
#: machine_slowdown): RENDER_RESERVE + RENDER_PER_FACE × min(faces, 20k) in one process, with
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


def render_reserve(faces: int, parallel: bool, slowdown: float = 1.0) -> float:
    """Seconds ``plan`` keeps for the pictures of a part with ``faces`` faces (see
    RENDER_RESERVE) on a machine ``slowdown`` times slower than the one they were measured on
    (hertzfix.processes.machine_slowdown), drawn in two processes when the search runs in
    parallel (with matplotlib's import when it does not and it is not imported yet)."""
    n = min(int(faces), 20_000)
    if parallel:
        return slowdown * (RENDER_RESERVE_PARALLEL + RENDER_PER_FACE_PARALLEL * n)
    seconds = RENDER_RESERVE - DRAW_IMPORT_RESERVE + RENDER_PER_FACE * n
    if "matplotlib.figure" not in sys.modules:
        seconds += DRAW_IMPORT_RESERVE
    return slowdown * seconds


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


def _fmt_vec(v, spec="{:+.4g}"):
    return "[" + ", ".join(spec.format(x) for x in v) + "]"


def format_summary(grasp, analysis, preload=None) -> str:
    """A readable summary of an analysis (eigenvalues, frequencies, a table per contact)."""
    a = analysis
    lines = [f"hertzfix analysis: {grasp.m} contacts, part {grasp.part_material.name}"]
    lines.append(f"  equilibrium residual   {a.equilibrium_relative:.2e} (relative to the total "
                 "force; torques over the length)")
    lines.append(f"  eigenvalues of K       {_fmt_vec(a.eigenvalues)}  (N/m | N·m/rad mixed)")
    lines.append(f"  scaled K̄ (ℓ = {a.length * 1e3:.4g} mm, k0 = {a.k0:.4g} N/m): "
                 f"λ_min = {a.scaled_lambda_min:.4g}")
    lines.append(f"  stable to first order  {'yes' if a.stable_first_order else 'no'}")
    lines.append(f"  stable (with curvature) {'yes' if a.stable else 'no'}")
    if not a.stable:
        lines.append("  the grasp does not hold the part: K is not positive definite; the part "
                     "is free to move by")
        for mo in a.free_motions:
            kind = "" if mo.kind == "free" else " (unstable: pushed further along it)"
            lines.append(f"    {mo.describe()}{kind}")
    if a.natural_frequencies is not None:
        lines.append(f"  natural frequencies    {_fmt_vec(a.natural_frequencies, '{:.5g}')} Hz")
    lines.append(f"  second-order size      max ‖Ψ̄_i‖ = {a.psi_bar_norm:.3g}; destabilizing "
                 f"part λ_min = {a.destabilizing_lambda:.3g} (scaled)")
    if preload is not None:
        lines.append(f"  preload                {preload}")
    lines.append("")
    if a.contacts:
        c0 = a.contacts[0]
        lines.append(f"  stress ratio           p_max over first yield of the weaker body / "
                     f"{c0.safety_factor:g} ({c0.criterion}); 1 = at the limit")
    header = (f"  {'#':>2} {'force N':>10} {'overlap µm':>10} {'f′ N/µm':>9} {'a mm':>8} "
              f"{'b mm':>8} {'e':>6} {'p_max MPa':>10} {'ratio':>6} {'body':>6} "
              f"{'F_lim N':>9} {'a/r':>7}  type")
    lines.append(header)
    for i, c in enumerate(a.contacts):
        flag = "" if c.hertz_valid else "  (Hertz not valid: contact too large)"
        if c.stress_ratio > 1 + 1e-6:     # solver accuracy of the preload programs ~1e-8
            flag += "  (beyond the stress limit)"
        ratio = f"{c.stress_ratio:6.3f}" if np.isfinite(c.stress_ratio) else "   n/a"
        flim = f"{c.force_limit:9.4g}" if np.isfinite(c.force_limit) else "      n/a"
        kind = c.contact_type + (" line" if c.law == "line" else "")
        lines.append(
            f"  {i:>2} {c.force:10.4g} {c.overlap * 1e6:10.4g} {c.stiffness * 1e-6:9.4g} "
            f"{c.semi_axes[0] * 1e3:8.4g} {c.semi_axes[1] * 1e3:8.4g} {c.eccentricity:6.3f} "
            f"{c.p_max * 1e-6:10.4g} {ratio} {c.governing or 'n/a':>6} {flim} "
            f"{c.a_over_r:7.3g}  {kind}{flag}")
    return "\n".join(lines)


def _um(v):
    return "        —" if v is None else _fmt_vec(np.asarray(v) * 1e6, "{:+9.4f}")


def _mult(x):
    return "— (not below 1e3)" if x is None else f"{x:.4g}×"


def format_loads(results, locating) -> str:
    """The per-case tables of ``analyze --loads`` (displacements in µm) and the locating
    errors (docs/theory.md §11)."""
    lines = []
    for r in results:
        state = ("holds" if r.holds else "DOES NOT HOLD"
                 if r.held else "NOT HELD (the grasp does not hold the part)")
        lines.append(f"load case '{r.name}': {state}; wrench {_fmt_vec(r.wrench, '{:+.4g}')} "
                     "(N, N·m)")
        if r.held:
            lines.append(f"  lift-off at {_mult(r.lift_off_multiplier)} the load; stress limit "
                         f"at {_mult(r.stress_multiplier)}")
        if not r.held:
            lines.append("  the part is free to move (see above): a load with any component "
                         "along its free motions has no equilibrium")
        if not r.converged:
            lines.append("  no equilibrium found at the full load: the contacts cannot hold it")
        lines.append(f"  {'point':<14} {'nonlinear µm':>33}   {'linear K⁻¹w µm':>33}")
        for k, u in r.points.items():
            lines.append(f"  {k:<14} {_um(u):>33}   {_um(r.linear_points[k]):>33}")
        if r.forces is not None:
            lifted = ", ".join(map(str, r.lifted_off)) or "none"
            lines.append(f"  forces N {_fmt_vec(r.forces, '{:.4g}')}; lifted off: {lifted}")
            if r.stress_ratios is not None:
                lines.append(f"  stress ratios (p_max / limit) max {np.max(r.stress_ratios):.3f}"
                             f" at contact {int(np.argmax(r.stress_ratios))}")
        lines.append("")
    loc = locating
    cond = "∞" if loc.condition_number is None else f"{loc.condition_number:.4g}"
    det = "deterministic" if loc.rank == 6 else "NOT deterministic (a motion is unrestrained)"
    lines.append(f"locating error per 1 µm locator error: wrench matrix rank {loc.rank} ({det}), "
                 f"condition number {cond}")
    for mo in loc.unlocated:
        lines.append(f"  not located: {mo.describe()}")
    if not loc.held:
        lines.append("  no locating error: the grasp does not hold the part (its free motions are "
                     "above), so a locator error moves it by an undetermined amount")
        return "\n".join(lines)
    lines.append(f"  {'point':<14} {'RSS µm':>9} {'worst µm':>9}")
    for k, (rss, worst, exact) in loc.points.items():
        lines.append(f"  {k:<14} {rss * 1e6:9.4g} {worst * 1e6:9.4g}"
                     + ("" if exact else "  (worst: upper bound)"))
    return "\n".join(lines)


def cmd_analyze(args) -> int:
    from hertzfix.files import dumps_strict, write_json_atomic
    from hertzfix.formats import analysis_to_dict, load_grasp
    from hertzfix.grasp import analyze

    grasp = load_grasp(args.grasp, require_preload=args.preload is None)
    if any(f.material.name == "steel" for f in grasp.fingers):
        _warn_structural_tips()
    preload_note = None
    extra = {}
    try:
        if args.preload is not None:
            from .preload_cli import choose_preload

            grasp, preload_note, extra = choose_preload(grasp, args)
        else:
            from .preload_cli import refuse_stress_fraction

            refuse_stress_fraction(args)
        analysis = analyze(grasp, length=args.length, criterion=args.criterion,
                           safety_factor=args.safety_factor)
    except HertzfixError as exc:   # name the file in errors found past loading
        exc.args = (f"{args.grasp}: {exc}",) + exc.args[1:]
        raise
    out = analysis_to_dict(analysis)
    out.update(extra)
    from hertzfix.locating import locating_report, locating_to_dict

    results, points = None, {}
    if args.loads:
        from hertzfix.loads import analyze_loads, contact_force_limits, load_loads, loads_to_dict

        loads = load_loads(args.loads)
        points = loads.points
        try:
            results = analyze_loads(grasp, analysis, loads,
                                    contact_force_limits(grasp, args.criterion,
                                                         args.safety_factor))
        except HertzfixError as exc:
            exc.args = (f"{args.loads}: {exc}",) + exc.args[1:]
            raise
        out["loads"] = loads_to_dict(results)
    locating = locating_report(grasp, analysis, points)
    out["locating"] = locating_to_dict(locating)
    if args.json == "-":
        sys.stdout.write(dumps_strict(out, what="stdout") + "\n")
    else:
        print(format_summary(grasp, analysis, preload_note))
        print()
        print(format_loads(results or [], locating))
        if args.json:
            write_json_atomic(args.json, out)
            print(f"\nwrote {args.json}")
    if args.html:
        _write_analysis_page(args.html, args.grasp, grasp, out)
        if args.json != "-":
            print(f"wrote {args.html}")
    return 0


def _write_analysis_page(path, grasp_file, grasp, analysis_dict):
    """``analyze --html``: the page of a grasp and its analysis; when the grasp file is a plan,
    its part (if the file is found unchanged) and its plan facts come along."""
    from hertzfix.formats import grasp_to_dict

    from .html import plan_mesh, write_page

    page = {"grasp": grasp_to_dict(grasp), "analysis": analysis_dict,
            "title": os.path.basename(grasp_file)}
    mesh, part_info, notes = plan_mesh(grasp_file)
    if part_info is not None:
        page["part"] = part_info
    page["notes"] = notes
    write_page(path, page, mesh)


def _floats(text, n_min, n_max, what):
    """Comma-separated finite numbers (n_min..n_max of them); InvalidInput names the option."""
    from hertzfix.errors import InvalidInput

    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise InvalidInput(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not n_min <= len(vals) <= n_max or not all(np.isfinite(vals)):
        count = str(n_min) if n_min == n_max else f"{n_min}-{n_max}"
        raise InvalidInput(f"{what}: expected {count} finite numbers, got {text!r}")
    return vals


def _positive(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _objective(text):
    """--objective: frequency, scaled, or deflection:NAME (a named point of --loads)."""
    if text in ("frequency", "scaled"):
        return text
    if text.startswith("deflection:") and len(text) > len("deflection:"):
        return text
    raise argparse.ArgumentTypeError(f"expected frequency, scaled or deflection:NAME, got "
                                     f"{text!r}")


def _load_settings(args):
    """(objective, loads dict or None, deflection point or None) from the plan options."""
    from hertzfix.errors import InvalidInput

    objective, point = args.objective, None
    if objective.startswith("deflection:"):
        objective, point = "frequency", objective.split(":", 1)[1]
        if not args.loads:
            raise InvalidInput(f"--objective deflection:{point} needs --loads (the load cases "
                               "and the named point)")
    loads = None
    if args.loads:
        from hertzfix.loads import load_loads_dict

        loads = load_loads_dict(args.loads)
        if point is not None and point not in loads.get("points", {}):
            names = ", ".join(loads.get("points", {})) or "none"
            raise InvalidInput(f"--objective deflection:{point}: {args.loads} has no point "
                               f"'{point}' (points: {names})")
    return objective, loads, point


def _contacts(text):
    """--contacts: an integer >= 7, refused at parsing with the message PlanSettings gives."""
    from hertzfix.planners.problem import contacts_problem

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    why = contacts_problem(n)
    if why:
        raise argparse.ArgumentTypeError(why)
    return n


def _nonnegative(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v >= 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def plan_settings(args):
    """PlanSettings from the ``plan`` options (lengths converted from --units to metres)."""
    from hertzfix.errors import InvalidInput
    from hertzfix.materials import parse_material
    from hertzfix.part import UNITS
    from hertzfix.planners import PlanSettings

    if args.units not in UNITS:
        raise InvalidInput(f"--units must be one of {', '.join(UNITS)}, got {args.units!r}")
    u = UNITS[args.units]
    normals = []
    for spec in args.keep_out_normal or []:
        v = _floats(spec, 3, 4, "--keep-out-normal")
        angle = v[3] if len(v) == 4 else 30.0          # degrees on the command line
        if not 0 < angle <= 180:
            raise InvalidInput(f"--keep-out-normal: ANGLE must be in (0, 180] degrees, got "
                               f"{angle:g}")
        normals.append((tuple(v[:3]), math.radians(angle)))   # the core takes radians
    boxes = []
    for spec in args.keep_out_box or []:
        v = _floats(spec, 6, 6, "--keep-out-box")
        boxes.append((tuple(x * u for x in v[:3]), tuple(x * u for x in v[3:])))
    faces = _face_list(getattr(args, "faces", None), "--faces")              # [issue 13]
    keep_out_faces = _face_list(",".join(getattr(args, "keep_out_face", None) or []) or None,
                                "--keep-out-face")
    if args.jobs is not None and args.jobs < 1:
        raise InvalidInput(f"--jobs must be a positive integer, got {args.jobs}")
    from .preload_cli import refuse_stress_fraction

    refuse_stress_fraction(args)
    if parse_material(args.tip_material).name == "steel":
        _warn_structural_tips()
    objective, loads, point = _load_settings(args)
    return PlanSettings(
        loads=loads, load_margin=args.load_margin, deflection_point=point,
        contacts=args.contacts, tip_radius=args.tip_radius * u,
        tip_material=parse_material(args.tip_material),
        part_material=parse_material(args.part_material), objective=objective,
        length=None if args.length is None else args.length * u,
        safety_factor=args.safety_factor, criterion=args.criterion,
        total_force=args.total_force, candidates=args.candidates,
        keep_out_normals=tuple(normals), keep_out_boxes=tuple(boxes), planner=args.planner,
        model=args.model, faces=faces, keep_out_faces=keep_out_faces,
        seed=args.seed, restarts=args.restarts, time_limit=args.time_limit, jobs=args.jobs,
        **_edge_settings(args, u))


def _edge_settings(args, u):
    """edge_margin (m) and sharp_angle (rad) from --edge-margin (in --units) and --sharp-angle
    (degrees)."""
    import math

    from hertzfix.errors import InvalidInput

    margin = 1e-3 if getattr(args, "edge_margin", None) is None else args.edge_margin * u
    angle = getattr(args, "sharp_angle", None)
    angle = 20.0 if angle is None else angle
    if not 0.0 < angle < 180.0:
        raise InvalidInput(f"--sharp-angle must be between 0 and 180 degrees, got {angle!r}")
    return {"edge_margin": float(margin), "sharp_angle": math.radians(angle)}


def _face_list(text, what):
    """[issue 13] "3,7,12" -> (3, 7, 12): face indices (integers >= 0), as ``hertzfix faces``
    numbers them; None -> ()."""
    from hertzfix.errors import InvalidInput

    if not text:
        return ()
    try:
        vals = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise InvalidInput(f"{what}: expected comma-separated face numbers, got {text!r}") from None
    if any(v < 0 for v in vals):
        raise InvalidInput(f"{what}: face numbers start at 0, got {text!r}")
    return vals


class _UnitsAction(argparse.Action):
    """--units, remembering that the user gave it (a STEP file's own unit wins, with a warning
    only when --units was explicit)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace.units_explicit = True


def _load_step_part(args):
    """[issue 13] Load the STEP file of ``plan``/``faces`` (one-line hint if OCP is missing)."""
    from hertzfix.step import load_step, require_ocp

    require_ocp()
    return load_step(args.part, units=args.units if getattr(args, "units_explicit", False)
                     else None, solid=args.solid, file_units=args.file_units)


def format_faces(part) -> str:
    """[issue 13] The table of ``hertzfix faces``: index, surface type, area, principal radii
    and the normal (planes) or axis (cylinders, cones, tori, revolutions; sphere: centre), mm."""
    g = part.geometry
    lines = [f"{part.path}: {len(g.faces)} faces (solid {g.solid_index} of {g.solid_count}; "
             f"file unit {g.file_unit}; lengths in mm)",
             f"  {'#':>4}  {'surface':<10} {'area mm²':>11} {'radii mm':>19}  normal / axis"]

    def r(x):
        return "-" if not np.isfinite(x) else f"{x * 1e3:.4g}"

    def v(x, spec="{:+.4g}"):
        return "(" + ", ".join(spec.format(c) for c in x) + ")"
    for reg in g.regions():
        radii = " ".join(r(x) for x in reg.radii) if np.isfinite(reg.radii).any() else "flat"
        if reg.normal is not None:
            where = f"normal {v(reg.normal, '{:+.4f}')}"
        elif reg.axis_direction is not None:
            where = (f"axis {v(reg.axis_direction, '{:+.4f}')} through "
                     f"{v(np.asarray(reg.axis_point) * 1e3)}")
        elif reg.axis_point is not None:
            where = f"centre {v(np.asarray(reg.axis_point) * 1e3)}"
        else:
            where = ""
        lines.append(f"  {reg.index:>4}  {reg.surface:<10} {reg.area * 1e6:11.5g} "
                     f"{radii:>19}  {where}")
    return "\n".join(lines)


def cmd_faces(args) -> int:
    """[issue 13] ``hertzfix faces part.step``: list the B-rep faces (optionally as JSON)."""
    from hertzfix.files import dumps_strict, write_json_atomic

    part = _load_step_part(args)
    if args.json:
        data = {"file": str(part.path), "solid": part.geometry.solid_index,
                "solids": part.geometry.solid_count, "file_unit": part.geometry.file_unit,
                "faces": [{"index": r.index, "surface": r.surface, "area_m2": r.area,
                           "radii_m": [None if not np.isfinite(x) else x for x in r.radii],
                           "normal": None if r.normal is None else np.asarray(r.normal).tolist(),
                           "axis_point": None if r.axis_point is None
                           else np.asarray(r.axis_point).tolist(),
                           "axis_direction": None if r.axis_direction is None
                           else np.asarray(r.axis_direction).tolist()}
                          for r in part.geometry.regions()]}
        if args.json == "-":
            sys.stdout.write(dumps_strict(data, what="stdout") + "\n")
            return 0
        write_json_atomic(args.json, data)
    print(format_faces(part))
    return 0


def _check_out_dir(out, part_sha, force):
    """Refuse to overwrite another part's plan without --force (inputs and results are kept)."""
    from hertzfix.errors import InvalidInput
    from hertzfix.files import check_output_folder

    out = check_output_folder(out)
    existing = out / "plan.json"
    if existing.exists() and not force:
        try:
            old = json.loads(existing.read_text())
            old_sha = old.get("part", {}).get("sha256")
        except (OSError, ValueError, AttributeError):
            old_sha = None
        if old_sha != part_sha:
            other = old.get("part", {}).get("file", "?") if old_sha else "unreadable"
            raise InvalidInput(f"--out {out}: already holds a plan of another part ({other}); "
                               "use --force to overwrite it or choose another folder")


def cmd_plan(args) -> int:
    import hashlib
    from pathlib import Path

    from hertzfix.errors import InvalidPart
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.parallel import resolve_jobs, searches_in_parallel

    from .plan_files import PicturesAhead, check_plan_folder, write_plan
    from .progress import Progress
    from .render import warm_up

    settings = plan_settings(args)
    cache = _part_cache(args)
    path = Path(args.part)
    try:
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read: {exc.strerror or exc}") from None
    _check_out_dir(args.out, sha, args.force)
    check_plan_folder(args.out)
    from hertzfix.step import is_step

    parallel = searches_in_parallel(settings)
    t_load = time.perf_counter()
    part = _load_step_part(args) if is_step(path) else path      # [issue 13]
    t_load = time.perf_counter() - t_load
    bar = Progress(enabled=False if args.quiet else None)
    # with parallel restarts, plan.png is drawn for the best set so far while the last
    # restarts run (and kept if the plan's picture is the same)
    pictures = PicturesAhead() if parallel else None
    try:
        result = plan_part(part, settings, units=args.units, progress=bar,
                           max_faces=args.max_faces, started=args.started,
                           reserve=lambda p, slow: render_reserve(len(p.mesh.faces), parallel,
                                                                  slow),
                           largest_body=getattr(args, "largest_body", False),
                           while_idle=warm_up, ahead=pictures, cache=cache)
    finally:
        bar.close()
    if part is not path:              # [issue 13] the STEP file was loaded here, not in plan_part
        result.timings["load"] = t_load
        result.timings["total"] += t_load
    # the pictures are drawn in two processes when the command was given two cores or more
    write_plan(result, args.out, html=not args.no_html, jobs=resolve_jobs(settings.jobs, 2),
               ahead=pictures)
    took = time.perf_counter() - args.started
    if took > settings.time_limit:
        prep = result.timings["load"] + result.timings["candidates"]
        print(f"hertzfix: warning: plan took {took:.1f} s, over --time-limit "
              f"{settings.time_limit:g} s: loading and preparing the part took {prep:.1f} s, "
              f"the search {result.timings['search']:.1f} s", file=sys.stderr)
    a = result.finished.analysis
    if not args.quiet:
        unit = "Hz" if settings.objective == "frequency" else "(scaled λ_min)"
        from hertzfix.planners.evaluate import INFEASIBLE

        spread = [q for q in result.restarts if np.isfinite(q) and q > INFEASIBLE]
        print(f"planned {settings.contacts} contacts on {path.name} in "
              f"{result.timings['total']:.1f} s ({result.evaluations} sets evaluated)")
        pre = result.finished.preload
        rel = pre.gap / abs(pre.lambda_min) if pre.lambda_min else float("nan")
        print(f"  {settings.objective}: {result.quality:.5g} {unit}; stable: "
              f"{'yes' if a.stable else 'no'}; preload {pre.status}, relative duality gap "
              f"{rel:.1e}")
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
        print(f"  wrote {Path(args.out) / 'plan.json'}, plan.png, convergence.png"
              + ("" if args.no_html else ", plan.html"))
    return 0


def _part_cache(args):
    """The prepared-part cache ``plan`` and ``plan-batch`` use (hertzfix.planners.cache): None
    with --no-cache; else in --cache-dir (default: the user's cache folder), capped at
    --cache-size MB."""
    from hertzfix.errors import InvalidInput
    from hertzfix.planners.cache import DEFAULT_SIZE_MB, PartCache, default_cache

    if args.no_cache:
        return None
    if args.cache_dir is not None and os.path.exists(args.cache_dir) \
            and not os.path.isdir(args.cache_dir):
        raise InvalidInput(f"--cache-dir {args.cache_dir}: exists and is not a folder")
    if args.cache_dir is None:
        cache = default_cache()          # None when the environment turns it off
        if cache is not None and args.cache_size is not None:
            cache = PartCache(cache.folder, max_mb=args.cache_size)
        return cache
    return PartCache(args.cache_dir,
                     max_mb=DEFAULT_SIZE_MB if args.cache_size is None else args.cache_size)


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


def cmd_plan_batch(args) -> int:
    from pathlib import Path

    from .library import connect, plan_batch, require_distributed
    from .progress import Progress

    settings = plan_settings(args)
    cache = _part_cache(args)
    if args.scheduler:
        require_distributed()
    out = Path(args.out)
    client = connect(args.scheduler) if args.scheduler else None
    bar = Progress(enabled=False if args.quiet else None)
    # the parts are planned in this process or in local workers, which read the cache the
    # environment names (hertzfix.planners.cache.default_cache)
    env = {k: os.environ.get(k) for k in ("HERTZFIX_NO_CACHE", "HERTZFIX_CACHE_DIR",
                                          "HERTZFIX_CACHE_SIZE_MB")}
    if cache is None:
        os.environ["HERTZFIX_NO_CACHE"] = "1"
    else:
        os.environ.update(HERTZFIX_NO_CACHE="0", HERTZFIX_CACHE_DIR=str(cache.folder),
                          HERTZFIX_CACHE_SIZE_MB=str(cache.max_bytes / 1e6))
    try:
        recs = plan_batch(args.paths, settings, out, client=client, workers=args.workers,
                          progress=bar, units=args.units, force=args.force,
                          html=not args.no_html)
    except KeyboardInterrupt:
        bar.close()
        print(f"hertzfix: interrupted; finished parts are listed in {out / 'summary.csv'}",
              file=sys.stderr)
        return 130
    finally:
        bar.close()
        if client is not None:
            client.close()
        for k, v in env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    n = {s: sum(r.status == s for r in recs) for s in ("ok", "skipped", "failed")}
    if not args.quiet:
        print(f"{len(recs)} parts: {n['ok']} planned, {n['skipped']} up to date, "
              f"{n['failed']} failed; wrote {out / 'summary.csv'} and summary.json")
    for r in recs:
        if r.status == "failed":
            msg = r.message if r.message.startswith(r.file) else f"{r.file}: {r.message}"
            print(f"  failed: {msg}", file=sys.stderr)
    return 1 if n["failed"] else 0


def _warn_structural_tips():
    warnings.warn("finger material 'steel' is a structural steel (S355, yield 355 MPa); locator "
                  "and finger tips are hardened: use 'bearing-steel' (AISI 52100, 60 HRC)",
                  stacklevel=2)


def _material_names():
    from hertzfix.materials import MATERIALS

    return list(MATERIALS)


def _add_stress_options(q):
    """--safety-factor and --criterion (docs/theory.md §6b); the old --stress-fraction is
    accepted by the parser only to be refused with a message saying what to use."""
    q.add_argument("--safety-factor", type=_positive, default=1.5, metavar="S",
                   help="contacts stay below first yield of the weaker body divided by S "
                   "(default 1.5)")
    q.add_argument("--criterion", choices=["tresca", "von-mises"], default="tresca",
                   help="yield criterion of both bodies (default tresca)")
    q.add_argument("--stress-fraction", default=None, help=argparse.SUPPRESS)


def _add_plan_options(q, out_help="output folder"):
    """The options of ``plan`` (shared by ``plan-batch``)."""
    q.add_argument("--out", required=True, metavar="DIR", help=out_help)
    q.add_argument("--contacts", type=_contacts, default=7, help="number of contacts (>= 7)")
    q.add_argument("--tip-radius", type=_positive, default=5.0,
                   help="radius of the spherical tips, in --units (default 5)")
    q.add_argument("--units", default="mm", action=_UnitsAction,
                   help="length unit of the part file and of lengths given here: mm, cm, m or "
                   "in (default mm); a STEP file's own unit wins for the part")
    q.add_argument("--part-material", default="aluminium-6061",
                   help="name or E=..,nu=..,density=..,yield=.. (SI); names: "
                   + ", ".join(_material_names()) + ". 'steel' is a structural steel (S355), "
                   "not a hardened tip")
    q.add_argument("--tip-material", default="bearing-steel",
                   help="name or spec, as --part-material (default bearing-steel: AISI 52100 at "
                   "60 HRC, what locator and finger tips are made of)")
    q.add_argument("--planner", default="swap", help="swap (default), greedy, random, exhaustive")
    q.add_argument("--model", choices=["hertz", "first-order", "linear"], default="hertz",
                   help="contact model steering the search: Hertz with curvature (default), "
                   "Hertz first order only, or classic linear springs matched to Hertz at the "
                   "nominal preload; the final preload and analysis always use full Hertz")
    q.add_argument("--objective", type=_objective, default="frequency",
                   metavar="frequency|scaled|deflection:NAME",
                   help="lowest natural frequency (default), λ_min of the scaled K̄, or the "
                   "worst displacement of the named point NAME of --loads over the cases")
    q.add_argument("--loads", metavar="LOADS", default=None,
                   help="load cases (hertzfix.loads/1, SI, the part file's frame in metres) "
                   "that the plan must hold")
    q.add_argument("--load-margin", type=_positive, default=1.0, metavar="M",
                   help="lift-off and stress multipliers of every case at least M (default 1)")
    q.add_argument("--length", type=_positive, default=None,
                   help="characteristic length for --objective scaled, in --units "
                   "(default: radius of gyration)")
    _add_stress_options(q)
    q.add_argument("--total-force", type=_positive, default=None, metavar="F",
                   help="total clamping budget in N")
    q.add_argument("--keep-out-normal", action="append", metavar="X,Y,Z[,ANGLE]",
                   help="no contacts on faces whose outward normal is within ANGLE degrees "
                   "(default 30) of X,Y,Z; repeatable")
    q.add_argument("--keep-out-box", action="append", metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
                   help="no contacts inside this box (in --units); repeatable")
    q.add_argument("--faces", default=None, metavar="I,J,..",
                   help="contacts only on these faces (STEP: as `hertzfix faces` lists them)")
    q.add_argument("--keep-out-face", action="append", metavar="I[,J..]",
                   help="no contacts on these faces; repeatable")
    _add_step_options(q)
    q.add_argument("--candidates", type=int, default=1500, help="candidate points sampled")
    q.add_argument("--restarts", type=int, default=4, help="multistart restarts")
    q.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="processes running the restarts in parallel (default: all cores; the "
                   "plan is the same for every N)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--time-limit", type=_positive, default=30.0, metavar="SECONDS",
                   help="wall-clock limit of the whole command, counted from its start "
                   "(imports, preparing the part, the search, plan.json, then the pictures): "
                   "the search stops early enough to leave the time measured for what follows "
                   "it and returns the best plan so far; when the other stages alone take "
                   "longer, the command still plans and warns by how much it ran over; the "
                   "summary and plan.json say whether the search converged (default 30)")
    q.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="folder of the prepared-part cache (default: $HERTZFIX_CACHE_DIR, "
                   "else $XDG_CACHE_HOME/hertzfix, else ~/.cache/hertzfix): a part planned "
                   "again with the same shaping settings skips its preparation")
    q.add_argument("--no-cache", action="store_true",
                   help="neither read nor write the prepared-part cache")
    q.add_argument("--cache-size", type=_nonnegative, default=None, metavar="MB",
                   help="size cap of the cache folder; the least recently used parts are "
                   "removed beyond it (default 2000; 0 writes nothing)")
    q.add_argument("--edge-margin", type=_nonnegative, default=None, metavar="D",
                   help="keep every contact point at least D from sharp edges, in --units "
                   "(default 1 mm)")
    q.add_argument("--sharp-angle", type=_positive, default=None, metavar="DEG",
                   help="a normal jump above DEG degrees between surfaces is a sharp edge "
                   "(default 20)")
    q.add_argument("--largest-body", action="store_true",
                   help="plan the largest body of a mesh of several bodies (default: refuse)")
    q.add_argument("--max-faces", type=int, default=5_000_000, metavar="N",
                   help="refuse meshes with more faces, before loading them whole where the "
                   "format allows (default 5,000,000)")
    q.add_argument("--force", action="store_true",
                   help="overwrite a plan of another part in --out")
    q.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    q.add_argument("--no-html", action="store_true",
                   help="do not write plan.html (the interactive, self-contained page)")


def _add_step_options(q):
    """[issue 13] Options for STEP files (ignored for meshes)."""
    q.add_argument("--solid", type=int, default=None, metavar="N",
                   help="STEP file with several solids: plan solid N (0-based)")
    q.add_argument("--file-units", choices=["mm", "cm", "m", "in"], default=None,
                   help="STEP: override the length unit the file declares (for files that "
                   "declare the wrong one)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hertzfix", description="Stiffness of parts held by "
                                "frictionless Hertzian contacts, and fixture planning.")
    sub = p.add_subparsers(dest="command", required=True)
    a = sub.add_parser("analyze", help="stiffness matrix and diagnostics of a grasp file")
    a.add_argument("grasp", help="grasp file (hertzfix.grasp/1 JSON, SI units)")
    a.add_argument("--json", metavar="OUT", help="write hertzfix.analysis/1 JSON ('-': stdout)")
    a.add_argument("--length", type=float, default=None,
                   help="characteristic length ℓ in m for the scaled K̄ (default: radius of "
                   "gyration, or the contacts' RMS spread)")
    a.add_argument("--preload", choices=["stiffest", "nearest"], default=None,
                   help="choose the contact forces: the stiffest preload or the nearest "
                   "equilibrium to the given forces")
    _add_stress_options(a)
    a.add_argument("--total-force", type=float, default=None, metavar="F",
                   help="total clamping budget Σ f_i <= F, in N")
    a.add_argument("--loads", metavar="LOADS", default=None,
                   help="load cases (hertzfix.loads/1 JSON): nonlinear equilibrium, lift-off "
                   "and stress multipliers, displacements at named points")
    a.add_argument("--html", metavar="OUT", help="write the grasp and its analysis as an "
                   "interactive, self-contained page (with the part when GRASP is a plan whose "
                   "part file is found)")
    a.set_defaults(func=cmd_analyze)

    q = sub.add_parser("plan", help="plan contacts and preloads on a part (STL/OBJ/PLY, "
                       "or STEP with the step extra)")
    q.add_argument("part", help="part file: mesh (STL, OBJ or PLY) or STEP (.step/.stp)")
    _add_plan_options(q)
    q.set_defaults(func=cmd_plan)

    b = sub.add_parser("plan-batch", help="plan every part of a library, on Dask (exit 1 if "
                       "some part failed)")
    b.add_argument("paths", nargs="+", metavar="PATH",
                   help="part files, or folders searched for STL/OBJ/PLY")
    _add_plan_options(b, out_help="output folder: OUT/<part>/plan.json, OUT/summary.csv")
    ex = b.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local worker processes planning parts in parallel (default: the cores; "
                    "1: in-process; no Dask needed)")
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on an existing Dask cluster, e.g. tcp://host:8786")
    b.set_defaults(func=cmd_plan_batch)

    f = sub.add_parser("faces", help="list the faces of a STEP part: index, surface type, "
                       "area, radii, normal or axis")
    f.add_argument("part", help="STEP file (.step/.stp)")
    _add_step_options(f)
    f.add_argument("--json", metavar="OUT", default=None, help="also write the list as JSON "
                   "('-': only JSON on stdout)")
    f.set_defaults(func=cmd_faces, units="mm")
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
        return EXIT_USAGE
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
