"""Planning under load (issue 12 item 4; docs/theory.md §11): keep only preloads that hold
every load case.

The layout comes from the search (frequency screen) and the refinement as without loads; this
module chooses its preload and checks it:

1. The preload program stays the convex stiffest-preload program of ``hertzfix.mechanics.preload``
(LMI
   + power cones, Clarabel, certified duality gap), with per-contact force bounds tightened for
   the loads: in the linear model the overlap of contact i changes by Δδ_ic = ∇δ_iᵀ K⁻¹ w_c
   under case c, so λ·w_c lifts it off when λ(−Δδ_ic) reaches δ_i and overloads it when
   δ_i + λΔδ_ic reaches the stress-limited overlap δ_lim,i. With margin M the forces must stay
   in the box  c_i (s M max_c(−Δδ_ic)⁺)^(3/2) <= f_i <= c_i (δ_lim,i − s M max_c(Δδ_ic)⁺)^(3/2)
   (Eq. 3), which for given Δδ is a box — the program with it is still convex and solved to
   its certified optimum.
2. Δδ depends on the preload (through K), so the box is a fixed point: solve, recompute Δδ at
   the new preload, re-solve; and every candidate preload is verified by the nonlinear
   equilibrium (``hertzfix.mechanics.loads``: exact sphere overlaps, one-sided contacts,
   multipliers by bracketing). While the verification fails, the safety factor s grows (×1.25).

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

from hertzfix.contact import point_stiffness_of_force
from hertzfix.errors import InfeasiblePreload, PlanningError
from hertzfix.geometry.surface import skew
from hertzfix.mechanics.frames import scaled_weight
from hertzfix.mechanics.loads import (
    analyze_loads,
    case_wrench,
    contact_force_limits,
    loads_from_dict,
    loads_to_dict,
)
from hertzfix.mechanics.locating import locating_report, locating_to_dict
from hertzfix.mechanics.quality import generalized_eigenvalues
from hertzfix.mechanics.stiffness import stiffness_matrix

from .evaluate import INFEASIBLE
from .finish import finish

__all__ = ["hold_loads", "deflection_weight", "load_box", "check_margins", "load_screen",
           "repair_layout", "problem_wrenches", "MAX_ROUNDS", "SAFETY_GROWTH"]

#: Rounds of the fixed point (solve, verify, tighten); each costs one conic re-solve and one
#: nonlinear check of every case. Measured: the example parts settle in 1–3.
MAX_ROUNDS = 8
#: Growth of the safety factor s on the linearized box after a failed verification: the
#: nonlinear margins differ from the linear ones by a few to ~20 % on the examples.
SAFETY_GROWTH = 1.25


def deflection_weight(origin, point, length):
    """W_x = Tᵀ diag(I, ℓ² I) T with T = [[I, −(x − o)^], [0, I]] (twist about o → about x;
    docs/theory.md §10–§11).

    origin, point : (3,) m;  length ℓ m  ->  (6, 6) SPD (kg-free: m², the units of |v_x|²).
    With K ⪰ λ W_x, the linear displacement of x under w obeys |u_x| <= sqrt(wᵀ W_x⁻¹ w) / λ.
    """
    T = np.eye(6)
    T[:3, 3:] = -skew(np.asarray(point, float) - np.asarray(origin, float))
    return T.T @ scaled_weight(1.0, length) @ T


def load_box(fin, wrenches, f_limit, margin, safety, f_floor):
    """The linearized box (lo, hi) (m,) N of module step 1 at the preload of ``fin``:
    Δδ = G K⁻¹ w (docs/theory.md §11), bounds through F = c δ^(3/2) (§6, Eq. 3).

    wrenches (C, 6) N, N·m; f_limit (m,) N; margin M; safety s; f_floor N.
    """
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
    multipliers >= margin (None: not below 1e3), and with friction no sliding below it."""
    for r in results:
        if not r.converged:
            return False, r.name, "no equilibrium under the load"
        if r.lift_off_multiplier is not None and r.lift_off_multiplier < margin:
            return False, r.name, f"lift-off at {r.lift_off_multiplier:.3g}× the load"
        if r.stress_multiplier is not None and r.stress_multiplier < margin:
            return False, r.name, f"stress limit at {r.stress_multiplier:.3g}× the load"
        slip = getattr(r, "slip_multiplier", None)       # [issue 28] with friction only
        if getattr(r, "friction", False) and slip is not None and slip < margin:
            return False, r.name, f"the part slides at {slip:.3g}× the load"
    return True, None, None


def _worst_deflection(results, name):
    vals = [np.linalg.norm(r.points[name]) for r in results if r.points.get(name) is not None]
    return float(max(vals)) if vals else None


def hold_loads(problem, contacts, fin, indices=None):
    """The preload of ``contacts`` that holds every load case with the settings' margin.

    Returns (Finished, report dict for plan.json). When this layout cannot hold the loads and
    ``indices`` (its candidate indices) are given, the layout is repaired by a load-aware swap
    search (:func:`repair_layout`, 7 contacts) and the preload chosen again. Raises
    PlanningError when no box preload holds the loads (the message names the case and why).
    """
    try:
        return _hold(problem, contacts, fin)
    except PlanningError as first:
        if indices is None or len(indices) != problem.terms.G.shape[1] + 1:
            raise
        loads = loads_from_dict(problem.settings.loads)
        new = repair_layout(problem, np.asarray(indices), loads,
                            float(problem.settings.load_margin))
        if new is None or set(new.tolist()) == set(np.asarray(indices).tolist()):
            raise first from None
        contacts = problem.terms.take(np.sort(new))
        fin, rep = _hold(problem, contacts, finish(problem, contacts))
        rep["layout_repaired"] = {"from": np.sort(indices).tolist(), "to": np.sort(new).tolist(),
                                  "reason": str(first)}
        return fin, rep


def _hold(problem, contacts, fin):
    """:func:`hold_loads` for a fixed layout."""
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
    f_limit = np.minimum(contact_force_limits(fin.grasp, s.criterion, s.safety_factor),
                         contacts.f_max)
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


def problem_wrenches(problem, loads):
    """Wrenches (C, 6) of the cases about the problem's origin (the centre of mass)."""
    out = []
    for c in loads.cases:
        F, p = c.forces, c.points
        if c.gravity is not None:
            F = np.vstack([F, problem.mass * c.gravity])
            p = np.vstack([p, problem.origin])
        out.append(np.concatenate([F.sum(0), np.cross(p - problem.origin, F).sum(0) + c.torque]))
    return np.array(out)


def _cubic_roots(a, b, d):
    """Positive roots (lower, upper) of a x³ − d x + b = 0 (a, d > 0, b >= 0), elementwise:
    the ends of {x > 0 : a x² + b / x <= d}; NaN where empty. Trigonometric (Viète) form."""
    p = -d / a
    q = b / a
    with np.errstate(invalid="ignore", divide="ignore"):
        r = 2 * np.sqrt(-p / 3)
        arg = np.clip(3 * q / (p * r), -1.0, 1.0)
        phi = np.arccos(arg) / 3
        x0 = r * np.cos(phi)                                # the largest root
        x1 = r * np.cos(phi - 4 * np.pi / 3)                # the middle root
        real = 4 * p**3 + 27 * q**2 <= 0
    lo = np.where(b > 0, x1, 0.0)
    return np.where(real, lo, np.nan), np.where(real, x0, np.nan)


def load_screen(problem, sets, wrenches, margin):
    """Load-aware scores of 7-contact sets (B, 7): the screened quality at the largest preload
    scale that holds every case in the linear box of the module docstring; below INFEASIBLE (by how
    far the scale window is empty) where no scale does; −inf without an equilibrium.

    For m = 7 the equilibrium preloads are f = s v (v the positive null vector of Gᵀ); the
    first-order K(s) = s^(1/3) K(1), so the overlap changes are Δδ(s) = s^(-1/3) Δδ(1), the
    lift-off bound is s >= max_i (c_i (M Δδ⁻_i)^(3/2) / v_i)^(2/3), and the stress bound
    (s v_i / c_i)^(2/3) + M s^(-1/3) Δδ⁺_i <= δ_lim,i is a cubic in x = s^(1/3).
    """
    t = problem.terms
    sets = np.atleast_2d(sets)
    G = t.G[sets]                                           # (B, 7, 6)
    c = t.c[sets]
    fmax = t.f_max[sets]
    _, _, Vt = np.linalg.svd(np.swapaxes(G, 1, 2))
    v = Vt[:, -1, :]
    v = v * np.sign(v.sum(axis=1, keepdims=True))
    vmax = np.abs(v).max(axis=1, keepdims=True)
    positive = (v > 1e-9 * vmax).all(axis=1)
    v = np.where(positive[:, None], v, 1.0)
    s_hi = np.min(fmax / v, axis=1)
    f_floor = problem.settings.min_force_fraction * fmax.min(axis=1)
    s_lo = np.max(f_floor[:, None] / v, axis=1)
    k1 = point_stiffness_of_force(v, c)                     # f′ at s = 1 (Eq. 3)
    K1 = stiffness_matrix(k1, np.zeros_like(k1), G)[1]       # first-order K at s = 1 (Eq. 10)
    K1 = K1 + 1e-12 * np.trace(K1, axis1=1, axis2=2)[:, None, None] * np.eye(6)
    dd = np.einsum("bij,bjc->bic", G, np.linalg.solve(K1, wrenches.T[None, :, :]))
    down = margin * np.maximum(-dd, 0).max(axis=2)          # (B, 7) at s = 1
    up = margin * np.maximum(dd, 0).max(axis=2)
    s_lift = np.max((c * down**1.5 / v) ** (2 / 3), axis=1)
    d_lim = np.cbrt((fmax / c) ** 2)
    a = np.cbrt((v / c) ** 2)                               # preload overlap = a s^(2/3)
    lo_x, hi_x = _cubic_roots(a, up, d_lim)
    ok_all = np.all(np.isfinite(hi_x), axis=1)
    s_need = np.maximum.reduce([s_lo, s_lift, np.nanmax(lo_x, axis=1) ** 3])
    s_top = np.minimum(s_hi, np.nanmin(hi_x, axis=1) ** 3)
    feasible = positive & ok_all & (s_need <= s_top)
    s_best = np.where(feasible, s_top, s_hi)
    Gw, Psiw = t.Gw[sets], t.Psiw[sets]
    Kw, _, _ = stiffness_matrix(k1 * np.cbrt(s_best)[:, None], v * s_best[:, None], Gw, Psiw)
    lam = np.linalg.eigvalsh(Kw)[:, 0]
    q = np.asarray(problem.quality(lam), dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        short = np.where(ok_all, np.log(np.maximum(s_need / s_top, 1.0)), 50.0)
    score = np.where(feasible, q, INFEASIBLE - short)
    return np.where(positive, score, -np.inf)


def repair_layout(problem, indices, loads, margin, max_rounds=20):
    """Swap search from ``indices`` (7 candidate indices) on :func:`load_screen`: first to a
    set that holds the loads in the linear box, then to the best such set. Returns the new
    indices, or None when no set reachable by swaps holds them."""
    w = problem_wrenches(problem, loads)
    n = len(problem.terms)
    cur = np.sort(indices)
    q_cur = float(load_screen(problem, cur[None, :], w, margin)[0])
    for _ in range(max_rounds):
        outside = np.setdiff1d(np.arange(n), cur)
        sets = np.repeat(cur[None, :], len(cur) * len(outside), axis=0)
        pos = np.repeat(np.arange(len(cur)), len(outside))
        sets[np.arange(len(sets)), pos] = np.tile(outside, len(cur))
        q = np.concatenate([load_screen(problem, sets[i:i + 2048], w, margin)
                            for i in range(0, len(sets), 2048)])
        b = int(np.argmax(q))
        if not q[b] > q_cur:
            break
        cur, q_cur = np.sort(sets[b]), float(q[b])
    return cur if q_cur > INFEASIBLE else None
