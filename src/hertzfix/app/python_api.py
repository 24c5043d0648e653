"""``hertzfix.plan``: plan a fixture from Python in one call; the frozen :class:`Plan` it returns.

The call mirrors ``hertzfix plan`` on the command line: the part is a mesh file or a
``trimesh.Trimesh``, ``units`` is the unit of the mesh and of every length given (the tip radius
and the length options), materials are names, spec strings, dicts or :class:`~hertzfix.Material`,
and any other :class:`hertzfix.planners.PlanSettings` field is passed by name. Bad settings are
refused where they are made, with the command line's messages.

>>> import hertzfix as hf                                      # doctest: +SKIP
>>> p = hf.plan("examples/parts/l_bracket.stl", contacts=7, tip_radius=10)  # doctest: +SKIP
>>> p.quality, p.analysis.stable                               # doctest: +SKIP
>>> p.save("plan/")                                            # plan.json, plan.png, ...
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hertzfix.app.plan_files import write_plan
from hertzfix.errors import InvalidInput
from hertzfix.geometry.part import UNITS, Part, part_from_trimesh
from hertzfix.materials import parse_material
from hertzfix.mechanics.grasp import Analysis, Grasp
from hertzfix.planners.api import PlanResult, plan_part
from hertzfix.planners.cache import PartCache, default_cache
from hertzfix.planners.problem import PlanSettings

__all__ = ["Plan", "plan", "make_settings", "LENGTH_OPTIONS"]

#: PlanSettings fields that are lengths: given in ``units`` to :func:`plan`, stored in metres.
#: ``keep_out_boxes`` holds pairs of corners ((x, y, z), (x, y, z)); the others are scalars.
#: Fields not listed here (and not present in this version) pass through unchanged.
LENGTH_OPTIONS = ("length", "approach_length", "edge_margin", "keep_out_boxes")
#: The arguments :func:`plan` names itself; every other PlanSettings field is an option.
_OWN = ("contacts", "tip_radius", "tip_radii", "tip_material", "part_material", "seed",
        "time_limit")


@dataclass(frozen=True, eq=False)
class Plan:
    """A finished plan: the grasp, its analysis, its quality and how the search got there.

    Attributes
    ----------
    grasp : Grasp               the contacts with their stiffest preload (SI, part frame).
    analysis : Analysis         the full analysis of ``grasp`` (as ``hertzfix analyze`` gives).
    quality : float             the objective's value: lowest natural frequency, Hz (objective
                                "frequency") or λ_min of the scaled K̄, 1 ("scaled").
    trace : tuple of dict       best quality against time: {"t": s, "label": str, "quality": ..}.
    checks : dict or None       the verification of the final plan (plan.json "verification"),
                                when this version of the planners makes one.
    settings : PlanSettings     what was planned with (lengths in m).
    result : PlanResult         the planners' full result (problem, preload certificate, timings).
    """

    grasp: Grasp
    analysis: Analysis
    quality: float
    trace: tuple
    checks: dict | None
    settings: PlanSettings
    result: PlanResult
    _data: dict = dataclasses.field(repr=False)

    def to_dict(self) -> dict:
        """The ``hertzfix.plan/1`` object (a copy: changing it does not change the plan)."""
        return copy.deepcopy(self._data)

    def save(self, folder, render: bool = True) -> Path:
        """Write FOLDER/plan.json and, with ``render``, plan.png, convergence.png and plan.html.
        The folder is complete or untouched: the files are written into a temporary folder
        beside it, moved into place once all are written (an existing plan folder is replaced
        whole); a folder holding files hertzfix did not write is refused (InvalidInput).
        Returns the path of plan.json."""
        write_plan(self.result, folder, render=render)
        return Path(folder) / "plan.json"

    def __repr__(self) -> str:
        unit = {"frequency": "Hz", "epsilon": "(Ferrari–Canny ε)"}.get(self.settings.objective,
                                                                        "(scaled λ_min)")
        return (f"Plan({self.grasp.m} contacts, {self.settings.objective} {self.quality:.5g} "
                f"{unit}, stable={self.analysis.stable})")


def _scale_length(name: str, value, u: float):
    if value is None:
        return None
    try:
        if name == "keep_out_boxes":
            return tuple((tuple(float(x) * u for x in lo), tuple(float(x) * u for x in hi))
                         for lo, hi in value)
        return float(value) * u
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: expected a length in the given units (a number"
                           + (", or pairs of corners ((x, y, z), (x, y, z))"
                              if name == "keep_out_boxes" else "")
                           + f"), got {value!r}") from None


def make_settings(contacts: int = 7, tip_radius: Any = 5.0, units: str = "mm",
                  part_material: Any = "aluminium-6061", tip_material: Any = "bearing-steel",
                  seed: int = 1, time_limit: float = 20.0, **options) -> PlanSettings:
    """The PlanSettings :func:`plan` uses (lengths converted from ``units`` to metres).

    Raises TypeError for an option that is not a PlanSettings field (listing the valid ones),
    InvalidInput for unknown units or materials, PlanningError for invalid values.
    ``tip_radius`` is one length or a list of them (issue 30: each contact takes any that fits
    its surface; PlanSettings.tip_radius is then the largest, tip_radii all of them).
    """
    if units not in UNITS:
        raise InvalidInput(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    u = UNITS[units]
    names = [f.name for f in dataclasses.fields(PlanSettings)]
    if "tip_radii" in options:
        raise TypeError("plan() takes several tip radii as tip_radius=[r1, r2, ...] (in units), "
                        "not tip_radii")
    unknown = sorted(set(options) - set(names))
    if unknown:
        valid = [n for n in names if n not in _OWN]
        raise TypeError(f"plan() got unexpected option(s) {', '.join(map(repr, unknown))}; "
                        f"valid options: {', '.join(valid)}")
    for name in LENGTH_OPTIONS:
        if name in options:
            options[name] = _scale_length(name, options[name], u)
    if "keep_out_normals" in options:
        options["keep_out_normals"] = tuple((tuple(d), a) for d, a in options["keep_out_normals"])
    given = tip_radius if isinstance(tip_radius, (list, tuple, np.ndarray)) else [tip_radius]
    try:
        if len(given) == 0 or any(isinstance(r, bool) for r in given):
            raise ValueError
        radii = sorted({float(r) for r in given})
    except (TypeError, ValueError):
        raise InvalidInput(f"tip_radius: expected a length in {units} or a list of them, got "
                           f"{tip_radius!r}") from None
    return PlanSettings(contacts=contacts, tip_radius=radii[-1] * u,
                        tip_radii=tuple(r * u for r in radii) if len(radii) > 1 else (),
                        tip_material=parse_material(tip_material),
                        part_material=parse_material(part_material), seed=seed,
                        time_limit=time_limit, **options)


def plan(part, contacts: int = 7, tip_radius: Any = 5.0, units: str = "mm",
         part_material: Any = "aluminium-6061", tip_material: Any = "bearing-steel",
         seed: int = 1, time_limit: float = 20.0, cache: Any = True, **options) -> Plan:
    """Plan where to put ``contacts`` spherical tips on a part and how hard to preload them.

    Parameters
    ----------
    part : str, Path, trimesh.Trimesh or Part
        An STL/OBJ/PLY file, or a mesh in memory, in ``units``.
    contacts : int              number of contacts, >= 2 (7 frictionless hold any part to first
                                order; fewer need friction= or concave features).
    tip_radius : float or list  radius of the spherical tips, in ``units``; a list (e.g.
                                ``[4, 5.7, 10]``): each contact takes any that fits its surface.
    units : {'mm', 'cm', 'm', 'in'}
        Unit of the mesh and of every length argument (``tip_radius``, ``length``,
        ``approach_length``, ``edge_margin``, ``keep_out_boxes``), as on the command line.
    part_material, tip_material : str, dict or Material
        A name (``hertzfix.MATERIALS``), a spec ``"E=..,nu=..,..."`` (SI) or a Material.
    seed : int                  seed of the sampling and of the search (>= 0).
    time_limit : float, s       wall-clock limit of the planning, counted from this call.
    cache : bool, str or Path   the prepared-part cache of a part file (as ``hertzfix plan``'s):
                                True the user's cache folder ($HERTZFIX_CACHE_DIR,
                                $XDG_CACHE_HOME/hertzfix or ~/.cache/hertzfix), a folder, or
                                False for none. A part planned again with the same settings
                                that shape it (all but planner, restarts, time_limit, jobs)
                                skips its preparation.
    **options
        ``locators=6, clamps=2, loads=L`` (with ``friction``, ``load_margin``) plan a fixture
        instead (docs/theory.md §26) and return a
        :class:`hertzfix.app.fixture_files.FixtureResult`.
        Any other :class:`hertzfix.planners.PlanSettings` field by name, e.g.
        ``objective="scaled"``, ``planner="greedy"``, ``candidates=800``, ``restarts=2``,
        ``keep_out_normals=[((0, 0, -1), math.radians(30))]`` (angles in radians).

    Returns
    -------
    Plan

    Raises
    ------
    TypeError         an option that is not a PlanSettings field (the message lists them).
    HertzfixError     InvalidInput / InvalidPart / InvalidMaterial for bad inputs,
                      PlanningError when no stable plan exists, SolverFailed, as the CLI reports.
    """
    if options.get("locators") is not None or options.get("clamps") is not None:
        from hertzfix.app.fixture_files import plan_fixture_call  # [issue 29] a fixture

        return plan_fixture_call(part, units, part_material, seed, **options)
    settings = make_settings(contacts, tip_radius, units, part_material, tip_material, seed,
                             time_limit, **options)
    if not isinstance(part, (str, Path, Part)):
        part = part_from_trimesh(part, units=units)
    if cache is True:
        store = default_cache()
    elif cache is False or cache is None:
        store = None
    else:
        store = PartCache(cache)
    result = plan_part(part, settings, units=units, cache=store)
    data = result.to_dict()
    return Plan(grasp=result.finished.grasp, analysis=result.finished.analysis,
                quality=float(result.quality), trace=tuple(data["search"]["trace"]),
                checks=data.get("verification"), settings=settings, result=result, _data=data)
