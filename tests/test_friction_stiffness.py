"""The stiffness with friction (docs/theory.md §17): K against central finite differences of the
no-slip potential written here independently (exact sphere–plane / sphere–sphere overlaps of the
displaced part, the rigid motion's tangential displacements, in 50-digit decimal arithmetic),
the frictionless K bit for bit, a box between four opposed spheres in closed form, the change of
origin, first-order stability from friction, the grasp/1 fields and ``analyze --friction``."""

import copy
import json
import subprocess
import sys
from decimal import Decimal, localcontext
from pathlib import Path

import numpy as np
import pytest

from hertzfix.errors import InvalidGrasp
from hertzfix.materials import get_material
from hertzfix.mechanics.formats import analysis_to_dict, grasp_from_dict, grasp_to_dict, load_grasp
from hertzfix.mechanics.grasp import Finger, Grasp, analyze
from hertzfix.mechanics.stiffness import stiffness_matrix

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "grasps"
ALU, TIP = get_material("aluminium-6061"), get_material("bearing-steel")
RF = 0.005                                   # finger tip radius, m


def G_of(mat):
    return mat.E / (2 * (1 + mat.nu))


def e_star(m1, m2):
    return 1.0 / ((1 - m1.nu ** 2) / m1.E + (1 - m2.nu ** 2) / m2.E)


def mindlin_circle(a, m1, m2):
    """Mindlin's k_t = 8a / Σ(2 − ν)/G and Lubkin's k_θ = (16/3) a³ / Σ 1/G (written here)."""
    return (8 * a / ((2 - m1.nu) / G_of(m1) + (2 - m2.nu) / G_of(m2)),
            16 / 3 * a ** 3 / (1 / G_of(m1) + 1 / G_of(m2)))


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def perp_pair(n):
    e = np.eye(3)[np.argmin(np.abs(n))]
    t1 = unit(np.cross(n, e))
    return np.stack([t1, np.cross(n, t1)])


def make_grasp(points, normals, kappa, forces, mu, torsion, tangential, origin=(0, 0, 0)):
    """Sphere tips (radius RF, bearing steel) on an aluminium part; kappa (m,) the part's
    (umbilic) curvature at each contact, 0 flat."""
    normals = np.array([unit(n) for n in normals])
    m = len(points)
    return Grasp(np.array(points, float), normals, np.array([[k, k] for k in kappa], float),
                 np.array([perp_pair(n) for n in normals]),
                 tuple(Finger("sphere", TIP, radius=RF) for _ in range(m)), ALU,
                 np.full(m, np.nan), np.array(forces, float), np.array(origin, float),
                 friction=np.array(mu, float), torsion=np.array(torsion, bool),
                 tangential_forces=np.array(tangential, float))


# ---- the independent potential, in decimal arithmetic --------------------------------------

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


def _rot(th, v):
    """exp(θ^) v by its series (|θ| <= 1e-9 here: 8 terms are exact to 1e-70)."""
    out, term = list(v), list(v)
    for k in range(1, 8):
        term = [th[1] * term[2] - th[2] * term[1], th[2] * term[0] - th[0] * term[2],
                th[0] * term[1] - th[1] * term[0]]
        term = _scale(Decimal(1) / k, term)
        out = _add(out, term)
    return out


class Potential:
    """U(q) of docs/theory.md §17 for sphere tips on flat or spherical part faces:
    Σ (2/5) c δ^{5/2} − T0·u + ½ k_t |u|² (+ ½ k_θ (n·θ)²), δ exact, u = P_n (t + (R − I) r)."""

    def __init__(self, grasp):
        self.rows = []
        o = grasp.origin
        for i in range(grasp.m):
            x, n, kap = grasp.points[i], grasp.normals[i], grasp.part_curvatures[i, 0]
            Rp = 1 / kap if kap > 0 else None
            R_rel = 1 / (1 / RF + (kap if kap > 0 else 0.0))
            Es = e_star(ALU, TIP)
            c = 4 / 3 * Es * np.sqrt(R_rel)
            F = grasp.forces[i]
            d0 = (F / c) ** (2 / 3)
            a = np.sqrt(R_rel * d0)
            kt, kth = mindlin_circle(a, ALU, TIP)
            mu = grasp.friction[i]
            centre = x - (RF - d0) * n
            self.rows.append(dict(
                x=[_D(v) for v in x - o], n=[_D(v) for v in n], o=[_D(v) for v in o],
                C=None if Rp is None else [_D(v) for v in x + Rp * n - o],
                Rs=_D(RF) + (_D(Rp) if Rp is not None else 0),
                c=_D(c), centre=[_D(v) for v in centre], kt=_D(kt if mu > 0 else 0),
                kth=_D(kth if (mu > 0 and grasp.torsion[i]) else 0),
                T0=[_D(v) for v in grasp.tangential_forces[i]], d0=d0))

    def __call__(self, q):
        t, th = [_D(v) for v in q[:3]], [_D(v) for v in q[3:]]
        U = Decimal(0)
        for r in self.rows:
            if r["C"] is None:                       # a flat face: δ = r_f + n'·(c − x')
                xp = _add(_add(r["o"], t), _rot(th, r["x"]))
                delta = _D(RF) + _dot(_rot(th, r["n"]), _sub(r["centre"], xp))
            else:                                    # a sphere: δ = r_f + r_p − |c − C'|
                Cp = _add(_add(r["o"], t), _rot(th, r["C"]))
                delta = r["Rs"] - _dot(_sub(r["centre"], Cp), _sub(r["centre"], Cp)).sqrt()
            U += Decimal(2) / 5 * r["c"] * delta * delta * delta.sqrt()
            disp = _add(t, _sub(_rot(th, r["x"]), r["x"]))
            u = _sub(disp, _scale(_dot(disp, r["n"]), r["n"]))
            U += -_dot(r["T0"], disp) + r["kt"] / 2 * _dot(u, u)
            U += r["kth"] / 2 * _dot(r["n"], th) ** 2
        return U


def fd_hessian(U, h):
    """Central second differences of U at q = 0, steps h (6,)."""
    with localcontext() as ctx:
        ctx.prec = 50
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


def wedge(mu=0.5, equilibrium=True, origin=(0, 0, 0)):
    """A part held on a 20°-tilted top face, two bottom contacts and two curved side contacts:
    not antipodal, so equilibrium needs tangential forces (the min-norm ones, solved here)."""
    s20, c20 = np.sin(np.radians(20)), np.cos(np.radians(20))
    points = [(-0.010, 0.004, -0.010), (0.012, -0.003, -0.010), (0.001, 0.002, 0.010),
              (0.002, -0.012, 0.001), (-0.001, 0.012, 0.002)]
    normals = [(0, 0, 1), (0, 0, 1), (s20, 0, -c20), (0, 1, 0), (0, -1, 0)]
    kappa = [0, 0, 0, 50.0, 50.0]
    forces = np.array([12.0, 9.0, 20.0, 8.0, 10.0])
    normals = np.array([unit(n) for n in normals])
    rho = np.array(points) - np.array(origin)
    Wn = np.concatenate([normals, np.cross(rho, normals)], axis=1).T @ forces
    d = np.array([perp_pair(n) for n in normals])                 # (m, 2, 3)
    Gt = np.concatenate([d, np.cross(rho[:, None, :], d)], axis=2).reshape(-1, 6).T
    T = np.zeros((5, 3))
    if equilibrium:
        coef = -np.linalg.pinv(Gt) @ Wn
        T = np.einsum("ij,ijk->ik", coef.reshape(5, 2), d)
    else:
        T = np.einsum("ij,ijk->ik", np.array([[1.5, -0.7], [0, 2.0], [3.0, 1.0], [-1.0, 0.4],
                                              [0.2, 0.3]]), d)
    return make_grasp(points, normals, kappa, forces, [mu] * 5,
                      [True, False, True, False, True], T, origin)


@pytest.mark.parametrize("equilibrium", [True, False])
def test_K_equals_finite_differences_of_the_potential(equilibrium):
    """K (17.4) with tangential preloads and torsion = the Hessian of U to 1e-6 (scaled,
    relative to the largest entry); the decimal arithmetic makes the 1e-13 m steps exact."""
    g = wedge(equilibrium=equilibrium)
    a = analyze(g)
    assert max(c.friction_ratio for c in a.contacts) > 0.05        # preloads really there
    H = fd_hessian(Potential(g), np.array([1e-13] * 3 + [1e-11] * 3))
    err = scaled_error(a.K, H)
    assert err < 1e-6, err
    # the tangential-preload term matters at this size: dropping it breaks the match
    assert scaled_error(a.K - (a.K_second_order - _normal_second_order(a)), H) > 1e-6 \
        or not np.any(g.tangential_forces)


def _normal_second_order(a):
    return np.einsum("i,ijk->jk", [c.force for c in a.contacts],
                     np.array([c.hessian for c in a.contacts]))


def test_potential_gradient_is_the_equilibrium_residual():
    """∇U(0) by central differences = equilibrium_residual (17.6), ~0 for the wedge in
    equilibrium and not for the other preloads."""
    for eq in (True, False):
        g = wedge(equilibrium=eq)
        a = analyze(g)
        U, h = Potential(g), np.array([1e-13] * 3 + [1e-11] * 3)
        with localcontext() as ctx:
            ctx.prec = 50
            grad = np.array([float((U(np.eye(6)[k] * h[k]) - U(-np.eye(6)[k] * h[k]))
                                   / (2 * _D(h[k]))) for k in range(6)])
        scale = np.abs(np.concatenate([grad[:3], grad[3:] / 0.01])).max() + 1.0
        res = a.equilibrium_residual
        diff = np.concatenate([res[:3] - grad[:3], (res[3:] - grad[3:]) / 0.01])
        assert np.abs(diff).max() < 1e-8 * max(scale, 10), (res, grad)
        assert (a.equilibrium_relative < 1e-12) == eq


def test_frictionless_K_unchanged_bit_for_bit():
    """μ = 0 (absent, explicit, with torsion set) gives the K of Eq. 10 exactly: the sum
    stiffness_matrix forms from the reports, as before friction existed."""
    base = load_grasp(EXAMPLES / "block_321.json")
    a0 = analyze(base)
    K_ref, K1_ref, K2_ref = stiffness_matrix([c.stiffness for c in a0.contacts],
                                             [c.force for c in a0.contacts],
                                             [c.gradient for c in a0.contacts],
                                             [c.hessian for c in a0.contacts])
    assert np.array_equal(a0.K, K_ref) and np.array_equal(a0.K_first_order, K1_ref)
    assert np.array_equal(a0.K_second_order, K2_ref)
    explicit = Grasp(base.points, base.normals, base.part_curvatures, base.part_directions,
                     base.fingers, base.part_material, base.overlaps, base.forces, base.origin,
                     base.mass_properties, np.zeros(base.m), np.ones(base.m, bool))
    a1 = analyze(explicit)
    for name in ("K", "K_first_order", "K_second_order", "eigenvalues", "equilibrium_residual"):
        assert np.array_equal(getattr(a0, name), getattr(a1, name)), name
    assert all(c.friction_ratio is None and c.torsional_stiffness is None
               and c.tangential_stiffness == (0.0, 0.0) for c in a1.contacts)


def test_box_between_four_opposed_spheres_closed_form():
    """Four spheres on the ±x faces of a box (N each, μ): K = Σ [f′ ∇δ∇δᵀ + f Ψ_flat] +
    k_t Σ [I; r^] P [I; r^]ᵀ, Ψ_flat = [[0, n^], [n^ᵀ, sym(w nᵀ) − (w·n) I]], w = r − r̃ n,
    r̃ = r_f − δ0, δ0 = (9N²/(16E*²r_f))^{1/3}, k_t = 8a/Σ(2−ν)/G, a = √(r_f δ0), all written
    here."""
    N, mu, w, s = 15.0, 0.4, 0.02, 0.012
    pts = [(-w, s, 0.003), (-w, -s, -0.002), (w, s, 0.003), (w, -s, -0.002)]
    nrm = [(1, 0, 0), (1, 0, 0), (-1, 0, 0), (-1, 0, 0)]
    g = make_grasp(pts, nrm, [0] * 4, [N] * 4, [mu] * 4, [False] * 4, np.zeros((4, 3)))
    a = analyze(g)
    Es = e_star(ALU, TIP)
    d0 = (9 * N ** 2 / (16 * Es ** 2 * RF)) ** (1 / 3)
    fp = 1.5 * N / d0
    aa = np.sqrt(RF * d0)
    kt, _ = mindlin_circle(aa, ALU, TIP)
    K = np.zeros((6, 6))
    for p, n in zip(pts, nrm, strict=True):
        r, n = np.array(p, float), np.array(n, float)
        gd = -np.concatenate([n, np.cross(r, n)])
        Nx = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
        Rx = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        wv = r - (RF - d0) * n
        psi = np.block([[np.zeros((3, 3)), Nx],
                        [Nx.T, 0.5 * (np.outer(wv, n) + np.outer(n, wv)) - (wv @ n) * np.eye(3)]])
        B = np.vstack([np.eye(3), Rx])
        K += fp * np.outer(gd, gd) + N * psi + kt * B @ (np.eye(3) - np.outer(n, n)) @ B.T
    assert scaled_error(a.K, K) < 1e-9
    for c in a.contacts:
        assert c.tangential_stiffness[0] == pytest.approx(kt, rel=1e-12)
        assert c.tangential_stiffness[1] == pytest.approx(kt, rel=1e-12)
        assert c.friction_ratio == 0.0
    # the springs add 4 k_t to the translational stiffness across x
    assert a.K_first_order[1, 1] == pytest.approx(4 * kt, rel=1e-12)
    assert a.K_first_order[2, 2] == pytest.approx(4 * kt, rel=1e-12)
    assert a.K_first_order[0, 0] == pytest.approx(4 * fp, rel=1e-9)


def test_change_of_origin_is_a_congruence():
    """At an equilibrium (the wedge with its tangential preloads), moving the origin by c:
    q′ = J q + O(q²), J = [[I, −c^], [0, I]], and K′ = J⁻ᵀ K J⁻¹."""
    c = np.array([0.004, -0.007, 0.011])
    a = analyze(wedge())
    b = analyze(wedge(origin=c))
    assert a.equilibrium_relative < 1e-12 and b.equilibrium_relative < 1e-12
    C = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    J = np.block([[np.eye(3), -C], [np.zeros((3, 3)), np.eye(3)]])
    Ji = np.linalg.inv(J)
    assert scaled_error(b.K, Ji.T @ a.K @ Ji) < 1e-10
    # the first-order part alone is not invariant, but the springs are: both orders together
    assert np.allclose(np.linalg.eigvalsh(b.K_scaled).min() > 0, a.stable)


def three_fingers(mu):
    """Three spheres at 120° around a cylinder of radius 12 mm (axis z)."""
    Rc = 0.012
    ang = np.radians([90, 210, 330])
    pts = [(Rc * np.cos(t), Rc * np.sin(t), 0.0) for t in ang]
    nrm = [(-np.cos(t), -np.sin(t), 0.0) for t in ang]
    normals = np.array(nrm)
    part_dirs = np.array([[(0, 0, 1.0), unit(np.cross(n, (0, 0, 1.0)))] for n in normals])
    return Grasp(np.array(pts), normals, np.tile([0.0, 1 / Rc], (3, 1)), part_dirs,
                 tuple(Finger("sphere", TIP, radius=RF) for _ in range(3)), ALU,
                 np.full(3, np.nan), np.full(3, 10.0), friction=np.full(3, mu))


def test_friction_makes_three_contacts_stable_to_first_order():
    """Three contacts: frictionless K_first_order has rank <= 3 (unstable); with μ = 0.5 the
    tangential springs make it positive definite."""
    a0, a1 = analyze(three_fingers(0.0)), analyze(three_fingers(0.5))
    assert not a0.stable_first_order and not a0.stable
    assert np.linalg.matrix_rank(a0.K_first_order, tol=1e-9 * np.abs(a0.K_first_order).max()) <= 3
    assert a1.stable_first_order and a1.stable
    assert np.linalg.eigvalsh(a1.K_first_order)[0] > 0


def test_elliptical_contact_directions_are_the_ellipse_axes():
    """A sphere on a cylinder (axis z): the major axis runs along the cylinder (smaller relative
    curvature), d2 = n × d1, and k_major, k_minor are contact.mindlin's at (a, b)."""
    from hertzfix.contact import mindlin

    a = analyze(three_fingers(0.5))
    for c, n in zip(a.contacts, three_fingers(0.5).normals, strict=True):
        d = c.tangential_directions
        assert abs(abs(d[0] @ [0, 0, 1.0]) - 1) < 1e-12
        assert np.allclose(d[1], np.cross(n, d[0]), atol=1e-15)
        A, B = c.semi_axes
        assert A > B
        k = mindlin.tangential_stiffness(A, B, G_of(ALU), ALU.nu, G_of(TIP), TIP.nu)
        assert c.tangential_stiffness == pytest.approx((float(k[0]), float(k[1])), rel=1e-14)


def test_grasp_fields_errors_and_round_trip():
    data = json.loads((EXAMPLES / "block_321.json").read_text())
    n2 = data["contacts"][2]["normal"]
    bad = {"friction": (-0.1, "contact 2: friction must be a number >= 0, got -0.1"),
           "torsion": ("yes", 'contact 2: torsion must be true or false, got "yes"'),
           "tangential_force": (n2, "contact 2: tangential_force must be perpendicular")}
    for key, (value, msg) in bad.items():
        d = copy.deepcopy(data)
        d["contacts"][2][key] = value
        with pytest.raises(InvalidGrasp, match=msg.replace("(", r"\(")):
            grasp_from_dict(d)
    d = copy.deepcopy(data)
    d["contacts"][2].update(friction=0.3, torsion=True, tangential_force=[1.0, -2.0, 0.0])
    d["contacts"][3]["friction"] = 0.0
    g = grasp_from_dict(d, friction=0.7)           # --friction: only where absent
    assert g.friction[2] == 0.3 and g.friction[3] == 0.0 and g.friction[0] == 0.7
    g2 = grasp_from_dict(grasp_to_dict(g), friction=0.1)
    assert np.array_equal(g2.friction, g.friction) and np.array_equal(g2.torsion, g.torsion)
    assert np.array_equal(g2.tangential_forces, g.tangential_forces)
    out = analysis_to_dict(analyze(g))["contacts"][2]
    assert out["friction_ratio"] == pytest.approx(np.sqrt(5) / (0.3 * 50.0), rel=1e-12)
    assert out["torsional_stiffness"] > 0 and len(out["tangential_directions"]) == 2
    with pytest.raises(InvalidGrasp, match="friction must be a number >= 0"):
        Grasp(g.points, g.normals, g.part_curvatures, g.part_directions, g.fingers,
              g.part_material, g.overlaps, g.forces, friction=-np.ones(g.m))
    d["contacts"][3]["tangential_force"] = [1.0, 0.0, 0.0]
    with pytest.raises(InvalidGrasp, match="contact 3: a tangential_force needs friction > 0"):
        analyze(grasp_from_dict(d))


def test_cli_friction_option(tmp_path):
    run = [sys.executable, "-m", "hertzfix.app.cli", "analyze", str(EXAMPLES / "shaft_vblock.json")]
    bad = subprocess.run(run + ["--friction", "-0.1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "argument --friction: expected a number >= 0" in bad.stderr
    ok = subprocess.run(run + ["--friction", "0.3", "--json", "-"], capture_output=True,
                        text=True, check=True)
    out = json.loads(ok.stdout)
    assert out["stable"] and all(c["friction"] == 0.3 for c in out["contacts"])
    plain = json.loads(subprocess.run(run + ["--json", "-"], capture_output=True, text=True,
                                      check=True).stdout)
    assert not plain["stable"]        # the shaft turns about its axis without friction


def test_friction_examples_are_stable():
    """examples/grasps: the three-finger grasp (μ = 0.5) and the parallel jaw (μ = 0.8, torsion)
    are stable, in equilibrium without tangential preloads; without friction neither is, and the
    jaw without torsion is free to turn about its axis (x)."""
    for name in ("three_finger.json", "parallel_jaw.json"):
        g = load_grasp(EXAMPLES / name)
        a = analyze(g)
        assert a.stable and a.stable_first_order and a.equilibrium_relative < 1e-12, name
        assert not np.any(g.tangential_forces) and all(c.friction_ratio == 0 for c in a.contacts)
        d = json.loads((EXAMPLES / name).read_text())
        for c in d["contacts"]:
            c.pop("friction")
        assert not analyze(grasp_from_dict(d)).stable, name
    d = json.loads((EXAMPLES / "parallel_jaw.json").read_text())
    for c in d["contacts"]:
        c["torsion"] = False
    a = analyze(grasp_from_dict(d))
    assert not a.stable
    assert np.allclose(np.abs(a.free_motions[0].direction), [1, 0, 0], atol=1e-9)
    assert analyze(load_grasp(EXAMPLES / "parallel_jaw.json")).contacts[0].torsional_stiffness \
        == pytest.approx(mindlin_circle(analyze(grasp_from_dict(d)).contacts[0].semi_axes[0],
                                        ALU, TIP)[1], rel=1e-12)


class CylinderPotential:
    """U(q) for sphere tips on a cylindrical face (axis: the part's first principal direction,
    curvature 0): δ = r_f + r_c − dist(tip centre, the displaced axis), exact; elliptical
    contacts, so the springs differ along d_1, d_2 (taken with k from the report: this checks
    their assembly along world-fixed axes). The normal law f = c δ^{3/2} with c = F/δ0^{3/2}."""

    def __init__(self, grasp, analysis):
        self.rows = []
        o = grasp.origin
        for i, rep in enumerate(analysis.contacts):
            x, n = grasp.points[i], grasp.normals[i]
            Rc = 1 / grasp.part_curvatures[i, 1]
            axis = grasp.part_directions[i, 0]
            d0 = rep.overlap
            self.rows.append(dict(
                x=[_D(v) for v in x - o], n=[_D(v) for v in n], o=[_D(v) for v in o],
                A=[_D(v) for v in x + Rc * n - o], e=[_D(v) for v in axis],
                Rs=_D(RF + Rc), c=_D(rep.force / d0 ** 1.5),
                centre=[_D(v) for v in x - (RF - d0) * n],
                d=[[_D(v) for v in dj] for dj in rep.tangential_directions],
                k=[_D(k) for k in rep.tangential_stiffness],
                kth=_D(rep.torsional_stiffness or 0.0),
                T0=[_D(v) for v in grasp.tangential_forces[i]]))

    def __call__(self, q):
        t, th = [_D(v) for v in q[:3]], [_D(v) for v in q[3:]]
        U = Decimal(0)
        for r in self.rows:
            Ap = _add(_add(r["o"], t), _rot(th, r["A"]))
            e = _rot(th, r["e"])
            w = _sub(r["centre"], Ap)
            w = _sub(w, _scale(_dot(w, e), e))
            delta = r["Rs"] - _dot(w, w).sqrt()
            U += Decimal(2) / 5 * r["c"] * delta * delta * delta.sqrt()
            disp = _add(t, _sub(_rot(th, r["x"]), r["x"]))
            U += -_dot(r["T0"], disp)
            U += sum(k / 2 * _dot(dj, disp) ** 2 for k, dj in zip(r["k"], r["d"], strict=True))
            U += r["kth"] / 2 * _dot(r["n"], th) ** 2
        return U


def test_K_equals_finite_differences_elliptical_contacts():
    """Three tips on a cylinder, off the middle plane, with tangential preloads along and across
    the axis and torsion: K = the Hessian of U to 1e-6, and k_major != k_minor matters."""
    base = three_fingers(0.5)
    pts = base.points + np.array([[0, 0, 0.004], [0, 0, -0.002], [0, 0, 0.001]])
    T = np.array([1.2 * base.part_directions[0, 0] - 0.6 * base.part_directions[0, 1],
                  0.8 * base.part_directions[1, 1], -1.0 * base.part_directions[2, 0]])
    g = Grasp(pts, base.normals, base.part_curvatures, base.part_directions, base.fingers,
              base.part_material, base.overlaps, base.forces, np.array([0.001, -0.002, 0.0]),
              friction=np.full(3, 0.5), torsion=np.array([True, False, True]),
              tangential_forces=T)
    a = analyze(g)
    k = np.array([c.tangential_stiffness for c in a.contacts])
    assert np.all(np.abs(k[:, 1] / k[:, 0] - 1) > 0.02)           # really elliptical
    H = fd_hessian(CylinderPotential(g, a), np.array([1e-13] * 3 + [1e-11] * 3))
    err = scaled_error(a.K, H)
    assert err < 1e-6, err
    swapped = CylinderPotential(g, a)                              # springs on the wrong axes
    for r in swapped.rows:
        r["k"] = r["k"][::-1]
    assert scaled_error(a.K, fd_hessian(swapped, np.array([1e-13] * 3 + [1e-11] * 3))) > 1e-4


def test_line_contact_with_friction_refused_and_slip_flagged(tmp_path, capsys):
    from hertzfix.app.cli import main

    d = json.loads((EXAMPLES / "block_321.json").read_text())
    d["contacts"][0]["finger"] = {"shape": "cylinder", "radius": 0.01, "length": 0.02,
                                  "axis": [1, 0, 0], "material": "bearing-steel"}
    (tmp_path / "line.json").write_text(json.dumps(d))
    assert main(["analyze", str(tmp_path / "line.json"), "--friction", "0.2"]) == 2
    err = capsys.readouterr().err
    assert "contact 0 is a line contact (Eq. 6) with friction" in err and len(err.splitlines()) == 1
    d["contacts"][0]["friction"] = 0.0                  # explicit: --friction leaves it alone
    (tmp_path / "line.json").write_text(json.dumps(d))
    assert main(["analyze", str(tmp_path / "line.json"), "--friction", "0.2"]) == 0
    capsys.readouterr()
    d = json.loads((EXAMPLES / "parallel_jaw.json").read_text())
    d["contacts"][0]["tangential_force"] = [0.0, 20.0, 0.0]     # 20 N > 0.8 × 20 N
    (tmp_path / "pj.json").write_text(json.dumps(d))
    assert main(["analyze", str(tmp_path / "pj.json")]) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if "slides" in r and "1.250" in r]
    assert len(rows) == 1 and rows[0].split()[0] == "0"
