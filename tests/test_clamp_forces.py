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
                 "--load-margin", str(M), "--json", str(out_file)]) == 0
    text = capsys.readouterr().out             # the summary, and the JSON written beside it
    out = json.loads(out_file.read_text(encoding="utf-8"))
    cf = out["clamp_forces"]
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
    assert cf["total"] == pytest.approx(cf["linear_total"]) == pytest.approx(M * W / (2 * mu))
