"""Planning under load (issue 12 item 4): keep only preloads that hold every load case.

The layout comes from the search (frequency screen) and the refinement as without loads; this
module chooses its preload and checks it:

1. The preload program stays the convex stiffest-preload program of ``hertzfix.preload`` (LMI
   + power cones, Clarabel, certified duality gap), with per-contact force bounds tightened for
   the loads: in the linear model the overlap of contact i changes by Δδ_ic = ∇δ_iᵀ K⁻¹ w_c
   under case c, so λ·w_c lifts it off when λ(−Δδ_ic) reaches δ_i and overloads it when
   δ_i + λΔδ_ic reaches the stress-limited overlap δ_lim,i. With margin M the forces must stay
   in the box  c_i (s M max_c(−Δδ_ic)⁺)^(3/2) <= f_i <= c_i (δ_lim,i − s M max_c(Δδ_ic)⁺)^(3/2)
   (Eq. 3), which for given Δδ is a box — the program with it is still convex and solved to
   its certified optimum.
2. Δδ depends on the preload (through K), so the box is a fixed point: solve, recompute Δδ at
   the new preload, re-solve; and every candidate preload is verified by the nonlinear
   equilibrium (``hertzfix.loads``: exact sphere overlaps, one-sided contacts, multipliers by
   bracketing). While the verification fails, the safety factor s grows (×1.25).

What is proven: the returned preload holds every case with lift-off and stress multipliers
>= M in the nonlinear model (verified, not assumed), and it is the stiffest preload (certified
optimum of the convex program) within the tightened box. It is not proven the stiffest of all
preloads that hold the loads: the box is a sufficient (linearized, safety-factored) condition.

``deflection:NAME`` replaces the program's weight M (natural frequencies) by
W_x = Tᵀ diag(I, ℓ² I) T, T the twist transfer to the named point x: since K ⪰ λ W_x implies
|u_x| <= sqrt(wᵀ W_x⁻¹ w) / λ = sqrt(|F|² + |τ_x|²/ℓ²) / λ for the linear model, maximizing
λ_min(K, W_x) minimizes a proven upper bound on the worst displacement of x over the cases. The
exact (nonlinear) worst displacement is reported next to the bound.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hertzfix.errors import InfeasiblePreload, PlanningError
from hertzfix.loads import (
    analyze_loads,
    case_wrench,
    contact_force_limits,
    loads_from_dict,
    loads_to_dict,
)
from hertzfix.locating import locating_report, locating_to_dict
from hertzfix.quality import generalized_eigenvalues
from hertzfix.surface import skew

from .finish import finish

__all__ = ["hold_loads", "deflection_weight", "load_box", "check_margins", "MAX_ROUNDS",
           "SAFETY_GROWTH"]

#: Rounds of the fixed point (solve, verify, tighten); each costs one conic re-solve and one
#: nonlinear check of every case. Measured: the example parts settle in 1–3.
MAX_ROUNDS = 8
#: Growth of the safety factor s on the linearized box after a failed verification: the
#: nonlinear margins differ from the linear ones by a few to ~20 % on the examples.
SAFETY_GROWTH = 1.25


def deflection_weight(origin, point, length):
    """W_x = Tᵀ diag(I, ℓ² I) T with T = [[I, −(x − o)^], [0, I]] (twist about o → about x).

    origin, point : (3,) m;  length ℓ m  ->  (6, 6) SPD (kg-free: m², the units of |v_x|²).
    With K ⪰ λ W_x, the linear displacement of x under w obeys |u_x| <= sqrt(wᵀ W_x⁻¹ w) / λ.
    """
    T = np.eye(6)
    T[:3, 3:] = -skew(np.asarray(point, float) - np.asarray(origin, float))
    D = np.diag([1.0, 1.0, 1.0, length**2, length**2, length**2])
    return T.T @ D @ T


def load_box(fin, wrenches, f_limit, margin, safety, f_floor):
    """The linearized box (lo, hi) (m,) N of module step 1 at the preload of ``fin``."""
    a = fin.analysis
    G = np.array([c.gradient for c in a.contacts])
    dd = G @ np.linalg.solve(a.K, np.asarray(wrenches, float).T)      # (m, cases) m per load
    law = fin.grasp.contact_geometry()[5]
    d_lim = law.overlap(f_limit)
    down = safety * margin * np.maximum(-dd, 0).max(axis=1)
    up = safety * margin * np.maximum(dd, 0).max(axis=1)
    lo = np.maximum(law.force(down), f_floor)
    hi = law.force(np.maximum(d_lim - up, 0.0))
    return lo, hi


def check_margins(results, margin):
    """(ok, worst case name, reason) — every case converged with lift-off and stress
    multipliers >= margin (None: not below 1e3)."""
    for r in results:
        if not r.converged:
            return False, r.name, "no equilibrium under the load"
        if r.lift_off_multiplier is not None and r.lift_off_multiplier < margin:
            return False, r.name, f"lift-off at {r.lift_off_multiplier:.3g}× the load"
        if r.stress_multiplier is not None and r.stress_multiplier < margin:
            return False, r.name, f"stress limit at {r.stress_multiplier:.3g}× the load"
    return True, None, None


def _worst_deflection(results, name):
    vals = [np.linalg.norm(r.points[name]) for r in results if r.points.get(name) is not None]
    return float(max(vals)) if vals else None


def hold_loads(problem, contacts, fin):
    """The preload of ``contacts`` that holds every load case with the settings' margin.

    Returns (Finished, report dict for plan.json). Raises PlanningError when no box preload
    of this layout holds the loads (the message names the case and why).
    """
    s = problem.settings
    loads = loads_from_dict(s.loads)
    margin = float(s.load_margin)
    name = s.deflection_point
    if name is not None and name not in loads.points:
        raise PlanningError(f"--objective deflection:{name}: no point '{name}' in the loads' "
                            f"points ({', '.join(loads.points) or 'none'})")
    W = problem.W
    if name is not None:
        W = deflection_weight(problem.origin, loads.points[name], problem.length)
        fin = finish(problem, contacts, W=W)
    f_limit = np.minimum(contact_force_limits(fin.grasp, s.stress_fraction), contacts.f_max)
    f_floor = s.min_force_fraction * float(contacts.f_max.min())
    safety, rounds, history = 1.0, 0, []
    wrenches = None
    while True:
        rounds += 1
        results = analyze_loads(fin.grasp, fin.analysis, loads, f_limit)
        ok, case, why = check_margins(results, margin)
        history.append({"round": rounds, "safety": safety, "holds": ok,
                        "total_force": float(np.sum(fin.grasp.forces)),
                        "quality": fin.quality, "failed_case": case, "reason": why})
        if ok:
            break
        if rounds >= MAX_ROUNDS:
            raise PlanningError(f"the planned layout cannot hold load case '{case}' with margin "
                                f"{margin:g} ({why}) after {rounds} preload rounds; try more "
                                "contacts, a larger tip, a lower --load-margin or lighter loads")
        if wrenches is None:
            wrenches = np.array([case_wrench(c, fin.grasp) for c in loads.cases])
        else:
            safety *= SAFETY_GROWTH
        lo, hi = load_box(fin, wrenches, f_limit, margin, safety, f_floor)
        if np.any(lo > hi):
            i = int(np.flatnonzero(lo > hi)[0])
            raise PlanningError(f"the planned layout cannot hold load case '{case}' with margin "
                                f"{margin:g} ({why}): contact {i} would need at least "
                                f"{lo[i]:.3g} N not to lift off and at most {hi[i]:.3g} N to stay "
                                "within its stress limit; try more contacts, a larger tip or a "
                                "lower --load-margin")
        try:
            fin = finish(problem, replace(contacts, f_max=hi), W=W, f_min=lo)
        except InfeasiblePreload as exc:
            raise PlanningError(f"the planned layout cannot hold load case '{case}' with margin "
                                f"{margin:g} ({why}): no equilibrium preload keeps every contact "
                                f"between its lift-off and stress bounds ({exc}); try more "
                                "contacts, a larger tip, a lower --load-margin or lighter "
                                "loads") from None
    rep = {"format": "hertzfix.loads/1 results", "margin": margin, "rounds": history,
           "cases": loads_to_dict(results), "holds": True,
           "locating": locating_to_dict(locating_report(fin.grasp, fin.analysis, loads.points)),
           "preload_convex": True,
           "preload_note": "stiffest preload (certified convex optimum) within force bounds "
                           "tightened by the linearized overlap changes; verified by the "
                           "nonlinear equilibrium"}
    if name is not None:
        Wi = np.linalg.inv(W)
        lam = float(generalized_eigenvalues(fin.analysis.K, W)[0])
        wr = np.array([case_wrench(c, fin.grasp) for c in loads.cases])
        bound = float(np.sqrt(np.einsum("ci,ij,cj->c", wr, Wi, wr)).max() / lam)
        rep["deflection"] = {"point": name, "worst_m": _worst_deflection(results, name),
                             "linear_bound_m": bound, "lambda_min_Kx": lam}
    return fin, rep
