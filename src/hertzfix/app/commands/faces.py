"""``hertzfix faces PART.step``: the faces of a STEP part — index, surface type, area, radii,
normal or axis — for ``plan --faces``/``--avoid-faces``.
"""

from __future__ import annotations

import sys

import numpy as np

from hertzfix.app.commands.options import _add_step_options


def _load_step_part(args):
    """[issue 13] Load the STEP file of ``plan``/``faces`` (one-line hint if OCP is missing)."""
    from hertzfix.geometry.step import load_step, require_ocp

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


def add_parser(sub) -> None:
    """Add the subcommand's parser to ``sub`` (argparse subparsers); it runs
    :func:`cmd_faces`."""
    f = sub.add_parser("faces", help="list the faces of a STEP part: index, surface type, "
                       "area, radii, normal or axis")
    f.add_argument("part", help="STEP file (.step/.stp)")
    _add_step_options(f)
    f.add_argument("--json", metavar="OUT", default=None, help="also write the list as JSON "
                   "('-': only JSON on stdout)")
    f.set_defaults(func=cmd_faces, units="mm")
