"""A fixture plan's folder (issue 29, docs/formats.md "fixture"): plan.json, plan.png, plan.html.

plan.json is a ``hertzfix.plan/1`` whose grasp holds the locators and clamps with their roles,
elements' fingers and the verified preload (``hertzfix analyze plan.json --loads L`` re-analyzes
it), its ``analysis`` (with ``loads`` and ``locating``) and the ``fixture`` block: the bill of
materials and the verification per case (:func:`hertzfix.planners.fixture.fixture_to_dict`).
plan.png shows locators (blue) and clamps (orange) apart with their forces; plan.html the role
of each contact. The folder is written as :mod:`hertzfix.app.plan_files` writes a plan's: into a
hidden temporary folder moved into place once every file is written, strict JSON, atomic.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["fixture_plan_dict", "write_fixture_plan", "FIXTURE_FILES"]

FIXTURE_FILES = ("plan.json", "plan.png", "plan.html")


def fixture_plan_dict(plan, loads_file=None) -> dict:
    """The ``hertzfix.plan/1`` object of a :class:`hertzfix.planners.fixture.FixturePlan`.

    Parameters
    ----------
    plan : FixturePlan
    loads_file : str, optional
        The loads file's path, recorded in ``fixture.loads_file``.

    Returns
    -------
    dict (JSON-ready, SI units)
    """
    from hertzfix.mechanics.formats import analysis_to_dict, grasp_to_dict
    from hertzfix.mechanics.loads import loads_to_dict
    from hertzfix.mechanics.locating import locating_to_dict
    from hertzfix.planners.fixture import fixture_to_dict

    g, part = plan.grasp, plan.part
    grasp = grasp_to_dict(g)
    for c, el, face, grp in zip(grasp["contacts"], plan.elements, plan.faces, plan.group,
                                strict=True):
        c["element"] = el
        c["face"] = int(face)
        c["surface"] = "plane"
        c["group"] = grp
    analysis = analysis_to_dict(plan.analysis)
    analysis["loads"] = loads_to_dict(plan.results)
    analysis["locating"] = locating_to_dict(plan.locating)
    mp = g.mass_properties
    s = plan.settings
    fixture = fixture_to_dict(plan)
    fixture["loads_file"] = None if loads_file is None else str(loads_file)
    return {
        "format": "hertzfix.plan/1",
        "grasp": grasp,
        "analysis": analysis,
        "fixture": fixture,
        "part": {"file": str(part.path), "sha256": part.sha256, "units": part.units,
                 "repairs": list(part.repairs), "faces": int(len(part.mesh.faces)),
                 "mass": None if mp is None else mp.mass,
                 "center_of_mass": None if mp is None else mp.center_of_mass.tolist()},
        "settings": {"planner": "fixture-3-2-1", "locators": s.locators, "clamps": s.clamps,
                     "friction": s.friction, "load_margin": s.load_margin,
                     "part_material": s.part_material.to_dict(), "candidates": s.candidates,
                     "seed": s.seed, "edge_margin": s.edge_margin,
                     "tool_clearance": s.tool_clearance, "criterion": s.criterion,
                     "safety_factor": s.safety_factor, "locator_element": s.locator_element,
                     "clamp_element": s.clamp_element, "statics": s.statics},
        "seed": s.seed,
        "timings": dict(plan.timings),
    }


def _labels(plan):
    out = []
    for i in range(plan.grasp.m):
        tag = "clamp" if plan.roles[i] == "clamp" else f"loc {plan.group[i][:3]}"
        out.append(f"{tag} f{plan.faces[i]}")
    return out


def _picture(plan, path):
    from hertzfix.app.render import PLAN_HALVES, compose_plan, draw_plan_half, plan_scene
    from hertzfix.files import write_bytes_atomic

    g, a = plan.grasp, plan.analysis
    fx = np.sum(plan.holding.forces)
    least = min((c["least_multiplier"] for c in plan.checks
                 if c["least_multiplier"] is not None), default=None)
    sub = (f"3-2-1: {sum(r == 'locator' for r in plan.roles)} locators (blue), "
           f"{sum(r == 'clamp' for r in plan.roles)} clamps (orange), clamping "
           f"{fx:.4g} N; μ {plan.settings.friction:g}; {len(plan.checks)} load cases held"
           + (f", least multiplier {least:.3g}×" if least is not None else ""))
    scene = plan_scene(part_mesh(plan), g.points, g.normals, g.forces,
                       title=f"{Path(str(plan.part.path)).name}: fixture", subtitle=sub,
                       stress_ratio=np.array([c.stress_ratio for c in a.contacts]),
                       units="mm", face_labels=_labels(plan), roles=list(plan.roles))
    png = compose_plan([draw_plan_half(scene, h) for h in PLAN_HALVES])
    write_bytes_atomic(path, png)


def part_mesh(plan):
    return plan.part.mesh


def write_fixture_plan(plan, out_dir, loads_file=None, render=True) -> dict:
    """Write the fixture plan's folder ``out_dir`` (module docstring); returns the plan dict.

    The folder is complete or untouched (a folder holding files hertzfix did not write is
    refused, InvalidInput naming --out).
    """
    from hertzfix.app.html import write_page
    from hertzfix.app.plan_files import _move_into_place, check_plan_folder
    from hertzfix.files import write_json_atomic

    out = check_plan_folder(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        data = fixture_plan_dict(plan, loads_file)
        write_json_atomic(tmp / "plan.json", data)
        if render:
            _picture(plan, tmp / "plan.png")
            write_page(tmp / "plan.html", data, plan.part.mesh)
        _move_into_place(tmp, out, "--out")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return data


class FixtureResult:
    """What ``hf.plan(part, locators=6, clamps=2, loads=...)`` returns: a verified fixture.

    Attributes
    ----------
    grasp : Grasp          the locators and clamps with the verified preload (SI, part frame).
    analysis : Analysis    its analysis.
    fixture : dict         plan.json's ``fixture`` block (bill of materials, verification).
    plan : FixturePlan     the planner's full result.
    """

    def __init__(self, plan, loads_file=None):
        self.plan = plan
        self.grasp = plan.grasp
        self.analysis = plan.analysis
        self._data = fixture_plan_dict(plan, loads_file)
        self._loads_file = loads_file
        self.fixture = self._data["fixture"]

    def to_dict(self) -> dict:
        """The ``hertzfix.plan/1`` object (a copy)."""
        import copy

        return copy.deepcopy(self._data)

    def save(self, folder, render: bool = True) -> Path:
        """Write FOLDER/plan.json (and plan.png, plan.html); returns the path of plan.json."""
        write_fixture_plan(self.plan, folder, self._loads_file, render)
        return Path(folder) / "plan.json"

    def __repr__(self) -> str:
        f = self.fixture
        return (f"FixtureResult({f['locators']} locators, {f['clamps']} clamps, clamping "
                f"{f['total_clamp_force']:.4g} N, verified={f['verification']['verified']})")


def plan_fixture_call(part, units="mm", part_material="aluminium-6061", seed=0, locators=6,
                      clamps=2, loads=None, friction=None, load_margin=1.0, **options):
    """``hf.plan(..., locators=6, clamps=2, loads=L)``: plan a fixture (docs/theory.md §26).

    Parameters
    ----------
    part : str, Path, trimesh.Trimesh or Part (in ``units``)
    loads : str, Path or dict      a ``hertzfix.loads/1`` file or object (SI), required.
    friction : float, optional     μ (default hertzfix.planners.fixture.DEFAULT_FRICTION).
    load_margin : float            M.
    **options                      other FixtureSettings fields (candidates, edge_margin in m,
                                   tool_clearance in m, criterion, safety_factor,
                                   locator_element, clamp_element).

    Returns
    -------
    FixtureResult
    """
    import dataclasses

    from hertzfix.errors import InvalidInput
    from hertzfix.geometry.part import Part, load_part, part_from_trimesh
    from hertzfix.materials import parse_material
    from hertzfix.mechanics.loads import load_loads, loads_from_dict
    from hertzfix.planners.fixture import DEFAULT_FRICTION, FixtureSettings, plan_fixture

    if loads is None:
        raise InvalidInput("plan(locators=..., clamps=...): a fixture is planned for its loads: "
                           "give loads= (a hertzfix.loads/1 file or dict)")
    names = {f.name for f in dataclasses.fields(FixtureSettings)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise TypeError(f"plan() with locators/clamps got unexpected option(s) "
                        f"{', '.join(map(repr, unknown))}; valid: {', '.join(sorted(names))}")
    L = loads_from_dict(loads) if isinstance(loads, dict) else load_loads(loads)
    settings = FixtureSettings(part_material=parse_material(part_material),
                               locators=6 if locators is None else int(locators),
                               clamps=2 if clamps is None else int(clamps),
                               friction=DEFAULT_FRICTION if friction is None else float(friction),
                               load_margin=float(load_margin), seed=int(seed), **options)
    if isinstance(part, (str, Path)):
        part = load_part(part, units)
    elif not isinstance(part, Part):
        part = part_from_trimesh(part, units=units)
    return FixtureResult(plan_fixture(part, L, settings),
                         None if isinstance(loads, dict) else str(loads))
