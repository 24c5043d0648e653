"""The options that several subcommands share (plan settings, stress, STEP, the cache) and
their argument types; a bad value is one clear error naming the option.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import warnings

import numpy as np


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


def _tip_radii(text):
    """--tip-radius: one positive number or a comma-separated list of them (issue 30: each
    contact takes any listed radius that fits its surface); a tuple, in the order given."""
    items = [t.strip() for t in str(text).split(",")]
    vals = []
    for t in items:
        try:
            v = float(t)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number or a comma-separated "
                                             f"list of them, got {text!r} ({t!r} is not a "
                                             "number)") from None
        if not (v > 0 and np.isfinite(v)):
            raise argparse.ArgumentTypeError(f"expected positive radii, got {text!r} ({t!r} is "
                                             "not positive)")
        vals.append(v)
    return tuple(vals)


def _objective(text):
    """--objective: frequency, scaled, epsilon, or deflection:NAME (a named point of --loads)."""
    if text in ("frequency", "scaled", "epsilon"):
        return text
    if text.startswith("deflection:") and len(text) > len("deflection:"):
        return text
    raise argparse.ArgumentTypeError(f"expected frequency, scaled, epsilon or deflection:NAME, got "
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
        from hertzfix.mechanics.loads import load_loads_dict

        loads = load_loads_dict(args.loads)
        if point is not None and point not in loads.get("points", {}):
            names = ", ".join(loads.get("points", {})) or "none"
            raise InvalidInput(f"--objective deflection:{point}: {args.loads} has no point "
                               f"'{point}' (points: {names})")
    return objective, loads, point


def _contacts(text):
    """--contacts: an integer >= 2, refused at parsing with the message PlanSettings gives."""
    from hertzfix.planners.problem import contacts_problem

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    why = contacts_problem(n)
    if why:
        raise argparse.ArgumentTypeError(why)
    return n


def _unit_fraction(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], got {text!r}")
    return v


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
    from hertzfix.geometry.part import UNITS
    from hertzfix.materials import parse_material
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
    from hertzfix.app.preload_cli import refuse_stress_fraction

    refuse_stress_fraction(args)
    if parse_material(args.tip_material).name == "steel":
        _warn_structural_tips()
    objective, loads, point = _load_settings(args)
    # [issue 30] one radius as before; several: each contact takes one that fits, tip_radius the
    # largest (docs/theory.md §25)
    given = args.tip_radius if isinstance(args.tip_radius, tuple) else (args.tip_radius,)
    radii = sorted({float(r) for r in given})
    return PlanSettings(
        loads=loads, load_margin=args.load_margin, deflection_point=point,
        contacts=args.contacts, tip_radius=radii[-1] * u,
        tip_radii=tuple(r * u for r in radii) if len(radii) > 1 else (),
        tip_material=parse_material(args.tip_material),
        part_material=parse_material(args.part_material), objective=objective,
        length=None if args.length is None else args.length * u,
        safety_factor=args.safety_factor, criterion=args.criterion,
        total_force=args.total_force, candidates=args.candidates,
        keep_out_normals=tuple(normals), keep_out_boxes=tuple(boxes), planner=args.planner,
        model=args.model, faces=faces, keep_out_faces=keep_out_faces,
        seed=args.seed, restarts=args.restarts, time_limit=args.time_limit, jobs=args.jobs,
        friction=float(getattr(args, "friction", 0.0) or 0.0),
        torsion=bool(getattr(args, "torsion", False)),
        friction_use=float(getattr(args, "friction_use", 0.5)),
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


def checked_output(args):
    """The part file's path and sha256 for ``plan`` (and its fixture form), after the --out
    checks: an unreadable part refused naming the file, another part's plan in --out refused
    without --force (:func:`_check_out_dir`), and a plan folder that would lose files refused
    (app.plan_files.check_plan_folder). Returns (Path, hex sha256)."""
    import hashlib
    from pathlib import Path

    from hertzfix.app.plan_files import check_plan_folder
    from hertzfix.errors import InvalidPart

    path = Path(args.part)
    try:
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read: {exc.strerror or exc}") from None
    _check_out_dir(args.out, sha, args.force)
    check_plan_folder(args.out)
    return path, sha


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
    q.add_argument("--contacts", type=_contacts, default=7,
                   help="number of contacts (default 7, the fewest frictionless ones that hold "
                   "a part to first order; 2 or more: fewer are held through curvature (concave "
                   "features) or --friction, and refused naming the free motion where they "
                   "cannot hold it)")
    q.add_argument("--friction", type=_nonnegative, default=0.0, metavar="MU",
                   help="Coulomb friction coefficient μ of every contact (default 0: "
                   "frictionless); the search, the preload and the verification then use "
                   "Mindlin's no-slip tangential springs and friction cones")
    q.add_argument("--torsion", action="store_true",
                   help="with --friction: soft-finger contacts that also resist spin about "
                   "their normal (torsional springs; a two-finger grasp needs them)")
    q.add_argument("--friction-use", type=_unit_fraction, default=0.5, metavar="F",
                   help="with --friction, preload tangential forces stay within F of the "
                   "friction limit μN (default 0.5), or all of it where the grasp needs it")
    q.add_argument("--tip-radius", type=_tip_radii, default=(5.0,), metavar="R[,R...]",
                   help="radius of the spherical tips, in --units (default 5); a list (e.g. "
                   "4,5.7,10): each contact takes any listed radius that fits its surface")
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
                   metavar="frequency|scaled|epsilon|deflection:NAME",
                   help="lowest natural frequency (default), λ_min of the scaled K̄, the "
                   "Ferrari–Canny ε of the contact wrenches (grasp quality: the largest load "
                   "resisted per N of total normal force), or the worst displacement of the "
                   "named point NAME of --loads over the cases")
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
                   "it and returns the best plan so far; when the part is still being prepared "
                   "when only the least search and the checks would still fit, plan ends there "
                   "without a plan (exit status 3) and its preparation goes on into the cache "
                   "(the next plan of the part reads it; with one core, a STEP part or in "
                   "plan-batch, the search gets 0.2 s and a warning says by how much it ran "
                   "over); "
                   "pictures (and plan.html) not written 3 %% past the limit come into --out "
                   "just after the command ends, from a process of their own, and a note says "
                   "so; the "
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
