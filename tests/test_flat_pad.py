"""Flat pads (docs/theory.md §21): the flat punch's stiffnesses against our own quadrature of
Boussinesq's and Cerruti's surface displacements (the pressure or traction of Eq. 21.1–21.5
must move the face rigidly), the edge lift-off moment, the rounded-rim pad (Sneddon) against its
Hertz limit and its own pressure integral, and flat pads in K against finite differences of
their potential."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import roots_jacobi

from hertzfix.contact import flat
from hertzfix.errors import InvalidGrasp

A0 = 0.006          # m
E_STAR = 7.5e10     # Pa
G, NU = 2.6e10, 0.33

# Gauss–Jacobi nodes for ∫_{-1}^{1} h(u) (1 − u)^(−1/2) du, and trapezoid angles
U, W = roots_jacobi(60, -0.5, 0.0)
PHI = np.linspace(0, 2 * np.pi, 256, endpoint=False)


def polar_integral(P, a, density):
    """∫∫_{disc a} density(Q, φ) ds dφ in polar coordinates (s, φ) centred at P inside the disc,
    for a density with the punch's (a² − r²)^(−1/2) rim singularity: a² − |P + s e|² =
    (s_max − s)(s − s_min), the factor 1/√(s_max − s) taken by Gauss–Jacobi."""
    P = np.asarray(P, float)
    total = 0.0
    for phi in PHI:
        e = np.array([np.cos(phi), np.sin(phi)])
        pe, pp = P @ e, P @ P
        disc = np.sqrt(pe * pe + a * a - pp)
        s_max, s_min = -pe + disc, -pe - disc
        s = 0.5 * s_max * (1 + U)                         # s in [0, s_max]
        Q = P + s[:, None] * e
        h = density(Q, phi) / np.sqrt(s - s_min)
        # ds = s_max/2 du, 1/√(s_max − s) = 1/√(s_max/2 (1 − u))
        total += np.sum(W * h) * 0.5 * s_max / np.sqrt(0.5 * s_max)
    return total * (2 * np.pi / len(PHI))


POINTS = [(0.0, 0.0), (0.3 * A0, 0.1 * A0), (-0.55 * A0, 0.4 * A0), (0.1 * A0, -0.85 * A0)]


@pytest.mark.parametrize("P", POINTS)
def test_normal_and_rocking_stiffness_by_boussinesq_quadrature(P):
    """u_z(P) = 1/(π E*) ∫ p(Q) / |P − Q| dA of the punch pressure: f/(2 a0 E*) for the force
    (Eq. 21.1) and θ x for the first moment m_x, with m_x/θ = (4/3) E* a0³ (Eq. 21.3)."""
    f, mx = 100.0, 0.05

    def press(Q, phi, f=0.0, mx=0.0):
        return flat.punch_pressure(Q[:, 0], Q[:, 1], f, (mx, 0.0), A0) * np.sqrt(
            A0 ** 2 - (Q ** 2).sum(1))

    def u_z(f, mx):
        # p/|P−Q| dA = p ds dφ; p = (coefficient) / √((s_max − s)(s − s_min))
        return polar_integral(P, A0, lambda Q, phi: press(Q, phi, f, mx)) / (np.pi * E_STAR)

    assert u_z(f, 0.0) == pytest.approx(f / flat.normal_stiffness(A0, E_STAR), rel=1e-12)
    theta = mx / flat.rocking_stiffness(A0, E_STAR)
    assert u_z(0.0, mx) == pytest.approx(theta * P[0], rel=1e-11, abs=1e-12 * theta * A0)


@pytest.mark.parametrize("P", POINTS)
def test_tangential_and_torsional_stiffness_by_cerruti_quadrature(P):
    """Cerruti's surface displacement of one body, u_α(P) = 1/(2πG) ∫ q_β [(1 − ν) δ_αβ/ρ +
    ν ρ_α ρ_β / ρ³] dA: the bonded punch's traction Q/(2π a0 √(a0² − r²)) moves the face by
    Q (2 − ν)/(8 G a0) (Eq. 21.2) and the twist traction 3 M r/(4π a0³ √(a0² − r²)) turns it by
    θ = 3 M / (16 G a0³) (Eq. 21.4)."""
    Qx, M = 10.0, 0.02
    P = np.asarray(P)

    def cerruti(traction):
        out = np.zeros(2)
        for alpha in range(2):
            def dens(Q, phi, alpha=alpha):
                q = traction(Q)                       # (k, 2) times √(a² − r²)
                e = np.array([np.cos(phi), np.sin(phi)])
                return (1 - NU) * q[:, alpha] + NU * e[alpha] * (q @ e)
            out[alpha] = polar_integral(P, A0, dens) / (2 * np.pi * G)
        return out

    u = cerruti(lambda Q: np.tile([Qx / (2 * np.pi * A0), 0.0], (len(Q), 1)))
    k_one_body = 8 * A0 / (2 - NU) * G
    assert u == pytest.approx([Qx / k_one_body, 0.0], rel=1e-12, abs=1e-13 * Qx / k_one_body)
    assert flat.tangential_stiffness(A0, G, NU, G, NU) == pytest.approx(k_one_body / 2,
                                                                         rel=1e-15)
    T = 3 * M / (4 * np.pi * A0 ** 3)
    u = cerruti(lambda Q: T * np.stack([-Q[:, 1], Q[:, 0]], axis=1))
    theta = 3 * M / (16 * G * A0 ** 3)
    assert u == pytest.approx(theta * np.array([-P[1], P[0]]), rel=1e-11,
                              abs=1e-12 * theta * A0)
    assert flat.torsional_stiffness(A0, G, G) == pytest.approx(M / (2 * theta), rel=1e-14)


def test_punch_pressure_resultants_and_edge_liftoff():
    """Eq. 21.5 integrated by quadrature carries (f, m_x, m_y); its rim coefficient
    p √(a0² − r²) stays >= 0 around the rim exactly while |m| <= f a0 / 3 (Eq. 21.6)."""
    f, m = 50.0, np.array([0.04, -0.03])

    def integral(weight):
        """∫∫ p weight dA with r = a0 sin u: r dr / √(a0² − r²) = a0 sin u du, no singularity."""
        def over_u(phi):
            def g(u):
                r = A0 * np.sin(u)
                x, y = r * np.cos(phi), r * np.sin(phi)
                rim = flat.punch_pressure(x, y, f, m, A0) * A0 * np.cos(u)
                return rim * weight(x, y) * A0 * np.sin(u)
            return quad(g, 0, np.pi / 2, epsrel=1e-12)[0]
        return quad(over_u, 0, 2 * np.pi, epsrel=1e-12)[0]

    assert integral(lambda x, y: 1.0) == pytest.approx(f, rel=1e-10)
    assert integral(lambda x, y: x) == pytest.approx(m[0], rel=1e-10)
    assert integral(lambda x, y: y) == pytest.approx(m[1], rel=1e-10)
    lift = flat.liftoff_moment(f, A0)
    assert lift == pytest.approx(f * A0 / 3, rel=1e-15)
    phi = np.linspace(0, 2 * np.pi, 3601)
    for scale, sign in ((0.999, 1), (1.001, -1)):
        d = scale * lift * np.array([np.cos(0.7), np.sin(0.7)])
        r = A0 * (1 - 1e-9)
        x, y = r * np.cos(phi), r * np.sin(phi)
        rim = flat.punch_pressure(x, y, f, d, A0) * np.sqrt(A0 ** 2 - x ** 2 - y ** 2)
        assert np.sign(rim.min()) == sign


def test_rounded_pad_tends_to_hertz_and_balances_its_pressure():
    """The rounded rim (Eq. 21.7–21.9): with b -> 0 it is Hertz (a = (3fR/4E*)^(1/3), p0 =
    3f/(2πa²), δ = a²/R); for b > 0 the force of Eq. 21.8 equals ∫ 2π r p(r) dr of Eq. 21.9."""
    R, f = 0.002, 200.0
    aH = (3 * f * R / (4 * E_STAR)) ** (1 / 3)
    b = 1e-9
    a = flat.rounded_contact_radius(f, b, R, E_STAR)
    assert a == pytest.approx(aH, rel=1e-5)
    assert flat.rounded_overlap(a, b, R) == pytest.approx(aH ** 2 / R, rel=1e-5)
    assert flat.rounded_max_pressure(f, b, R, E_STAR)[0] == pytest.approx(
        3 * f / (2 * np.pi * aH ** 2), rel=1e-4)
    for b in (0.2 * aH, 2 * aH, 0.004):
        a = flat.rounded_contact_radius(f, b, R, E_STAR)
        assert flat.rounded_load(a, b, R, E_STAR) == pytest.approx(f, rel=1e-10)
        total = quad(lambda r, a=a, b=b: 2 * np.pi * r * flat.rounded_pressure(r, a, b, R, E_STAR),
                     0, a, points=[b], epsrel=1e-10, limit=200)[0]
        assert total == pytest.approx(f, rel=1e-7)
        p_max, r_max = flat.rounded_max_pressure(f, b, R, E_STAR)
        assert b <= r_max <= a
        grid = np.linspace(0, a, 400, endpoint=False)
        assert p_max >= max(flat.rounded_pressure(r, a, b, R, E_STAR) for r in grid) * (1 - 1e-9)
        # the force limit inverts the peak pressure
        assert flat.rounded_force_limit(p_max, b, R, E_STAR) == pytest.approx(f, rel=1e-8)


def pad_dict(curvature=0.0, **finger):
    fd = {"shape": "flat", "radius": 0.005, "material": "tool-steel"}
    fd.update(finger)
    return {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
            "contacts": [{"point": [0, 0, 0], "normal": [0, 0, 1],
                          "part_curvature": {"principal": [curvature, 0.0],
                                             "directions": [[1, 0, 0], [0, 1, 0]]},
                          "finger": fd, "force": 100.0}]}


def test_flat_pad_is_refused_off_a_planar_face_and_read_on_one():
    from hertzfix.mechanics.formats import grasp_from_dict, grasp_to_dict
    with pytest.raises(InvalidGrasp, match=r"contact 0: a flat pad needs a planar part face, "
                                           r"got part curvatures \[2.0, 0.0\] 1/m") as err:
        grasp_from_dict(pad_dict(2.0))
    assert "\n" not in str(err.value)
    with pytest.raises(InvalidGrasp, match="contact 0: finger.edge_radius must be > 0 m"):
        grasp_from_dict(pad_dict(edge_radius=-1.0))
    g = grasp_from_dict(pad_dict(1e-12, edge_radius=0.0008))
    assert g.fingers[0].shape == "flat" and g.fingers[0].edge_radius == 0.0008
    back = grasp_from_dict(grasp_to_dict(g))
    assert back.fingers[0].radius == 0.005 and back.fingers[0].edge_radius == 0.0008


def test_rounded_pad_pressure_gives_the_punch_profile_by_boussinesq():
    """The Sneddon pressure (Eq. 21.9) solves the contact problem: its axisymmetric Boussinesq
    displacement u(r0) = 4/(π E*) ∫ p(r) r/(r + r0) K(4 r r0/(r + r0)²) dr equals the approach
    δ (Eq. 21.7) on the flat and δ − (r0 − b)²/(2R) on the rounded rim (4e-7)."""
    import warnings

    from scipy.integrate import IntegrationWarning
    from scipy.special import ellipk
    R, f, b = 0.002, 200.0, 0.004
    a = flat.rounded_contact_radius(f, b, R, E_STAR)
    d = flat.rounded_overlap(a, b, R)

    def u(r0):
        def g(r):
            k2 = min(4 * r * r0 / (r + r0) ** 2, 1 - 1e-16)     # log singularity at r = r0
            return flat.rounded_pressure(r, a, b, R, E_STAR) * r / (r + r0) * ellipk(k2)
        edges = sorted({0.0, r0, b, a})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IntegrationWarning)
            return 4 / (np.pi * E_STAR) * sum(quad(g, lo, hi, limit=100, epsrel=1e-7)[0]
                                              for lo, hi in zip(edges[:-1], edges[1:], strict=True))
    for r0 in (0.5 * b, b + 0.5 * (a - b)):
        assert u(r0) == pytest.approx(d - max(r0 - b, 0.0) ** 2 / (2 * R), rel=1e-6)


# --- flat pads in the Ferrari–Canny ε (docs/theory.md Eq. 21.19) ------------------------------

def _extent(W, u):
    """max s with s u in conv(W ∪ {0}) (the L1 hull, Σ λ ≤ 1), by scipy's linprog — independent
    of the qhull hull of hertzfix.mechanics.epsilon."""
    from scipy.optimize import linprog
    P = len(W)
    c = np.zeros(P + 1)
    c[-1] = -1.0
    A_eq = np.hstack([W.T, -np.asarray(u, float)[:, None]])
    res = linprog(c, A_ub=np.concatenate([np.ones(P), [0.0]])[None, :], b_ub=[1.0],
                  A_eq=A_eq, b_eq=np.zeros(6), bounds=[(0, None)] * P + [(None, None)],
                  method="highs")
    assert res.status == 0
    return -res.fun


def test_one_pad_primitive_wrenches_reach_its_spin_and_rocking_limits():
    """One pad pressed by a unit force at the torque origin (μ 0.3, a0 6 mm, ℓ 10 mm): its
    primitive wrenches reach (π/4)μ a0/ℓ along the spin about n (Eq. 21.11), a0/(3ℓ) about
    each tangent axis (edge lift-off, Eq. 21.6) and a0 cos(π/8)/(3ℓ) half-way between two of the
    octagon's vertices; the normal force 1 and the friction circle μ cos(π/8)."""
    from hertzfix.mechanics.epsilon import primitive_wrenches
    mu, ell = 0.3, 0.01
    n, t1 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    W = primitive_wrenches([[0.0, 0.0, 0.0]], [n], [mu], [0, 0, 0], ell, 8, [t1],
                           [np.pi / 4 * mu * A0], [A0 / 3])
    assert W.shape == (8 + 2 + 8, 6)

    def h(u):
        return float(np.max(W @ np.asarray(u, float)))
    c8 = np.cos(np.pi / 8)
    assert h([0, 0, 0, 0, 0, 1]) == pytest.approx(np.pi / 4 * mu * A0 / ell, rel=1e-14)
    assert h([0, 0, 0, 1, 0, 0]) == pytest.approx(A0 / 3 / ell, rel=1e-14)
    assert h([0, 0, 0, 0, -1, 0]) == pytest.approx(A0 / 3 / ell, rel=1e-14)
    u = np.array([0, 0, 0, np.cos(np.pi / 8), np.sin(np.pi / 8), 0])
    assert h(u) == pytest.approx(A0 / 3 / ell * c8, rel=1e-14)
    assert h([0, 0, 1, 0, 0, 0]) == pytest.approx(1.0, rel=1e-14)
    assert h([np.cos(np.pi / 8), np.sin(np.pi / 8), 0, 0, 0, 0]) == pytest.approx(mu * c8,
                                                                                  rel=1e-14)


def test_two_pads_squeezing_a_part_epsilon_by_linprog():
    """A part squeezed between two opposed pads at z = ∓h (h 2 mm, a locator and an ideal clamp
    of 500 N; μ 0.3, a0 6 mm) through grasp_epsilon: force closure; along the spin about z the
    hull reaches (π/4)μ a0/ℓ, about x max(a0/3, μh)/ℓ = a0/(3ℓ) (the rocking primitives: the
    friction couple alone gives μh = 0.6 mm < a0/3 = 2 mm), both by linprog; ε is linprog's
    extent along ε's weakest direction (1e-9)."""
    from hertzfix.materials import get_material
    from hertzfix.mechanics.epsilon import grasp_epsilon, primitive_wrenches
    from hertzfix.mechanics.grasp import Finger, Grasp, analyze
    alu, tool = get_material("aluminium-6061"), get_material("tool-steel")
    h, mu = 0.002, 0.3
    pts = np.array([[0.0, 0.0, -h], [0.0, 0.0, h]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    dirs = np.array([[[1.0, 0, 0], [0, 1.0, 0]]] * 2)
    g = Grasp(pts, nrm, np.zeros((2, 2)), dirs,
              (Finger("flat", tool, radius=A0, edge_radius=0.001),) * 2, alu,
              np.full(2, np.nan), np.array([500.0, 500.0]), np.zeros(3), None,
              np.full(2, mu), None, None, np.array(["locator", "clamp"]), np.zeros(2),
              np.zeros(2, bool))
    a = analyze(g)
    e = grasp_epsilon(g, a)
    ell = a.length
    tangent = np.array([c.tangential_directions[0] for c in a.contacts])
    W = primitive_wrenches(pts, nrm, [mu, mu], [0, 0, 0], ell, 8, tangent,
                           [np.pi / 4 * mu * A0] * 2, [A0 / 3] * 2)
    assert e.primitives == len(W) == 2 * (8 + 2 + 8)
    assert e.force_closure
    spin = _extent(W, [0, 0, 0, 0, 0, 1])
    rock = _extent(W, [0, 0, 0, 1, 0, 0])
    print(f"ε = {e.eps!r}, spin extent {spin!r}, rocking extent {rock!r}, ℓ = {ell!r}")
    assert spin == pytest.approx(np.pi / 4 * mu * A0 / ell, rel=1e-9)
    assert rock == pytest.approx(A0 / 3 / ell, rel=1e-9)
    assert e.eps == pytest.approx(_extent(W, e.weakest_direction), rel=1e-9)
    assert e.eps <= min(spin, rock) * (1 + 1e-12)
