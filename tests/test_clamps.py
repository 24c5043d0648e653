"""Contact roles (docs/theory.md §21): locators and clamps in the grasp/1 reader and the model,
in K (an ideal clamp drops its normal spring, an actuator spring in series, a locked clamp is a
locator), under load (an ideal clamp's force stays constant) and in analyze's JSON."""

import copy

import numpy as np
import pytest

from hertzfix.errors import InvalidGrasp
from hertzfix.mechanics.formats import grasp_from_dict, grasp_to_dict


def box_dict(role_top="clamp", **top):
    """A 40 x 30 x 20 mm aluminium box on 3-2-1 steel spheres (R 5 mm) and one top contact."""
    def c(p, n, force, **extra):
        d = {"point": p, "normal": n,
             "part_curvature": {"principal": [0, 0],
                                "directions": [[1, 0, 0], [0, 1, 0]] if abs(n[2]) else
                                ([[0, 1, 0], [0, 0, 1]] if abs(n[0]) else
                                 [[1, 0, 0], [0, 0, 1]])},
             "finger": {"shape": "sphere", "radius": 0.005, "material": "bearing-steel"},
             "force": force}
        d.update(extra)
        return d
    contacts = [c([-0.01, -0.01, -0.01], [0, 0, 1], 10.0),
                c([0.015, -0.01, -0.01], [0, 0, 1], 10.0),
                c([0.0, 0.01, -0.01], [0, 0, 1], 10.0),
                c([-0.02, -0.005, 0.0], [1, 0, 0], 5.0), c([-0.02, 0.008, 0.0], [1, 0, 0], 5.0),
                c([0.0, -0.015, 0.0], [0, 1, 0], 5.0),
                c([0.0, 0.0, 0.01], [0, 0, -1], 30.0, role=role_top, **top)]
    return {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
            "contacts": contacts}


def test_roles_read_and_round_trip():
    g = grasp_from_dict(box_dict(actuator_stiffness=2e7))
    assert g.role.tolist() == ["locator"] * 6 + ["clamp"]
    assert g.actuator_stiffness.tolist() == [0.0] * 6 + [2e7]
    assert g.locked.tolist() == [False] * 7
    back = grasp_from_dict(grasp_to_dict(g))
    assert back.role.tolist() == g.role.tolist()
    assert np.array_equal(back.actuator_stiffness, g.actuator_stiffness)
    g2 = grasp_from_dict(box_dict(locked=True))
    assert g2.locked.tolist() == [False] * 6 + [True]
    assert grasp_from_dict(grasp_to_dict(g2)).locked.tolist() == g2.locked.tolist()
    # today's grasps: all locators, no role field written
    plain = grasp_from_dict(box_dict(role_top="locator"))
    assert plain.role.tolist() == ["locator"] * 7
    assert "role" not in grasp_to_dict(plain)["contacts"][6]


@pytest.mark.parametrize("change, message", [
    ({"role": "vise"}, "contact 6: role must be 'locator' or 'clamp'"),
    ({"actuator_stiffness": -1.0}, "contact 6: actuator_stiffness must be >= 0 N/m"),
    ({"locked": "yes"}, "contact 6: locked must be true or false"),
    ({"force": None, "overlap": 1e-6}, "contact 6: a clamp is set by its 'force'"),
    ({"force": None}, "contact 6: a clamp needs its 'force'"),
    ({"locked": True, "actuator_stiffness": 1e7}, "contact 6: a locked clamp has no actuator"),
    ({"role": "locator", "locked": True}, "contact 6: 'locked' is a clamp's field"),
])
def test_bad_role_fields_are_refused_in_one_line(change, message):
    d = box_dict()
    top = d["contacts"][6]
    top.update(change)
    for k in [k for k, v in change.items() if v is None]:
        del top[k]
    with pytest.raises(InvalidGrasp, match=message.replace("(", r"\(")) as err:
        grasp_from_dict(copy.deepcopy(d), require_preload=False)
    assert "\n" not in str(err.value)


# ---- K with roles and flat pads against finite differences of an independent potential -----

from decimal import Decimal, localcontext  # noqa: E402

from hertzfix.materials import get_material  # noqa: E402
from hertzfix.mechanics.grasp import Finger, Grasp, analyze  # noqa: E402

ALU, TOOL, BALL = (get_material(n) for n in ("aluminium-6061", "tool-steel", "bearing-steel"))
A0, RF, RP = 0.004, 0.005, 0.03          # pad radius, tip radius, a curved part face's radius


def e_star(m1, m2):
    return 1.0 / ((1 - m1.nu ** 2) / m1.E + (1 - m2.nu ** 2) / m2.E)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def perp_pair(n):
    e = np.eye(3)[np.argmin(np.abs(n))]
    t1 = unit(np.cross(n, e))
    return np.stack([t1, np.cross(n, t1)])


# (point, normal, kind, role, force N, actuator N/m, locked, part curvature 1/m)
ROWS = [
    ((-0.012, -0.008, -0.01), (0, 0, 1), "flat", "locator", 110.0, 0.0, False, 0.0),
    ((0.012, -0.008, -0.01), (0, 0, 1), "flat", "locator", 95.0, 0.0, False, 0.0),
    ((0.0, 0.01, -0.01), (0, 0, 1), "sphere", "locator", 90.0, 0.0, False, 0.0),
    ((-0.02, -0.006, 0.0), (1, 0, 0), "sphere", "locator", 80.0, 0.0, False, 1 / RP),
    ((-0.02, 0.008, 0.0), (1, 0, 0), "flat", "clamp", 120.0, 3e7, False, 0.0),
    ((0.005, -0.015, 0.001), (0, 1, 0), "flat", "clamp", 70.0, 0.0, True, 0.0),
    ((0.001, -0.002, 0.01), (0, 0, -1), "flat", "clamp", 300.0, 0.0, False, 0.0),
    ((0.02, 0.001, 0.0), (-1, 0, 0), "sphere", "clamp", 200.0, 0.0, False, 1 / RP),
    ((0.005, 0.015, -0.002), (0, -1, 0), "sphere", "clamp", 150.0, 0.0, False, 0.0),
]


def role_grasp(rows=ROWS, origin=(0.003, -0.002, 0.001), as_locators=False):
    pts = np.array([r[0] for r in rows], float)
    nrm = np.array([unit(r[1]) for r in rows])
    fingers = tuple(Finger("flat", TOOL, radius=A0, edge_radius=0.001) if r[2] == "flat"
                    else Finger("sphere", BALL, radius=RF) for r in rows)
    role = ["locator" if as_locators else r[3] for r in rows]
    k_a = [0.0 if as_locators else r[5] for r in rows]
    locked = [False if as_locators else r[6] for r in rows]
    m = len(rows)
    return Grasp(pts, nrm, np.array([[r[7], r[7]] for r in rows]),
                 np.array([perp_pair(n) for n in nrm]), fingers, ALU, np.full(m, np.nan),
                 np.array([r[4] for r in rows]), np.array(origin, float), role=np.array(role),
                 actuator_stiffness=np.array(k_a), locked=np.array(locked))


def _D(x):
    return Decimal(repr(float(x)))


def _dot(a, b):
    return sum(x * y for x, y in zip(a, b, strict=True))


def _add(a, b):
    return [x + y for x, y in zip(a, b, strict=True)]


def _sub(a, b):
    return [x - y for x, y in zip(a, b, strict=True)]


def _scale(s, a):
    return [s * x for x in a]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _rot(th, v):
    """exp(θ^) v by its series (|θ| <= 1e-8 here: 8 terms exact to 1e-60)."""
    out, term = list(v), list(v)
    for k in range(1, 8):
        term = _scale(Decimal(1) / k, _cross(th, term))
        out = _add(out, term)
    return out


class RolePotential:
    """U(q) written here from the physics (docs/theory.md §21), not from K's formulas:

    - a locator: its elastic energy ∫f dδ of the exact overlap (a sphere: (2/5) c δ^{5/2} with
      δ = r − dist(centre, face); a flat pad: ½ k_n δ² with δ the depth of the pad's centre
      below the displaced plane) plus, for a pad, ½ k_r |n × R n|² (rocking);
    - an ideal clamp (plunger fixed in the world along n, constant force C): −C s(q), s the
      plunger's advance that keeps the contact's overlap at its preload (solved exactly);
    - a clamp on an actuator spring k_a: min over the advance s of E(δ(q, s)) − C s + ½ k_a s²;
    - a locked clamp: a locator."""

    def __init__(self, grasp):
        self.rows = []
        o = grasp.origin
        for i in range(len(ROWS)):
            x, n = grasp.points[i], grasp.normals[i]
            f = grasp.fingers[i]
            Es = e_star(ALU, f.material)
            kap = grasp.part_curvatures[i, 0]
            row = dict(kind=f.shape, role=grasp.role[i], locked=bool(grasp.locked[i]),
                       ka=_D(grasp.actuator_stiffness[i]), C=_D(grasp.forces[i]),
                       n=[_D(v) for v in n], x=[_D(v) for v in x - o], o=[_D(v) for v in o])
            if f.shape == "flat":
                kn = 2 * A0 * Es
                d0 = grasp.forces[i] / kn
                row.update(kn=_D(kn), kr=_D(4 / 3 * Es * A0 ** 3), d0=_D(d0),
                           centre=[_D(v) for v in x + d0 * n])
            else:
                R_rel = 1 / (1 / RF + kap)
                c = 4 / 3 * Es * np.sqrt(R_rel)
                d0 = (grasp.forces[i] / c) ** (2 / 3)
                row.update(c=_D(c), d0=_D(d0), centre=[_D(v) for v in x - (RF - d0) * n],
                           Cp=None if kap == 0 else [_D(v) for v in x + n / kap - o],
                           Rs=_D(RF) + (_D(1 / kap) if kap else 0))
            self.rows.append(row)

    @staticmethod
    def overlap(r, t, th, s):
        """Exact overlap of contact r with its finger advanced by s along n."""
        n = r["n"]
        c = _add(r["centre"], _scale(s, n))
        if r["kind"] == "flat":                   # depth of the pad's centre below the plane
            xp = _add(_add(r["o"], t), _rot(th, r["x"]))
            return _dot(_rot(th, n), _sub(c, xp))
        if r["Cp"] is None:                       # sphere on a plane
            xp = _add(_add(r["o"], t), _rot(th, r["x"]))
            return _D(RF) + _dot(_rot(th, n), _sub(c, xp))
        Cp = _add(_add(r["o"], t), _rot(th, r["Cp"]))   # sphere on a sphere
        w = _sub(c, Cp)
        return r["Rs"] - _dot(w, w).sqrt()

    @staticmethod
    def energy(r, delta):
        if r["kind"] == "flat":
            return r["kn"] / 2 * delta * delta
        return Decimal(2) / 5 * r["c"] * delta * delta * delta.sqrt()

    def advance(self, r, t, th, target):
        """The advance s with overlap(s) = target, by Newton (the overlap is smooth in s)."""
        s = Decimal(0)
        for _ in range(60):
            g = self.overlap(r, t, th, s) - target
            h = Decimal(10) ** -30
            slope = (self.overlap(r, t, th, s + h) - self.overlap(r, t, th, s - h)) / (2 * h)
            step = g / slope
            s -= step
            if abs(step) < Decimal(10) ** -45:
                break
        return s

    def __call__(self, q):
        t, th = [_D(v) for v in q[:3]], [_D(v) for v in q[3:]]
        U = Decimal(0)
        for r in self.rows:
            if r["kind"] == "flat":
                tilt = _cross(r["n"], _rot(th, r["n"]))
                U += r["kr"] / 2 * _dot(tilt, tilt)
            if r["role"] == "locator" or r["locked"]:
                U += self.energy(r, self.overlap(r, t, th, Decimal(0)))
            elif r["ka"] == 0:
                U -= r["C"] * self.advance(r, t, th, r["d0"])
            else:                                  # minimize over the advance s (flat pads)
                assert r["kind"] == "flat"
                # E = ½ kn (δ_p + s a)² − C s + ½ ka s², δ linear in s with slope a
                dp = self.overlap(r, t, th, Decimal(0))
                a = self.overlap(r, t, th, Decimal(1)) - dp
                s = (r["C"] - r["kn"] * dp * a) / (r["kn"] * a * a + r["ka"])
                U += r["kn"] / 2 * (dp + s * a) ** 2 - r["C"] * s + r["ka"] / 2 * s * s
        return U


def fd_hessian(U, h):
    with localcontext() as ctx:
        ctx.prec = 60
        H = np.zeros((6, 6))
        E = np.eye(6) * h
        for i in range(6):
            for j in range(i, 6):
                s = (U(E[i] + E[j]) - U(E[i] - E[j]) - U(-E[i] + E[j]) + U(-E[i] - E[j]))
                H[i, j] = H[j, i] = float(s / (4 * _D(h[i]) * _D(h[j])))
    return H


def scaled_error(K, H, ell=0.01):
    s = np.array([1, 1, 1, 1 / ell, 1 / ell, 1 / ell])
    Ks, Hs = K * s[:, None] * s, H * s[:, None] * s
    return float(np.abs(Ks - Hs).max() / np.abs(Ks).max())


def test_K_with_roles_and_flat_pads_equals_fd_of_the_potential():
    """Flat-pad locators, sphere locators (one on a curved face), an actuator clamp, a locked
    clamp, ideal clamps on flat pads, spheres and a curved face: K of analyze equals the
    central-difference Hessian of RolePotential (50-digit decimals) to 1e-9 scaled."""
    g = role_grasp()
    a = analyze(g)
    H = fd_hessian(RolePotential(g), np.array([1e-12] * 3 + [1e-10] * 3))
    err = scaled_error(a.K, H)
    print(f"K vs FD: {err:.3g}; first order alone {scaled_error(a.K_first_order, H):.3g}; "
          f"clamps as locators {scaled_error(analyze(role_grasp(as_locators=True)).K, H):.3g}")
    assert err < 1e-9
    # both parts are seen: the first-order part alone, or the clamps' springs kept, miss
    assert scaled_error(a.K_first_order, H) > 1e4 * err
    assert scaled_error(analyze(role_grasp(as_locators=True)).K, H) > 1e-2


def test_ideal_clamps_drop_their_normal_spring_and_nothing_else():
    """K with ideal clamps = K with the clamps as locators − Σ_clamps f′ ∇δ ∇δᵀ (1e-9)."""
    rows = [r[:5] + (0.0, False) + r[7:] for r in ROWS]      # every clamp ideal
    g = role_grasp(rows)
    a, loc = analyze(g), analyze(role_grasp(rows, as_locators=True))
    drop = sum(c.contact_stiffness * np.outer(c.gradient, c.gradient)
               for c, r in zip(loc.contacts, rows, strict=True) if r[3] == "clamp")
    expect = loc.K - drop
    assert np.abs(a.K - expect).max() <= 1e-9 * np.abs(expect).max()
    assert np.array_equal(a.K_second_order, loc.K_second_order)
    assert [c.stiffness for c, r in zip(a.contacts, rows, strict=True) if r[3] == "clamp"] \
        == [0.0] * 5


def test_a_locked_clamp_is_a_locator_and_an_actuator_is_in_series():
    """locked: K of the clamp equals K of a locator preloaded to its force (1e-12); an actuator
    spring k_a: the clamp's normal spring is f′ k_a / (f′ + k_a) (k_a = f′: half of it)."""
    rows = [r[:5] + (0.0, True) + r[7:] for r in ROWS]       # every clamp locked
    a, loc = analyze(role_grasp(rows)), analyze(role_grasp(rows, as_locators=True))
    assert np.abs(a.K - loc.K).max() <= 1e-12 * np.abs(loc.K).max()
    kn = loc.contacts[6].contact_stiffness
    for k_a, expect in ((kn, kn / 2), (3 * kn, 0.75 * kn), (1e-6 * kn, 1e-6 * kn / (1 + 1e-6))):
        rows2 = list(ROWS)
        rows2[6] = ROWS[6][:5] + (k_a, False) + ROWS[6][7:]
        c = analyze(role_grasp(rows2)).contacts[6]
        assert c.stiffness == pytest.approx(expect, rel=1e-14)
        assert c.contact_stiffness == kn


# ---- under load: an ideal clamp's force stays constant ----------------------------------------

from hertzfix.mechanics.loads import analyze_loads, loads_from_dict  # noqa: E402


def box_321(kind="sphere", C=300.0, top_role="clamp", top_locked=False, top_ka=0.0):
    """A 40 x 30 x 20 mm box on 3-2-1 locators (bottom, −x side, −y side) with three clamps
    opposite (top, +x, +y) at C, 200 N and 150 N; the top clamp above the bottom locators'
    centroid, the side clamps between their locators so the preload is in equilibrium (the
    locators' forces solved here)."""
    bottom = np.array([[-0.012, -0.008], [0.012, -0.008], [0.0, 0.013]])
    cen = bottom.mean(0)
    rows = [((x, y, -0.01), (0, 0, 1), kind, "locator", C / 3, 0.0, False, 0.0)
            for x, y in bottom]
    rows += [((-0.02, -0.006, 0.0), (1, 0, 0), kind, "locator", 200 * 0.5, 0.0, False, 0.0),
             ((-0.02, 0.008, 0.0), (1, 0, 0), kind, "locator", 200 * 0.5, 0.0, False, 0.0),
             ((0.004, -0.015, 0.0), (0, 1, 0), kind, "locator", 150.0, 0.0, False, 0.0),
             ((cen[0], cen[1], 0.01), (0, 0, -1), kind, top_role, C, top_ka, top_locked, 0.0),
             ((0.02, 0.001, 0.0), (-1, 0, 0), kind, "clamp", 200.0, 0.0, False, 0.0),
             ((0.004, 0.015, 0.0), (0, -1, 0), kind, "clamp", 150.0, 0.0, False, 0.0)]
    return role_grasp(rows, origin=(0.0, 0.0, 0.0)), cen


@pytest.mark.parametrize("kind", ["sphere", "flat"])
def test_pull_off_lifts_the_box_at_C_over_P_with_the_clamp_force_unchanged(kind):
    """The pull-off load P along the top clamp's axis, away from the bottom locators, through
    their centroid (a pure translation): the bottom locators unload together and lift at
    multiplier C/P; the ideal clamp's force stays C all the way (1e-6)."""
    C, P = 300.0, 120.0
    g, cen = box_321(kind, C)
    a = analyze(g)
    assert a.stable and a.equilibrium_relative < 1e-12
    loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "pull", "force": [0, 0, P], "point": [cen[0], cen[1], 0.0]},
        {"name": "pull-2", "force": [0, 0, 2 * P], "point": [cen[0], cen[1], 0.0]}]})
    one, two = analyze_loads(g, a, loads)
    print(f"{kind}: lift-off at {one.lift_off_multiplier!r} (C/P = {C / P}), clamp force at 1x "
          f"{one.forces[6]!r}")
    assert one.lift_off_multiplier == pytest.approx(C / P, rel=1e-6)
    assert two.lift_off_multiplier == pytest.approx(C / (2 * P), rel=1e-6)
    assert one.holds and one.converged
    assert one.forces[6] == pytest.approx(C, rel=1e-6)
    assert one.forces[:3] == pytest.approx([(C - P) / 3] * 3, rel=1e-6)
    # the side clamps and locators are untouched by the vertical motion
    assert one.forces[3:6] == pytest.approx([100.0, 100.0, 150.0], rel=1e-6)
    # as a locator the top contact would unload as well: the part lifts later, not at C/P
    g_loc, _ = box_321(kind, C, top_role="locator")
    lift_loc = analyze_loads(g_loc, analyze(g_loc), loads)[0].lift_off_multiplier
    assert lift_loc is None or lift_loc > 1.02 * C / P


def test_locked_clamp_loads_like_a_locator_and_an_actuator_is_a_series_spring():
    """A locked top clamp answers a load exactly as a locator preloaded to its force (1e-12);
    on flat pads (linear laws) an actuator clamp k_a moves the box up by
    Δz = P / (3 k_n + k_n k_a/(k_n + k_a)), towards the clamp, whose force grows by k_eff Δz
    (1e-8)."""
    C, P = 300.0, 120.0
    loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "pull", "force": [0, 0, P], "point": [0.0, 0.001, 0.0]},
        {"name": "side", "force": [30.0, -20.0, 10.0], "point": [0.01, 0.0, 0.01],
         "torque": [0.1, 0.0, 0.2]}]})
    for kind in ("sphere", "flat"):
        g_lock, _ = box_321(kind, C, top_locked=True)
        g_loc, _ = box_321(kind, C, top_role="locator")
        r_lock = analyze_loads(g_lock, analyze(g_lock), loads)
        r_loc = analyze_loads(g_loc, analyze(g_loc), loads)
        for x, y in zip(r_lock, r_loc, strict=True):
            assert np.abs(x.forces - y.forces).max() <= 1e-12 * np.abs(y.forces).max()
            assert np.abs(x.displacement - y.displacement).max() \
                <= 1e-12 * np.abs(y.displacement).max()
            assert x.lift_off_multiplier == y.lift_off_multiplier
    g, cen = box_321("flat", C)
    kn = analyze(g).contacts[0].contact_stiffness
    for k_a in (0.5 * kn, 4 * kn):
        g, cen = box_321("flat", C, top_ka=k_a)
        pull = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
            {"name": "pull", "force": [0, 0, P], "point": [cen[0], cen[1], 0.0]}]})
        one = analyze_loads(g, analyze(g), pull)[0]
        k_eff = kn * k_a / (kn + k_a)
        dz = P / (3 * kn + k_eff)
        assert one.displacement[2] == pytest.approx(dz, rel=1e-8)
        assert one.forces[6] == pytest.approx(C + k_eff * dz, rel=1e-10)


# ---- the example: a box on 3-2-1 flat buttons with three clamps -------------------------------

import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "grasps" / "box_321_clamped.json"


def test_example_box_321_clamped_through_analyze(tmp_path):
    """examples/grasps/box_321_clamped.json (a 60 x 50 x 30 mm 6061 box on six flat buttons
    a0 = 6 mm, R 1 mm; an ideal top clamp of 1000 N, a side clamp of 500 N on a 7e7 N/m
    actuator, a locked 300 N toggle; μ 0.3) through ``hertzfix analyze --json``: the roles and
    forces reported, the ideal clamp without a normal spring, the actuator in series
    (2a0E* k_a/(2a0E* + k_a)), the rocking springs (4/3)E* a0³ and lift-off moments f a0/3, a
    stable K with frequencies; without friction, a pull-off through the bottom buttons'
    centroid lifts the box at 1000/400 = 2.5 with the top clamp at 1000 N."""
    out = tmp_path / "a.json"
    run = subprocess.run([sys.executable, "-m", "hertzfix.app.cli", "analyze", str(EXAMPLE),
                          "--json", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    d = json.loads(out.read_text())
    c = d["contacts"]
    assert [x["role"] for x in c] == ["locator"] * 6 + ["clamp"] * 3
    assert [x["force"] for x in c[6:]] == pytest.approx([1000.0, 500.0, 300.0], rel=1e-12)
    Es = e_star(ALU, TOOL)
    kn, kr = 2 * 0.006 * Es, 4 / 3 * Es * 0.006 ** 3
    assert c[6]["stiffness"] == 0.0 and c[6]["contact_stiffness"] == pytest.approx(kn, rel=1e-12)
    assert c[7]["stiffness"] == pytest.approx(kn * 7e7 / (kn + 7e7), rel=1e-12)
    assert c[8]["locked"] and c[8]["stiffness"] == pytest.approx(kn, rel=1e-12)
    assert all(x["law"] == "flat" and x["rocking_stiffness"] == pytest.approx(kr, rel=1e-12)
               for x in c)
    assert [x["liftoff_moment"] for x in c] == pytest.approx(
        [x["force"] * 0.006 / 3 for x in c], rel=1e-12)
    assert d["stable"] and all(f > 0 for f in d["quality"]["natural_frequencies_hz"])
    assert all(0 < x["stress_ratio"] < 1 for x in c)
    # under load, frictionless (fast): the ideal top clamp's force stays, the box lifts at C/P
    from hertzfix.mechanics.formats import load_grasp
    g = load_grasp(EXAMPLE)
    g = Grasp(g.points, g.normals, g.part_curvatures, g.part_directions, g.fingers,
              g.part_material, g.overlaps, g.forces, g.origin, g.mass_properties,
              role=g.role, actuator_stiffness=g.actuator_stiffness, locked=g.locked)
    loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "pull-off", "force": [0, 0, 400.0], "point": [0.0, 0.0, 0.0]}]})
    r = analyze_loads(g, analyze(g), loads)[0]
    assert r.lift_off_multiplier == pytest.approx(2.5, rel=1e-6)
    assert r.forces[6] == pytest.approx(1000.0, rel=1e-9)


def test_edge_liftoff_under_a_torque_is_where_the_rim_unloads():
    """The box on flat pads under a torque about x: the lift-off multiplier is the edge lift-off
    of a bottom pad (its rocking moment k_r |n × R n| reaches f a0/3, Eq. 21.6, with k_r and
    the moment recomputed here from the solved pose) while every overlap is still > 0; just below
    the rim is pressed, just above it has unloaded and the case does not hold."""
    from hertzfix.contact import flat
    from hertzfix.mechanics.loads import contact_model, reference_pose, solve_equilibrium
    g, _ = box_321("flat", 300.0)
    a = analyze(g)
    T = np.array([1.0, 0.0, 0.0])
    loads = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "t", "torque": T.tolist()}]})
    lam = analyze_loads(g, a, loads)[0].lift_off_multiplier
    model = contact_model(g, a)
    ref = reference_pose(model)
    kr = flat.rocking_stiffness(A0, e_star(ALU, TOOL))
    margins = []
    for s in (1 - 1e-4, 1 + 1e-4):
        sol = solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), lam * s * T,
                                start=ref)
        assert sol.converged and sol.delta.min() > 0.1 * model.delta0.max()
        tilt = np.linalg.norm(np.cross(g.normals[:3], g.normals[:3] @ sol.R.T), axis=1)
        margins.append(flat.liftoff_moment(sol.forces[:3], A0) - kr * tilt)
    print(f"edge lift-off at {lam:.6g}x; margins {margins[0].min():.3g}, "
          f"{margins[1].min():.3g} N·m")
    assert margins[0].min() > 0 > margins[1].min()
    assert abs(margins[0].min()) < 1e-3 * flat.liftoff_moment(100.0, A0)
    over = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "t", "torque": (1.01 * lam * T).tolist()}]})
    r = analyze_loads(g, a, over)[0]
    assert r.edge_lifted and not r.lifted_off and not r.holds
    # the stress check of a rocking pad uses f + 3|M|/a0 (Eq. 21.18), recomputed here
    from hertzfix.mechanics.loads import contact_force_limits
    f_lim = contact_force_limits(g)
    half = loads_from_dict({"format": "hertzfix.loads/1", "cases": [
        {"name": "t", "torque": (0.5 * lam * T).tolist()}]})
    r = analyze_loads(g, a, half, f_lim)[0]
    sol = solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), 0.5 * lam * T, start=ref)
    tilt = np.linalg.norm(np.cross(g.normals[:3], g.normals[:3] @ sol.R.T), axis=1)
    f_eq = sol.forces[:3] + 3 * kr * tilt / A0
    Es = e_star(ALU, TOOL)
    expect = [flat.rounded_max_pressure(f, A0, 0.001, Es)[0]
              / flat.rounded_max_pressure(fl, A0, 0.001, Es)[0]
              for f, fl in zip(f_eq, f_lim[:3], strict=True)]
    assert r.stress_ratios[:3] == pytest.approx(expect, rel=1e-6)
    assert np.all(3 * kr * tilt / A0 > 0.1 * sol.forces[:3])       # the moment counts


def test_hessians_at_knows_flat_pads():
    g = role_grasp()
    a = analyze(g)
    from hertzfix.mechanics.grasp import hessians_at
    psi = hessians_at(g, np.array([c.overlap for c in a.contacts]))
    assert np.array_equal(psi, np.stack([c.hessian for c in a.contacts]))


def test_flat_pads_with_friction_spin_at_their_spin_limit():
    """A part pressed between a flat-pad locator and an ideal flat-pad clamp (C = 500 N, μ 0.3,
    a0 4 mm) is held by the pads alone (rocking, tangential and torsional springs: K positive
    definite with two contacts) and spins under a torque about their normal at
    2 (π/4) μ C a0 (Eq. 21.11) = 0.9424778 N·m (1e-5)."""
    rows = [((0.0, 0.0, -0.01), (0, 0, 1), "flat", "locator", 500.0, 0.0, False, 0.0),
            ((0.0, 0.0, 0.01), (0, 0, -1), "flat", "clamp", 500.0, 0.0, False, 0.0)]
    g = role_grasp(rows, origin=(0, 0, 0))
    mu = 0.3
    g = Grasp(g.points, g.normals, g.part_curvatures, g.part_directions, g.fingers,
              g.part_material, g.overlaps, g.forces, g.origin, g.mass_properties,
              np.full(2, mu), None, None, g.role, g.actuator_stiffness, g.locked)
    a = analyze(g)
    assert a.stable
    G1, G2 = ALU.E / (2 * (1 + ALU.nu)), TOOL.E / (2 * (1 + TOOL.nu))
    assert a.contacts[0].torsional_stiffness == pytest.approx(
        16 / 3 * A0 ** 3 / (1 / G1 + 1 / G2), rel=1e-14)
    from hertzfix.mechanics.loads import (
        contact_model,
        find_multiplier,
        reference_pose,
        solve_equilibrium,
    )
    model = contact_model(g, a)
    ref = reference_pose(model)
    T = np.array([0.0, 0.0, 1.0])

    def solve(lam, start):        # the "slip" event alone (analyze_case finds all four)
        return solve_equilibrium(model, np.zeros((0, 3)), np.zeros((0, 3)), lam * T,
                                 start=start, rtol=1e-11)
    lam = find_multiplier(model, solve, ref, "slip", first=0.1)
    print(f"spins at {lam!r} N·m, 2(π/4)μCa0 = {2 * np.pi / 4 * mu * 500.0 * A0!r}")
    assert lam == pytest.approx(2 * np.pi / 4 * mu * 500.0 * A0, rel=1e-5)


# --- locating (docs/theory.md §21: only locators locate) --------------------------------------

from hertzfix.mechanics.locating import (  # noqa: E402
    locating_report,
    point_sensitivity,
    pose_sensitivity,
    unlocated_twists,
)


def _example(friction=True):
    from hertzfix.mechanics.formats import load_grasp
    g = load_grasp(EXAMPLE)
    if friction:
        return g
    return Grasp(g.points, g.normals, g.part_curvatures, g.part_directions, g.fingers,
                 g.part_material, g.overlaps, g.forces, g.origin, g.mass_properties,
                 role=g.role, actuator_stiffness=g.actuator_stiffness, locked=g.locked)


def test_force_controlled_clamps_do_not_locate():
    """examples/grasps/box_321_clamped.json (six pad locators, an ideal top clamp 6, an actuator
    clamp 7, a locked clamp 8; μ 0.3): the locating sensitivity is the one of the same K with
    the two force-controlled clamps removed from the wrench matrix (1e-12, at a tool point), the
    clamps' columns are exactly zero (a 1 µm error of the ideal clamp moves the part by 0
    exactly), the locked clamp locates, and the rank is the locators'."""
    g = _example()
    a = analyze(g)
    x = np.array([0.01, 0.005, 0.015])
    rep = locating_report(g, a, {"tool": x})
    loc = [0, 1, 2, 3, 4, 5, 8]
    assert rep.locators == tuple(loc)
    G = np.array([c.gradient for c in a.contacts])
    fp = np.array([c.stiffness for c in a.contacts])
    S_ref = pose_sensitivity(a.K, G[loc], fp[loc], a.length)        # the clamps removed
    B = point_sensitivity(rep.sensitivity, g.origin, x)
    B_ref = point_sensitivity(S_ref, g.origin, x)
    scale = np.max(np.abs(B_ref))
    assert np.max(np.abs(B[:, loc] - B_ref)) <= 1e-12 * scale
    assert np.max(np.abs(rep.sensitivity[:, loc] - S_ref)) <= 1e-12 * np.max(np.abs(S_ref))
    eps = np.zeros(g.m)
    eps[6] = 1e-6
    assert np.all(B @ eps == 0.0) and np.all(rep.sensitivity @ eps == 0.0)
    eps[6], eps[7] = 0.0, 1e-6            # the actuator clamp is force-controlled too
    assert np.all(B @ eps == 0.0)
    assert np.max(np.abs(rep.sensitivity[:, 8])) > 0      # the locked clamp locates
    # RSS over the locators' errors: ‖B_ref‖_F (1 µm each)
    assert rep.points["tool"][0] == pytest.approx(np.linalg.norm(B_ref) * 1e-6, rel=1e-12)
    assert rep.rank == unlocated_twists(G[loc], a.length)[0] == 6


def test_a_clamp_error_moves_the_part_by_nothing_in_the_nonlinear_model():
    """The same box frictionless, its pose solved with a tip ε into the part (§11): the ideal
    top clamp's 1 µm error is absorbed by its plunger (the part moves < 1e-15 m); a bottom
    locator's moves the tool point by the linear sensitivity's B ε up to a second-order rest:
    2.7e-5 of it at 1 µm, ten times less at 0.1 µm (1 %)."""
    from hertzfix.mechanics.loads import contact_model, reference_pose, solve_equilibrium
    g = _example(friction=False)
    a = analyze(g)
    x = np.array([0.01, 0.005, 0.015])
    rep = locating_report(g, a, {"tool": x})
    B = point_sensitivity(rep.sensitivity, g.origin, x)
    model = contact_model(g, a)
    ref = reference_pose(model)
    none = np.zeros((0, 3))
    f0 = float(np.sum(model.law.force(model.delta0)))

    def moved(i, e):
        shift = np.zeros(g.m)
        shift[i] = e
        s = solve_equilibrium(model, none, none, np.zeros(3), start=ref, tip_shift=shift,
                              atol=1e-12 * f0)
        assert s.converged
        return (s.t - ref.t) + (x - g.origin) @ (s.R - ref.R).T, B @ shift

    u, lin = moved(6, 1e-6)
    print(f"clamp error: the tool point moves {np.linalg.norm(u)!r} m (linear {lin})")
    assert np.linalg.norm(u) < 1e-15 and np.all(lin == 0.0)
    rel = []
    for e in (1e-6, 1e-7):
        u, lin = moved(0, e)
        rel.append(np.linalg.norm(u - lin) / np.linalg.norm(lin))
    print(f"locator error: nonlinear vs linear {rel}")
    assert rel[0] < 5e-5 and rel[0] / rel[1] == pytest.approx(10.0, rel=0.01)


def test_locating_rank_counts_the_locators_only():
    """Without the two −x locators (3, 4) the box is still held (friction) and the actuator
    clamp 7 pushes along −x, but it does not locate: the locators' wrench matrix has rank 4
    (x and the turn about z unlocated), while all contacts' has rank 5."""
    g = _example().subset([0, 1, 2, 5, 6, 7, 8])
    a = analyze(g)
    assert a.stable
    rep = locating_report(g, a, {})
    G = np.array([c.gradient for c in a.contacts])
    assert unlocated_twists(G, a.length)[0] == 5
    assert rep.rank == 4 and rep.locators == (0, 1, 2, 3, 6)
    assert len(rep.unlocated) == 2 and all(m.kind == "unlocated" for m in rep.unlocated)
    _, null, _ = unlocated_twists(G[[0, 1, 2, 3, 6]], a.length)
    for e in (np.eye(6)[0], np.eye(6)[5]):    # x translation, the turn about z (scaled twists)
        assert np.linalg.norm(null @ e) == pytest.approx(1.0, abs=1e-12)


def test_analyze_summary_shows_roles_and_a_sharp_rim_without_nan(tmp_path):
    """``hertzfix analyze`` on the example with its pads' rims made sharp (no edge_radius): the
    table has a role column (locator, clamp, clamp+spring, clamp locked), a line with each
    clamp's force, and the pads' peak pressure reads "singular" (sharp rim), never "nan"."""
    d = json.loads(EXAMPLE.read_text())
    for c in d["contacts"]:
        del c["finger"]["edge_radius"]
    path = tmp_path / "sharp.json"
    path.write_text(json.dumps(d))
    run = subprocess.run([sys.executable, "-m", "hertzfix.app.cli", "analyze", str(path)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    text = run.stdout
    assert "nan" not in text.lower()
    rows = [ln.split() for ln in text.splitlines() if ln.strip().endswith("no stress limit)")]
    assert len(rows) == 9 and all(r[7] == "singular" for r in rows)
    roles = [" ".join(r[12:r.index("flat-flat")]) for r in rows]
    assert roles == ["locator"] * 6 + ["clamp", "clamp+spring", "clamp locked"]
    assert ("clamps: 6 pushes 1000 N (ideal: constant force); 7 pushes 500 N (on a 7e+07 N/m "
            "actuator); 8 pushes 300 N (locked after clamping: a locator)") in text
    plain = subprocess.run([sys.executable, "-m", "hertzfix.app.cli", "analyze",
                            str(Path(__file__).resolve().parents[1] / "examples" / "grasps"
                                / "three_finger.json")], capture_output=True, text=True)
    assert plain.returncode == 0 and " role " not in plain.stdout      # no clamps: no column
