"""surface.py: Weingarten maps and their tangent-plane algebra (docs/theory.md §3) — each map
checked by its eigen-structure, each inverse by its product."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hertzfix.errors import ConformingContact
from hertzfix.geometry.surface import (
    cylinder_weingarten,
    relative_curvature,
    shrunk_weingarten,
    skew,
    sphere_weingarten,
    tangent_basis,
    tangent_eigen,
    tangent_inverse,
    weingarten,
)

N = Rotation.from_rotvec([0.3, -0.2, 0.9]).apply([0.0, 0.0, 1.0])   # a generic unit normal


def test_skew_is_the_cross_product():
    x, y = np.array([0.3, -1.2, 2.0]), np.array([-0.7, 0.4, 1.1])
    np.testing.assert_allclose(skew(x) @ y, np.cross(x, y), rtol=1e-15)


def test_tangent_basis_is_orthonormal_and_right_handed():
    t = tangent_basis(N)
    np.testing.assert_allclose(t @ t.T, np.eye(2), atol=1e-15)
    np.testing.assert_allclose(t @ N, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(t[0], t[1]), N, atol=1e-15)


def test_sphere_and_cylinder_maps():
    r = 0.004
    w, _ = tangent_eigen(sphere_weingarten(r, N), N)
    np.testing.assert_allclose(w, [1 / r, 1 / r], rtol=1e-14)
    np.testing.assert_allclose(sphere_weingarten(r, N) @ N, 0.0, atol=1e-12)
    axis = tangent_basis(N)[0]
    L = cylinder_weingarten(r, axis, N)
    np.testing.assert_allclose(L @ axis, 0.0, atol=1e-12)              # straight along the axis
    across = np.cross(N, axis)
    np.testing.assert_allclose(L @ across, across / r, rtol=1e-14)    # 1/r across it


def test_weingarten_from_principal_data_and_its_tangent_inverse():
    d = tangent_basis(N)
    k = np.array([250.0, -40.0])
    L = weingarten(k, d)
    w, v = tangent_eigen(L, N)
    np.testing.assert_allclose(w, np.sort(k), rtol=1e-13)
    P = np.eye(3) - np.outer(N, N)
    np.testing.assert_allclose(L @ tangent_inverse(L, N), P, atol=1e-12)


def test_shrunk_finger_curvature():
    """κ → κ / (1 − δ0 κ): a 5 mm sphere shrunk by 1 µm has radius 4.999 mm (§3)."""
    r, d0 = 0.005, 1e-6
    w, _ = tangent_eigen(shrunk_weingarten(sphere_weingarten(r, N), d0), N)
    np.testing.assert_allclose(w, [1 / (r - d0)] * 2, rtol=1e-12)


def test_relative_curvature_of_a_sphere_on_a_concave_seat_and_conforming_refused():
    r_tip, r_seat = 0.005, 0.008
    L_A = sphere_weingarten(r_tip, N)[None]
    L_B = -sphere_weingarten(r_seat, N)[None]                 # concave part face
    L_rel, L_inv, k, _ = relative_curvature(L_A, L_B, N[None])
    np.testing.assert_allclose(k[0], [1 / r_tip - 1 / r_seat] * 2, rtol=1e-12)
    with pytest.raises(ConformingContact, match="contact 0"):
        relative_curvature(L_A, -L_A, N[None], ["contact 0"])
