"""Preloads with Coulomb friction cones (docs/theory.md §18): the nearest-equilibrium SOCP, the
smallest μ (against an independent polyhedral-cone LP), the refusal, the stiffest program."""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import re

import numpy as np
import pytest
from scipy.linalg import eigh, expm
from scipy.optimize import linprog, minimize

from hertzfix.errors import InfeasiblePreload
from hertzfix.mechanics.frames import scaled_weight
from hertzfix.mechanics.preload import nearest_equilibrium, stiffest_preload
from hertzfix.mechanics.preload.friction import (
    friction_escape_twist,
    friction_residual,
    frictional_stiffness,
    min_friction,
    nearest_equilibrium_friction,
    stiffest_preload_friction,
    tangent_basis,
    tangential_hessians,
    tangential_wrenches,
)

ROOT = pathlib.Path(__file__).resolve().parents[1]
TAN10 = float(np.tan(np.radians(10.0)))
C_HERTZ = 1.0e10


def _G(points, normals):
    return -np.hstack([normals, np.cross(points, normals)])


def wedge(w=0.02, h=0.01, L=0.04):
    """Two contacts on x = −w (normal +x), two on a face tilted 20° opposite, paired along lines
    at 10° to both normals: μ_min = tan 10° exactly."""
    d = np.array([np.cos(np.radians(10)), -np.sin(np.radians(10)), 0.0])
    n1 = np.array([1.0, 0, 0])
    n2 = np.array([-np.cos(np.radians(20)), np.sin(np.radians(20)), 0.0])
    P, N = [], []
    for z in (-h, h):
        p1 = np.array([-w, 0.0, z])
        P += [p1, p1 + L * d]
        N += [n1, n2]
    return np.array(P), np.array(N)


def box12(seed=1, a=0.02):
    """Two contacts on each face of a cube, off-centre: frictionless form closure."""
    rng = np.random.default_rng(seed)
    P, N = [], []
    for ax in range(3):
        for s in (-1, 1):
            for _ in range(2):
                p = rng.uniform(-0.8 * a, 0.8 * a, 3)
                p[ax] = s * a
                n = np.zeros(3)
                n[ax] = -s
                P.append(p)
                N.append(n)
    return np.array(P), np.array(N)


def arrays(P, N, directions=None):
    D = tangent_basis(N) if directions is None else directions
    return _G(P, N), tangential_wrenches(P, D), D


def cones_ok(N, T, mu, rel=1e-9):
    return np.all(np.linalg.norm(T, axis=1) <= mu * N * (1 + rel) + 1e-300)


def polyhedral_min_mu(G, Gt, edges=64, rtol=1e-9):
    """Independent check: bisection on μ of LP feasibility with each friction cone replaced by
    the inscribed pyramid of ``edges`` generators N (n; r×n) + μ N (cos φ g_1 + sin φ g_2)
    (HiGHS). Its answer lies in [μ*, μ*/cos(π/edges)]."""
    m = G.shape[0]
    phi = 2 * np.pi * np.arange(edges) / edges
    ell = 0.01
    sv = np.r_[np.ones(3), np.full(3, 1 / ell)]

    def feasible(mu):
        cols = []
        for i in range(m):
            for p in phi:
                cols.append(-G[i] + mu * (np.cos(p) * Gt[i, 0] + np.sin(p) * Gt[i, 1]))
        A = (np.array(cols) * sv).T                      # (6, m·edges), weights λ >= 0
        # N_i = Σ_k λ_ik >= 1
        B = np.zeros((m, m * edges))
        for i in range(m):
            B[i, i * edges:(i + 1) * edges] = -1.0
        res = linprog(np.ones(m * edges), A_ub=B, b_ub=-np.ones(m), A_eq=A, b_eq=np.zeros(6),
                      bounds=[(0, None)] * (m * edges), method="highs")
        return res.status == 0

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def test_tangential_hessian_is_the_second_derivative_of_u():
    rng = np.random.default_rng(7)
    m = 3
    P = rng.normal(size=(m, 3)) * 0.03
    N = rng.normal(size=(m, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    D = tangent_basis(N)
    o = np.array([0.004, -0.002, 0.001])
    H = tangential_hessians(P, D, o)
    Gt = tangential_wrenches(P, D, o)

    def u(q, i, j):
        t, th = q[:3], q[3:]
        hat = np.array([[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]])
        return D[i, j] @ (t + (expm(hat) - np.eye(3)) @ (P[i] - o))

    h = 1e-4
    E = np.eye(6)
    for i in range(m):
        for j in range(2):
            grad = np.array([(u(h * E[a], i, j) - u(-h * E[a], i, j)) / (2 * h)
                             for a in range(6)])
            assert np.allclose(grad, Gt[i, j], rtol=0, atol=1e-9)
            fd = np.array([[(u(h * (E[a] + E[b]), i, j) - u(h * (E[a] - E[b]), i, j)
                             - u(h * (E[b] - E[a]), i, j) + u(-h * (E[a] + E[b]), i, j))
                            / (4 * h * h) for b in range(6)] for a in range(6)])
            assert np.max(np.abs(fd - H[i, j])) <= 1e-6 * max(np.max(np.abs(H[i, j])), 1e-3)
            assert np.all(H[i, j, :3, :] == 0) and np.all(H[i, j, :, :3] == 0)


def test_frictional_stiffness_tangential_part_matches_the_potential():
    """K's tangential part Σ k g gᵀ − T D²u is the Hessian of Σ (−T u + ½ k u²) (§16–§18)."""
    rng = np.random.default_rng(3)
    P, N = wedge()
    G, Gt, D = arrays(P, N)
    D2u = tangential_hessians(P, D)
    Nf = np.full(4, 10.0)
    T = rng.normal(size=(4, 2))
    kt = rng.uniform(1e6, 3e6, (4, 2))
    K1 = frictional_stiffness(G, Gt, D2u, Nf, T, C_HERTZ, kt)
    K0 = frictional_stiffness(G, Gt, D2u, Nf, np.zeros((4, 2)), C_HERTZ, np.zeros((4, 2)))
    k = kt * np.cbrt(Nf)[:, None]

    def U(q):
        t, th = q[:3], q[3:]
        hat = np.array([[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]])
        R = expm(hat)
        uu = np.einsum("ijk,ik->ij", D, t + (P @ (R - np.eye(3)).T))
        return float(np.sum(-T * uu + 0.5 * k * uu ** 2))

    h = 1e-5
    E = np.eye(6)
    fd = np.array([[(U(h * (E[a] + E[b])) - U(h * (E[a] - E[b])) - U(h * (E[b] - E[a]))
                     + U(-h * (E[a] + E[b]))) / (4 * h * h) for b in range(6)]
                   for a in range(6)])
    assert np.max(np.abs(fd - (K1 - K0))) <= 1e-6 * np.max(np.abs(K1 - K0))


def test_mu_zero_reproduces_nearest_equilibrium():
    P, N = box12()
    G, Gt, _ = arrays(P, N)
    rng = np.random.default_rng(5)
    for _ in range(3):
        target = rng.uniform(5.0, 50.0, len(P))
        ref = nearest_equilibrium(G, target, f_max=80.0, f_min=1.0)
        out = nearest_equilibrium_friction(G, Gt, 0.0, target, f_max=80.0, f_min=1.0)
        assert np.max(np.abs(out.forces - ref.forces)) <= 1e-6 * 80.0
        assert np.all(out.tangential == 0)
        assert abs(out.distance - ref.distance) <= 1e-6 * 80.0
        assert out.residual <= 1e-8


def test_wedge_min_friction_is_tan_10_degrees_and_matches_a_polyhedral_lp():
    P, N = wedge()
    G, Gt, _ = arrays(P, N)
    mf = min_friction(G, Gt, f_min=2.0)
    assert abs(mf.mu - TAN10) <= 1e-6
    assert mf.residual <= 1e-8
    assert np.all(mf.forces >= 2.0 * (1 - 1e-12))
    assert cones_ok(mf.forces, mf.tangential, mf.mu)
    poly = polyhedral_min_mu(G, Gt, 64)
    assert mf.mu <= poly * (1 + 1e-7)
    assert poly <= mf.mu / np.cos(np.pi / 64) * (1 + 1e-7)


def test_min_friction_of_a_random_tripod_matches_a_polyhedral_lp():
    """Three contacts on a sphere, normals tilted 5–20° from the centre: non-antipodal."""
    rng = np.random.default_rng(11)
    ang = np.radians([0.0, 125.0, 240.0]) + rng.uniform(-0.2, 0.2, 3)
    P = 0.02 * np.column_stack([np.cos(ang), np.sin(ang), rng.uniform(-0.3, 0.3, 3)])
    N = -P / np.linalg.norm(P, axis=1, keepdims=True)
    N += 0.25 * rng.normal(size=(3, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    G, Gt, _ = arrays(P, N)
    mf = min_friction(G, Gt)
    assert 0 < mf.mu < np.inf
    assert mf.residual <= 1e-8 and cones_ok(mf.forces, mf.tangential, mf.mu)
    poly = polyhedral_min_mu(G, Gt, 64)
    assert mf.mu <= poly * (1 + 1e-7)
    assert poly <= mf.mu / np.cos(np.pi / 64) * (1 + 1e-7)
    # just below μ*, the nearest program refuses
    with pytest.raises(InfeasiblePreload):
        nearest_equilibrium_friction(G, Gt, mf.mu * (1 - 1e-4), np.full(3, 5.0))


def test_nearest_with_friction_on_the_wedge():
    P, N = wedge()
    G, Gt, _ = arrays(P, N)
    target = np.array([10.0, 20.0, 10.0, 5.0])
    out = nearest_equilibrium_friction(G, Gt, 0.3, target, f_max=40.0, f_min=1.0)
    assert out.residual <= 1e-8
    assert cones_ok(out.forces, out.tangential, np.full(4, 0.3))
    assert np.all(out.forces >= 1.0) and np.all(out.forces <= 40.0)
    # equilibrium needs tangential forces here (the normals alone cannot balance)
    assert np.max(np.linalg.norm(out.tangential, axis=1)) > 0.1
    # the tangential force vectors are ⟂ the normals and equal Σ T_ij d_ij
    assert np.max(np.abs(np.einsum("ij,ij->i", out.tangential_forces, N))) <= 1e-12
    # an independent solver (SLSQP on the smooth form μ²N² − ‖T‖² >= 0, from the smallest-μ
    # preload) finds the same optimum of ‖N − target‖² + ε‖T‖²
    from hertzfix.mechanics.preload.friction import TANGENTIAL_WEIGHT

    fref = 40.0
    flat = Gt.reshape(8, 6)
    mf = min_friction(G, Gt, f_min=2.0)
    x0 = np.r_[mf.forces, mf.tangential.ravel()] / fref

    def obj(x):
        return np.sum((x[:4] - target / fref) ** 2) + TANGENTIAL_WEIGHT * np.sum(x[4:] ** 2)

    cons = [{"type": "eq", "fun": lambda x: (-G.T @ x[:4] + flat.T @ x[4:])
             * np.r_[np.ones(3), np.full(3, 100.0)]},
            {"type": "ineq", "fun": lambda x: 0.09 * x[:4] ** 2
             - np.sum(x[4:].reshape(4, 2) ** 2, axis=1)}]
    ind = minimize(obj, x0, constraints=cons, bounds=[(1 / fref, 1.0)] * 4 + [(None, None)] * 8,
                   method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    assert ind.success
    assert abs(np.sqrt(obj(ind.x)) * fref - np.sqrt(obj(np.r_[out.forces, out.tangential.ravel()]
                                                        / fref)) * fref) <= 1e-5 * fref
    assert np.max(np.abs(ind.x[:4] * fref - out.forces)) <= 1e-4 * fref


def test_refusal_names_the_smallest_mu_and_the_escape_twist():
    P, N = wedge()
    G, Gt, _ = arrays(P, N)
    with pytest.raises(InfeasiblePreload) as exc:
        nearest_equilibrium_friction(G, Gt, 0.1, np.full(4, 10.0))
    msg = str(exc.value)
    found = re.search(r"smallest common μ that allows one is ([0-9.eE+-]+)", msg)
    assert found, msg
    assert abs(float(found.group(1)) - TAN10) <= 1e-5
    assert "escape along translation" in msg
    xi = exc.value.escape_twist
    assert xi is not None and np.linalg.norm(xi) > 0
    # the twist opens every contact at least μ times as fast as it slides there (Eq. 18.4)
    s = -G @ xi
    u = np.einsum("iaj,j->ia", Gt, xi)
    assert np.all(s >= 0.1 * np.linalg.norm(u, axis=1) - 1e-9 * np.max(np.abs(s)))
    assert np.max(s) > 0
    twist, sep, _ = friction_escape_twist(G, Gt, np.full(4, 0.1))
    assert np.allclose(twist, xi)


def test_no_friction_coefficient_can_hold_contacts_on_one_side():
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]])
    N = np.tile([0.0, 0.0, 1.0], (3, 1))
    G, Gt, _ = arrays(P, N)
    assert min_friction(G, Gt).mu == np.inf
    with pytest.raises(InfeasiblePreload, match="no friction coefficient allows one"):
        nearest_equilibrium_friction(G, Gt, 0.5, np.full(3, 5.0))


def test_antipodal_grasp_needs_no_tangential_force():
    P = np.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]])
    N = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    G, Gt, _ = arrays(P, N)
    out = nearest_equilibrium_friction(G, Gt, 0.5, np.array([3.0, 5.0]), f_min=1.0)
    assert np.allclose(out.forces, 4.0, rtol=0, atol=1e-7)
    assert np.max(np.abs(out.tangential)) <= 1e-12
    assert out.residual <= 1e-8
    assert min_friction(G, Gt).mu == 0.0


def test_stiffest_with_mu_zero_reproduces_the_frictionless_program():
    P, N = box12()
    G, Gt, D = arrays(P, N)
    m = len(P)
    W = scaled_weight(1e8, 0.01)
    ref = stiffest_preload(G, C_HERTZ, W, f_max=100.0, f_min=1.0)
    out = stiffest_preload_friction(G, Gt, tangential_hessians(P, D), 0.0, C_HERTZ,
                                    np.zeros((m, 2)), W, f_max=100.0, f_min=1.0)
    assert abs(out.lambda_min - ref.lambda_min) <= 1e-8 * ref.lambda_min
    assert np.all(out.tangential == 0)
    assert out.residual <= 1e-8
    assert -1e-9 * ref.lambda_min <= out.gap <= 1e-6 * ref.lambda_min


def test_stiffest_with_friction_is_certified_and_beats_feasible_preloads():
    P, N = wedge()
    G, Gt, D = arrays(P, N)
    D2u = tangential_hessians(P, D)
    W = scaled_weight(1e8, 0.01)
    kt = np.full((4, 2), 3.0e6)
    mu = np.full(4, 0.3)
    res = stiffest_preload_friction(G, Gt, D2u, mu, C_HERTZ, kt, W, f_max=100.0, f_min=1.0,
                                    torsion_coef=np.full(4, 1e-3))
    K = frictional_stiffness(G, Gt, D2u, res.forces, res.tangential, C_HERTZ, kt,
                             torsion_coef=np.full(4, 1e-3))
    lam = eigh(K, W, eigvals_only=True)[0]
    assert abs(lam - res.lambda_min) <= 1e-12 * abs(lam)
    assert lam > 0
    assert -1e-8 * lam <= res.gap <= 1e-6 * lam
    assert res.residual <= 1e-8 and cones_ok(res.forces, res.tangential, mu)
    rng = np.random.default_rng(2)
    for _ in range(5):   # feasible preloads from the nearest program: none is stiffer
        near = nearest_equilibrium_friction(G, Gt, mu, rng.uniform(2, 100, 4), f_max=100.0)
        Kn = frictional_stiffness(G, Gt, D2u, near.forces, near.tangential, C_HERTZ, kt,
                                  torsion_coef=np.full(4, 1e-3))
        assert eigh(Kn, W, eigvals_only=True)[0] <= res.lambda_min * (1 + 1e-8)


def test_stiffest_cone_fraction_keeps_a_margin_to_slip():
    P, N = wedge()
    G, Gt, D = arrays(P, N)
    D2u = tangential_hessians(P, D)
    W = scaled_weight(1e8, 0.01)
    kt = np.full((4, 2), 3.0e6)
    full = stiffest_preload_friction(G, Gt, D2u, 0.3, C_HERTZ, kt, W, f_max=100.0)
    part = stiffest_preload_friction(G, Gt, D2u, 0.3, C_HERTZ, kt, W, f_max=100.0,
                                     cone_fraction=0.8)
    assert np.nanmax(full.friction_ratio) >= 0.999      # the optimum sits on the cone's edge
    assert np.nanmax(part.friction_ratio) <= 0.8 * (1 + 1e-9)
    assert part.lambda_min <= full.lambda_min * (1 + 1e-9)
    assert part.residual <= 1e-8
    with pytest.raises(InfeasiblePreload, match="μ = 0.1"):   # η μ = 0.1 < tan 10°
        stiffest_preload_friction(G, Gt, D2u, 0.2, C_HERTZ, kt, W, f_max=100.0,
                                  cone_fraction=0.5)


def test_friction_residual_without_tangentials_is_the_frictionless_residual():
    from hertzfix.mechanics.preload import equilibrium_residual

    P, N = box12()
    G, Gt, _ = arrays(P, N)
    f = np.random.default_rng(0).uniform(1, 9, len(P))
    assert np.isclose(friction_residual(G, Gt, f, np.zeros((len(P), 2))),
                      equilibrium_residual(G, f), rtol=1e-14)


def _args(preload):
    return argparse.Namespace(preload=preload, criterion="tresca", safety_factor=1.5,
                              total_force=None, length=None, stress_fraction=None)


@pytest.mark.parametrize("preload", ["nearest", "stiffest"])
def test_choose_preload_with_friction(preload):
    from hertzfix.app.preload_cli import choose_preload
    from hertzfix.mechanics.formats import load_grasp

    grasp = load_grasp(ROOT / "examples" / "grasps" / "shaft_vblock.json")
    grasp = dataclasses.replace(grasp, friction=np.full(grasp.m, 0.3))
    out, note, extra = choose_preload(grasp, _args(preload))
    p = extra["preload"]
    assert "friction cones" in p["friction_program"] and "friction cones" in note
    assert p["mu_min"] == 0.0       # the V-block holds the shaft without friction
    N = out.forces
    T = out.tangential_forces
    assert np.max(np.abs(np.einsum("ij,ij->i", T, out.normals))) <= 1e-9 * np.max(N)
    assert np.all(np.linalg.norm(T, axis=1) <= 0.3 * N * (1 + 1e-9))
    r = out.points - out.origin
    wrench = np.r_[(N[:, None] * out.normals + T).sum(0),
                   np.cross(r, N[:, None] * out.normals + T).sum(0)]
    assert np.linalg.norm(wrench[:3]) + np.linalg.norm(wrench[3:]) / 0.0187 <= 1e-8 * N.sum()
    if preload == "stiffest":
        assert p["relative_gap"] <= 1e-6
        # the analysis' own K (Mindlin springs at the chosen N, −T0 D²u, Ψ; §17) has the λ_min
        # the program optimized: κ N^{1/3} scaling, tangents and the preload term agree
        from hertzfix.mechanics.grasp import analyze
        from hertzfix.mechanics.quality import spatial_inertia

        mp = out.mass_properties
        M = spatial_inertia(mp.mass, mp.center_of_mass - out.origin, mp.inertia)
        lam = eigh(analyze(out).K, M, eigvals_only=True)[0]
        assert abs(lam - p["lambda_min"]) <= 1e-6 * lam


def _wedge_grasp_file(tmp_path, friction=None):
    import json

    P, N = wedge()
    D = tangent_basis(N)
    contacts = []
    for p, n, d in zip(P, N, D, strict=True):
        c = {"point": p.tolist(), "normal": n.tolist(),
             "part_curvature": {"principal": [0.0, 0.0], "directions": d.tolist()},
             "finger": {"shape": "sphere", "radius": 0.005, "material": "bearing-steel"},
             "force": 3.0}
        if friction is not None:
            c["friction"] = friction
        contacts.append(c)
    path = tmp_path / "wedge.json"
    path.write_text(json.dumps({"format": "hertzfix.grasp/1", "origin": [0, 0, 0],
                                "part": {"material": "steel-1045"}, "contacts": contacts}))
    return path


def test_analyze_refuses_a_wedge_below_its_smallest_mu_and_preloads_it_above(tmp_path, capsys):
    import json

    from hertzfix.app.cli import main

    path = _wedge_grasp_file(tmp_path, friction=0.1)
    assert main(["analyze", str(path), "--preload", "nearest"]) != 0
    err = capsys.readouterr().err
    found = re.search(r"smallest common μ that allows one is ([0-9.eE+-]+)", err)
    assert found, err
    assert abs(float(found.group(1)) - TAN10) <= 1e-5
    assert "escape along translation" in err and err.count("\n") == 1
    path = _wedge_grasp_file(tmp_path)
    out = tmp_path / "a.json"
    assert main(["analyze", str(path), "--friction", "0.3", "--preload", "stiffest",
                 "--json", str(out)]) == 0
    capsys.readouterr()
    p = json.loads(out.read_text())
    assert abs(p["preload"]["mu_min"] - TAN10) <= 1e-6
    assert p["preload"]["friction_program"].startswith("stiffest")
    assert p["stable"] is True


def test_nearest_with_a_wrench_shares_the_tangential_load():
    """An antipodal pair carrying 2 N along y: each contact takes 1 N (the least-norm split)."""
    P = np.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]])
    N = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    G, Gt, _ = arrays(P, N)
    w = np.array([0.0, 2.0, 0.0, 0.0, 0.0, 0.0])
    out = nearest_equilibrium_friction(G, Gt, 0.5, np.array([5.0, 5.0]), wrench=w)
    assert np.allclose(out.forces, 5.0, rtol=0, atol=1e-7)
    assert np.allclose(out.tangential_forces, [[0, 1, 0], [0, 1, 0]], rtol=0, atol=1e-9)
    assert out.residual <= 1e-10 and np.allclose(out.friction_ratio, 0.4, atol=1e-9)
    with pytest.raises(InfeasiblePreload, match="cannot balance the wrench"):
        nearest_equilibrium_friction(G, Gt, 0.5, np.array([5.0, 5.0]), f_max=5.5,
                                     wrench=3 * w)


def test_min_friction_with_no_frictional_contact_is_the_frictionless_lp():
    P, N = wedge()
    G, Gt, _ = arrays(P, N)
    assert min_friction(G, Gt, frictional=np.zeros(4, bool)).mu == np.inf
    P, N = box12()
    G, Gt, _ = arrays(P, N)
    assert min_friction(G, Gt, frictional=np.zeros(12, bool)).mu == 0.0
