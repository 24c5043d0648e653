"""The planning API: ``plan_part(path, settings) -> PlanResult`` and the ``hertzfix.plan/1`` file.

Stages: load and validate the part → sample candidates with curvature, filter, precompute terms
→ search (the chosen planner, within the time limit) → continuous refinement on the surface →
stiffest preload and full analysis. Deterministic for a given seed as long as the time limit does
not cut the search (the plan records whether it did).
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hertzfix.contact.table import install_table
from hertzfix.errors import InfeasiblePreload, PlanningError
from hertzfix.files import finite_or_none
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.part import Part
from hertzfix.mechanics.epsilon import grasp_epsilon
from hertzfix.mechanics.formats import analysis_to_dict, grasp_to_dict
from hertzfix.mechanics.preload import prepare_program
from hertzfix.processes import ForkedCall, fork_available, machine_pace, machine_slowdown

from .base import Evaluator, Trace
from .cache import default_cache
from .evaluate import INFEASIBLE
from .finish import Finished, finish
from .parallel import plan_search, refine_task, resolve_jobs, searches_in_parallel
from .prepare import _mesh_file, prepare_early, prepare_part, prepare_recorded, prepared_key
from .problem import PlanSettings, Problem
from .refine import refine_contacts
from .verify import describe_failures, verify_plan

__all__ = ["PlanResult", "plan_part", "prepare_part", "prepare_early", "prepared_key",
           "PLAN_FORMAT", "settings_hash", "contact_geometry", "search_time", "anytime_evidence"]

PLAN_FORMAT = "hertzfix.plan/1"
#: Share of the search-and-refine time given to the refinement on the surface, up to
#: REFINE_RESERVE seconds (times the machine's slowdown; see search_time).
FINISH_SHARE = 0.25
#: The most seconds the refinement is kept on the reference machine (hertzfix.processes.
#: PACE_REFERENCE): it evaluates at most refine.MAX_EVALUATIONS sets, which took 0.19–0.33 s
#: on l_bracket and on the 96k-face bracket, and more on freeform regions, where a poll fits
#: a local quadric per moved point (~45 ms a poll on the screw of the realparts). Beyond this,
#: a quarter of a long time limit went unused (7 s of the default 30).
REFINE_RESERVE = 1.0
#: [issue 31] Seconds kept from the time limit for the final preload program, the analysis and
#: the verification once cvxpy is imported, on the reference machine (hertzfix.processes.
#: PACE_REFERENCE; a slower one keeps more, machine_slowdown): a fixed FINISH_BASE s plus
#: FINISH_PER_FACE s per face (measured: 0.04 s on the 1k-face demo, 0.18–0.21 s at 95k faces,
#: the verification's distance queries growing with the mesh; a flat 0.45 s left a 3 s demo
#: plan its minimum search), and FINISH_FRICTION / FINISH_SETTLED more for the programs with
#: friction cones (a fixed point of conic solves, run twice with the verification's re-solve)
#: and for the settling of curvature-held layouts (Gauss–Newton on the surface, twice); the
#: caller adds its own (the CLI: the pictures).
FINISH_BASE = 0.1
FINISH_PER_FACE = 0.25 / 100_000
FINISH_FRICTION = 1.0
FINISH_SETTLED = 0.5


#: Seconds per face, on the reference machine, of sending a prepared part from the child that
#: prepared it (pickling and unpickling: 0.1 s at 95k faces, 2-core machine), kept by
#: :func:`_give_up_at`.
TRANSFER_PER_FACE = 1.0e-6
#: Seconds, on the reference machine, of the least search as ``hertzfix plan`` runs it when its
#: part is prepared only as the search should end (the workers' start, one descent each, the
#: refinement of the best set and its preload beside them), kept by :func:`_give_up_at`.
#: Measured with bench_cli_anytime.py on the 95k-face bracket at --time-limit 3, cold (2-core
#: machine, 3 runs): 0.38–0.48 s (MIN_SEARCH is its budget, 0.2 s, which the first descents
#: outlast); 0.29 s on the demo part.
LEAST_SEARCH_WALL = 0.4


def _give_up_at(must_end: float, settings: PlanSettings, child, slow: float) -> float:
    """[issue 31] The last time.perf_counter() value at which a part still being prepared in
    ``child`` can be waited for and give a plan by ``must_end``: that less the least search
    (LEAST_SEARCH_WALL), the final stages (finish_reserve) and the result's transfer from the
    child (TRANSFER_PER_FACE), each times the machine's slowdown ``slow``, for the part's face
    count as the child reports it once loaded (``child.faces``, a shared int: -1 until then,
    taken as 0)."""
    faces = max(_faces_of(child), 0)
    return must_end - slow * (LEAST_SEARCH_WALL + finish_reserve(settings, faces)
                              + TRANSFER_PER_FACE * faces)


def _faces_of(child) -> int:
    """The face count a preparing child reports once it has loaded its part (``child.faces``,
    a shared int); -1 before that or when it reports none."""
    shared = getattr(child, "faces", None)
    return int(shared.value) if shared is not None else -1


def _wait_or_give_up(child, must_end: float, settings: PlanSettings, slow: float, part,
                     cache) -> None:
    """[issue 31] Wait for ``child``'s prepared part until :func:`_give_up_at`; then raise
    OutOfTime, with the child let go to store the part in ``cache`` (the early child's, which
    stores its result there) or, when None, ended."""
    from hertzfix.errors import OutOfTime

    while not child.ready(0.0):
        left = _give_up_at(must_end, settings, child, slow) - time.perf_counter()
        if left <= 0:
            break
        child.ready(min(left, 0.05))
    else:
        return
    faces = _faces_of(child)
    keep = cache is not None and getattr(cache, "max_bytes", 1) > 0    # (a cap of 0 stores none)
    if keep:
        child.let_go()
    else:
        child.close(now=True)
    name = Path(str(part)).name
    size = f" ({faces:,} faces)" if faces > 0 else ""
    raise OutOfTime(
        f"no plan within --time-limit {settings.time_limit:g} s: {name}{size} was still being "
        "loaded and prepared when only the least search and the plan's verification could "
        "still end inside the limit"
        + ("; its preparation goes on after this command ends and is stored in the cache "
           f"({cache.folder}), where the next plan of it with the same settings (--seed "
           "included) finds it" if keep else "")
        + "; give a longer --time-limit to plan it now")


def finish_reserve(settings: PlanSettings, faces: int) -> float:
    """Seconds (on the reference machine) kept after the search for the final preload, the
    analysis and the verification of a plan of ``settings`` on a part of ``faces`` faces."""
    t = FINISH_BASE + FINISH_PER_FACE * faces
    if settings.friction > 0:
        t += FINISH_FRICTION
    elif settings.contacts < 7:
        t += FINISH_SETTLED
    return t


#: Seconds kept as well when the search runs in this process only (one job, or a planner
#: without parallel restarts): importing cvxpy and building the preload program, measured
#: 0.18–0.25 s on a machine ~2x slower than the reference with scipy.stats deferred
#: (hertzfix.mechanics.preload.solver.import_cvxpy), and 0.8–1.2 s there when scipy.stats was
# imported  already (then cvxpy's import is the plain one). With two jobs or more it is done in this
#: process while the part is prepared or as the search starts.
PRELOAD_IMPORT_RESERVE = 0.3
PRELOAD_IMPORT_RESERVE_WITH_STATS = 0.8
#: Smallest search time, s, even when loading the part used up the time limit.
MIN_SEARCH = 0.2
#: Rounds of "replace the contacts that failed verification and search again" before a plan
#: that still fails is refused.
MAX_REPLACEMENTS = 2


def search_time(budget: float, slowdown: float = 1.0) -> float:
    """Seconds of a search-and-refine ``budget`` (s) given to the search: all but the
    refinement's share, FINISH_SHARE of it up to REFINE_RESERVE × ``slowdown`` s (the machine's
    slowdown against the reference, hertzfix.processes.machine_slowdown)."""
    return budget - min(FINISH_SHARE * budget, REFINE_RESERVE * slowdown)


def settings_hash(settings: PlanSettings) -> str:
    """sha256 of the canonical JSON of the settings (to tell whether a plan is up to date)."""
    text = json.dumps(settings.to_dict(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class PlanResult:
    """Everything a plan produced: problem, search plan, finished grasp, trace and timings."""

    problem: Problem
    search_quality: float
    refined_quality: float
    finished: Finished
    trace: Trace
    restarts: list
    evaluations: int
    timings: dict
    cut_by_time_limit: bool
    loads: dict | None = None          # planners.loads.hold_loads report (with --loads)
    #: [issue 13] rows of problem.candidates the contacts came from (refinement keeps regions)
    contact_rows: np.ndarray | None = None
    verification: dict | None = None
    #: the search's convergence and its evidence (:func:`anytime_evidence`), plan.json
    #: search.anytime
    anytime: dict | None = None

    @property
    def quality(self) -> float:
        return self.finished.quality

    @functools.cached_property
    def epsilon(self):
        """The finished grasp's Ferrari–Canny ε (docs/theory.md §20), computed once for plan.json
        and the summary."""
        return grasp_epsilon(self.finished.grasp, self.finished.analysis)

    def to_dict(self) -> dict:
        p = self.problem
        s = p.settings
        pre = self.finished.preload
        # restarts that found no set with an equilibrium preload (score <= INFEASIBLE) are
        # counted, not averaged in
        finite = [q for q in self.restarts if np.isfinite(q) and q > INFEASIBLE]
        spread = {"restarts": [q if np.isfinite(q) and q > INFEASIBLE else None
                               for q in self.restarts],
                  "restarts_without_equilibrium": len(self.restarts) - len(finite)}
        if finite:
            best = max(finite)
            spread.update(best=best, worst=min(finite), median=float(np.median(finite)),
                          worst_relative_to_best=min(finite) / best if best > 0 else None)
        unit = {"frequency": "Hz", "epsilon": "N/N"}.get(s.objective, "1")
        # the Ferrari–Canny ε beside the frequency (docs/theory.md §20), as analyze reports it
        analysis = analysis_to_dict(self.finished.analysis, epsilon=self.epsilon)
        if self.loads is not None:         # interfaces D: "loads" and "locating" in the analysis
            analysis["loads"] = self.loads["cases"]
            analysis["locating"] = self.loads["locating"]
        geometry = self._geometry_dict()
        grasp = grasp_to_dict(self.finished.grasp)
        extras = geometry.get("geometry", {}).get("contacts", [])
        if len(extras) == len(grasp["contacts"]):    # [issue 13] "face": 12, "surface": ...
            for c, extra in zip(grasp["contacts"], extras, strict=True):
                c.update(extra)
        return {
            "format": PLAN_FORMAT,
            "grasp": grasp,
            "analysis": analysis,
            **({"loads": {k: v for k, v in self.loads.items() if k not in ("cases", "locating")}}
               if self.loads is not None else {}),
            "quality": {"objective": s.objective, "value": self.quality, "unit": unit,
                        "search_screened": self.search_quality,
                        "after_refinement_screened": self.refined_quality},
            "part": {"file": str(p.part.path), "sha256": p.part.sha256, "units": p.part.units,
                     "repairs": list(p.part.repairs), "faces": int(len(p.part.mesh.faces)),
                     "mass": p.mass, "center_of_mass": np.asarray(p.origin).tolist()},
            "settings": s.to_dict(),
            "settings_sha256": settings_hash(s),
            "seed": s.seed,
            "preload": {"program": self.finished.program, "status": pre.status,
                        # null: no dual bound (a settled preload, docs/formats.md)
                        "lambda_min": pre.lambda_min,
                        "dual_bound": finite_or_none(pre.dual_bound),
                        "gap": finite_or_none(pre.gap),
                        "at_stress_limit": np.asarray(pre.at_max).tolist(),
                        "at_min_force": np.asarray(pre.at_min).tolist(),
                        "budget_active": bool(pre.budget_active),
                        "fixed_point_iterations": pre.iterations},
            "candidates": p.excluded,
            "search": {"planner": s.planner, "evaluations": self.evaluations,
                       "spread": spread, "cut_by_time_limit": self.cut_by_time_limit,
                       "converged": not self.cut_by_time_limit,
                       **({"anytime": self.anytime} if self.anytime is not None else {}),
                       "jobs": resolve_jobs(s.jobs, max(1, s.restarts)),
                       "trace": self.trace.to_list()},
            "timings": self.timings,
            "holding": holding_report(self.finished.analysis, p.W, p.length,
                                      self.finished.grasp),
            **geometry,
            **({"verification": _public(self.verification)} if self.verification else {}),
        }

    def _geometry_dict(self) -> dict:
        """[issue 13] Per contact its region/face and surface type (also written into each
        grasp contact as "face" and "surface"), and the exact model's tessellation."""
        p = self.problem
        geometry = getattr(p.part, "geometry", None)
        contacts = contact_geometry(p, self.contact_rows)
        if contacts is None:
            return {}
        out = {"geometry": {"kind": geometry.kind, "contacts": contacts}}
        if geometry.kind == "brep":
            out["geometry"].update(
                tessellation={"linear_deflection_m": geometry.deflection[0],
                              "angular_deflection_rad": geometry.deflection[1],
                              "triangles": int(len(p.part.mesh.faces))},
                file_unit=getattr(geometry, "file_unit", None),
                solid=getattr(geometry, "solid_index", 0),
                solids_in_file=getattr(geometry, "solid_count", 1),
                faces_in_solid=len(geometry.faces),
                tangent_angle_deg=float(np.degrees(geometry.tangent_angle)))
        return out


#: Seconds plan_part waits for the part prepared in a child process before it starts cvxpy's
#: warm-up (of ~0.2–1 s), which would delay the search if the child were about to end.
PREPARE_GRACE = 0.3


def warm_tables() -> None:
    """Compute, in this process, the tables the finish builds at its first use (~0.07 s): the
    Hertz coefficients' spline (hertz.table; a part prepared in a child process brings the
    child's back) and the subsurface stress table (hertzfix.contact.subsurface). A parallel search
    does it with cvxpy's warm-up, so that the final preload does not wait for them."""
    from hertzfix.contact.subsurface import load_table
    from hertzfix.contact.table import tabulated_beta1

    tabulated_beta1(np.ones(1))
    load_table()


def _unpickled(part):
    """``part`` as it comes back from a pickle (a child process's result, a cache entry) made
    whole: trimesh's cached R-tree of the facets (mesh.triangles_tree, used by
    reach.tip_clearance) does not survive pickling (an unpickled rtree index is empty and finds
    nothing), so it is dropped, to be built again on its first use. Returns ``part``."""
    mesh = getattr(part, "mesh", None)
    cache = getattr(mesh, "_cache", None)
    if cache is not None and "triangles_tree" in getattr(cache, "cache", {}):
        cache.delete("triangles_tree")
    return part


def _from_cache(got, path, settings: PlanSettings, seconds: float):
    """prepare_part's (part, problem, load s, candidates s) from a cache entry (prepare_in_child's
    (out, warnings, Hertz table)): the part with this ``path``, the problem with these
    ``settings`` (the entry's differ at most in SEARCH_ONLY), its warnings issued again, its
    table installed; ``seconds`` (the read) is the load time, the candidates' is 0."""
    (part, problem, _, _), raised, table = got
    install_table(table)
    for message, category, filename, lineno in raised:
        warnings.warn_explicit(message, category, filename, lineno)
    part = replace(_unpickled(part), path=str(path))
    return part, replace(problem, part=part, settings=settings), seconds, 0.0


def _collect(entry):
    """Take a refinement done ahead in a worker (planners.parallel.refine_task) into ``entry``:
    "refined" (ContactSet or None, quality), its "trace", and the seconds it took ("spent")."""
    refined, side_trace, called_off = entry.pop("future").result()
    entry.update(refined=refined, trace=side_trace, called_off=called_off,
                 spent=time.perf_counter() - entry.pop("t"))


def plan_part(part, settings: PlanSettings, units: str = "mm", progress=None,
              max_faces: int = 5_000_000, started: float | None = None,
              reserve=0.0, largest_body: bool = False,
              while_idle=None, ahead=None, cache="default", early=None,
              pace: float | None = None, must_end: float | None = None) -> PlanResult:
    """Plan a fixture for a part (a path to STL/OBJ/PLY or a loaded :class:`Part`).

    ``progress(stage: str, fraction: float)`` is called as the work advances (for a progress bar).
    The time limit counts from ``started`` (a time.perf_counter() value; default: now) and keeps
    finish_reserve() (+ PRELOAD_IMPORT_RESERVE[_WITH_STATS] in one process) seconds for the final
    preload, the analysis and the verification, times the machine's slowdown against the machine
    they were measured on (hertzfix.processes.machine_slowdown, measured here in ~10 ms: at
    least 1), and ``reserve`` seconds more for what the caller does after (the CLI: the
    pictures; a number, or a function ``reserve(part, slowdown)`` of the loaded Part and that
    slowdown giving one):
    search and refinement stop in time, with the best plan found so far. ``while_idle()``: work
    of the caller's (e.g. importing what draws the pictures) done once in this process when the
    restarts run in parallel: while a child process prepares the part (a mesh file), or else as
    the search starts; so is importing cvxpy and building the preload program. Near the
    search's end, a free worker refines the best set so far and this process solves its preload
    (kept if that set stays the best: the plan a serial run makes).
    ``ahead(problem, finished, rows, submit, free)``: the caller's work on that finished set
    (rows (m,) of the problem's candidates) while the last restarts still run (the CLI draws
    plan.png, which it keeps if the plan's picture turns out the same), one step per call, as
    :func:`planners.parallel.run_restarts`' ``idle``; not called with load cases (they change
    the finished plan) or when the search runs in one process. ``ahead.convergence(problem,
    curves, submit, free)``, if it has it: called once no restart runs and a set's refinement
    is done, with the trace's curves (Trace.curves()) as the plan will have them if that set
    is the best (the CLI draws convergence.png from them on a free worker).
    ``cache``: where a mesh file's prepared problem is looked up first and stored after
    (a :class:`planners.cache.PartCache`; "default": the environment's,
    :func:`planners.cache.default_cache`; None: none): a hit skips the preparation
    (``timings["cache"]`` is "hit", "miss" or absent without a cache).
    ``early``: a processes.ForkedCall of :func:`prepare_early` for this part, started by the
    caller; taken in place of this call's own child process when its key is this call's,
    else ended. ``pace``: the machine's pace (processes.machine_pace) measured by the caller
    before it started its child processes (default: measured here, while the part is
    prepared). ``must_end``: a time.perf_counter() value by which the plan must be reported
    (``hertzfix plan``: its --time-limit, with its grace, less its exit); when the part is
    prepared in a child process that has not ended by the last moment from which the least
    search and the final stages can still end by then (:func:`_give_up_at`), OutOfTime is
    raised at that moment: the early child (``early``) is let go to store the part in
    ``cache``, when there is one, else it is ended.
    Raises the core's errors (InvalidPart, PlanningError, InfeasiblePreload, SolverFailed); a
    plan whose best contacts do not hold the part stably is refused with PlanningError.
    """
    def say(stage, frac):
        if progress:
            progress(stage, frac)

    t0 = time.perf_counter()
    if cache == "default":
        cache = default_cache()
    own = 0.0
    if not (searches_in_parallel(settings) or "cvxpy" in sys.modules):
        own += (PRELOAD_IMPORT_RESERVE_WITH_STATS if "scipy.stats" in sys.modules
                else PRELOAD_IMPORT_RESERVE)
    timings = {}
    pace = None
    # work that is never wasted, as (step, seconds to wait for the child before it): the
    # caller's (e.g. importing what draws the pictures, which the workers forked after it then
    # have too), then cvxpy's import and the preload programs for these contacts (~0.2–0.3 s,
    # ~1 s when scipy.stats was imported already; this process alone needs them), which waits
    # PREPARE_GRACE for a child about to end; the machine's pace (~10–20 ms: the time reserves
    # follow it) is measured before them, or after the preparation in one process
    def warm_preload():
        prepare_program(settings.contacts, 6, settings.total_force is not None)
        warm_tables()

    warm_ups = [] if while_idle is None else [(while_idle, 0.0)]
    # (a child started early by the caller has had that time already: the warm-ups start at
    # once, beside it, rather than with the search, whose workers they would slow)
    warm_ups.append((warm_preload, 0.0 if early is not None else PREPARE_GRACE))

    def prepare():
        return prepare_part(part, settings, units=units, max_faces=max_faces,
                            largest_body=largest_body, progress=progress)

    def prepare_in_child():
        """prepare(), the warnings it raised (issued again here: the caller sees them) and the
        Hertz table it built (installed here: hertz.table.install_table)."""
        return prepare_recorded(part, settings, units=units, max_faces=max_faces,
                                largest_body=largest_body, progress=progress)

    prepared = None
    cache_key = None
    mesh_file = not isinstance(part, Part) and _mesh_file(part)
    if mesh_file and (cache is not None or early is not None):
        cache_key = prepared_key(part, settings, units, max_faces, largest_body)
    if cache is not None and mesh_file:
        t = time.perf_counter()
        got = cache.get(cache_key)
        timings["cache"] = "miss" if got is None else "hit"
        if got is not None:
            prepared = _from_cache(got, part, settings, time.perf_counter() - t)
    in_child = (prepared is None and searches_in_parallel(settings) and mesh_file
                and fork_available())
    if early is not None and not in_child:
        early.close(now=True)          # not wanted: the cache held the part, or no child here
        early = None
    if in_child:
        # the other core is idle while the part is prepared: prepare it in a child process
        # (the result comes back pickled: 16 ms for l_bracket, 0.12 s at 96k faces), or take
        # the caller's, started before this process imported the planners, and do the
        # warm-ups here meanwhile, as many as end before it does
        from_early = early is not None
        child = early if from_early else ForkedCall(prepare_in_child, name="hertzfix-prepare")
        try:
            t = time.perf_counter()
            if pace is None:
                pace = machine_pace()
            while warm_ups and not child.ready(warm_ups[0][1]):
                if must_end is not None and time.perf_counter() >= _give_up_at(
                        must_end, settings, child, machine_slowdown(pace)):
                    break
                warm_ups.pop(0)[0]()
            timings["warm_up_while_preparing"] = time.perf_counter() - t
            if must_end is not None:
                _wait_or_give_up(child, must_end, settings, machine_slowdown(pace), part,
                                 cache if from_early else None)
            got = child.result()
        finally:
            child.close()
        if from_early:
            # (its key, what it prepared): another key (cannot happen: the same settings), a
            # failed child or an entry the cache held but could not give (damaged) leave the
            # preparation to this process, below, which raises any error as usual
            key, got = got if got is not None else (None, None)
            if key != cache_key:
                got = None
            timings["prepared_early"] = got is not None
        if got is not None:
            if cache is not None and not from_early:   # (the early child stores its own)
                cache.put(cache_key, got)    # in a thread, while the search runs
            prepared, raised, table = got
            _unpickled(prepared[0])
            install_table(table)         # the workers forked next inherit it
            for message, category, filename, lineno in raised:
                warnings.warn_explicit(message, category, filename, lineno)
    if prepared is None and cache is not None and cache_key is not None:
        got = prepare_in_child()         # here: its warnings are recorded for the cache
        cache.put(cache_key, got)
        prepared = got[0]
        for message, category, filename, lineno in got[1]:
            warnings.warn_explicit(message, category, filename, lineno)
    part, problem, timings["load"], timings["candidates"] = (
        prepared if prepared is not None else prepare())
    # the verification's distance queries need the mesh's AABB tree (~0.08 s at 95k faces),
    # which a part sent by a child or read from the cache does not have: built by this process
    # among its warm-ups, during the search (where this process otherwise waits), not after it
    warm_ups.append((lambda: closest_points(part.mesh, part.mesh.vertices[:1]), 0.0))
    if pace is None:
        pace = machine_pace()
    slow = machine_slowdown(pace)
    timings["pace"], timings["slowdown"] = pace, slow
    kept = reserve(part, slow) if callable(reserve) else reserve
    own += finish_reserve(settings, len(part.mesh.faces))
    end = (t0 if started is None else started) + settings.time_limit - own * slow - kept
    trace = Trace()
    # seconds from this call (or the caller's start) to the search's start: the fixed stages
    # before it (loading or reading the cache, preparing, the pace)
    timings["search_start"] = trace.t0 - t0
    if started is not None:
        timings["search_start_since_started"] = trace.t0 - started
    budget = max(end - trace.t0, MIN_SEARCH)
    evaluator = Evaluator(problem, trace, deadline=max(search_time(budget, slow), MIN_SEARCH))
    rng = np.random.default_rng(settings.seed)
    say(f"searching ({settings.planner})", 0.2)
    t = time.perf_counter()
    sets_ahead: dict = {}

    def work_ahead(indices, submit, free):
        """While a core is free near the end of a parallel search (the warm-ups are done by
        then: warm_up_now), one step per call: hand the refinement of the best set so far to a
        free worker (``submit``, when ``free`` >= 1; a refinement still running for a set that
        is no longer the best is called off, which frees its core at its next poll), then solve
        the refined set's stiffest preload here (each kept only if that set stays the best, so
        the plan is the one a serial run makes), then the caller's ``ahead`` steps on it.
        True: a step was done."""
        key = tuple(np.sort(indices).tolist())
        entry = sets_ahead.get(key)
        if entry is None:
            if free < 1:
                stale = [k for k, e in sets_ahead.items()
                         if "future" in e and not e["future"].done()]
                if stale:
                    submit.call_off()
                    for k in stale:
                        del sets_ahead[k]
                return False
            sets_ahead[key] = {"future": submit(refine_task, np.sort(indices), trace.t0,
                                                max(budget, evaluator.deadline), submit.ticket),
                               "t": time.perf_counter()}
            return True
        if "refined" not in entry:
            if not entry["future"].done():
                return False
            _collect(entry)
            if entry["called_off"]:         # cut short: not the serial refinement
                del sets_ahead[key]
            elif submit.running == 0 and ahead is not None and settings.loads is None \
                    and hasattr(ahead, "convergence"):
                # the search is over: with this set's refinement the trace is the plan's if
                # this set is the best (as the final stage merges it), for the caller's
                # convergence picture
                merged = Trace(t0=trace.t0)
                merged.events = sorted(trace.events + entry["trace"].events, key=lambda e: e[0])
                ahead.convergence(problem, merged.curves(), submit, free)
            return True
        if "finished" not in entry:
            t_side = time.perf_counter()
            refined = entry["refined"][0]
            contacts = refined if refined is not None else problem.terms.take(indices)
            try:
                entry["finished"] = finish(problem, contacts)
            except InfeasiblePreload:     # the final stage falls back as it would have
                entry["finished"] = None
            entry["spent"] += time.perf_counter() - t_side
            return True
        # the caller's work on it, while the time left exceeds what the caller keeps for it
        if (ahead is not None and entry["finished"] is not None and settings.loads is None
                and budget - trace.elapsed() > kept):
            return bool(ahead(problem, entry["finished"], np.asarray(key), submit, free))
        return False

    def warm_up_now(left):
        """At the parallel search's first poll (the restarts have started on every worker): the
        warm-ups the preparation did not hide. They take this process's share of the cores for
        ~1 s, which costs the search as much now as in its tail, where a warm-up left to the
        last free core would delay the end instead (True: nothing remains)."""
        t_warm = time.perf_counter()
        while warm_ups:
            warm_ups.pop(0)[0]()
        timings["warm_up_during_search"] = time.perf_counter() - t_warm
        timings["warm_up_done"] = trace.elapsed()
        return True

    plan = plan_search(problem, evaluator, rng,
                       progress=lambda stage, f: say(stage, 0.2 + 0.55 * f),
                       idle=work_ahead, urgent=warm_up_now)
    timings["search"] = time.perf_counter() - t
    search_end = trace.elapsed()
    cut = evaluator.out_of_time()
    if plan.indices is None or not np.isfinite(plan.quality) or plan.quality <= -1e9:
        raise PlanningError(_no_equilibrium_message(problem, cut))
    replaced: list[str] = []
    for attempt in range(MAX_REPLACEMENTS + 1):
        say("refining on the surface", 0.75)
        t = time.perf_counter()
        evaluator.deadline = max(budget, evaluator.deadline)
        key = tuple(np.sort(plan.indices).tolist())
        early = sets_ahead.get(key) if attempt == 0 else None
        if early is not None and "refined" not in early:
            _collect(early)                          # the worker finished it with the search
        if early is not None and early["called_off"]:
            early = None                             # cut short: refined here instead
        if early is not None:                        # refined while the search finished
            refined, q_ref = early["refined"]
            trace.events.extend(early["trace"].events)
            trace.events.sort(key=lambda e: e[0])
            trace.evaluations += early["trace"].evaluations
            timings["ahead_during_search"] = early["spent"]
        else:
            refined, q_ref = refine_contacts(problem, plan.indices, evaluator)
        timings["refine"] = timings.get("refine", 0.0) + time.perf_counter() - t
        contacts = refined if refined is not None else problem.terms.take(plan.indices)
        say("stiffest preload", 0.9)
        t = time.perf_counter()
        try:
            done = early.get("finished") if early is not None else None
            fin = done if done is not None else finish(problem, contacts)
        except InfeasiblePreload as exc:
            # the screening's equilibrium is approximate (Dykstra, docs/theory.md §15); a set it
            # passed, or its refinement, may have no exact one: fall back to the searched set
            if refined is None:
                _refuse_curvature_set(problem, plan.indices, exc)
                raise
            say("refined contacts lost equilibrium; using the searched ones", 0.9)
            contacts = problem.terms.take(plan.indices)
            try:
                fin = finish(problem, contacts)
            except InfeasiblePreload as exc2:
                _refuse_curvature_set(problem, plan.indices, exc2)
                raise
        timings["preload_and_analysis"] = (timings.get("preload_and_analysis", 0.0)
                                           + time.perf_counter() - t)
        say("verifying", 0.95)
        t = time.perf_counter()
        ver = verify_plan(problem, contacts, fin, finish)
        timings["verify"] = timings.get("verify", 0.0) + time.perf_counter() - t
        if ver["passed"] or not ver["failed_contacts"] or attempt == MAX_REPLACEMENTS:
            break
        # replace the failing contacts: search again without their candidates
        bad = np.asarray(plan.indices)[ver["failed_contacts"]]
        replaced.append(describe_failures(ver))
        keep = np.setdiff1d(np.arange(len(problem.terms)), bad)
        if len(keep) < settings.contacts:
            break
        problem = replace(problem, candidates=problem.candidates.select(keep),
                          terms=problem.terms.take(keep),
                          excluded={**problem.excluded, "replaced_after_verification":
                                    problem.excluded.get("replaced_after_verification", 0)
                                    + len(bad), "kept": len(keep)})
        say(f"replacing {len(bad)} contacts that failed verification", 0.7)
        remaining = max(end - time.perf_counter(), MIN_SEARCH)
        evaluator = Evaluator(problem, trace, deadline=max(
            (time.perf_counter() - trace.t0) + search_time(remaining, slow), MIN_SEARCH))
        budget = (time.perf_counter() - trace.t0) + remaining
        t = time.perf_counter()
        plan = plan_search(problem, evaluator, rng)
        timings["search"] += time.perf_counter() - t
        cut = cut or evaluator.out_of_time()
        if plan.indices is None or not np.isfinite(plan.quality) or plan.quality <= -1e9:
            raise PlanningError("every contact set left after replacing contacts that failed "
                                "verification lacks an equilibrium; failures: "
                                + " | ".join(replaced))
    ver["replaced"] = replaced
    load_report = None
    if settings.loads is not None:
        from .loads import hold_loads

        say("checking the load cases", 0.95)
        t = time.perf_counter()
        fin, load_report = hold_loads(problem, contacts, fin, indices=plan.indices)
        timings["loads"] = time.perf_counter() - t
    if not fin.analysis.stable:
        lowest = fin.analysis.natural_frequencies
        raise PlanningError(
            f"the best {settings.contacts} contacts found do not hold the part stably (lowest "
            f"mode {lowest[0]:.3g} Hz{_free_mode_text(fin.analysis.K, problem)}): the reachable "
            "surface leaves a motion unrestrained; try more contacts, a smaller tip or fewer "
            "keep-out zones")
    if not ver["passed"] and ver.get("nearly_unheld") and not ver["failed_contacts"]:
        hint = ("; two point contacts leave the turn about the line through them to curvature "
                "alone: give them --torsion (soft fingers) or use more contacts"
                if settings.contacts == 2 and not settings.torsion else
                "; try more contacts, --friction, or a part with concave features")
        raise PlanningError(
            f"the best {settings.contacts} contacts found hold the part's softest motion only "
            f"through curvature (lowest/next frequency {ver['lowest_to_next_frequency']:.2g}"
            f"{_free_mode_text(fin.analysis.K, problem)}){hint}; no plan is reported")
    if not ver["passed"]:
        raise PlanningError("the best plan found fails its verification ("
                            + describe_failures(ver) + "); no plan is reported"
                            + (f" (replaced before: {' | '.join(replaced)})" if replaced else ""))
    timings["total"] = time.perf_counter() - t0
    anytime = anytime_evidence(trace, plan.restarts, cut, search_end, settings.restarts)
    if cache is not None and cache_key is not None:
        # the limit at which this search converged on this part, when a run found it
        runs = {"planner": settings.planner, "restarts": settings.restarts,
                "jobs": resolve_jobs(settings.jobs, max(1, settings.restarts))}
        anytime["converged_at"] = cache.converged_limit(cache_key, runs) if cut else None
        cache.record_run(cache_key, runs, settings.time_limit, not cut,
                         time.perf_counter() - (t0 if started is None else started),
                         float(fin.quality))
        cache.wait()
    say("done", 1.0)
    return PlanResult(problem, plan.quality, max(q_ref, plan.quality), fin, trace,
                      plan.restarts, trace.evaluations, timings, cut, loads=load_report,
                      contact_rows=np.asarray(plan.indices), verification=ver,
                      anytime=anytime)


#: Share of a restart's time (from its first set to the search's end) whose gain tells whether
#: it was still improving when the time limit stopped it.
LATE_SHARE = 0.2


def anytime_evidence(trace: Trace, restarts, cut: bool, search_end: float,
                     asked: int) -> dict:
    """Whether the search converged and the evidence (plan.json search.anytime): "converged"
    (every restart ended by its own rule, not by the time limit: not ``cut``), the restarts
    ``asked``, those started (``restarts``: their qualities) and those of them with a set in
    equilibrium (a restart the limit stops before its first set has none: its quality is
    INFEASIBLE or below, as that of one without any equilibrium set), the best restart
    ("restart r" of the ``trace``), its
    relative gain in the last LATE_SHARE of its time (from its first recorded set to
    ``search_end``, s since trace.t0: 1 when it had no set before that) and the worst
    restart's quality relative to the best's."""
    finite = [q for q in restarts if np.isfinite(q) and q > INFEASIBLE]
    out: dict = {"converged": not cut, "restarts_asked": int(asked),
                 "restarts_started": len(restarts), "restarts_with_a_set": len(finite),
                 "best_restart": None,
                 "best_gain_in_last_20_percent": None, "worst_relative_to_best": None}
    curves: dict[str, list] = {}
    for t, label, q in trace.events:
        if label.startswith("restart ") and np.isfinite(q) and q > INFEASIBLE:
            curves.setdefault(label, []).append((t, q))
    if not curves:
        return out
    label = max(curves, key=lambda k: max(q for _, q in curves[k]))
    events = curves[label]
    best = max(q for _, q in events)
    start = events[0][0]
    late = search_end - LATE_SHARE * max(search_end - start, 0.0)
    before = [q for t, q in events if t <= late]
    gain = 1.0 if not before else (best - max(before)) / best if best > 0 else 0.0
    out.update(best_restart=int(label.split()[1]) if label.split()[1].isdigit() else label,
               best_gain_in_last_20_percent=float(gain),
               worst_relative_to_best=(float(min(finite) / max(finite))
                                       if finite and max(finite) > 0 else None))
    return out


def contact_geometry(problem, rows) -> list[dict] | None:
    """[issue 13] For the candidates ``rows`` (m,) of a problem, each contact's region (a mesh)
    or B-rep face and its surface type: [{"region" or "face": int, "surface": str}], or None
    without a recognized geometry (or without rows)."""
    geometry = getattr(problem.part, "geometry", None)
    if geometry is None or rows is None:
        return None
    c = problem.candidates
    key = "face" if geometry.kind == "brep" else "region"
    return [{key: int(c.region[i]), "surface": None if c.surface is None else str(c.surface[i])}
            for i in rows]


def holding_report(analysis, W, length, grasp) -> dict:
    """[issue 30] How the part is held (plan.json ``holding``, docs/formats.md): ``held_to``
    "first order" (K₁ = Σ f′ g gᵀ alone is positive definite), "second order" (only K = K₁ + K₂
    is: curvature holds the motions K₁ leaves free) or "not held"; ``friction`` whether the
    contacts carry Mindlin's springs (they are part of K₁ then); ``curvature_held_motions``:
    the twists (translation m, rotation rad, unit in the scaled norm) spanning the null space
    of the scaled K₁, which K₂ holds; ``mode_curvature_share``: for each natural mode x_k
    (K x = λ W x, ascending) the share x_kᵀ K₂ x_k / x_kᵀ K x_k of its stiffness that comes from
    the curvature terms (docs/theory.md §23)."""
    from scipy.linalg import eigh

    K = np.asarray(analysis.K, float)
    K1 = np.asarray(analysis.K_first_order, float)
    K2 = np.asarray(analysis.K_second_order, float)
    S = np.r_[np.ones(3), np.full(3, 1.0 / length)]
    Ks, K1s = K * S[:, None] * S[None], K1 * S[:, None] * S[None]
    w1, V1 = np.linalg.eigh(K1s)
    free = V1[:, w1 <= 1e-9 * max(abs(w1[-1]), 1e-300)]
    held = bool(np.linalg.eigvalsh(Ks)[0] > 0) and bool(analysis.stable)
    first = bool(getattr(analysis, "stable_first_order", False))
    lam, X = eigh(K, W)
    share = [float(x @ K2 @ x / (x @ K @ x)) if abs(x @ K @ x) > 0 else None for x in X.T]
    return {"held_to": "first order" if first else ("second order" if held else "not held"),
            "friction": bool(np.any(np.asarray(getattr(grasp, "friction", 0.0)) > 0)),
            "curvature_held_motions": [(v * S).tolist() for v in free.T] if held else [],
            "mode_curvature_share": share,
            "contacts": [curvature_indicators(c, length) for c in analysis.contacts]}


def curvature_indicators(c, length) -> dict:
    """[issue 30] The seed's curvature-effect indicators of one contact (docs/theory.md §23,
    Eq. 23.4–23.5), in the scaled coordinates of §8 (S = diag(1, 1/ℓ)):

    - ``xi``: ξ = ‖S f Ψ S‖₂ / (f′ ‖S g‖²), the contact's curvature stiffness over its normal
      stiffness (the ξ_T, ξ_R of the paper's examples are its entries over k̄); None without a
      normal spring (an ideal clamp);
    - ``A``: A = δ r_rel1 / ℓ², Cor. 5.4's ratio (r̄² δ0/Δr for a finger of radius r − Δr in a
      face of radius r: ε = Δr/r, r_rel1 = r/ε); curvature matters when it is O(1), and
      dominates as it grows (a nearly matched finger in a concave face); None for a flat pad.
    """
    S = np.r_[np.ones(3), np.full(3, length)]
    g = np.asarray(c.gradient, float) * S
    psi = np.asarray(c.hessian, float) * S[:, None] * S[None]
    denom = float(c.stiffness) * float(g @ g)
    xi = float(np.linalg.norm(c.force * psi, 2) / denom) if denom > 0 else None
    r1 = max(c.r_rel) if c.r_rel is not None else float("nan")
    A = float(c.overlap * r1 / length**2) if np.isfinite(r1) else None
    return {"xi": xi, "A": A}


def _refuse_curvature_set(problem, indices, exc) -> None:
    """[issue 30] A frictionless plan of m <= 6 contacts whose best set does not settle into a
    held equilibrium: PlanningError naming what first order leaves free and the motion that is
    least held (from K of the searched set at its screened preload)."""
    from .evaluate import screen

    s = problem.settings
    if problem.terms.frictional or s.contacts > 6:
        return
    idx = np.sort(np.asarray(indices))[None]
    r = screen(problem.terms, idx, s.min_force_fraction, s.total_force)
    L = np.linalg.inv(problem.L_inv)
    Kw = problem.terms.factors.stiffness(idx, r.forces)[0]
    rank = int(np.linalg.matrix_rank(problem.terms.G[idx[0]]))
    why = (f"they resist at most {rank} of its 6 motions to first order, and curvature "
           "(concave features: dimples, grooves, bores) does not hold the other "
           f"{6 - rank} in equilibrium at the best set found" if rank < s.contacts else
           f"their {s.contacts} normals are independent, so no preload with every contact "
           "loaded is in equilibrium at the best set found, and the search found none that is")
    raise PlanningError(
        f"no layout of {s.contacts} frictionless contacts found holds this part: {why} ({exc})"
        f"{_free_mode_text(L @ Kw @ L.T, problem)}; try more contacts (7 hold any part to first "
        "order) or --friction") from exc


def _free_mode_text(K, problem) -> str:
    """[issue 13] The least restrained motion as words: the screw axis of the lowest mode of
    K x = λ M x (twist about the centre of mass; docs/theory.md §10), e.g. ", which turns the
    part about the axis [0, 0, 1] through [0, 0, 12.5] mm"."""
    from scipy.linalg import eigh

    try:
        _, vec = eigh(np.asarray(K, float), problem.W)
    except (ValueError, np.linalg.LinAlgError):
        return ""
    v, w = vec[:3, 0], vec[3:, 0]
    sign = np.sign(w[np.argmax(np.abs(w))]) or 1.0     # eigenvectors have no sign: fix one
    v, w = sign * v, sign * w
    if np.linalg.norm(w) * problem.length < 0.5 * np.linalg.norm(v):
        return f", which translates the part along {np.round(v / np.linalg.norm(v), 3).tolist()}"
    axis = w / np.linalg.norm(w)
    point = np.asarray(problem.origin) + np.cross(w, v) / float(w @ w)
    pitch = float(w @ v) / float(w @ w)
    text = (f", which turns the part about the axis {(np.round(axis, 3) + 0.0).tolist()} "
            f"through {(np.round(point * 1e3, 2) + 0.0).tolist()} mm")       # + 0.0: no -0.0
    if abs(pitch) > 0.05 * problem.length:
        text += f" while moving {pitch * 1e3 * 2 * np.pi:.3g} mm along it per turn (a screw)"
    return text


def _public(ver: dict) -> dict:
    """The verification dict as written to plan.json (without internal bookkeeping)."""
    return {k: v for k, v in ver.items() if k != "failed_contacts"}


def _no_equilibrium_message(problem, cut: bool = False) -> str:
    """Why no contact set holds the part, in terms a user can act on: proven when the
    candidates together cannot hold it (the LP's escape twist), else what the search did not
    find — a search is not a proof that no set of m exists (``cut``: the time limit stopped
    it)."""
    from hertzfix.mechanics.preload import check_feasible

    s = problem.settings
    feas = check_feasible(problem.terms.G, f_min=1.0, scale=problem.length)
    if not feas.feasible and feas.escape_twist is not None:
        v, w = feas.escape_twist[:3], feas.escape_twist[3:]
        return (f"no contacts on the reachable surface can hold this part: it can move away from "
                f"every candidate along translation {np.round(v, 3).tolist()} with rotation "
                f"{np.round(w, 3).tolist()} rad/m (keep-out zones: {len(s.keep_out_normals)} "
                f"normal, {len(s.keep_out_boxes)} box"
                + (f"; --faces {len(s.faces)} faces" if s.faces else "")          # [issue 13]
                + (f"; --keep-out-face {len(s.keep_out_faces)}" if s.keep_out_faces else "")
                + "); remove a keep-out zone or use a smaller tip")
    if s.contacts <= 6 and not problem.terms.frictional:          # [issue 30]
        return (f"no layout of {s.contacts} frictionless contacts found holds this part: "
                f"{s.contacts} contacts in equilibrium resist at most {s.contacts - 1} of its 6 "
                "motions to first order (their preload needs linearly dependent normals), and "
                "the search found no layout where curvature (concave features: "
                "dimples, grooves, bores) holds the other motions in equilibrium among the "
                f"{len(problem.terms)} candidates"
                + (" before the time limit stopped it" if cut else "")
                + "; try more contacts (7 hold any part to first order) or --friction")
    return (f"the search found no set of {s.contacts} of the {len(problem.terms)} candidate "
            "contacts with an equilibrium preload"
            + (" before the time limit stopped it" if cut else "")
            + (" (the candidates together can hold the part, so such a set may exist)"
               if feas.feasible else "")
            + "; try a longer --time-limit, more --restarts, more contacts or --candidates")
