"""Equilibrium, feasibility, nearest-equilibrium QP, stiffest preload (docs/theory.md §2, §6, §8,
§10).

Grasps are built here from explicit points and inward normals (docs/theory.md §1):
g_i = −(n_i; ρ_i × n_i).
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import warnings

import numpy as np
import pytest
from scipy.linalg import eigh, null_space
from scipy.spatial.transform import Rotation

from hertzfix.errors import InfeasiblePreload, InvalidInput
from hertzfix.mechanics.frames import scaled_weight
from hertzfix.mechanics.preload import (
    NearestEquilibriumQP,
    StiffestPreloadProgram,
    check_feasible,
    equilibrium_residual,
    grasp_matrix,
    local_preload,
    nearest_equilibrium,
    stiffest_preload,
    stiffness_of_forces,
)
from hertzfix.tol import tol

ROOT = pathlib.Path(__file__).resolve().parents[1]
C_HERTZ = 1.0e10  # N/m^1.5: (4/3) E* sqrt(r) for a 5 mm steel sphere on steel


def _bench():
    spec = importlib.util.spec_from_file_location("bench_preload",
                                                  ROOT / "benchmarks" / "bench_preload.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def planar_G(points, normals):
    p, n = np.asarray(points, float), np.asarray(normals, float)
    return -np.column_stack([n, p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]])


def spatial_G(points, normals):
    p, n = np.asarray(points, float), np.asarray(normals, float)
    return -np.hstack([n, np.cross(p, n)])


def random_psi(rng, m, dim, r):
    """Curvature-like Ψ: m⁻¹ on vv, 1 on vω, m on ωω (radius r), PSD-leaning rotational block."""
    nt = 2 if dim == 3 else 3
    T = np.diag([1.0] * nt + [r] * (dim - nt))
    B = rng.normal(size=(m, dim, dim)) * 0.1
    B = 0.5 * (B + np.swapaxes(B, 1, 2))
    B[:, nt:, nt:] += 0.5 * np.eye(dim - nt)
    return T @ B @ T / r


def planar_grasp(rng, m=5, R=0.02, tilt=0.35):
    """m contacts on a circle of radius R, normals inward and tilted: a positive equilibrium."""
    while True:
        ang = rng.uniform(0, 2 * np.pi, m)
        u = np.column_stack([np.cos(ang), np.sin(ang)])
        phi = ang + np.pi + rng.uniform(-tilt, tilt, m)
        n = np.column_stack([np.cos(phi), np.sin(phi)])
        G = planar_G(R * u, n)
        if check_feasible(G, 1.0).margin > 0.1:
            return G


def disk_mass(R=0.02, thickness=0.01, rho=7850.0):
    mass = rho * np.pi * R**2 * thickness
    return np.diag([mass, mass, mass * R**2 / 2])


def triangle(a=0.01):
    """Three identical contacts 120° apart, normals through the centre (docs/theory.md §9, Ex.
    6.1)."""
    ang = np.deg2rad([90.0, 210.0, 330.0])
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    return a * u, -u


def flat_face_psi(normals, a, r_tip):
    """Planar Ψ of a spherical tip on a flat face, Cor. 4.2 limit r_B → ∞: [[0, n̄], [n̄ᵀ, r + ρ]]."""
    m = len(normals)
    P = np.zeros((m, 3, 3))
    for i, n in enumerate(normals):
        nbar = np.array([n[1], -n[0]])  # n rotated by −90°
        P[i, :2, 2] = P[i, 2, :2] = nbar
        P[i, 2, 2] = r_tip + a  # ρ = −(ρ_vec · n) = a
    return P


@pytest.fixture(scope="module")
def grasp3d():
    rng = np.random.default_rng(7)
    G, c, f_max, Psi, M = _bench().random_placement(7, rng, min_margin=0.01)
    return G, c, f_max, Psi, M


def hit_and_run(G, lo, hi, f0, n, rng, total=None):
    """Samples of the polytope {Gᵀf = 0, lo <= f <= hi, Σf <= total} by hit-and-run from f0."""
    N = null_space(G.T)
    f = f0.copy()
    out = []
    for _ in range(n):
        d = N @ rng.normal(size=N.shape[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            a1, a2 = (lo - f) / d, (hi - f) / d
        amin = np.max(np.where(d > 0, a1, np.where(d < 0, a2, -np.inf)))
        amax = np.min(np.where(d > 0, a2, np.where(d < 0, a1, np.inf)))
        if total is not None and d.sum() > 0:
            amax = min(amax, (total - f.sum()) / d.sum())
        elif total is not None and d.sum() < 0:
            amin = max(amin, (total - f.sum()) / d.sum())
        if amax > amin:
            f = np.clip(f + rng.uniform(amin, amax) * d, lo, hi)
        out.append(f.copy())
    return np.array(out)


# ------------------------------------------------------------------------------- grasp matrix


def test_grasp_matrix_is_the_contact_wrench():
    p, n = triangle()
    G = planar_G(p, n)
    Wg = grasp_matrix(G)
    assert Wg.shape == (3, 3)
    # column i = (n_i; (ρ_i × n_i)_z): the wrench of a unit push along +n_i
    np.testing.assert_allclose(Wg[:2].T, n, atol=0)  # exact: just a sign flip
    f = np.array([2.0, 2.0, 2.0])
    assert np.linalg.norm(Wg @ f) < 1e-14  # three equal forces 120° apart: a few ulps of 2 N


# -------------------------------------------------------------------------------- feasibility


def test_feasible_symmetric_triangle():
    p, n = triangle()
    fe = check_feasible(planar_G(p, n), f_min=3.0)
    assert fe.feasible and fe.escape_twist is None
    # equal forces are the only equilibrium; the LP is exact to ~1e-12 on these O(1) numbers
    np.testing.assert_allclose(fe.forces, 3.0, rtol=1e-9)
    assert fe.margin == pytest.approx(1.0, rel=1e-9)


def _rigid_motion_body_coords(x_world, twist, eps):
    """Fixed world points in the part frame after the motion q = (ε v, exp(ε ω^)) (Eq. 1)."""
    d = len(twist)
    if d == 3:
        v, w = np.r_[twist[:2], 0.0], np.array([0.0, 0.0, twist[2]])
        x = np.column_stack([x_world, np.zeros(len(x_world))])
    else:
        v, w, x = twist[:3], twist[3:], x_world
    R = Rotation.from_rotvec(eps * w).as_matrix()
    return (x - eps * v) @ R  # rows of Rᵀ (x − d)


def test_escape_twist_planar_half_plane():
    # a disk of radius R touched only from below: all normals have n_y > 0
    R = 0.02
    ang = np.deg2rad([200.0, 250.0, 290.0, 330.0])
    p = R * np.column_stack([np.cos(ang), np.sin(ang)])
    n = -p / R
    G = planar_G(p, n)
    fe = check_feasible(G, 1.0)
    assert not fe.feasible and fe.reason == "no_equilibrium"
    assert "escape along translation" in fe.message and "every contact separates" in fe.message
    xi = fe.escape_twist
    assert np.all(G @ xi < 0)  # every overlap decreases to first order
    np.testing.assert_allclose(fe.separation, G @ xi, rtol=1e-12)  # same product, round-off
    # exact geometry: after a finite motion, every fixed finger point lies outside the disk
    for eps in (1e-6, 1e-3, 1e-2):
        y = _rigid_motion_body_coords(p, xi, eps)
        assert np.all(np.linalg.norm(y[:, :2], axis=1) > R)
    with pytest.raises(InfeasiblePreload, match="can escape along translation") as ei:
        fe.raise_if_infeasible()
    np.testing.assert_array_equal(ei.value.escape_twist, xi)


def test_escape_twist_3d_ellipsoid_exact_geometry():
    axes = np.array([0.05, 0.04, 0.03])
    rng = np.random.default_rng(3)
    u = rng.normal(size=(7, 3))
    u[:, 2] = -np.abs(u[:, 2]) - 0.2  # lower half only: every inward normal has n_z > 0
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * axes
    n = -p / axes**2
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    G = spatial_G(p, n)
    fe = check_feasible(G, 1.0)
    assert not fe.feasible
    xi = fe.escape_twist
    assert np.all(G @ xi < 0)
    s = fe.length
    assert np.linalg.norm(np.r_[xi[:3], s * xi[3:]]) == pytest.approx(1.0, rel=1e-12)  # normalized
    for eps in (1e-6, 1e-4, 1e-3):  # up to a millimetre of motion on a 30 mm part
        y = _rigid_motion_body_coords(p, xi, eps)
        assert np.all(np.sum((y / axes) ** 2, axis=1) > 1.0)  # outside the ellipsoid
    with pytest.raises(InfeasiblePreload, match="escape") as ei:
        stiffest_preload(G, np.full(7, C_HERTZ), np.eye(6), f_max=100.0)
    assert np.all(G @ ei.value.escape_twist < 0)


def test_bounds_and_budget_reasons():
    p, n = triangle()
    G = planar_G(p, n)
    # equilibrium forces on the triangle are equal: f_1 >= 10 N but f_3 <= 5 N is impossible
    fe = check_feasible(G, f_min=[10.0, 1.0, 1.0], f_max=[30.0, 30.0, 5.0])
    assert fe.reason == "stress_limit" and "2 times their stress limit" in fe.message
    with pytest.raises(InfeasiblePreload, match="stress limit"):
        nearest_equilibrium(G, [10.0] * 3, f_max=[30.0, 30.0, 5.0], f_min=[10.0, 1.0, 1.0])
    with pytest.raises(InfeasiblePreload, match=r"total force of at least 30 N"):
        stiffest_preload(G, np.full(3, C_HERTZ), np.eye(3), f_max=100.0, f_min=10.0, total=20.0)
    with pytest.raises(InvalidInput, match="contact 2: f_max = 5 N is below f_min = 10 N"):
        check_feasible(G, f_min=[1.0, 1.0, 10.0], f_max=[30.0, 30.0, 5.0])


# ------------------------------------------------------------------ nearest equilibrium (QP)


def test_nearest_equilibrium_limits_and_residual(grasp3d):
    G, c, f_max, Psi, M = grasp3d
    target = np.linspace(0.2, 1.5, 7) * f_max
    out = nearest_equilibrium(G, target, f_max=f_max, f_min=5.0, total=0.9 * f_max.sum())
    f = out.forces
    assert out.status == "optimal"
    assert out.residual < tol.equilibrium_rel
    # bounds met exactly: the result is clipped to them (clipping moves it by solver accuracy)
    assert np.all(f >= 5.0) and np.all(f <= f_max)
    assert f.sum() <= 0.9 * f_max.sum() * (1 + 1e-9)  # 1e-9: Clarabel's feasibility tolerance
    assert np.all(out.at_max == (f_max - f <= 1e-6 * f_max.max()))  # ACTIVE_REL of the scale


def test_qp_resolve_equals_fresh_problem(grasp3d):
    G, c, f_max, Psi, M = grasp3d
    rng = np.random.default_rng(1)
    qp = NearestEquilibriumQP(7, 6, budget=False, bounded=True)
    assert qp.problem.is_dpp()
    G2, _, f_max2, _, _ = _bench().random_placement(7, rng, min_margin=0.01)
    qp.solve(G, f_max, f_max=f_max, f_min=1.0)  # first placement, then re-solve a new one
    again = qp.solve(G2, 0.5 * f_max2, f_max=f_max2, f_min=1.0)
    fresh = NearestEquilibriumQP(7, 6).solve(G2, 0.5 * f_max2, f_max=f_max2, f_min=1.0)
    # the answer depends on the problem alone, not on what the QP solved before: bit for bit
    # (canonicalized when built, a new Clarabel solver each solve: no warm start)
    np.testing.assert_array_equal(again.forces, fresh.forces)


# --------------------------------------------------------------------------- stiffest preload


def test_symmetric_triangle_closed_form():
    a, r = 0.01, 0.005
    p, n = triangle(a)
    G = planar_G(p, n)
    Psi = flat_face_psi(n, a, r)
    W = disk_mass()
    f_max = np.array([100.0, 80.0, 120.0])
    res = stiffest_preload(G, np.full(3, C_HERTZ), W, f_max=f_max, f_min=1.0, hessian=Psi)
    # equilibrium forces are equal; K grows with f, so all sit at the smallest stress limit
    np.testing.assert_allclose(res.forces, 80.0, rtol=1e-7)  # 1e-7: interior-point accuracy
    # closed form: Σ n nᵀ = (3/2) I, Σ n̄ = 0, so K = diag((3/2) f', (3/2) f', 3 f (r + a))
    fp = 1.5 * C_HERTZ ** (2 / 3) * 80.0 ** (1 / 3)
    lam = min(1.5 * fp / W[0, 0], 3 * 80.0 * (r + a) / W[2, 2])
    assert res.lambda_min == pytest.approx(lam, rel=1e-7)
    assert res.t == pytest.approx(lam, rel=1e-7)
    assert res.at_max.tolist() == [False, True, False]
    # with a budget below 3 f_max: equal forces at total / 3
    res = stiffest_preload(G, np.full(3, C_HERTZ), W, f_max=f_max, hessian=Psi, total=150.0)
    np.testing.assert_allclose(res.forces, 50.0, rtol=1e-7)
    assert res.budget_active


def _certificate_checks(res, W, rel):
    Z = res.dual_psd
    K = res.K
    assert np.linalg.eigvalsh(Z)[0] >= -rel * np.linalg.norm(Z, 2)  # Z ⪰ 0 up to solver accuracy
    assert np.trace(Z @ W) == pytest.approx(1.0, rel=1e-6)  # stationarity in t; Clarabel ~1e-8
    # complementarity ⟨Z, K − tW⟩ = 0, relative to the size of ⟨Z, K⟩
    assert abs(np.trace(Z @ (K - res.lambda_min * W))) <= rel * abs(np.trace(Z @ K))
    # the Lagrangian bound (stationarity in f with the solver's ν, μ) closes the gap
    assert -rel * abs(res.lambda_min) <= res.gap <= rel * abs(res.lambda_min)
    assert res.t == pytest.approx(res.lambda_min, rel=rel)


def test_planar_stiffest_beats_random_search_and_certificate():
    rng = np.random.default_rng(11)
    G = planar_grasp(rng, m=5)
    Psi = random_psi(rng, 5, 3, 0.02)
    W = disk_mass()
    c = C_HERTZ * rng.uniform(0.5, 2, 5)
    f_max = rng.uniform(50, 200, 5)
    res = stiffest_preload(G, c, W, f_max=f_max, f_min=2.0, hessian=Psi)
    assert res.status == "optimal" and res.residual < tol.equilibrium_rel
    assert np.all(res.forces >= 2.0) and np.all(res.forces <= f_max)
    # 1e-5: Clarabel's 1e-10 gaps in scaled units, amplified by the conditioning of K and W
    _certificate_checks(res, W, rel=1e-5)
    f0 = nearest_equilibrium(G, 0.5 * (2.0 + f_max), f_max=f_max, f_min=2.0).forces
    samples = hit_and_run(G, np.full(5, 2.0), f_max, f0, 3000, rng)
    lams = [eigh(stiffness_of_forces(G, f, c, Psi), W, eigvals_only=True)[0] for f in samples]
    # the optimum is at least as good as every sample; 1e-7: solver accuracy of the optimum
    assert max(lams) <= res.lambda_min * (1 + 1e-7)


def test_spatial_stiffest_beats_random_search_and_certificate(grasp3d):
    G, c, f_max, Psi, M = grasp3d
    rng = np.random.default_rng(5)
    total = 0.8 * f_max.sum()
    res = stiffest_preload(G, c, M, f_max=f_max, f_min=1.0, total=total, hessian=Psi)
    assert res.residual < tol.equilibrium_rel
    assert res.forces.sum() <= total * (1 + 1e-9)  # Clarabel's feasibility tolerance
    _certificate_checks(res, M, rel=1e-5)  # as in the planar test
    f0 = nearest_equilibrium(G, 0.3 * f_max, f_max=f_max, f_min=1.0).forces
    samples = hit_and_run(G, np.ones(7), f_max, f0, 3000, rng, total=total)
    lams = [eigh(stiffness_of_forces(G, f, c, Psi), M, eigvals_only=True)[0] for f in samples]
    assert max(lams) <= res.lambda_min * (1 + 1e-7)  # solver accuracy of the optimum


def test_scaling_all_lengths():
    """Lengths × s: G' = G T, T = diag(I, sI); c' = s^½ c (c ∝ r_rel^½, Eq. 3); Ψ' = TΨT/s
    (Ψ_vv ∝ 1/L, Ψ_vω ∝ 1, Ψ_ωω ∝ L, Prop. 4.1); stress-limited forces f_max' = s² f_max
    (δ_max ∝ r_rel, f = c δ^{3/2}); M' = s³ T M T (same density). Then f' = s² f gives
    f'' = s f', K' = s T K T, so λ' = λ / s² (natural frequencies ∝ 1/L) and forces scale by s².
    With W = k0 S² (k0 = E* ℓ ∝ s, ℓ ∝ s) instead, W' = s T W T and λ is invariant."""
    rng = np.random.default_rng(2)
    G = planar_grasp(rng, m=5)
    Psi = random_psi(rng, 5, 3, 0.02)
    c = np.full(5, C_HERTZ)
    f_max = rng.uniform(50, 200, 5)
    M = disk_mass()
    Wk = scaled_weight(1e9, 0.02, dim=3)
    base = stiffest_preload(G, c, M, f_max=f_max, f_min=1.0, hessian=Psi)
    base_k = stiffest_preload(G, c, Wk, f_max=f_max, f_min=1.0, hessian=Psi)
    for s in (1e-3, 10.0):
        T = np.diag([1.0, 1.0, s])
        args = dict(f_max=s**2 * f_max, f_min=s**2, hessian=T @ Psi @ T / s)
        r = stiffest_preload(G @ T, np.sqrt(s) * c, s**3 * T @ M @ T, **args)
        # 1e-6: both solves accurate to ~1e-8 relative; the scaled problems are identical in
        # exact arithmetic (the internal scaling removes s), so only round-off differs
        np.testing.assert_allclose(r.forces, s**2 * base.forces, rtol=1e-6)
        assert r.lambda_min == pytest.approx(base.lambda_min / s**2, rel=1e-6)
        rk = stiffest_preload(G @ T, np.sqrt(s) * c, s * T @ Wk @ T, **args)
        assert rk.lambda_min == pytest.approx(base_k.lambda_min, rel=1e-6)


def test_scaling_force_limits_first_order():
    """Ψ = 0, f_min, f_max × s: K(s f) = s^{1/3} K(f) (f' ∝ f^{1/3}), so f* × s, λ × s^{1/3}."""
    rng = np.random.default_rng(4)
    G = planar_grasp(rng, m=5)
    c = np.full(5, C_HERTZ)
    f_max = rng.uniform(50, 200, 5)
    W = disk_mass()
    base = stiffest_preload(G, c, W, f_max=f_max, f_min=1.0)
    for s in (0.1, 7.0):
        r = stiffest_preload(G, c, W, f_max=s * f_max, f_min=s)
        # λ_min is exactly homogeneous; the maximizer may be non-unique in f, so compare λ
        assert r.lambda_min == pytest.approx(s ** (1 / 3) * base.lambda_min, rel=1e-6)


def test_linear_springs_same_program():
    """Linear springs: K = Σ k g gᵀ + Σ f Ψ is affine in f; closed form on the triangle."""
    a, r = 0.01, 0.005
    p, n = triangle(a)
    G = planar_G(p, n)
    Psi = flat_face_psi(n, a, r)
    W = disk_mass()
    k = 2e7
    res = stiffest_preload(G, np.full(3, k), W, f_max=60.0, hessian=Psi, law="linear")
    lam = min(1.5 * k / W[0, 0], 3 * 60.0 * (r + a) / W[2, 2])
    assert res.lambda_min == pytest.approx(lam, rel=1e-7)  # interior-point accuracy
    np.testing.assert_allclose(res.overlaps, 60.0 / k, rtol=1e-7)


def test_hessian_fixed_point():
    """Ψ(δ) with curvature κ/(1 − δκ) (imaginary finger, docs/theory.md §3): iterate to a fixed
    point."""
    rng = np.random.default_rng(8)
    G = planar_grasp(rng, m=5)
    Psi0 = random_psi(rng, 5, 3, 0.02)
    c = np.full(5, C_HERTZ)
    f_max = rng.uniform(50, 200, 5)
    W = disk_mass()
    kappa = 1 / 2e-5  # an exaggerated tip curvature so that δκ ~ 0.1 matters

    def hessian_at(delta):
        return Psi0 / (1 - delta * kappa)[:, None, None]

    res = stiffest_preload(G, c, W, f_max=f_max, hessian=hessian_at)
    assert res.converged and 2 <= res.iterations <= 20
    fixed = stiffest_preload(G, c, W, f_max=f_max, hessian=hessian_at(res.overlaps))
    # self-consistent: re-solving with Ψ at the returned overlaps gives the same optimum
    # (1e-6 = the fixed-point tolerance FIXED_POINT_RTOL on forces → λ)
    assert fixed.lambda_min == pytest.approx(res.lambda_min, rel=1e-5)


def test_local_preload_matches_conic_for_hertz():
    rng = np.random.default_rng(9)
    G = planar_grasp(rng, m=5)
    Psi = random_psi(rng, 5, 3, 0.02)
    c = np.full(5, C_HERTZ)
    f_max = rng.uniform(50, 200, 5)
    W = disk_mass()
    conic = stiffest_preload(G, c, W, f_max=f_max, hessian=Psi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # SLSQP may stop at its own tolerance
        loc = local_preload(G, W, lambda f: 1.5 * c ** (2 / 3) * np.cbrt(f), f_max=f_max,
                            hessian=Psi, overlap=lambda f: np.cbrt(f / c) ** 2)
    assert loc.residual < tol.equilibrium_rel
    assert np.all(loc.forces <= f_max) and np.all(loc.forces >= 1.0)
    assert loc.lambda_min <= conic.lambda_min * (1 + 1e-7)  # never better than the optimum
    # concave problem: the local method reaches the optimum up to its non-smooth stopping (1e-3)
    assert loc.lambda_min == pytest.approx(conic.lambda_min, rel=1e-3)


def test_program_is_dpp_and_resolve_matches_fresh(grasp3d):
    G, c, f_max, Psi, M = grasp3d
    prog = StiffestPreloadProgram(7, 6)
    assert prog.problem.is_dpp()
    rng = np.random.default_rng(12)
    G2, c2, f2, P2, M2 = _bench().random_placement(7, rng, min_margin=0.01)
    prog.solve(G, c, M, f_max=f_max, hessian=Psi)
    again = prog.solve(G2, c2, M2, f_max=f2, hessian=P2)
    fresh = StiffestPreloadProgram(7, 6).solve(G2, c2, M2, f_max=f2, hessian=P2)
    # bit for bit: the answer does not depend on what the program solved before
    assert again.lambda_min == fresh.lambda_min
    np.testing.assert_array_equal(again.forces, fresh.forces)


def test_needs_bounds():
    p, n = triangle()
    with pytest.raises(InvalidInput, match="needs f_max"):
        stiffest_preload(planar_G(p, n), np.full(3, C_HERTZ), np.eye(3))


def test_equilibrium_residual_units():
    p, n = triangle()
    G = planar_G(p, n)
    assert equilibrium_residual(G, [1.0, 1.0, 1.0]) < 1e-15  # exact up to round-off
    assert equilibrium_residual(G, [1.0, 1.0, 2.0]) == pytest.approx(0.25, rel=1e-12)


# --------------------------------------------------------------------------------- benchmark


def test_benchmark_smoke(capsys):
    out = _bench().main(["--quick", "--json"])
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == {"4", "7"} and printed == json.loads(json.dumps(out))
    for row in printed.values():
        assert set(row) >= {"qp_build_s", "qp_median_ms", "conic_build_s", "conic_median_ms",
                            "conic_first_solve_s", "conic_max_rel_gap"}
        assert all(np.isfinite(v) for v in row.values())


def test_cvxpy_imported_with_scipy_stats_deferred():
    """import_cvxpy leaves scipy.stats unimported, keeps the one cvxpy function that uses it
    (quantum_rel_entr's entropy) equal to scipy's, and leaves the real module to later imports;
    cvxpy then solves. Run in a fresh interpreter: this one may have imported scipy.stats."""
    import subprocess
    import sys

    code = """
import sys, json
from hertzfix.mechanics.preload.solver import import_cvxpy
cp = import_cvxpy()
out = {"stats_after_import": "scipy.stats" in sys.modules}
atom = sys.modules.get("cvxpy.atoms.quantum_rel_entr")
out["entropy"] = (float(atom.entropy([0.25, 0.75])) if hasattr(atom, "entropy") else None)
import scipy.stats
out["real"] = type(sys.modules["scipy.stats"]).__name__ == "module" and hasattr(scipy.stats, "norm")
x = cp.Variable()
cp.Problem(cp.Minimize((x - 2) ** 2)).solve(solver=cp.CLARABEL)
out["x"] = float(x.value)
from hertzfix.mechanics.preload.solver import _DeferredStats
out["stand_in_entropy"] = float(_DeferredStats("scipy.stats").entropy([0.25, 0.75]))
print(json.dumps(out))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["stats_after_import"] is False
    h = -(0.25 * np.log(0.25) + 0.75 * np.log(0.75))
    assert out["stand_in_entropy"] == pytest.approx(h, rel=1e-14)
    if out["entropy"] is not None:       # cvxpy <= 1.9.3 imports it (1.9.4 no longer does)
        assert out["entropy"] == pytest.approx(h, rel=1e-14)
    assert out["real"] is True
    assert out["x"] == pytest.approx(2.0, abs=1e-6)
