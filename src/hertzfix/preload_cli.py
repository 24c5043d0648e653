"""``hertzfix analyze --preload stiffest|nearest``: choose the contact forces of a grasp file.

The stress limit of every contact comes from ``--stress-fraction G`` (τ_max = 0.31 p_max at most
G σ_a, σ_a of the weaker body; FORMULAS §6); ``--total-force F`` bounds Σ f_i. With neither, G = 1
(the allowable stress itself) — the stiffest preload is unbounded without a limit. Every contact
carries at least MIN_FORCE_FRACTION of the smallest stress limit. The quality is λ_min of
K x = λ M x when the grasp has mass properties, else λ_min of the scaled K̄ (FORMULAS §10).
"""

from __future__ import annotations

import warnings

import numpy as np

from . import hertz
from .equilibrium import nearest_equilibrium
from .errors import InvalidInput
from .grasp import Grasp, hessians_at
from .preload import scaled_weight, stiffest_preload
from .quality import characteristic_length, spatial_inertia

__all__ = ["choose_preload", "MIN_FORCE_FRACTION", "force_limits"]

#: Smallest force of any contact, as a fraction of the smallest stress limit: "every contact
#: loaded" (DESIGN.md) with a margin that survives solver tolerances (forces accurate to ~1e-8).
MIN_FORCE_FRACTION = 0.05


def force_limits(grasp: Grasp, stress_fraction: float):
    """Stress-limited force of every contact (m,) N (FORMULAS §6), and the Hertz laws."""
    if not 0 < stress_fraction <= 1:
        raise InvalidInput(f"--stress-fraction must be in (0, 1], got {stress_fraction}")
    _, grads, _, _, E_star, law, allow = grasp.contact_geometry()
    if not np.all(np.isfinite(allow)):
        raise InvalidInput("a stress limit needs an allowable stress for the materials "
                           "(give 'allowable_stress' in the material)")
    p_allow = hertz.allowable_pressure(allow, stress_fraction)
    d_max = hertz.stress_limited_overlap(p_allow, E_star, law.r_rel, law.beta2)
    return law.force(d_max), grads, law, E_star


def choose_preload(grasp: Grasp, args):
    """(grasp with the chosen forces, a one-line note, extra JSON fields) for the CLI."""
    gamma = 1.0 if args.stress_fraction is None and args.total_force is None \
        else args.stress_fraction
    if args.total_force is not None and not args.total_force > 0:
        raise InvalidInput(f"--total-force must be > 0 N, got {args.total_force}")
    f_max, G, law, E_star = force_limits(grasp, gamma) if gamma is not None else \
        (None, *force_limits(grasp, 1.0)[1:])
    if f_max is None:
        f_min = MIN_FORCE_FRACTION * args.total_force / grasp.m
    else:
        f_min = MIN_FORCE_FRACTION * float(np.min(f_max))
    mp = grasp.mass_properties
    length = args.length if args.length is not None else characteristic_length(grasp.points, mp)
    extra = {"program": args.preload, "stress_fraction": gamma, "total_force": args.total_force,
             "min_force": f_min}
    if args.preload == "stiffest":
        if mp is not None:
            W = spatial_inertia(mp.mass, mp.center_of_mass - grasp.origin, mp.inertia)
            extra["objective"] = "lambda_min(K, M) (natural frequencies)"
        else:
            W = scaled_weight(float(np.mean(E_star)) * length, length)
            extra["objective"] = "lambda_min of the scaled K"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = stiffest_preload(G, law.c, W, f_max=f_max, f_min=f_min, total=args.total_force,
                                   hessian=lambda d: hessians_at(grasp, d), length=length)
        forces = np.asarray(res.forces, dtype=float)
        extra.update(status=res.status, lambda_min=res.lambda_min, dual_bound=res.dual_bound,
                     gap=res.gap, fixed_point_iterations=res.iterations)
        at_max, at_min, budget = res.at_max, res.at_min, res.budget_active
        rel = res.gap / abs(res.lambda_min) if res.lambda_min else float("nan")
        extra["relative_gap"] = rel
        note = f"stiffest ({res.status}, relative duality gap {rel:.2g})"
    else:
        target = np.where(np.isfinite(grasp.forces), grasp.forces,
                          law.force(np.where(np.isfinite(grasp.overlaps), grasp.overlaps, 0.0)))
        if np.all(target <= 0):
            target = f_max if f_max is not None else np.full(grasp.m, args.total_force / grasp.m)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = nearest_equilibrium(G, target, f_max=f_max, f_min=f_min,
                                      total=args.total_force, length=length)
        forces = np.asarray(res.forces, dtype=float)
        extra.update(status=res.status, distance=res.distance, target=target.tolist())
        at_max, at_min, budget = res.at_max, res.at_min, res.budget_active
        note = f"nearest equilibrium ({res.status}, ‖f − target‖ = {res.distance:.4g} N)"
    extra.update(forces=forces.tolist(), at_stress_limit=np.asarray(at_max).tolist(),
                 at_min_force=np.asarray(at_min).tolist(), budget_active=bool(budget),
                 warnings=[str(w.message) for w in caught])
    if f_max is not None:
        extra["force_limits"] = np.asarray(f_max).tolist()
    active = []
    if np.any(at_max):
        active.append(f"stress limit at contacts {', '.join(map(str, np.flatnonzero(at_max)))}")
    if np.any(at_min):
        active.append(f"minimum force at {', '.join(map(str, np.flatnonzero(at_min)))}")
    if budget:
        active.append("total-force budget")
    note += "; active: " + ("; ".join(active) if active else "none")
    return grasp.with_forces(forces), note, {"preload": extra}
