"""``hertzfix analyze --preload stiffest|nearest``: choose the contact forces of a grasp file.

Every contact's largest force is first yield of the weaker body divided by ``--safety-factor S``
(default 1.5; Tresca, or von Mises with ``--criterion von-mises``) or the Hertz validity limit
a ≤ 0.1 r, whichever is smaller (docs/theory.md §6, §6b; :mod:`hertzfix.contact.limits`);
``--total-force F`` bounds Σ f_i. Without a known yield strength of both bodies the programs
refuse, naming the body and the field — unless ``--total-force`` bounds the forces, in which case
only the validity limit applies. Every contact carries at least MIN_FORCE_FRACTION of the
smallest force limit. The quality is λ_min of K x = λ M x when the grasp has mass properties,
else λ_min of the scaled K̄ (docs/theory.md §10).

When any contact has friction μ > 0 the programs are those with Coulomb friction cones
(docs/theory.md §18, :mod:`hertzfix.mechanics.preload.friction`): the chosen grasp carries the
normal forces and the tangential forces on the part, and the JSON says which program ran
(``friction_program``) and the smallest common μ that admits a preload (``mu_min``).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from hertzfix.contact.limits import force_limits
from hertzfix.errors import InvalidInput
from hertzfix.mechanics.frames import scaled_weight
from hertzfix.mechanics.grasp import Grasp, hessians_at
from hertzfix.mechanics.preload import nearest_equilibrium, stiffest_preload
from hertzfix.mechanics.preload.friction import (
    min_friction,
    nearest_equilibrium_friction,
    stiffest_preload_friction,
    tangent_basis,
    tangential_hessians,
    tangential_wrenches,
)
from hertzfix.mechanics.quality import characteristic_length, spatial_inertia

__all__ = ["choose_preload", "MIN_FORCE_FRACTION", "refuse_stress_fraction"]

#: Smallest force of any contact, as a fraction of the smallest force limit: "every contact
#: loaded" (DESIGN.md) with a margin that survives solver tolerances (forces accurate to ~1e-8).
MIN_FORCE_FRACTION = 0.05


def refuse_stress_fraction(args):
    """The first version's ``--stress-fraction`` is refused with what to use instead."""
    if getattr(args, "stress_fraction", None) is not None:
        raise InvalidInput("--stress-fraction is no longer supported: contacts are now limited to "
                           "first yield of the weaker body divided by --safety-factor S (default "
                           "1.5), with --criterion tresca (default) or von-mises")


def _friction_stiffness_coefficients(grasp: Grasp, forces):
    """The contacts' tangent directions (the ellipse axes) and the coefficients of k_t = κ N^{1/3}
    (N/m per N^{1/3}, (m, 2)) and k_θ = κθ N (N·m/rad per N, (m,)), from the analysis of the
    grasp preloaded with ``forces`` (docs/theory.md §17, §18: a ∝ N^{1/3} at a fixed ellipse)."""
    from hertzfix.mechanics.grasp import analyze

    a = analyze(dataclasses.replace(grasp.with_forces(forces),
                                    tangential_forces=np.zeros((grasp.m, 3))))
    D = np.array([c.tangential_directions for c in a.contacts], dtype=float)
    kt = np.array([c.tangential_stiffness for c in a.contacts], dtype=float)
    kth = np.array([c.torsional_stiffness or 0.0 for c in a.contacts], dtype=float)
    f = np.asarray(forces, dtype=float)
    return D, kt / np.cbrt(f)[:, None], kth / f


def _choose_friction(grasp: Grasp, args, G, law, f_max, f_min, length, W, target):
    """The cone programs (docs/theory.md §18) for a grasp with friction: (forces (m,), tangential
    forces (m, 3), extra fields, at_max, at_min, budget, note)."""
    mu = np.asarray(grasp.friction, dtype=float)
    Gt = tangential_wrenches(grasp.points, tangent_basis(grasp.normals), grasp.origin)
    mf = min_friction(G, Gt, f_min=f_min, length=length)
    extra = {"friction_program": None, "mu_min": mf.mu if np.isfinite(mf.mu) else None,
             "mu_min_method": mf.method}
    near = nearest_equilibrium_friction(G, Gt, mu, target, f_max=f_max, f_min=f_min,
                                        total=args.total_force, length=length)
    if args.preload == "nearest":
        extra.update(friction_program="nearest-equilibrium SOCP with friction cones",
                     status=near.status, distance=near.distance, target=target.tolist(),
                     max_friction_ratio=float(np.nanmax(near.friction_ratio)))
        note = (f"nearest equilibrium with friction cones ({near.status}, ‖N − target‖ = "
                f"{near.distance:.4g} N)")
        return (near.forces, near.tangential_forces, extra, near.at_max, near.at_min,
                near.budget_active, note)
    D, kt, kth = _friction_stiffness_coefficients(grasp, near.forces)
    Gt = tangential_wrenches(grasp.points, D, grasp.origin)
    D2u = tangential_hessians(grasp.points, D, grasp.origin)
    kt = np.where((mu > 0)[:, None], kt, 0.0)
    # the cone's edge is where Cattaneo-Mindlin's tangent stiffness vanishes and the stiffest
    # program likes to sit: keep a fraction of it (--friction-use), or what equilibrium needs
    use = float(getattr(args, "friction_use", 1.0))
    mu_f = mu[mu > 0]
    need = (1.01 * mf.mu / float(mu_f.min())) if np.isfinite(mf.mu) and len(mu_f) else 1.0
    use = min(1.0, max(use, need))
    res = stiffest_preload_friction(G, Gt, D2u, mu, law.c, kt, W, f_max=f_max, f_min=f_min,
                                    total=args.total_force,
                                    hessian=lambda d: hessians_at(grasp, d),
                                    torsion_coef=np.where(grasp.torsion, kth, 0.0),
                                    length=length, cone_fraction=use)
    extra["friction_use"] = use
    rel = res.gap / abs(res.lambda_min) if res.lambda_min else float("nan")
    extra.update(friction_program="stiffest-preload conic program with friction cones",
                 status=res.status, lambda_min=res.lambda_min, dual_bound=res.dual_bound,
                 gap=res.gap, relative_gap=rel, fixed_point_iterations=res.iterations,
                 max_friction_ratio=float(np.nanmax(res.friction_ratio)))
    note = f"stiffest with friction cones ({res.status}, relative duality gap {rel:.2g})"
    return (res.forces, res.tangential_forces, extra, res.at_max, res.at_min, res.budget_active,
            note)


def choose_preload(grasp: Grasp, args):
    """(grasp with the chosen forces, a one-line note, extra JSON fields) for the CLI."""
    refuse_stress_fraction(args)
    if args.total_force is not None and not args.total_force > 0:
        raise InvalidInput(f"--total-force must be > 0 N, got {args.total_force}")
    f_max, G, law, E_star, lim = force_limits(grasp, args.criterion, args.safety_factor,
                                              need_stress=args.total_force is None)
    f_min = MIN_FORCE_FRACTION * float(np.min(f_max))
    if args.total_force is not None:
        f_min = min(f_min, MIN_FORCE_FRACTION * args.total_force / grasp.m)
    mp = grasp.mass_properties
    length = args.length if args.length is not None else characteristic_length(grasp.points, mp)
    extra = {"program": args.preload, "criterion": args.criterion,
             "safety_factor": args.safety_factor, "total_force": args.total_force,
             "min_force": f_min, "limits": list(lim.limit),
             "stress_limit_known": bool(np.all(np.isfinite(lim.force_limit)))}
    if mp is not None:
        W = spatial_inertia(mp.mass, mp.center_of_mass - grasp.origin, mp.inertia)
        objective = "lambda_min(K, M) (natural frequencies)"
    else:
        W = scaled_weight(float(np.mean(E_star)) * length, length)
        objective = "lambda_min of the scaled K"
    tangential = None
    if np.any(np.asarray(grasp.friction) > 0):
        if args.preload == "stiffest":
            extra["objective"] = objective
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            forces, tangential, fx, at_max, at_min, budget, note = _choose_friction(
                grasp, args, G, law, f_max, f_min, length, W, _target(grasp, law, f_max, args))
        extra.update(fx)
    elif args.preload == "stiffest":
        extra["objective"] = objective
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
        target = _target(grasp, law, f_max, args)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            near = nearest_equilibrium(G, target, f_max=f_max, f_min=f_min,
                                       total=args.total_force, length=length)
        forces = np.asarray(near.forces, dtype=float)
        extra.update(status=near.status, distance=near.distance, target=target.tolist())
        at_max, at_min, budget = near.at_max, near.at_min, near.budget_active
        note = f"nearest equilibrium ({near.status}, ‖f − target‖ = {near.distance:.4g} N)"
    extra.update(forces=forces.tolist(), at_stress_limit=np.asarray(at_max).tolist(),
                 at_min_force=np.asarray(at_min).tolist(), budget_active=bool(budget),
                 warnings=[str(w.message) for w in caught])
    extra["force_limits"] = np.asarray(f_max).tolist()
    active = []
    for kind in ("stress", "validity"):
        idx = [i for i in np.flatnonzero(at_max) if lim.limit[i] == kind]
        if idx:
            active.append(f"{kind} limit at contacts {', '.join(map(str, idx))}")
    if np.any(at_min):
        active.append(f"minimum force at {', '.join(map(str, np.flatnonzero(at_min)))}")
    if budget:
        active.append("total-force budget")
    note += "; active: " + ("; ".join(active) if active else "none")
    out = grasp.with_forces(forces)
    if tangential is not None:
        extra["tangential_forces"] = np.asarray(tangential).tolist()
        out = dataclasses.replace(out, tangential_forces=tangential)
    return out, note, {"preload": extra}


def _target(grasp: Grasp, law, f_max, args):
    """The nearest program's target forces: the grasp's forces, else those of its overlaps,
    else the force limits (or the budget shared out)."""
    target = np.where(np.isfinite(grasp.forces), grasp.forces,
                      law.force(np.where(np.isfinite(grasp.overlaps), grasp.overlaps, 0.0)))
    if np.all(target <= 0):
        target = f_max if args.total_force is None else \
            np.minimum(f_max, args.total_force / grasp.m)
    return target
