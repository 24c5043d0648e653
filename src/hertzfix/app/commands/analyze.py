"""``hertzfix analyze GRASP``: the stiffness matrix and diagnostics of a grasp file, its
loads and locating errors (docs/theory.md §2–11).
"""

from __future__ import annotations

import os
import sys

import numpy as np

from hertzfix.app.commands.options import (
    _add_stress_options,
    _nonnegative,
    _unit_fraction,
    _warn_structural_tips,
)
from hertzfix.errors import HertzfixError


def _fmt_vec(v, spec="{:+.4g}"):
    return "[" + ", ".join(spec.format(x) for x in v) + "]"


def format_summary(grasp, analysis, preload=None, epsilon=None) -> str:
    """A readable summary of an analysis (eigenvalues, frequencies, the Ferrari–Canny ε when
    given, a table per contact)."""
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
    if epsilon is not None:
        lines.append(epsilon_line(grasp, epsilon))
    lines.append(f"  second-order size      max ‖Ψ̄_i‖ = {a.psi_bar_norm:.3g}; destabilizing "
                 f"part λ_min = {a.destabilizing_lambda:.3g} (scaled)")
    if preload is not None:
        lines.append(f"  preload                {preload}")
    lines.append("")
    if a.contacts:
        c0 = a.contacts[0]
        lines.append(f"  stress ratio           p_max over first yield of the weaker body / "
                     f"{c0.safety_factor:g} ({c0.criterion}); 1 = at the limit")
    roles = any(c.role == "clamp" for c in a.contacts)     # the role column with clamps only
    header = (f"  {'#':>2} {'force N':>10} {'overlap µm':>10} {'f′ N/µm':>9} {'a mm':>8} "
              f"{'b mm':>8} {'e':>6} {'p_max MPa':>10} {'ratio':>6} {'body':>6} "
              f"{'F_lim N':>9} {'a/r':>7}  " + (f"{'role':<13} " if roles else "") + "type")
    lines.append(header)
    for i, c in enumerate(a.contacts):
        flag = "" if c.hertz_valid else "  (Hertz not valid: contact too large)"
        if c.stress_ratio > 1 + 1e-6:     # solver accuracy of the preload programs ~1e-8
            flag += "  (beyond the stress limit)"
        ratio = f"{c.stress_ratio:6.3f}" if np.isfinite(c.stress_ratio) else "   n/a"
        flim = f"{c.force_limit:9.4g}" if np.isfinite(c.force_limit) else "      n/a"
        kind = c.contact_type + (" line" if c.law == "line" else "")
        if np.isfinite(c.p_max):
            pmax = f"{c.p_max * 1e-6:10.4g}"
        elif c.law == "flat":             # a sharp rim (no edge_radius): no peak, no limit
            pmax = f"{'singular':>10}"
            flag += "  (sharp rim: no stress limit)"
        else:
            pmax = f"{'n/a':>10}"
        role = f"{_role(c):<13} " if roles else ""
        lines.append(
            f"  {i:>2} {c.force:10.4g} {c.overlap * 1e6:10.4g} {c.stiffness * 1e-6:9.4g} "
            f"{c.semi_axes[0] * 1e3:8.4g} {c.semi_axes[1] * 1e3:8.4g} {c.eccentricity:6.3f} "
            f"{pmax} {ratio} {c.governing or 'n/a':>6} {flim} "
            f"{c.a_over_r:7.3g}  {role}{kind}{flag}")
    if roles:
        lines.append("  clamps: " + "; ".join(
            f"{i} pushes {c.force:.4g} N " + (
                "(locked after clamping: a locator)" if c.locked else
                f"(on a {c.actuator_stiffness:.4g} N/m actuator)" if c.actuator_stiffness > 0
                else "(ideal: constant force)")
            for i, c in enumerate(a.contacts) if c.role == "clamp"))
    if any(c.friction > 0 for c in a.contacts):
        lines.extend(_friction_table(a.contacts))
    return "\n".join(lines)


def _role(c) -> str:
    """The role column of :func:`format_summary` (docs/theory.md §21)."""
    if c.role != "clamp":
        return "locator"
    return "clamp locked" if c.locked else "clamp+spring" if c.actuator_stiffness > 0 \
        else "clamp"


def epsilon_line(grasp, e) -> str:
    """The summary's line of the Ferrari–Canny ε (docs/theory.md §20)."""
    cones = (f"cones with {e.edges} edges" if np.any(np.asarray(grasp.friction) > 0)
             else "frictionless contacts")
    return (f"  Ferrari–Canny ε = {e.eps:.3g} ({cones}, torques over ℓ = {e.length * 1e3:.4g} mm;"
            f" force closure: {'yes' if e.force_closure else 'no'})")


def _friction_table(contacts) -> list[str]:
    """The friction rows of :func:`format_summary` (docs/theory.md §17)."""
    lines = ["", "  friction (Mindlin no-slip springs along the contact ellipse's axes; ratio "
             "|T|/(μN), > 1 slides)",
             f"  {'#':>2} {'μ':>5} {'k1 N/µm':>9} {'k2 N/µm':>9} {'kθ N·m/rad':>11} "
             f"{'|T| N':>9} {'ratio':>6}"]
    for i, c in enumerate(contacts):
        if c.friction <= 0:
            lines.append(f"  {i:>2} {0:5.3g}  (frictionless)")
            continue
        kt = "          —" if c.torsional_stiffness is None else \
            f"{c.torsional_stiffness:11.4g}"
        ratio = c.friction_ratio
        flag = "  (slides: beyond the friction cone)" if ratio > 1 else ""
        lines.append(f"  {i:>2} {c.friction:5.3g} {c.tangential_stiffness[0] * 1e-6:9.4g} "
                     f"{c.tangential_stiffness[1] * 1e-6:9.4g} {kt} "
                     f"{np.linalg.norm(c.tangential_force):9.4g} {ratio:6.3f}{flag}")
    return lines


def _um(v):
    return "        —" if v is None else _fmt_vec(np.asarray(v) * 1e6, "{:+9.4f}")


def _mult(x):
    return "— (not below 1e3)" if x is None else f"{x:.4g}×"


def format_loads(results, locating) -> str:
    """The per-case tables of ``analyze --loads`` (displacements in µm) and the locating
    errors (docs/theory.md §11; with friction the slip multipliers and tangential forces, §19)."""
    lines = []
    for r in results:
        state = ("holds" if r.holds else "DOES NOT HOLD"
                 if r.held else "NOT HELD (the grasp does not hold the part)")
        lines.append(f"load case '{r.name}': {state}; wrench {_fmt_vec(r.wrench, '{:+.4g}')} "
                     "(N, N·m)")
        if r.held:
            lines.append(f"  lift-off at {_mult(r.lift_off_multiplier)} the load; stress limit "
                         f"at {_mult(r.stress_multiplier)}")
            if r.friction:
                lines.append(f"  friction: the part slides at {_mult(r.slip_multiplier)} the load;"
                             f" first full slip at {_mult(r.first_slip_multiplier)}")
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
            if r.friction and r.tangential_forces is not None:
                slipping = ", ".join(map(str, r.slipping)) or "none"
                tn = np.linalg.norm(r.tangential_forces, axis=1)
                lines.append(f"  tangential forces |T| N {_fmt_vec(tn, '{:.4g}')}; in full slip: "
                             f"{slipping}")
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
    from hertzfix.mechanics.formats import analysis_to_dict, load_grasp
    from hertzfix.mechanics.grasp import analyze

    clamp_plan = clamp_holding = None
    if getattr(args, "clamp_forces", None) in ("minimal", "holding"):
        grasp, clamp_plan, clamp_holding = _minimal_clamp_forces(args)
    else:
        grasp = load_grasp(args.grasp, require_preload=args.preload is None,
                           friction=getattr(args, "friction", None))
    if any(f.material.name == "steel" for f in grasp.fingers):
        _warn_structural_tips()
    preload_note = None
    extra = {}
    try:
        if args.preload is not None:
            from hertzfix.app.preload_cli import choose_preload

            grasp, preload_note, extra = choose_preload(grasp, args)
        else:
            from hertzfix.app.preload_cli import refuse_stress_fraction

            refuse_stress_fraction(args)
        analysis = analyze(grasp, length=args.length, criterion=args.criterion,
                           safety_factor=args.safety_factor)
    except HertzfixError as exc:   # name the file in errors found past loading
        exc.args = (f"{args.grasp}: {exc}",) + exc.args[1:]
        raise
    from hertzfix.mechanics.epsilon import grasp_epsilon

    eps = grasp_epsilon(grasp, analysis)
    out = analysis_to_dict(analysis, epsilon=eps)
    out.update(extra)
    from hertzfix.mechanics.locating import locating_report, locating_to_dict

    results, points = None, {}
    if args.loads:
        from hertzfix.mechanics.loads import (
            analyze_loads,
            contact_force_limits,
            load_loads,
            loads_to_dict,
        )

        loads = load_loads(args.loads)
        points = loads.points
        try:
            if clamp_holding is not None:    # the last nonlinear check of the same grasp
                results = clamp_holding[1]
            else:
                results = analyze_loads(grasp, analysis, loads,
                                        contact_force_limits(grasp, args.criterion,
                                                             args.safety_factor))
        except HertzfixError as exc:
            exc.args = (f"{args.loads}: {exc}",) + exc.args[1:]
            raise
        out["loads"] = loads_to_dict(results)
        if clamp_plan is not None:
            from hertzfix.mechanics.preload.clamps import case_checks, clamp_forces_to_dict

            clamp_checks = case_checks(results, clamp_plan.margin)
            out["clamp_forces"] = clamp_forces_to_dict(
                clamp_plan, clamp_checks, None if clamp_holding is None else clamp_holding[0])
    locating = locating_report(grasp, analysis, points)
    out["locating"] = locating_to_dict(locating)
    if args.json == "-":
        sys.stdout.write(dumps_strict(out, what="stdout") + "\n")
    else:
        print(format_summary(grasp, analysis, preload_note, eps))
        print()
        print(format_loads(results or [], locating))
        if clamp_plan is not None:
            print()
            print(format_clamp_forces(clamp_plan, clamp_checks,
                                      None if clamp_holding is None else clamp_holding[0]))
        if args.json:
            write_json_atomic(args.json, out)
            print(f"\nwrote {args.json}")
    if args.html:
        _write_analysis_page(args.html, args.grasp, grasp, out)
        if args.json != "-":
            print(f"wrote {args.html}")
    return 0


def _grasp_json(path):
    """The ``hertzfix.grasp/1`` object of a grasp or plan file, unvalidated (one error line
    naming the file when it cannot be read)."""
    import json
    from pathlib import Path

    from hertzfix.errors import InvalidGrasp

    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidGrasp(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidGrasp(f"{p}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InvalidGrasp(f"{p}: not valid JSON: {exc}") from None
    if isinstance(data, dict) and data.get("format") == "hertzfix.plan/1":
        data = data.get("grasp")
    if not isinstance(data, dict) or not isinstance(data.get("contacts"), list):
        raise InvalidGrasp(f"{p}: not a grasp (a JSON object with a 'contacts' list)")
    return data


def _minimal_clamp_forces(args):
    """``analyze --clamp-forces minimal|holding``: the grasp preloaded with the least clamp
    forces that hold every case of ``--loads`` at ``--load-margin`` in the linear statics
    (docs/theory.md §22), the
    :class:`~hertzfix.mechanics.preload.clamps.ClampForces`, and for ``holding`` (else None)
    ``(HoldingForces, results)``: those forces scaled until the nonlinear load analysis holds
    every case, with its last results. The file's preload forces are not used (a clamp's force
    may be left out); catalogue clamps bring their maximum force."""
    from hertzfix.errors import InvalidInput
    from hertzfix.mechanics.catalogue import element_max_force, resolve_contact
    from hertzfix.mechanics.formats import grasp_from_dict
    from hertzfix.mechanics.loads import contact_force_limits, load_loads
    from hertzfix.mechanics.preload.clamps import clamp_forces_for_loads, holding_clamp_forces

    if not args.loads:
        raise InvalidInput(f"--clamp-forces {args.clamp_forces} needs --loads (the cases the "
                           "clamps must hold)")
    if args.preload is not None:
        raise InvalidInput(f"--clamp-forces {args.clamp_forces} chooses the preload itself: "
                           "leave out --preload")
    data = dict(_grasp_json(args.grasp))
    contacts = []
    try:
        for i, c in enumerate(data["contacts"]):
            c = resolve_contact(c, f"contact {i}")
            if isinstance(c, dict):
                c = {k: v for k, v in c.items() if k not in ("force", "overlap")}
                if c.get("role") == "clamp":
                    c["force"] = 1.0         # a placeholder: the program sets it
            contacts.append(c)
        max_force = [element_max_force(c) for c in data["contacts"]]
        data["contacts"] = contacts
        grasp = grasp_from_dict(data, require_preload=False,
                                friction=getattr(args, "friction", None))
    except HertzfixError as exc:
        exc.args = (f"{args.grasp}: {exc}",) + exc.args[1:]
        raise
    loads = load_loads(args.loads)
    try:
        f_limit = contact_force_limits(grasp, args.criterion, args.safety_factor)
        plan = clamp_forces_for_loads(grasp, loads, margin=args.load_margin, f_limit=f_limit,
                                      max_force=max_force, length=args.length,
                                      statics=getattr(args, "clamp_statics", "elastic"))
        if args.clamp_forces == "holding":
            holding, held, _, results = holding_clamp_forces(
                grasp, plan, loads, f_limit, max_force, length=args.length,
                criterion=args.criterion, safety_factor=args.safety_factor)
            return held, plan, (holding, results)
    except HertzfixError as exc:
        exc.args = (f"{args.grasp}: {exc}",) + exc.args[1:]
        raise
    return grasp.with_forces(plan.preload, plan.preload_tangential), plan, None


def format_clamp_forces(plan, checks, holding=None) -> str:
    """The summary of ``--clamp-forces minimal|holding``: each clamp's force to set, what binds
    each case, and the nonlinear check at 1× (docs/theory.md §22)."""
    from hertzfix.mechanics.preload.clamps import shortfall

    how = (f"elastic statics at the preload: the contacts' springs share the load, "
           f"{plan.spring_rounds} programs" if plan.statics == "elastic" else "rigid statics")
    lines = [f"clamp forces: the least total that holds every case at {plan.margin:g}× its load "
             f"({how}; friction cones, locators >= {plan.floor:g} N, stress limits, clamp "
             "maxima)"]
    if plan.statics == "elastic" and plan.rigid_forces is not None:
        lines.append(f"  (the rigid statics, every cone filling at once, would set "
                     f"{float(np.sum(plan.rigid_forces)):.5g} N in total)")
    if holding is not None:
        lines.append(f"  scaled {holding.scale:.4g}× until the nonlinear analysis holds every "
                     f"case ({holding.rounds} checks)" + (f": {holding.note}" if holding.note
                                                          else ""))
    forces = plan.forces if holding is None else holding.forces
    for i, f, f0, at in zip(plan.clamps, forces, plan.forces, plan.at_max, strict=True):
        lines.append(f"  contact {int(i):>2}: set {f:.5g} N"
                     + (f" ({plan.statics} statics {f0:.5g} N)" if holding is not None
                        else "")
                     + ("  (at its maximum)" if at else ""))
    lines.append(f"  total {float(np.sum(forces)):.5g} N")
    for name, binding, c in zip(plan.case_names, plan.binding, checks, strict=True):
        what = ", ".join(f"{b['constraint'].replace('_', '-')} at {b['contact']}"
                         for b in binding) or "nothing (another case sets the forces)"
        least = "—" if c["least_multiplier"] is None else f"{c['least_multiplier']:.4g}×"
        lines.append(f"  case '{name}': bound by {what}; nonlinear solve: "
                     f"{'holds' if c['holds'] else 'DOES NOT HOLD'}, first event at {least} "
                     f"({'verified' if c['verified'] else 'NOT verified'} against "
                     f"{plan.margin:g}×)")
    need = max((shortfall(c, plan.margin) for c in checks), default=1.0)
    if holding is None and need > 1:
        why = ("the rigid statics ignores how the contacts' compliance shares the load"
               if plan.statics == "rigid" else "the elastic statics is linear at the preload")
        lines.append(f"  the nonlinear analysis needs about {need:.3g}× these forces ({why}): "
                     "--clamp-forces holding scales them until it holds")
    return "\n".join(lines)


def _write_analysis_page(path, grasp_file, grasp, analysis_dict):
    """``analyze --html``: the page of a grasp and its analysis; when the grasp file is a plan,
    its part (if the file is found unchanged) and its plan facts come along."""
    from hertzfix.app.html import plan_mesh, write_page
    from hertzfix.mechanics.formats import grasp_to_dict

    page = {"grasp": grasp_to_dict(grasp), "analysis": analysis_dict,
            "title": os.path.basename(grasp_file)}
    mesh, part_info, notes = plan_mesh(grasp_file)
    if part_info is not None:
        page["part"] = part_info
    page["notes"] = notes
    write_page(path, page, mesh)


def _positive_margin(text):
    """--load-margin M: a finite number > 0."""
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def add_parser(sub) -> None:
    """Add the subcommand's parser to ``sub`` (argparse subparsers); it runs
    :func:`cmd_analyze`."""
    a = sub.add_parser("analyze", help="stiffness matrix and diagnostics of a grasp file")
    a.add_argument("grasp", help="grasp file (hertzfix.grasp/1 JSON, SI units)")
    a.add_argument("--json", metavar="OUT", help="write hertzfix.analysis/1 JSON ('-': stdout)")
    a.add_argument("--length", type=float, default=None,
                   help="characteristic length ℓ in m for the scaled K̄ (default: radius of "
                   "gyration, or the contacts' RMS spread)")
    a.add_argument("--friction", type=_nonnegative, default=None, metavar="MU",
                   help="Coulomb friction coefficient μ >= 0 of every contact without its own "
                   "'friction' (default: those are frictionless); adds the Mindlin tangential "
                   "springs to K (docs/theory.md §17)")
    a.add_argument("--friction-use", type=_unit_fraction, default=0.5, metavar="F",
                   help="with friction, the stiffest preload keeps every tangential force within "
                   "F of its friction limit μN (default 0.5: under Cattaneo-Mindlin a contact "
                   "then keeps 79 %% of its no-slip tangential stiffness, and a margin of 2 "
                   "against slip; raised to what equilibrium needs when that is more)")
    a.add_argument("--preload", choices=["stiffest", "nearest"], default=None,
                   help="choose the contact forces: the stiffest preload or the nearest "
                   "equilibrium to the given forces")
    _add_stress_options(a)
    a.add_argument("--total-force", type=float, default=None, metavar="F",
                   help="total clamping budget Σ f_i <= F, in N")
    a.add_argument("--loads", metavar="LOADS", default=None,
                   help="load cases (hertzfix.loads/1 JSON): nonlinear equilibrium, lift-off "
                   "and stress multipliers, displacements at named points")
    a.add_argument("--clamp-forces", choices=["minimal", "holding"], default=None,
                   help="with --loads: set the clamps' forces to the least total that holds "
                   "every case at --load-margin times its load in the linear statics (no "
                   "sliding, no locator lifting off, stress limits, catalogue clamps' maxima; "
                   "docs/theory.md §22), checked by the nonlinear load analysis; 'holding': "
                   "then scaled until that analysis holds every case too. The file's preload "
                   "forces are not used")
    a.add_argument("--clamp-statics", choices=["elastic", "rigid"], default="elastic",
                   help="with --clamp-forces: 'elastic' (default) shares each case among the "
                   "contacts through their springs at the preload, as K does (docs/theory.md "
                   "Eq. 22.10-22.13); 'rigid' lets every friction cone fill at once (fewer "
                   "newtons, more often short in the nonlinear check)")
    a.add_argument("--load-margin", type=_positive_margin, default=1.0, metavar="M",
                   help="with --clamp-forces minimal: hold every case at M times its load "
                   "(default 1)")
    a.add_argument("--html", metavar="OUT", help="write the grasp and its analysis as an "
                   "interactive, self-contained page (with the part when GRASP is a plan whose "
                   "part file is found)")
    a.set_defaults(func=cmd_analyze)
