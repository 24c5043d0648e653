"""The event search of the load analysis (docs/theory.md §11, §19, §21): the four searches of a
frictional case share one path (``PathRecord``) and give the multipliers of four independent
searches to tol.multiplier_rtol with fewer solves; a clamp's plunger solve stops at round-off."""

from pathlib import Path

import numpy as np
import pytest

import hertzfix.mechanics.loads.equilibrium as eq
from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.loads import (
    contact_model,
    find_multiplier,
    loads_from_dict,
    reference_pose,
    solve_equilibrium,
)
from hertzfix.mechanics.loads.cases import loads_stiffness
from hertzfix.mechanics.loads.events import EVENT_RTOL, PathRecord, _first_multiplier
from hertzfix.mechanics.loads.reader import _point_loads, case_wrench
from hertzfix.tol import tol

EX = Path(__file__).resolve().parents[1] / "examples"


def _case(grasp_file, case, friction=None):
    g = load_grasp(EX / "grasps" / grasp_file, friction=friction)
    a = analyze(g)
    model = contact_model(g, a)
    ref = reference_pose(model)
    c = loads_from_dict({"format": "hertzfix.loads/1", "cases": [case]}).cases[0]
    F, p = _point_loads(c, g)
    K, stable = loads_stiffness(model, a)
    first = _first_multiplier(model, K, case_wrench(c, g), stable)
    count = {"n": 0}

    def solve(lam, start):
        count["n"] += 1
        return solve_equilibrium(model, lam * F, p, lam * c.torque, start=start, rtol=EVENT_RTOL)
    return model, ref, solve, first, count


@pytest.mark.parametrize("grasp_file, case", [
    ("three_finger.json", {"name": "push_x", "force": [1.0, 0, 0]}),
    ("three_finger.json", {"name": "twist_z", "torque": [0, 0, 0.01]}),
    ("shaft_vblock.json", {"name": "weight", "gravity": [0, 0, -9.81]}),
])
def test_shared_path_gives_the_independent_searches_multipliers(grasp_file, case):
    """Four independent searches (each its own path from λ = 0) and the shared path of
    analyze_case (lift, stress, slip, first_slip in that order, the first-slip search resumed
    from the recorded equilibria; the others take their own steps, a step another search
    made (λ to 13 digits, same start) not solved again): the same multipliers to
    tol.multiplier_rtol (lift exactly), with fewer solves (177 → 58 for the twist; the
    shaft's first slip resumed takes 4 more than its own path). The shaft in its V-block
    under 20× its weight loses its top contacts and has all others in full slip: the solver
    fails near 19.2× from close starts although equilibria exist beyond (its own path's steps
    jump over them): the slip search, which only its own failures end, still finds none below
    1e3. The three-finger grasp twisted about its axis slides (no equilibrium) at 5.4×."""
    from hertzfix.mechanics.loads.cases import contact_force_limits
    model, ref, solve, first, count = _case(grasp_file, case, friction=0.2
                                            if grasp_file.startswith("shaft") else None)
    d_limit = model.law.overlap(contact_force_limits(model.grasp))
    kinds = [("lift", None), ("stress", d_limit), ("slip", None), ("first_slip", None)]
    alone = [find_multiplier(model, solve, ref, w, d, first=first) for w, d in kinds]
    n_alone = count["n"]
    count["n"] = 0
    rec = PathRecord(solve)
    shared = [find_multiplier(model, solve, ref, w, d, first=first, record=rec,
                              resume=w == "first_slip") for w, d in kinds]
    print(f"alone {alone} ({n_alone} solves), shared {shared} ({count['n']} solves)")
    if case["name"] == "twist_z":      # where the part slides the shared path saves most
        assert count["n"] <= 0.5 * n_alone
    elif case["name"] == "push_x":
        assert count["n"] < n_alone
    assert shared[0] == alone[0]
    for x, y in zip(alone, shared, strict=True):
        assert (x is None) == (y is None)
        if x is not None:
            assert y == pytest.approx(x, rel=tol.multiplier_rtol)
    if grasp_file.startswith("shaft"):
        assert alone[2] is None and alone[0] == pytest.approx(19.0659, rel=1e-5)


def test_the_clamp_plunger_solve_stops_at_round_off(monkeypatch):
    """The pad box's plunger solve (two force-controlled clamps): at a displaced pose it takes
    at most 3 overlap evaluations before the final one (a linear pad: one exact Newton step,
    then a round-off step), and its overlaps equal those of the solve run to its 30 iterations
    (the round-off floor off) to their round-off, 16 ε max|x − o| (1e-16 m here; the overlaps
    are ~1e-6 m)."""
    g = load_grasp(EX / "grasps" / "box_321_clamped.json")
    model = contact_model(g, analyze(g))
    t, R = np.array([1e-7, -2e-7, 3e-7]), eq.rotation_matrix(np.array([1e-5, 2e-5, -1e-5]))
    calls = {"n": 0}
    inner = eq.overlaps

    def counted(*a, **k):
        calls["n"] += 1
        return inner(*a, **k)
    monkeypatch.setattr(eq, "overlaps", counted)
    d1, g1 = eq._clamp_overlaps(model, t, R, None)
    fast = calls["n"]
    monkeypatch.setattr(eq, "CLAMP_ROUNDOFF", 0)
    calls["n"] = 0
    d2, g2 = eq._clamp_overlaps(model, t, R, None)
    print(f"{fast} overlap evaluations with the floor, {calls['n']} without")
    assert fast <= 4 and calls["n"] == eq.CLAMP_ITERATIONS + 1
    noise = 16 * np.finfo(float).eps * np.max(np.linalg.norm(g.points - g.origin, axis=1))
    print(f"overlaps differ by {np.max(np.abs(d1 - d2))!r} m (round-off {noise!r} m)")
    assert np.max(np.abs(d1 - d2)) <= noise
    assert np.max(np.abs(g1 - g2)) <= 1e-12 * np.max(np.abs(g2))
    # the clamps' forces are their set forces (the ideal one's exactly C, Eq. 21.16)
    f = model.law.force(d1)
    slope = -np.einsum("ij,ij->i", g1[model.clamps, :3], g.normals[model.clamps])
    assert f[6] * slope[0] == pytest.approx(1000.0, rel=1e-12)
