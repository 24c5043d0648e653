"""``hertzfix plan PART --locators 6 --clamps 2 --loads L``: plan a fixture (issue 29,
docs/theory.md §26): 3-2-1 rest buttons, the clamps opposing them and their least clamping
forces, verified by the nonlinear load analysis; and write its folder (plan.json with the
``fixture`` block, plan.png, plan.html).

Its options join ``plan``'s (:func:`add_fixture_options`); ``plan`` hands over to
:func:`cmd_fixture` when --locators or --clamps is given. Of ``plan``'s options it uses --out,
--loads, --load-margin, --friction (default 0.3 here: :data:`UNSET_FRICTION` marks it not
given), --units, --part-material, --candidates (default 4000 here), --seed, --safety-factor,
--criterion, --edge-margin, --force, --quiet and --no-html; the search's options (--contacts,
--tip-radius, --planner, --time-limit, ...) do not apply.
"""

from __future__ import annotations

import argparse

__all__ = ["add_fixture_options", "wants_fixture", "cmd_fixture", "UNSET_FRICTION",
           "UNSET_CANDIDATES"]


class _Unset(float):
    """A float default that tells 'not given' apart (it equals its value everywhere else)."""


class _UnsetInt(int):
    """An int default that tells 'not given' apart."""


#: --friction's default on ``plan``: 0.0 (frictionless) for a contact plan; a fixture takes
#: hertzfix.planners.fixture.DEFAULT_FRICTION when --friction is not given.
UNSET_FRICTION = _Unset(0.0)
#: --candidates' default on ``plan`` (1500); a fixture samples FixtureSettings.candidates.
UNSET_CANDIDATES = _UnsetInt(1500)


def _count(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def add_fixture_options(q) -> None:
    """Add --locators, --clamps, --locator-element and --clamp-element to ``plan``'s parser."""
    q.add_argument("--locators", type=_count, default=None, metavar="N",
                   help="plan a fixture: N locators (6: 3-2-1 flat rest buttons on three "
                   "mutually perpendicular planar faces), with --clamps and --loads; the "
                   "fixture's friction defaults to 0.3")
    q.add_argument("--clamps", type=_count, default=None, metavar="K",
                   help="with a fixture: K clamps (default 2: opposite the primary and the "
                   "secondary locators; 1: the primary only; 3: the tertiary too)")
    q.add_argument("--locator-element", default=None, metavar="NAME",
                   help="with a fixture: this catalogue rest button for every locator (default: "
                   "the smallest flat one >= 10 mm that verifies)")
    q.add_argument("--clamp-element", default=None, metavar="NAME",
                   help="with a fixture: this catalogue clamp for every clamp (default: each "
                   "clamp the one of least maximum force that gives its force)")
    q.set_defaults(friction=UNSET_FRICTION, candidates=UNSET_CANDIDATES)


def wants_fixture(args) -> bool:
    """True when ``plan`` was asked for a fixture (--locators or --clamps)."""
    return getattr(args, "locators", None) is not None or getattr(args, "clamps", None) is not None


def fixture_settings(args):
    """FixtureSettings from the ``plan`` options (one error line naming the option)."""
    from hertzfix.errors import InvalidInput
    from hertzfix.geometry.part import UNITS
    from hertzfix.materials import parse_material
    from hertzfix.planners.fixture import DEFAULT_FRICTION, FixtureSettings

    if not args.loads:
        raise InvalidInput("--locators/--clamps: a fixture is planned for its loads: give "
                           "--loads L (hertzfix.loads/1)")
    if args.units not in UNITS:
        raise InvalidInput(f"--units must be one of {', '.join(UNITS)}, got {args.units!r}")
    mu = DEFAULT_FRICTION if isinstance(args.friction, _Unset) else float(args.friction)
    cands = 4000 if isinstance(args.candidates, _UnsetInt) else int(args.candidates)
    if cands < 100:
        raise InvalidInput(f"--candidates {cands}: a fixture needs at least 100 sampled points")
    edge = 0.001 if getattr(args, "edge_margin", None) is None else \
        float(args.edge_margin) * UNITS[args.units]
    try:
        material = parse_material(args.part_material)
    except Exception as exc:   # noqa: BLE001 - parse_material raises InvalidMaterial
        raise InvalidInput(f"--part-material: {exc}") from None
    for name in ("locator_element", "clamp_element"):
        value = getattr(args, name, None)
        if value is not None:
            from hertzfix.mechanics.catalogue import element

            e = element(value)
            want = "rest_button" if name == "locator_element" else "clamp"
            if e.kind != want:
                raise InvalidInput(f"--{name.replace('_', '-')} {value}: a {e.kind}, not a "
                                   f"{want.replace('_', ' ')}")
            if name == "locator_element" and e.face != "flat":
                raise InvalidInput(f"--locator-element {value}: the planner seats the part on "
                                   "planar faces: give a flat rest button")
    return FixtureSettings(part_material=material,
                           locators=6 if args.locators is None else args.locators,
                           clamps=2 if args.clamps is None else args.clamps, friction=mu,
                           load_margin=float(args.load_margin), candidates=cands,
                           seed=int(args.seed), edge_margin=edge,
                           criterion=args.criterion, safety_factor=float(args.safety_factor),
                           locator_element=args.locator_element,
                           clamp_element=args.clamp_element)


def cmd_fixture(args) -> int:
    """Plan the fixture, write its folder and print the summary."""
    import time
    from pathlib import Path

    from hertzfix.app.commands.options import checked_output
    from hertzfix.app.fixture_files import write_fixture_plan
    from hertzfix.geometry.part import load_part
    from hertzfix.mechanics.loads import load_loads
    from hertzfix.planners.fixture import plan_fixture

    t0 = time.perf_counter()
    settings = fixture_settings(args)
    path, sha = checked_output(args)
    loads = load_loads(args.loads)
    part = load_part(path, args.units, max_faces=args.max_faces)
    say = None if args.quiet else (lambda m: print(f"  .. {m}", flush=True))
    plan = plan_fixture(part, loads, settings, progress=say)
    plan.timings["command"] = time.perf_counter() - t0
    write_fixture_plan(plan, args.out, loads_file=args.loads, render=not args.no_html)
    if not args.quiet:
        for line in summary_lines(plan):
            print(line)
        print(f"  wrote {Path(args.out) / 'plan.json'}"
              + ("" if args.no_html else ", plan.png, plan.html"))
    return 0


def summary_lines(plan) -> list:
    """The summary of a fixture plan: faces, the bill of materials, each case's check."""
    from hertzfix.planners.fixture import fixture_to_dict

    d = fixture_to_dict(plan)
    f = d["faces"]
    lines = [f"planned a 3-2-1 fixture on {plan.part.path}: primary face {f['primary']}, "
             f"secondary {f['secondary']}, tertiary {f['tertiary']}; μ {d['friction']:g}, "
             f"load margin {d['load_margin']:g}"]
    for r in d["bill_of_materials"]:
        pos = ", ".join(f"{x * 1e3:.1f}" for x in r["position"])
        app = ", ".join(f"{x:+.3g}" for x in r["approach"])
        tail = (f"; set {r['clamp_force']:.4g} N (max {r['max_force']:.4g} N, {r['actuation']})"
                if r["role"] == "clamp" else f"; {r['normal_force']:.4g} N preload")
        lines.append(f"  {r['contact']}: {r['role']:7} {r['element']:28} face {r['face']:>3} at "
                     f"({pos}) mm, approach ({app}){tail}")
    lines.append(f"  total clamping force {d['total_clamp_force']:.4g} N (least with a "
                 f"{d['reserve_floor_n']:.3g} N reserve per locator); rigid locating error "
                 f"{d['locating_rss_rigid_m'] * 1e6:.3g} µm per µm at the tool points")
    for c in d["verification"]["cases"]:
        def fm(x):
            return "never" if x is None else f"{x:.3g}×"
        defl = "; ".join(f"|u_{k}| {v * 1e6:.4g} µm" for k, v in c["deflection_m"].items()
                         if v is not None)
        lines.append(f"  load '{c['name']}': {'holds' if c['holds'] else 'DOES NOT HOLD'}; "
                     f"lift-off {fm(c['lift_off_multiplier'])}, stress "
                     f"{fm(c['stress_multiplier'])}, sliding {fm(c['slip_multiplier'])}"
                     + (f"; {defl}" if defl else ""))
    lines.append("  verified: the grasp as written to plan.json, nonlinear load analysis at 1× "
                 "(every multiplier >= the margin)")
    return lines
