"""The check that trusts no formula (docs/theory.md §4): the finite-difference Hessian of the exact
overlap of a spherical finger on analytic surfaces against Prop. 4.1, and Cor. 4.2 against the
3-D Ψ.

For a spherical finger of radius r_A whose centre c is fixed in the world and a smooth body B, the
overlap is exactly δ(q) = r_A − dist(y, ∂B), y = R(θ)ᵀ(c − d) the finger centre in B's frame
(R0 = I, d0 = 0), c = x0 − (r_A − δ0) n.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hertzfix.geometry.surface import (
    relative_curvature,
    shrunk_weingarten,
    sphere_weingarten,
    weingarten,
)
from hertzfix.mechanics.stiffness import overlap_gradient, overlap_hessian, planar_overlap_hessian

# Canonical analytic bodies: signed distance from a point outside B (or in the cavity) to ∂B,
# and a contact point with its inward normal and principal curvatures (+ convex) / directions.
R_TORUS, A_TORUS = 1.0, 0.35


def torus_dist(y):
    return np.hypot(np.hypot(y[0], y[1]) - R_TORUS, y[2]) - A_TORUS


SURFACES = {
    # name: (distance function, x0, inward normal, (k1, k2), (d1, d2))
    "sphere-convex": (lambda y: np.linalg.norm(y) - 0.8, [0, 0, 0.8], [0, 0, -1],
                      (1 / 0.8, 1 / 0.8), ([1, 0, 0], [0, 1, 0])),
    "sphere-concave": (lambda y: 1.5 - np.linalg.norm(y), [0, 0, 1.5], [0, 0, 1],
                       (-1 / 1.5, -1 / 1.5), ([1, 0, 0], [0, 1, 0])),
    "cylinder-convex": (lambda y: np.hypot(y[0], y[1]) - 0.6, [0.6, 0, 0], [-1, 0, 0],
                        (1 / 0.6, 0.0), ([0, 1, 0], [0, 0, 1])),
    "cylinder-concave": (lambda y: 1.2 - np.hypot(y[0], y[1]), [1.2, 0, 0], [1, 0, 0],
                         (-1 / 1.2, 0.0), ([0, 1, 0], [0, 0, 1])),
    "plane": (lambda y: y[2], [0, 0, 0], [0, 0, -1], (0.0, 0.0), ([1, 0, 0], [0, 1, 0])),
    "torus-outer": (torus_dist, [R_TORUS + A_TORUS, 0, 0], [-1, 0, 0],
                    (1 / A_TORUS, 1 / (R_TORUS + A_TORUS)), ([0, 0, 1], [0, 1, 0])),
    "torus-inner": (torus_dist, [R_TORUS - A_TORUS, 0, 0], [1, 0, 0],
                    (1 / A_TORUS, -1 / (R_TORUS - A_TORUS)), ([0, 0, 1], [0, 1, 0])),
}


def expm_so3(theta):
    return Rotation.from_rotvec(theta).as_matrix()


def fd_hessian(fun, h):
    """Central-difference Hessian of fun: R^6 -> R with per-coordinate steps h (6,)."""
    H = np.zeros((6, 6))
    E = np.eye(6) * h
    for i in range(6):
        for j in range(i, 6):
            H[i, j] = (fun(E[i] + E[j]) - fun(E[i] - E[j]) - fun(-E[i] + E[j])
                       + fun(-E[i] - E[j])) / (4 * h[i] * h[j])
            H[j, i] = H[i, j]
    return H


def fd_gradient(fun, h):
    E = np.eye(6) * h
    return np.array([(fun(E[i]) - fun(-E[i])) / (2 * h[i]) for i in range(6)])


def setup_case(name, r_finger, delta0, seed):
    dist, x0, n, k, d = SURFACES[name]
    rng = np.random.default_rng(seed)
    Q = Rotation.random(random_state=rng).as_matrix()
    offset = rng.normal(scale=0.5, size=3)  # random lever arm: B's origin away from the contact
    x0w, nw = Q @ np.asarray(x0, float) + offset, Q @ np.asarray(n, float)
    dw = np.asarray(d, float) @ Q.T

    def dist_world(y):
        return dist(Q.T @ (y - offset))

    c = x0w - (r_finger - delta0) * nw

    def overlap(q):
        v, th = q[:3], q[3:]
        y = expm_so3(th).T @ (c - v)
        return r_finger - dist_world(y)

    L_B = weingarten(np.asarray(k, float), dw)
    L_At = shrunk_weingarten(sphere_weingarten(r_finger, nw), delta0)
    _, L_inv, _, _ = relative_curvature(L_At[None], L_B[None], nw[None])
    psi = overlap_hessian(L_At, L_B, L_inv[0], nw, x0w)
    return overlap, psi, overlap_gradient(x0w, nw), x0w, nw


CASES = [(name, r, frac, seed)
         for name in SURFACES
         for r, frac in [(0.3, 0.01), (0.25, 0.25)]
         for seed in (1, 2)
         if not (name == "sphere-concave" and r > 1.5)
         and not (name == "cylinder-concave" and r > 1.2)]


@pytest.mark.parametrize("name,r_finger,frac,seed", CASES)
def test_prop41_matches_finite_difference_of_exact_overlap(name, r_finger, frac, seed):
    delta0 = frac * r_finger
    overlap, psi, grad, rho, n = setup_case(name, r_finger, delta0, seed)
    assert overlap(np.zeros(6)) == pytest.approx(delta0, abs=1e-12)
    # Steps: 1e-4 in metres and radians on geometry of size ~1 m; truncation error ~h² ~ 1e-8,
    # round-off ~ 1e-16/h² ~ 1e-8, both far below the 1e-5 tolerance below.
    h = np.full(6, 1e-4)
    H = fd_hessian(overlap, h)
    g = fd_gradient(overlap, h)
    np.testing.assert_allclose(g, grad, atol=1e-7)
    # Relative to the largest entry: docs/theory.md §4 reports ~1e-6 agreement.
    scale = max(np.abs(H).max(), 1.0)
    np.testing.assert_allclose(psi, H, atol=1e-5 * scale)


def test_real_finger_instead_of_imaginary_breaks_the_match():
    """Replacing L_Ã by L_A is wrong by ~10 % at δ0/r_A = 0.25 (docs/theory.md §4)."""
    dist, x0, n, k, d = SURFACES["torus-outer"]
    r, delta0 = 0.25, 0.0625
    overlap, psi, _, rho, nw = setup_case("torus-outer", r, delta0, 3)
    H = fd_hessian(overlap, np.full(6, 1e-4))
    # rebuild with the real finger map
    rng = np.random.default_rng(3)
    Q = Rotation.random(random_state=rng).as_matrix()
    L_B = weingarten(np.asarray(k, float), np.asarray(d, float) @ Q.T)
    L_A = sphere_weingarten(r, nw)
    _, L_inv, _, _ = relative_curvature(L_A[None], L_B[None], nw[None])
    wrong = overlap_hessian(L_A, L_B, L_inv[0], nw, rho)
    assert np.abs(wrong - H).max() > 0.05 * np.abs(H).max()
    assert np.abs(psi - H).max() < 1e-5 * np.abs(H).max()


@pytest.mark.parametrize("r_part", [0.6, -1.2, np.inf])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planar_cor42_equals_3d_restricted(r_part, seed):
    """For an extruded part (a cylinder with axis z, or a plane) and motion in the x–y plane, the
    planar D²δ of Cor. 4.2 equals the 3-D Ψ restricted to (vx, vy, ωz)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi)
    n3 = np.array([np.cos(phi), np.sin(phi), 0.0])
    t = np.array([-np.sin(phi), np.cos(phi), 0.0])
    rho3 = np.append(rng.normal(scale=0.5, size=2), rng.normal(scale=0.3))
    r_finger, delta0 = 0.3, 0.01
    kappa = 0.0 if np.isinf(r_part) else 1.0 / r_part
    L_B = weingarten(np.array([kappa, 0.0]), np.array([t, [0, 0, 1.0]]))
    L_At = shrunk_weingarten(sphere_weingarten(r_finger, n3), delta0)
    _, L_inv, _, _ = relative_curvature(L_At[None], L_B[None], n3[None])
    psi3 = overlap_hessian(L_At, L_B, L_inv[0], n3, rho3)
    idx = [0, 1, 5]
    planar = planar_overlap_hessian(r_finger - delta0, r_part, n3[:2], rho3[:2])
    np.testing.assert_allclose(planar, psi3[np.ix_(idx, idx)], rtol=1e-12, atol=1e-12)
