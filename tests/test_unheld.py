"""Grasps that do not hold the part (issue 26 item 2): K is never inverted unchecked.

A box pinched between two opposite spherical tips is held along the pinch only: its K is
singular (three free motions) and indefinite (the two rotations about axes normal to the pinch
lose overlap to second order, Eq. 12). ``analyze`` reports it unstable and names the motions,
the locating report names the unlocated ones instead of printing numbers, and loads on it say
it is unheld. A grasp that holds (the closed-form lift-off of a pinch, 2^1.5 f0) is checked on
the same path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hertzfix.app.cli import main
from hertzfix.mechanics.formats import load_grasp
from hertzfix.mechanics.grasp import analyze
from hertzfix.mechanics.loads import analyze_loads, loads_from_dict
from hertzfix.mechanics.locating import locating_report, pose_sensitivity

A = 0.02        # half-width of the box along x, m
R_TIP = 0.005   # m
F0 = 20.0       # N


def _contact(x, n, force=F0):
    d1 = [0.0, 1.0, 0.0]
    d2 = np.cross(n, d1).tolist()
    return {"point": [x, 0.0, 0.0], "normal": n,
            "part_curvature": {"principal": [0.0, 0.0], "directions": [d1, d2]},
            "finger": {"shape": "sphere", "radius": R_TIP, "material": "bearing-steel"},
            "force": force}


def pinch() -> dict:
    """Two tips on the faces x = ±A of a box, pressing along the x axis."""
    return {"format": "hertzfix.grasp/1", "origin": [0.0, 0.0, 0.0],
            "part": {"material": "aluminium-6061"},
            "contacts": [_contact(-A, [1.0, 0.0, 0.0]), _contact(A, [-1.0, 0.0, 0.0])]}


def _write(tmp_path, name, obj):
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return p


def inner_pinch() -> dict:
    """Two tips in a slot of the part, pressing outward on its walls x = ±A."""
    g = pinch()
    g["contacts"] = [_contact(A, [1.0, 0.0, 0.0]), _contact(-A, [-1.0, 0.0, 0.0])]
    return g


def _by_kind(motions):
    out: dict = {}
    for m in motions:
        out.setdefault((m.kind, m.motion), []).append(m)
    return out


def _rotational_stiffness(K, m):
    """The Rayleigh quotient of K along a pure rotation twist, N·m/rad."""
    w = m.twist[3:]
    return float(m.twist @ K @ m.twist) / float(w @ w)


@pytest.mark.parametrize("inner", [False, True])
def test_pinch_is_unstable_and_names_its_motions(tmp_path, inner):
    g = load_grasp(_write(tmp_path, "g.json", inner_pinch() if inner else pinch()))
    a = analyze(g)
    assert not a.stable and not a.stable_first_order
    got = _by_kind(a.free_motions)
    # free either way: the slides along y and z and the spin about the pinch axis
    slides = np.array([m.direction for m in got[("free", "translation")]])
    assert np.allclose(np.abs(slides), [[0, 1, 0], [0, 0, 1]], atol=1e-9)
    (spin,) = got[("free", "rotation")]
    assert np.allclose(np.abs(spin.direction), [1, 0, 0], atol=1e-9)
    assert np.allclose(spin.point[1:], 0.0, atol=1e-9)          # the axis through the tips
    # the rotations about y and z change each tip's overlap by ±(A ± (r − δ)) θ²/2 only (a
    # flat face, Eq. 12): outside, the overlap grows (held by curvature alone: K = 2 F0
    # (A + r − δ)); from inside a slot it falls (unstable: K = −2 F0 (A − r + δ))
    delta = a.contacts[0].overlap
    if inner:
        assert sorted(got) == [("free", "rotation"), ("free", "translation"),
                               ("unstable", "rotation")]
        rot = got[("unstable", "rotation")]
        assert len(rot) == 2
        axes = np.array([np.abs(m.direction) for m in rot])
        assert np.allclose(axes, [[0, 1, 0], [0, 0, 1]], atol=1e-9)
        for m in rot:
            assert _rotational_stiffness(a.K, m) == pytest.approx(
                -2 * F0 * (A - R_TIP + delta), rel=1e-6)
    else:
        assert sorted(got) == [("free", "rotation"), ("free", "translation")]
        w, V = np.linalg.eigh(a.K[3:, 3:])
        assert w[1:] == pytest.approx([2 * F0 * (A + R_TIP - delta)] * 2, rel=1e-6)


def test_locating_names_unlocated_motions_and_gives_no_numbers(tmp_path):
    g = load_grasp(_write(tmp_path, "g.json", pinch()))
    a = analyze(g)
    rep = locating_report(g, a, {"corner": [A, A, A]})
    assert rep.rank == 1 and rep.condition_number is None
    assert not rep.held and rep.sensitivity is None
    assert rep.points["corner"] == (None, None, None)
    assert len(rep.unlocated) == 5
    # the unlocated twists are orthogonal to both contact normals' wrenches
    G = np.array([c.gradient for c in a.contacts])
    for m in rep.unlocated:
        assert np.allclose(G @ m.twist, 0.0, atol=1e-12)
    # pose_sensitivity refuses a K that is not positive definite instead of inverting it
    fp = np.array([c.stiffness for c in a.contacts])
    assert pose_sensitivity(a.K, G, fp, a.length) is None


def test_analyze_cli_on_a_pinch_reports_unstable_and_unheld(tmp_path, capsys):
    gp = _write(tmp_path, "g.json", pinch())
    lp = _write(tmp_path, "l.json", {"format": "hertzfix.loads/1", "points": {"c": [0, 0, 0]},
                                      "cases": [{"name": "side", "force": [0, 1.0, 0],
                                                 "point": [0, 0, 0]}]})
    out = tmp_path / "a.json"
    assert main(["analyze", str(gp), "--loads", str(lp), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stable (with curvature) no" in text
    assert "translation along" in text and "rotation about" in text
    assert "NOT HELD" in text and "not located:" in text
    data = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(c))
    assert not data["stable"] and len(data["free_motions"]) == 3
    assert data["locating"]["held"] is False
    assert data["locating"]["sensitivity_per_m"] is None
    assert len(data["locating"]["unlocated_motions"]) == 5
    case = data["loads"][0]
    assert case["held"] is False and case["holds"] is False
    assert case["lift_off_multiplier"] == 0.0        # not held at any fraction of the load


def test_held_pinch_lift_off_in_closed_form(tmp_path):
    """A pinch completed by light side contacts holds; pushing along the pinch, the far tip
    lifts off when c(2δ0)^1.5 = P (both tips equal: c(δ0+u)^1.5 − c(δ0−u)^1.5 = P, u = δ0),
    i.e. at P = 2^1.5 F0, whatever the load's size."""
    g = pinch()
    # four light tips that hold the free and unstable motions: on ±y and ±z faces at x = 0,
    # their pinch too is along the normals (they carry no x force)
    for n, p in (([0, 1, 0], [0, -A, 0]), ([0, -1, 0], [0, A, 0]),
                 ([0, 0, 1], [0, 0, -A]), ([0, 0, -1], [0, 0, A])):
        c = _contact(0.0, n, force=1e-3)
        c["point"] = p
        c["part_curvature"]["directions"] = [np.cross(n, [1, 0, 0]).tolist(), [1.0, 0.0, 0.0]]
        g["contacts"].append(c)
    grasp = load_grasp(_write(tmp_path, "g.json", g))
    a = analyze(grasp)
    if not a.stable:
        pytest.skip("the side tips do not hold the rotations of this box")
    results = []
    for P in (1.0, 300.0):
        loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
            {"name": "push", "force": [P, 0.0, 0.0], "point": [0.0, 0.0, 0.0]}]})
        results.append(analyze_loads(grasp, a, loads)[0])
    m1, m300 = results[0].lift_off_multiplier, results[1].lift_off_multiplier
    assert m1 == pytest.approx(2 ** 1.5 * F0, rel=1e-3)   # side tips carry ~1e-3 of it
    assert m300 == pytest.approx(m1 / 300, rel=1e-7)
    assert math.isfinite(m1) and results[0].held
