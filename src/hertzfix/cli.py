"""The ``hertzfix`` command line: ``analyze``, ``plan``, ``plan-batch``.

Every error a user can cause ends in one line on stderr and exit status 2, never a traceback;
outputs are written atomically and inputs are never modified.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np

from .errors import HertzfixError

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2
#: When the command started: ``plan --time-limit`` counts from here.
_T0 = time.perf_counter()
#: Seconds ``plan`` keeps from its time limit to draw plan.png and convergence.png (measured
#: ~1.5–2 s on the example parts, decimated above 20k faces).
RENDER_RESERVE = 2.0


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


def cmd_analyze(args) -> int:
    from .grasp import analyze
    from .io import analysis_to_dict, load_grasp, write_json_atomic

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
    if args.json == "-":
        sys.stdout.write(json.dumps(out, indent=2, allow_nan=False) + "\n")
    else:
        print(format_summary(grasp, analysis, preload_note))
        if args.json:
            write_json_atomic(args.json, out)
            print(f"\nwrote {args.json}")
    return 0


def _floats(text, n_min, n_max, what):
    """Comma-separated finite numbers (n_min..n_max of them); InvalidInput names the option."""
    from .errors import InvalidInput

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


def plan_settings(args):
    """PlanSettings from the ``plan`` options (lengths converted from --units to metres)."""
    from .errors import InvalidInput
    from .materials import parse_material
    from .part import UNITS
    from .planners import PlanSettings

    if args.units not in UNITS:
        raise InvalidInput(f"--units must be one of {', '.join(UNITS)}, got {args.units!r}")
    u = UNITS[args.units]
    normals = []
    for spec in args.keep_out_normal or []:
        v = _floats(spec, 3, 4, "--keep-out-normal")
        normals.append((tuple(v[:3]), v[3] if len(v) == 4 else 30.0))
    boxes = []
    for spec in args.keep_out_box or []:
        v = _floats(spec, 6, 6, "--keep-out-box")
        boxes.append((tuple(x * u for x in v[:3]), tuple(x * u for x in v[3:])))
    if args.contacts < 1:
        raise InvalidInput(f"--contacts must be a positive integer, got {args.contacts}")
    from .preload_cli import refuse_stress_fraction

    refuse_stress_fraction(args)
    if parse_material(args.tip_material).name == "steel":
        _warn_structural_tips()
    return PlanSettings(
        contacts=args.contacts, tip_radius=args.tip_radius * u,
        tip_material=parse_material(args.tip_material),
        part_material=parse_material(args.part_material), objective=args.objective,
        length=None if args.length is None else args.length * u,
        safety_factor=args.safety_factor, criterion=args.criterion,
        total_force=args.total_force, candidates=args.candidates,
        keep_out_normals=tuple(normals), keep_out_boxes=tuple(boxes), planner=args.planner,
        model=args.model,
        seed=args.seed, restarts=args.restarts, time_limit=args.time_limit)


def _check_out_dir(out, part_sha, force):
    """Refuse to overwrite another part's plan without --force (inputs and results are kept)."""
    from pathlib import Path

    from .errors import InvalidInput

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInput(f"--out {out}: exists and is not a folder")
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

    from .errors import InvalidPart
    from .planners.api import FINISH_RESERVE, plan_part, write_plan
    from .progress import Progress

    settings = plan_settings(args)
    path = Path(args.part)
    try:
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read: {exc.strerror or exc}") from None
    _check_out_dir(args.out, sha, args.force)
    bar = Progress(enabled=False if args.quiet else None)
    try:
        result = plan_part(path, settings, units=args.units, progress=bar,
                           max_faces=args.max_faces, started=_T0,
                           reserve=FINISH_RESERVE + RENDER_RESERVE)
    finally:
        bar.close()
    write_plan(result, args.out)
    a = result.finished.analysis
    if not args.quiet:
        unit = "Hz" if settings.objective == "frequency" else "(scaled λ_min)"
        from .planners.evaluate import INFEASIBLE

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
                     if len(spread) < len(result.restarts) else ""))
        print(f"  wrote {Path(args.out) / 'plan.json'}, plan.png, convergence.png")
    return 0


def cmd_plan_batch(args) -> int:
    from pathlib import Path

    from .planners.batch import connect, plan_batch, require_distributed
    from .progress import Progress

    settings = plan_settings(args)
    if args.scheduler or args.workers != 1:
        require_distributed()
    out = Path(args.out)
    client = connect(args.scheduler) if args.scheduler else None
    bar = Progress(enabled=False if args.quiet else None)
    try:
        recs = plan_batch(args.paths, settings, out, client=client, workers=args.workers,
                          progress=bar, units=args.units, force=args.force)
    except KeyboardInterrupt:
        bar.close()
        print(f"hertzfix: interrupted; finished parts are listed in {out / 'summary.csv'}",
              file=sys.stderr)
        return 130
    finally:
        bar.close()
        if client is not None:
            client.close()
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
    from .materials import MATERIALS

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
    q.add_argument("--contacts", type=int, default=7, help="number of contacts (>= 7)")
    q.add_argument("--tip-radius", type=_positive, default=5.0,
                   help="radius of the spherical tips, in --units (default 5)")
    q.add_argument("--units", default="mm", help="length unit of the part file and of "
                   "lengths given here: mm, cm, m or in (default mm)")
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
    q.add_argument("--objective", choices=["frequency", "scaled"], default="frequency",
                   help="lowest natural frequency (default) or λ_min of the scaled K̄")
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
    q.add_argument("--candidates", type=int, default=1500, help="candidate points sampled")
    q.add_argument("--restarts", type=int, default=4, help="multistart restarts")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--time-limit", type=_positive, default=30.0, metavar="SECONDS",
                   help="wall-clock limit of the whole command; the search stops in time and "
                   "returns the best plan so far (default 30)")
    q.add_argument("--max-faces", type=int, default=5_000_000, metavar="N",
                   help="refuse meshes with more faces, before loading them whole where the "
                   "format allows (default 5,000,000)")
    q.add_argument("--force", action="store_true",
                   help="overwrite a plan of another part in --out")
    q.add_argument("--quiet", action="store_true", help="no progress bar or summary")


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
    a.set_defaults(func=cmd_analyze)

    q = sub.add_parser("plan", help="plan contacts and preloads on a part (STL/OBJ/PLY)")
    q.add_argument("part", help="part mesh file (STL, OBJ or PLY)")
    _add_plan_options(q)
    q.set_defaults(func=cmd_plan)

    b = sub.add_parser("plan-batch", help="plan every part of a library, on Dask (exit 1 if "
                       "some part failed)")
    b.add_argument("paths", nargs="+", metavar="PATH",
                   help="part files, or folders searched for STL/OBJ/PLY")
    _add_plan_options(b, out_help="output folder: OUT/<part>/plan.json, OUT/summary.csv")
    ex = b.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local worker processes (default: the cores; 1: in-process, no Dask)")
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on an existing Dask cluster, e.g. tcp://host:8786")
    b.set_defaults(func=cmd_plan_batch)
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


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed a one-line usage error
        return int(exc.code or 0)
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


if __name__ == "__main__":
    sys.exit(main())
