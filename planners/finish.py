"""Finish a plan: the stiffest preload for the chosen contacts, and the full analysis.

The search works with screened preloads (planners.evaluate). For the answer, the contacts'
forces come from the convex stiffest-preload program (hertzfix.mechanics.preload, Clarabel, with
Ψ(δ) iterated to its fixed point and a certified dual bound), and the grasp is re-evaluated by the
core's generic analysis (hertzfix.mechanics.grasp.analyze) — the same path ``hertzfix analyze
plan.json`` takes, so the plan file re-evaluates to the same K.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hertzfix.mechanics.batch import contact_terms
from hertzfix.mechanics.grasp import Analysis, Finger, Grasp, MassProperties, analyze
from hertzfix.mechanics.preload import PreloadResult, stiffest_preload

from .problem import ContactSet

__all__ = ["Finished", "finish"]


@dataclass(frozen=True)
class Finished:
    """grasp (with the chosen forces), analysis, preload (program result), quality (objective's
    value from the analysis: Hz or λ_min of K̄)."""

    grasp: Grasp
    analysis: Analysis
    preload: PreloadResult
    quality: float


def finish(problem, contacts: ContactSet, W=None, f_min=None) -> Finished:
    """Stiffest preload of ``contacts`` (bounds ``contacts.f_max``; ``f_min`` (m,) N or the
    settings' floor; weight ``W`` (6, 6) or the problem's) and the full analysis."""
    s = problem.settings
    m = len(contacts)
    tip = np.full(m, s.tip_radius)
    Es = np.full(m, problem.E_star)

    def hessian_at(delta):
        return contact_terms(contacts.points, contacts.normals, contacts.k, contacts.directions,
                             tip, Es, delta, problem.origin).hessians

    if f_min is None:
        f_min = s.min_force_fraction * float(contacts.f_max.min())
    res = stiffest_preload(contacts.G, contacts.c, problem.W if W is None else W,
                           f_max=contacts.f_max, f_min=f_min,
                           total=s.total_force, hessian=hessian_at, length=problem.length)
    finger = Finger("sphere", s.tip_material, radius=s.tip_radius)
    grasp = Grasp(points=contacts.points, normals=contacts.normals,
                  part_curvatures=contacts.k, part_directions=contacts.directions,
                  fingers=(finger,) * m, part_material=s.part_material,
                  overlaps=np.full(m, np.nan), forces=np.asarray(res.forces, dtype=float),
                  origin=np.asarray(problem.origin, dtype=float),
                  mass_properties=MassProperties(problem.mass, np.asarray(problem.origin, float),
                                                 np.asarray(problem.inertia, float)))
    analysis = analyze(grasp, length=problem.length, criterion=s.criterion,
                       safety_factor=s.safety_factor)
    if s.objective == "frequency":
        quality = float(analysis.natural_frequencies[0])
    else:
        quality = float(analysis.scaled_lambda_min)
    return Finished(grasp, analysis, res, quality)
