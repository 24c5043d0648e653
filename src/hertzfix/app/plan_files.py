"""Plan files: a plan's folder — plan.png, convergence.png, plan.html and plan.json.

The application layer's writer of what ``hertzfix plan`` and ``hf.Plan.save`` leave on disk
(each file atomically, plan.json last: a folder whose plan.json exists holds a complete plan).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hertzfix.files import write_bytes_atomic, write_json_atomic
from hertzfix.planners.api import PlanResult
from hertzfix.processes import ForkedCall, fork_available

from .html import write_page
from .render import PLAN_HALVES, compose_plan, draw_plan_half, plan_scene, render_convergence

__all__ = ["write_plan"]


def _load_subtitle(result: PlanResult) -> str:
    """The load results for plan.png: cases held and the smallest margin."""
    if result.loads is None:
        return ""
    cases = result.loads["cases"]
    mults = [x for c in cases for x in (c["lift_off_multiplier"], c["stress_multiplier"])
             if x is not None]
    low = f", smallest margin {min(mults):.3g}×" if mults else ""
    text = f"; {len(cases)} load cases hold{low}"
    d = result.loads.get("deflection")
    if d and d["worst_m"] is not None:
        text += f"; worst |u_{d['point']}| {d['worst_m'] * 1e6:.3g} µm"
    return text


def write_plan(result: PlanResult, out_dir, render=True, html=None, jobs=1) -> dict:
    """Write DIR/plan.png, DIR/convergence.png, DIR/plan.html and then DIR/plan.json, each
    atomically (the JSON last: a folder whose plan.json exists holds a complete plan).
    ``render`` draws the PNGs; ``html`` writes the page (default: as ``render``). With ``jobs``
    >= 2 (the cores ``hertzfix plan --jobs`` was given), plan.png's orthographic half is drawn
    in a forked child process while this one draws its isometric half, convergence.png and the
    page (the same bytes as a serial run); if the child fails, that half is drawn again here, so
    that its error is raised as in a serial run. Returns the plan dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_dict()
    p = result.problem
    g = result.finished.grasp
    a = result.finished.analysis
    page = render if html is None else html
    child = None
    if render:
        unit = "Hz" if p.settings.objective == "frequency" else ""
        scene = plan_scene(
            p.part.mesh, g.points, g.normals, g.forces,
            title=f"{Path(p.part.path).name}: {g.m} contacts, tip r = "
                  f"{p.settings.tip_radius * 1e3:.3g} mm",
            subtitle=f"{p.settings.objective}: {result.quality:.4g} {unit}  "
                     f"(stable: {'yes' if a.stable else 'no'})" + _load_subtitle(result),
            stress_ratio=np.array([c.stress_ratio for c in a.contacts]), units="mm",
            face_labels=[f"{c.get('face', c.get('region'))} {c['surface']}"
                         for c in data["geometry"]["contacts"]]
            if "geometry" in data else None)    # [issue 13] label the faces
        iso, views = PLAN_HALVES
        if jobs >= 2 and fork_available():
            child = ForkedCall(lambda: draw_plan_half(scene, views), name="hertzfix-plan.png")
    try:
        if render:
            pixels = {iso: draw_plan_half(scene, iso)}
            if child is None:
                pixels[views] = draw_plan_half(scene, views)
            curves = result.trace.curves()
            if curves:
                render_convergence(out / "convergence.png", curves,
                                   title=f"{p.settings.planner}: best quality against time",
                                   ylabel="lowest natural frequency (Hz)"
                                   if p.settings.objective == "frequency" else "λ_min of K̄")
        if page:
            write_page(out / "plan.html", data, p.part.mesh)
        if child is not None:
            got = child.result()
            # its error, if it failed, is raised here as in a serial run
            pixels[views] = got if got is not None else draw_plan_half(scene, views)
    finally:
        if child is not None:
            child.close()
    if render:
        write_bytes_atomic(out / "plan.png", compose_plan([pixels[h] for h in PLAN_HALVES]))
    write_json_atomic(out / "plan.json", data)
    return data
