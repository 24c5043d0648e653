"""The least clamp forces that hold the load cases with a margin (mechanics/preload/clamps.py,
issue 29 item 4, docs/theory.md §22): the vise's m·W/(2μ), the 3-2-1 box's M·P against an
independent LP, refusals naming the case, the nonlinear check of the chosen forces."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import linprog

from hertzfix.app.cli import main
from hertzfix.errors import PlanningError
from hertzfix.mechanics.formats import grasp_from_dict
from hertzfix.mechanics.loads import loads_from_dict
from hertzfix.mechanics.preload.clamps import (
    clamp_forces_for_loads,
    clamp_forces_to_dict,
    contact_wrench_bases,
    minimal_clamp_forces,
    shortfall,
    verify_clamp_forces,
)


def _contact(p, n, role="locator", mu=None, force=10.0, **extra):
    d = {"point": p, "normal": n, "part_curvature": {"principal": [0, 0]},
         "finger": {"shape": "sphere", "radius": 0.005, "material": "bearing-steel"},
         "force": force}
    if mu is not None:
        d["friction"] = mu
    if role == "clamp":
        d["role"] = "clamp"
    d.update(extra)
    return d


def vise(mu=0.3, **clamp_fields):
    """Two locators on one jaw (normal +x) against two clamps on the other, 40 mm apart."""
    return grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                            "contacts": [
                                _contact([-0.02, 0, 0.006], [1, 0, 0], mu=mu),
                                _contact([-0.02, 0, -0.006], [1, 0, 0], mu=mu),
                                _contact([0.02, 0, 0.006], [-1, 0, 0], "clamp", mu, **clamp_fields),
                                _contact([0.02, 0, -0.006], [-1, 0, 0], "clamp", mu,
                                         **clamp_fields)]})


def loads(*cases):
    return loads_from_dict({"format": "hertzfix.loads/1", "cases": list(cases)})


BOTTOM = np.array([[-0.01, -0.01], [0.015, -0.01], [0.0, 0.01]])
X_LOC = np.array([-0.005, 0.008])        # y of the two x-locators; the x clamp at y = 0


def box(mu=None):
    """A 40 x 30 x 20 mm box on 3-2-1 locators with a clamp opposite each group: the top clamp
    above the point (0, 0), the x clamp on the x-locators' line z = 0, the y clamp facing the
    y-locator."""
    cs = [_contact([x, y, -0.01], [0, 0, 1], mu=mu) for x, y in BOTTOM]
    cs += [_contact([-0.02, y, 0.0], [1, 0, 0], mu=mu) for y in X_LOC]
    cs += [_contact([0.0, -0.015, 0.0], [0, 1, 0], mu=mu)]
    cs += [_contact([0.0, 0.0, 0.01], [0, 0, -1], "clamp", mu),
           _contact([0.02, 0.0, 0.0], [-1, 0, 0], "clamp", mu),
           _contact([0.0, 0.015, 0.0], [0, -1, 0], "clamp", mu)]
    return grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                            "contacts": cs})


@pytest.mark.parametrize("mu, W, M", [(0.3, 100.0, 2.0), (0.5, 40.0, 1.0), (0.15, 250.0, 3.0)])
def test_vise_needs_m_w_over_2_mu(mu, W, M):
    g = vise(mu)
    r = clamp_forces_for_loads(g, loads({"name": "weight", "force": [0, 0, -W]}), margin=M)
    assert r.total == pytest.approx(M * W / (2 * mu), rel=1e-6)
    assert r.forces == pytest.approx([M * W / (4 * mu)] * 2, rel=1e-6)   # the least ‖c‖² split
    assert r.clamps.tolist() == [2, 3] and r.objective == "sum"
    # every contact on its cone's edge: the slip constraints bind
    assert r.binding[0] == [{"constraint": "slip", "contact": i} for i in range(4)]
    assert r.preload == pytest.approx([M * W / (4 * mu)] * 4, rel=1e-6)
    assert r.residual < 1e-9
    T = r.case_tangential[0]
    assert np.linalg.norm(T, axis=1) == pytest.approx(mu * r.case_forces[0], rel=1e-6)


def test_vise_forces_verified_by_the_nonlinear_solve():
    M, W, mu = 2.0, 100.0, 0.3
    g = vise(mu)
    L = loads({"name": "weight", "force": [0, 0, -W]})
    r = clamp_forces_for_loads(g, L, margin=M)
    g2, analysis, results, checks = verify_clamp_forces(g, r, L)
    assert analysis.stable
    assert g2.forces[2:] == pytest.approx(r.forces)
    (c,) = checks
    assert c["holds"] and c["verified"]
    assert c["slip_multiplier"] == pytest.approx(M, rel=1e-4)
    assert c["slip_multiplier"] >= M * (1 - 1e-4)
    # 10 % less clamping: the nonlinear solve slides below the margin
    weaker = r.__class__(**{**r.__dict__, "forces": 0.9 * r.forces,
                            "preload": 0.9 * r.preload})
    *_, (c9,) = verify_clamp_forces(g, weaker, L)
    assert c9["slip_multiplier"] == pytest.approx(0.9 * M, rel=1e-4) and not c9["verified"]
    assert shortfall(c9, M) == pytest.approx(1 / 0.9, rel=1e-4) and shortfall(c, M) <= 1
    d = clamp_forces_to_dict(r, checks)
    assert d["total"] == pytest.approx(M * W / (2 * mu), rel=1e-6)
    assert [c["contact"] for c in d["clamps"]] == [2, 3]
    assert d["cases"][0]["verified"]["verified"] is True


def _barycentric(tri, p):
    A = np.vstack([tri.T, np.ones(3)])
    return np.linalg.solve(A, np.append(p, 1.0))


def _lp_least_total(g, w, M, floor):
    """The same statics (frictionless) by scipy's HiGHS: variables N_preload (m), N_case (m),
    c (k); Σ c minimized."""
    Wn, _, _ = contact_wrench_bases(g.points, g.normals, g.origin)
    m = g.m
    cl = np.flatnonzero(g.clamps)
    k = len(cl)
    n = 2 * m + k
    A_eq, b_eq = [], []
    for case, load in ((0, np.zeros(6)), (1, M * w)):
        for row in range(6):
            a = np.zeros(n)
            a[case * m:(case + 1) * m] = Wn[row]
            A_eq.append(a)
            b_eq.append(-load[row])
        for j, i in enumerate(cl):
            a = np.zeros(n)
            a[case * m + i] = 1.0
            a[2 * m + j] = -1.0
            A_eq.append(a)
            b_eq.append(0.0)
    cost = np.concatenate([np.zeros(2 * m), np.ones(k)])
    res = linprog(cost, A_eq=np.array(A_eq), b_eq=np.array(b_eq),
                  bounds=[(floor, None)] * n, method="highs")
    assert res.status == 0
    return res.x[2 * m:]


@pytest.mark.parametrize("M, P", [(1.0, 50.0), (1.5, 50.0), (2.5, 400.0)])
def test_321_box_top_clamp_holds_m_p(M, P):
    g = box()
    floor = 1.0
    L = loads({"name": "pull-off", "force": [0, 0, P], "point": [0, 0, 0]})
    r = clamp_forces_for_loads(g, L, margin=M, floor=floor)
    lam = _barycentric(BOTTOM, np.zeros(2))
    lam_x = np.array([X_LOC[1], -X_LOC[0]]) / (X_LOC[1] - X_LOC[0])
    # bottom locators carry (C − M P) λ_b >= floor: the top clamp C = M P + floor / min λ
    top, side_x, side_y = r.forces
    assert top >= M * P
    assert top - floor / lam.min() == pytest.approx(M * P, rel=1e-6)
    # (the solver's accuracy is relative to the program's force scale M P)
    assert side_x == pytest.approx(floor / lam_x.min(), abs=1e-8 * M * P)
    assert side_y == pytest.approx(floor, abs=1e-8 * M * P)
    # an independent LP of the same statics
    w = np.array([0, 0, P, 0, 0, 0.0])
    assert r.forces == pytest.approx(_lp_least_total(g, w, M, floor), abs=1e-8 * M * P)
    # the case binds by lifting the bottom locator of least λ off (and the side locators, at
    # the floor in the preload and the case alike, share their duals between the two)
    assert {"constraint": "lift_off", "contact": int(np.argmin(lam))} in r.binding[0]
    assert {e["constraint"] for e in r.binding[0]} == {"lift_off"}
    assert {e["contact"] for e in r.binding[0]} <= {int(np.argmin(lam)), 3, 4, 5}
    assert r.case_forces[0][:3] == pytest.approx((top - M * P) * lam, rel=1e-6)


def test_321_box_verified_lifts_off_beyond_the_margin():
    M, P = 1.5, 50.0
    g = box()
    L = loads({"name": "pull-off", "force": [0, 0, P], "point": [0, 0, 0]})
    r = clamp_forces_for_loads(g, L, margin=M)
    _, analysis, results, checks = verify_clamp_forces(g, r, L)
    assert analysis.stable
    (c,) = checks
    assert c["holds"] and c["verified"] and c["lift_off_multiplier"] >= M
    # the ideal clamps keep their forces under the load, and the statics is determinate: the
    # bottom locators carry (C − P) λ and the part lifts off at C/P (to 2e-4: the small
    # rotations of the nonlinear solve shift the side locators' share)
    assert results[0].forces[6:] == pytest.approx(r.forces, rel=1e-6)
    lam = _barycentric(BOTTOM, np.zeros(2))
    assert results[0].forces[:3] == pytest.approx((r.forces[0] - P) * lam, rel=1e-3)
    assert c["lift_off_multiplier"] == pytest.approx(r.forces[0] / P, rel=1e-3)
    assert results[0].forces is not None


def test_case_no_contact_can_react_is_refused_naming_it():
    g = vise(mu=0.0)            # frictionless jaws: nothing reacts the weight along z
    L = loads({"name": "side", "force": [5.0, 0, 0]}, {"name": "weight", "force": [0, 0, -10.0]})
    with pytest.raises(PlanningError) as exc:
        clamp_forces_for_loads(g, L, margin=2.0)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("case 'weight' at margin 2: no clamp force holds it: a load component "
                          "no contact can react")
    assert "[0, 0, -20] N" in msg


def test_clamp_maximum_and_stress_limit_refusals():
    g = vise(0.3)
    L = loads({"name": "weight", "force": [0, 0, -100.0]})
    with pytest.raises(PlanningError, match=r"case 'weight' at margin 2: no clamp force holds it "
                       r"within the clamps' maximum forces: it needs 166.7 N at the clamp of "
                       r"contact 2, above its maximum 150 N"):
        clamp_forces_for_loads(g, L, margin=2.0, max_force=[np.inf, np.inf, 150.0, 150.0])
    # at the maximum exactly it holds, and says so
    r = clamp_forces_for_loads(g, L, margin=2.0, max_force=[np.inf, np.inf, 170.0, 170.0])
    assert r.at_max.tolist() == [False, False]
    r = clamp_forces_for_loads(g, L, margin=2.0, max_force=[np.inf, np.inf, 150.0, 183.4])
    assert r.forces == pytest.approx([150.0, 183.333333], rel=1e-6)
    assert r.at_max.tolist() == [True, False]
    with pytest.raises(PlanningError, match=r"case 'weight' at margin 2: no clamp force holds it "
                       r"within the contacts' stress limits: .* above its stress force limit "
                       r"120 N"):
        clamp_forces_for_loads(g, L, margin=2.0, f_limit=np.full(4, 120.0))
    # a stress limit that binds without refusing: a locator's limit shifts the split
    r = clamp_forces_for_loads(g, L, margin=2.0, f_limit=[1e4, 1e4, 1e4, 1e4])
    assert r.total == pytest.approx(2 * 100 / 0.6, rel=1e-6)


def test_cases_needing_opposite_limits_together_are_refused():
    # a push into the locators loads them up to their stress limit; a pull-off needs clamping
    g = box()
    lim = np.full(g.m, 120.0)
    L = loads({"name": "pull", "force": [0, 0, 100.0]}, {"name": "push", "force": [0, 0, -100.0]})
    r = clamp_forces_for_loads(g, L, margin=1.0, f_limit=lim)
    assert r.forces[0] >= 100.0
    assert np.all(np.concatenate(r.case_forces) <= 120.0 * (1 + 1e-8))
    with pytest.raises(PlanningError) as exc:
        clamp_forces_for_loads(g, L, margin=1.0, f_limit=np.full(g.m, 60.0))
    msg = str(exc.value)
    assert "\n" not in msg and ("'pull'" in msg or "'push'" in msg)


def test_pure_function_input_errors():
    g = vise(0.3)
    with pytest.raises(Exception, match="the grasp has no clamp"):
        minimal_clamp_forces(g.points, g.normals, g.origin, g.friction, np.zeros(4, bool),
                             np.zeros(4, bool), [[0, 0, -1, 0, 0, 0]])
    with pytest.raises(Exception, match="load margin must be a number > 0"):
        minimal_clamp_forces(g.points, g.normals, g.origin, g.friction, g.clamps, g.clamps,
                             [[0, 0, -1, 0, 0, 0]], margin=0)


def _vise_file(tmp_path, mu=0.3):
    """The vise with catalogue elements: crowned R16 rest buttons against 5 kN hydraulic swing
    clamps (crowned R25), no forces given."""
    def c(p, n, element):
        return {"point": p, "normal": n, "part_curvature": {"principal": [0, 0]},
                "finger": {"element": element}, "friction": mu}
    grasp = {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
             "contacts": [c([-0.02, 0, 0.006], [1, 0, 0], "rest-button-crowned-10-r16"),
                          c([-0.02, 0, -0.006], [1, 0, 0], "rest-button-crowned-10-r16"),
                          c([0.02, 0, 0.006], [-1, 0, 0], "swing-clamp-hydraulic-5kn"),
                          c([0.02, 0, -0.006], [-1, 0, 0], "swing-clamp-hydraulic-5kn")]}
    path = tmp_path / "vise.json"
    path.write_text(json.dumps(grasp), encoding="utf-8")
    return path


def _loads_file(tmp_path, *cases):
    path = tmp_path / "loads.json"
    path.write_text(json.dumps({"format": "hertzfix.loads/1", "cases": list(cases)}),
                    encoding="utf-8")
    return path


def test_cli_analyze_clamp_forces_minimal(tmp_path, capsys):
    W, M, mu = 5.0, 2.0, 0.3          # 8.3 N a contact: the R16 buttons' stress limit is 11 N
    g, L = _vise_file(tmp_path, mu), _loads_file(tmp_path, {"name": "weight",
                                                            "force": [0, 0, -W]})
    out_file = tmp_path / "analysis.json"
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "minimal",
                 "--load-margin", str(M), "--json", str(out_file), "--clamp-statics",
                 "rigid"]) == 0
    text = capsys.readouterr().out             # the summary, and the JSON written beside it
    out = json.loads(out_file.read_text(encoding="utf-8"))
    cf = out["clamp_forces"]
    assert cf["statics"] == "rigid" and cf["spring_rounds"] == 0
    assert cf["total"] == pytest.approx(M * W / (2 * mu), rel=1e-6)
    assert [c["contact"] for c in cf["clamps"]] == [2, 3]
    assert [c["force"] for c in cf["clamps"]] == pytest.approx([M * W / (4 * mu)] * 2, rel=1e-6)
    assert cf["margin"] == M and cf["objective"].startswith("least total")
    (case,) = cf["cases"]
    assert case["name"] == "weight" and case["verified"]["verified"] is True
    assert {b["constraint"] for b in case["binding"]} == {"slip"}
    assert out["loads"][0]["holds"] is True
    assert out["loads"][0]["slip_multiplier"] == pytest.approx(M, rel=1e-4)
    # the analysed preload is the chosen one
    assert [c["force"] for c in out["contacts"]] == pytest.approx([M * W / (4 * mu)] * 4,
                                                                  rel=1e-6)
    # the summary
    assert "contact  2: set 8.3333 N" in text and "total 16.667 N" in text
    assert "case 'weight': bound by slip at 0, slip at 1, slip at 2, slip at 3" in text


def test_cli_clamp_forces_refusals_are_one_line(tmp_path, capsys):
    g = _vise_file(tmp_path, mu=0.0)
    L = _loads_file(tmp_path, {"name": "weight", "force": [0, 0, -10.0]})
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "minimal"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert f"{g}: case 'weight' at margin 1: no clamp force holds it: a load component no " \
           "contact can react" in err
    # the catalogue clamp's maximum (5 kN each) bounds it
    g = _vise_file(tmp_path, mu=0.3)
    L = _loads_file(tmp_path, {"name": "heavy", "force": [0, 0, -4000.0]})
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "minimal"]) == 2
    err = capsys.readouterr().err.strip()
    assert "case 'heavy' at margin 1: no clamp force holds it within" in err
    # the crowned R16 buttons' stress limit on aluminium (first yield / 1.5) bounds it
    L = _loads_file(tmp_path, {"name": "weight", "force": [0, 0, -10.0]})
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "minimal",
                 "--load-margin", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "case 'weight' at margin 2: no clamp force holds it within the contacts' stress " \
           "limits" in err and "above its stress force limit 11.02 N" in err
    assert main(["analyze", str(g), "--clamp-forces", "minimal"]) == 2
    assert "--clamp-forces minimal needs --loads" in capsys.readouterr().err


@pytest.mark.parametrize("fields", [{"locked": True}, {"actuator_stiffness": 7e7}])
def test_locked_and_sprung_clamps_are_set_forces_in_the_statics(fields):
    M, W, mu = 2.0, 100.0, 0.3
    g = vise(mu, **fields)
    L = loads({"name": "weight", "force": [0, 0, -W]})
    r = clamp_forces_for_loads(g, L, margin=M)
    assert r.total == pytest.approx(M * W / (2 * mu), rel=1e-6)
    # left free under load, the rigid statics squeezes the part for any friction it needs
    free = minimal_clamp_forces(g.points, g.normals, g.origin, g.friction, g.clamps,
                                np.zeros(4, bool), [[0, 0, -W, 0, 0, 0]], margin=M)
    assert free.forces == pytest.approx([1.0, 1.0], rel=1e-6)          # the floor
    *_, (c,) = verify_clamp_forces(g, r, L)
    assert c["verified"] and c["slip_multiplier"] == pytest.approx(M, rel=1e-3)


def test_cli_flat_catalogue_vise_holds_a_drill_thrust(tmp_path, capsys):
    """Real magnitudes: flat D16 rest buttons against a 20 kN block clamp and a 3 kN edge clamp
    (flat D25, D10) on 6061, μ 0.3, a 6 mm drill's 300 N thrust at margin 2: 1000 N of clamping
    (M W / 2μ), within the pads' stress limits, verified by the nonlinear solve."""
    def c(p, n, element):
        return {"point": p, "normal": n, "part_curvature": {"principal": [0, 0]},
                "finger": {"element": element}, "friction": 0.3}
    grasp = {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
             "contacts": [c([-0.02, 0, 0.015], [1, 0, 0], "rest-button-flat-16"),
                          c([-0.02, 0, -0.015], [1, 0, 0], "rest-button-flat-16"),
                          c([0.02, 0, 0.015], [-1, 0, 0], "hydraulic-block-clamp-20kn"),
                          c([0.02, 0, -0.015], [-1, 0, 0], "hydraulic-edge-clamp-3kn")]}
    g = tmp_path / "vise.json"
    g.write_text(json.dumps(grasp), encoding="utf-8")
    L = _loads_file(tmp_path, {"name": "drill", "force": [0, 0, -300.0], "point": [0, 0, 0]})
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "minimal",
                 "--load-margin", "2", "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    cf = out["clamp_forces"]
    assert cf["total"] == pytest.approx(2 * 300 / (2 * 0.3), rel=1e-6)
    assert all(c["force"] <= lim for c, lim in zip(cf["clamps"], (20e3, 3e3), strict=True))
    assert cf["cases"][0]["verified"]["verified"] is True
    assert out["loads"][0]["slip_multiplier"] == pytest.approx(2.0, rel=1e-3)
    assert max(out["loads"][0]["stress_ratios"]) < 1


def _short_vise(M=2.0, W=100.0, mu=0.3):
    """The vise at 0.9 x its least forces: it slides at 0.9 M."""
    from dataclasses import replace

    g = vise(mu)
    L = loads({"name": "weight", "force": [0, 0, -W]})
    r = clamp_forces_for_loads(g, L, margin=M)
    return g, L, r, replace(r, forces=0.9 * r.forces, preload=0.9 * r.preload)


def test_holding_forces_scale_a_short_preload_until_the_nonlinear_check_holds():
    from hertzfix.mechanics.preload.clamps import SCALE_OVERSHOOT, holding_clamp_forces

    M = 2.0
    g, L, r, short = _short_vise(M)
    h, g2, _, results = holding_clamp_forces(g, short, L)
    assert h.verified and h.note == "" and h.rounds == 2
    # one scaling by the shortfall 1/0.9 (test above) and the overshoot
    assert h.scale == pytest.approx((1 + SCALE_OVERSHOOT) / 0.9, rel=1e-4)
    assert h.forces == pytest.approx(0.9 * h.scale * r.forces)
    assert g2.forces[2:] == pytest.approx(h.forces)
    assert results[0].slip_multiplier >= M and h.checks[0]["verified"]


def test_holding_forces_stop_at_a_clamp_maximum():
    from hertzfix.mechanics.preload.clamps import holding_clamp_forces

    g, L, r, short = _short_vise()
    h, *_ = holding_clamp_forces(g, short, L, max_force=[np.inf, np.inf, 0.9 * r.forces[0],
                                                          np.inf])
    assert not h.verified and h.rounds == 1 and h.scale == 1.0
    assert "to a clamp's maximum force or a contact's stress limit" in h.note


def test_cli_clamp_forces_holding(tmp_path, capsys):
    W, M, mu = 5.0, 2.0, 0.3
    g, L = _vise_file(tmp_path, mu), _loads_file(tmp_path, {"name": "weight",
                                                            "force": [0, 0, -W]})
    assert main(["analyze", str(g), "--loads", str(L), "--clamp-forces", "holding",
                 "--load-margin", str(M), "--json", "-"]) == 0
    cf = json.loads(capsys.readouterr().out)["clamp_forces"]
    assert cf["verified"] is True and cf["scale"] == 1.0 and cf["shortfall"] <= 1
    # the elastic statics (the default): the R25 clamps' and R16 buttons' tangential springs
    # differ, yet with the preload's tangential forces (within half their cones) every cone
    # fills at M: the rigid answer, M W / (2 μ)
    assert cf["statics"] == "elastic" and cf["spring_rounds"] >= 2
    assert cf["total"] == pytest.approx(cf["linear_total"]) == pytest.approx(M * W / (2 * mu))
    assert cf["rigid_total"] == pytest.approx(M * W / (2 * mu))
    assert [c["force"] for c in cf["clamps"]] == pytest.approx([M * W / (4 * mu)] * 2, rel=1e-6)


# --- the elastic statics (docs/theory.md Eq. 22.10-22.13) ---------------------------------------

def side_box(mu=0.3):
    """A 40 x 30 x 20 mm box on three bottom locators with a top clamp over (0, 0), and one
    x-locator facing an x clamp on the line y = z = 0: the y and spin loads are held by friction
    alone, shared by the six contacts' tangential springs."""
    cs = [_contact([x, y, -0.01], [0, 0, 1], mu=mu) for x, y in BOTTOM]
    cs += [_contact([-0.02, 0.0, 0.0], [1, 0, 0], mu=mu),
           _contact([0.02, 0.0, 0.0], [-1, 0, 0], "clamp", mu),
           _contact([0.0, 0.0, 0.01], [0, 0, -1], "clamp", mu)]
    return grasp_from_dict({"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
                            "contacts": cs})


SIDE_Y = {"name": "side-y", "force": [0, -30.0, 0], "point": [0.0, 0, 0.0]}


def _springs_at(g, r):
    from hertzfix.mechanics.grasp import analyze
    from hertzfix.mechanics.preload.clamps import contact_springs

    analysis = analyze(g.with_forces(r.preload, r.preload_tangential))
    return analysis, contact_springs(analysis, g.normals)


def test_elastic_springs_are_the_analysis_first_order_stiffness():
    """The springs' K1 (22.11) is the analysis' K_first_order: on the side box (Mindlin springs,
    ideal clamps without normal spring) and on box_321_clamped (flat pads with rocking springs,
    a clamp on an actuator in series, a locked one)."""
    import pathlib

    from hertzfix.mechanics.formats import load_grasp
    from hertzfix.mechanics.grasp import analyze
    from hertzfix.mechanics.preload.clamps import contact_springs, elastic_stiffness

    example = pathlib.Path(__file__).parents[1] / "examples" / "grasps" / "box_321_clamped.json"
    g = side_box()
    for grasp in (g.with_forces(np.array([8.0, 9.0, 20.0, 30.0, 30.0, 37.0])),
                  load_grasp(str(example))):
        a = analyze(grasp)
        sp = contact_springs(a, grasp.normals)
        K1 = elastic_stiffness(sp, grasp.points, grasp.normals, grasp.origin)
        assert np.abs(K1 - a.K_first_order).max() <= 1e-12 * np.abs(a.K_first_order).max()
    assert np.all(sp.pad_radius == 0.006)                # nine flat pads, each rocking
    assert np.all(np.trace(sp.moment, axis1=1, axis2=2) > 0)
    assert sp.normal[6] == 0 and 0 < sp.normal[7] < a.contacts[7].contact_stiffness


def test_elastic_statics_twist_forces_and_an_independent_lp():
    """With fixed springs: each case's twist solves K1 q = M w (the program's equilibrium),
    its forces are the preload's plus the springs' (22.10), and the least total lies between
    those of scipy's HiGHS with the cones replaced by the circumscribed and inscribed 64-gons."""
    from hertzfix.mechanics.loads.reader import case_wrench
    from hertzfix.mechanics.preload.clamps import (
        PRELOAD_FRICTION_USE,
        _motion_maps,
        elastic_stiffness,
    )
    from hertzfix.mechanics.preload.friction import tangent_basis

    M, floor = 1.5, 1.0
    g = side_box()
    L = loads(SIDE_Y)
    r0 = clamp_forces_for_loads(g, L, margin=M, statics="rigid")
    _, sp = _springs_at(g, r0)
    w = M * case_wrench(L.cases[0], g)
    r = minimal_clamp_forces(g.points, g.normals, g.origin, g.friction, g.clamps, g.clamps,
                             [w / M], ["side-y"], M, floor, springs=sp)
    assert r.statics == "elastic"
    K1 = elastic_stiffness(sp, g.points, g.normals, g.origin)
    q = np.linalg.solve(K1, w)
    (qk,) = r.twists
    assert qk == pytest.approx(q, rel=1e-5, abs=1e-5 * np.abs(q).max())
    Wn, _, _ = contact_wrench_bases(g.points, g.normals, g.origin)
    B = _motion_maps(g.points, g.origin)
    dN = -sp.normal * (Wn.T @ q)
    dT = -np.einsum("iab,ibk,k->ia", sp.tangential, B, q)
    scale = np.abs(r.preload).max()
    assert r.case_forces[0] == pytest.approx(r.preload + dN, abs=1e-6 * scale)
    assert r.case_tangential[0] == pytest.approx(r.preload_tangential + dT, abs=1e-6 * scale)
    assert np.all(np.linalg.norm(r.case_tangential[0], axis=1)
                  <= 0.3 * r.case_forces[0] * (1 + 1e-6))

    # the LP: variables N0 (m), T0 (m, 2) in the tangent bases, c (2)
    m, cl = g.m, np.flatnonzero(g.clamps)
    D = tangent_basis(g.normals)
    dT2 = np.einsum("ija,ia->ij", D, dT)
    nv = 3 * m + len(cl)
    iN, iT, ic = np.arange(m), m + np.arange(2 * m).reshape(m, 2), 3 * m + np.arange(len(cl))
    Wt = np.concatenate([D, np.cross((g.points - g.origin)[:, None, :], D)], axis=2)
    A_eq = np.zeros((6 + len(cl), nv))
    A_eq[:6, iN] = Wn
    for j in range(2):
        A_eq[:6, iT[:, j]] = Wt[:, j, :].T
    for a, i in enumerate(cl):
        A_eq[6 + a, iN[i]], A_eq[6 + a, ic[a]] = 1.0, -1.0
    b_eq = np.zeros(6 + len(cl))
    phi = 2 * np.pi * np.arange(64) / 64

    def least_total(shrink):
        rows, rhs = [], []
        for i in range(m):
            for p in phi:
                for use, dn, dt in ((PRELOAD_FRICTION_USE, 0.0, np.zeros(2)),
                                    (1.0, dN[i], dT2[i])):
                    # (T0 + dT)·(cos, sin) <= shrink use μ (N0 + dN)
                    a = np.zeros(nv)
                    a[iT[i]] = [np.cos(p), np.sin(p)]
                    a[iN[i]] = -shrink * use * 0.3
                    rows.append(a)
                    rhs.append(shrink * use * 0.3 * dn - dt @ [np.cos(p), np.sin(p)])
            if not g.clamps[i] or sp.normal[i] > 0:           # no lift-off under the load
                a = np.zeros(nv)
                a[iN[i]] = -1.0
                rows.append(a)
                rhs.append(dN[i] - floor)
        bounds = [(floor if not g.clamps[i] else None, None) for i in range(m)]
        bounds += [(None, None)] * (2 * m) + [(floor, None)] * len(cl)
        cost = np.zeros(nv)
        cost[ic] = 1.0
        res = linprog(cost, A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=A_eq, b_eq=b_eq,
                      bounds=bounds, method="highs")
        assert res.status == 0
        return res.fun

    lower, upper = least_total(1.0), least_total(np.cos(np.pi / 64))
    assert lower * (1 - 1e-7) <= r.total <= upper * (1 + 1e-7)
    assert upper / lower < 1.003


def test_rigid_statics_of_a_side_load_falls_short_in_the_nonlinear_check():
    """The side box under a 30 N side load at M = 1.5: the rigid statics fills every cone at
    once: the x clamp takes it all and the top clamp stays at the 1 N floor; the nonlinear solve
    slides below the margin and does not hold the part at 1x (the lightly loaded bottom contacts'
    springs take their share and slip)."""
    M = 1.5
    g, L = side_box(), loads(SIDE_Y)
    r = clamp_forces_for_loads(g, L, margin=M, statics="rigid")
    assert r.statics == "rigid" and r.spring_rounds == 0
    assert r.forces[1] == pytest.approx(1.0, rel=1e-4)            # the top clamp at the floor
    *_, (c,) = verify_clamp_forces(g, r, L)
    assert not c["verified"] and not c["holds"]
    assert c["slip_multiplier"] < M * 0.98
    assert shortfall(c, M) > 1.02


def test_elastic_statics_of_the_same_side_load_holds_in_the_nonlinear_check():
    """The same box and load in the elastic statics: the springs share the side load, the top
    clamp loads the bottom contacts for their share, and the nonlinear solve holds the part at
    1x and slides only at M."""
    M = 1.5
    g, L = side_box(), loads(SIDE_Y)
    r = clamp_forces_for_loads(g, L, margin=M, statics="elastic")
    rigid = clamp_forces_for_loads(g, L, margin=M)                  # rigid: the default here
    assert r.statics == "elastic" and 2 <= r.spring_rounds <= 12
    assert r.rigid_forces == pytest.approx(rigid.forces)
    assert r.forces[1] > 20 * rigid.forces[1]               # the top clamp now carries load
    # the springs recomputed at the answer's preload give the same forces (the rounds settled)
    _, sp = _springs_at(g, r)
    again = minimal_clamp_forces(g.points, g.normals, g.origin, g.friction, g.clamps, g.clamps,
                                 [[0, -30.0, 0, 0, 0, 0]], ["side-y"], M, springs=sp)
    assert again.forces == pytest.approx(r.forces, rel=1e-3)
    assert np.all(np.linalg.norm(r.preload_tangential, axis=1)
                  <= 0.5 * 0.3 * r.preload * (1 + 1e-6))
    *_, (c,) = verify_clamp_forces(g, r, L)
    assert c["verified"] and c["holds"]
    assert c["slip_multiplier"] >= M * (1 - 1e-4)
    assert c["first_slip_multiplier"] > 1
    d = clamp_forces_to_dict(r, [c])
    assert d["statics"] == "elastic" and d["rigid_total"] == pytest.approx(rigid.total)
    assert [x["rigid_force"] for x in d["clamps"]] == pytest.approx(rigid.forces)
