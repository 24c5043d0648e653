"""The ``hertzfix`` command line: ``analyze``, ``plan``, ``plan-batch``.

Every error a user can cause ends in one line on stderr and exit status 2, never a traceback;
outputs are written atomically and inputs are never modified.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import HertzfixError

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2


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
    header = (f"  {'#':>2} {'force N':>10} {'overlap µm':>10} {'f′ N/µm':>9} {'a mm':>8} "
              f"{'b mm':>8} {'e':>6} {'p_max MPa':>10} {'τ/σa':>6} {'a/r2':>7}  type")
    lines.append(header)
    for i, c in enumerate(a.contacts):
        flag = "" if c.hertz_valid else "  (Hertz not valid: contact too large)"
        ratio = f"{c.stress_ratio:6.3f}" if np.isfinite(c.stress_ratio) else "   n/a"
        lines.append(
            f"  {i:>2} {c.force:10.4g} {c.overlap * 1e6:10.4g} {c.stiffness * 1e-6:9.4g} "
            f"{c.semi_axes[0] * 1e3:8.4g} {c.semi_axes[1] * 1e3:8.4g} {c.eccentricity:6.3f} "
            f"{c.p_max * 1e-6:10.4g} {ratio} {c.a_over_r_rel2:7.3g}  {c.contact_type}{flag}")
    return "\n".join(lines)


def cmd_analyze(args) -> int:
    from .grasp import analyze
    from .io import analysis_to_dict, load_grasp, write_json_atomic

    grasp = load_grasp(args.grasp, require_preload=args.preload is None)
    preload_note = None
    extra = {}
    try:
        if args.preload is not None:
            from .preload_cli import choose_preload

            grasp, preload_note, extra = choose_preload(grasp, args)
        analysis = analyze(grasp, length=args.length)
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
    a.add_argument("--stress-fraction", type=float, default=None, metavar="G",
                   help="largest shear stress at most G times the allowable (0 < G <= 1)")
    a.add_argument("--total-force", type=float, default=None, metavar="F",
                   help="total clamping budget Σ f_i <= F, in N")
    a.set_defaults(func=cmd_analyze)
    return p




def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed a one-line usage error
        return int(exc.code or 0)
    try:
        return args.func(args)
    except HertzfixError as exc:
        print(f"hertzfix: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("hertzfix: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
