"""frames.py: S = diag(I, ℓ I), its inverse, the scaled wrench and weight, the length ℓ
(docs/theory.md §8) — checked against the matrices written out and their defining identities."""

import numpy as np
import pytest

from hertzfix.errors import InvalidInput
from hertzfix.mechanics.frames import (
    as_gradients,
    inverse_scale_diagonal,
    length_scale,
    n_translation,
    scale_diagonal,
    scaled_weight,
    scaled_wrench,
    scaling_matrix,
)
from hertzfix.mechanics.stiffness import scaled_stiffness
from hertzfix.tol import tol


@pytest.mark.parametrize("dim,nt", [(6, 3), (3, 2)])
def test_scaling_matrix_written_out(dim, nt):
    ell = 0.037
    S = scaling_matrix(ell, dim)
    want = np.diag([1.0] * nt + [ell] * (dim - nt))
    np.testing.assert_array_equal(S, want)
    np.testing.assert_array_equal(scale_diagonal(ell, dim), np.diag(want))
    # S⁻¹ exactly (a diagonal of ones and 1/ℓ: no rounding beyond the one division)
    np.testing.assert_array_equal(np.diag(inverse_scale_diagonal(ell, dim)),
                                  np.diag(1.0 / np.diag(want)))
    assert n_translation(dim) == nt


def test_scaled_wrench_is_s_inverse_times_w():
    rng = np.random.default_rng(3)
    w = rng.normal(size=(4, 6))
    ell = 0.2
    np.testing.assert_allclose(scaled_wrench(w, ell), w @ np.linalg.inv(scaling_matrix(ell)).T,
                               rtol=1e-15)
    np.testing.assert_array_equal(scaled_wrench(w, ell)[:, :3], w[:, :3])   # forces untouched


def test_scaled_weight_gives_lambda_min_of_the_scaled_stiffness():
    """λ_min(K, k0 S²) = λ_min(K̄) with K̄ = S⁻¹ K S⁻¹ / k0 (§8): the generalized eigenvalues
    of the pencil against those of the scaled matrix."""
    from scipy.linalg import eigh

    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 6))
    K = A @ A.T + 6 * np.eye(6)
    K[3:, 3:] *= 1e-4                     # N·m/rad against N/m: the blocks differ by ℓ²
    ell, k0 = 0.01, 2e8
    W = scaled_weight(k0, ell)
    np.testing.assert_array_equal(W, k0 * scaling_matrix(ell) @ scaling_matrix(ell))
    lam = eigh(K, W, eigvals_only=True)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(scaled_stiffness(K, ell, k0)),
                               rtol=1e-10)


def test_length_scale_choices():
    G = np.array([[0, 0, -1, 0.3, 0.0, 0], [0, 0, -1, 0.0, 0.4, 0]], float)
    assert length_scale(G, length=0.5) == 0.5
    # the weight k0 S² carries ℓ exactly
    assert length_scale(G, W=scaled_weight(3e7, 0.07)) == pytest.approx(0.07, rel=1e-15)
    # no weight: the RMS lever arm of the torque rows, sqrt((0.3² + 0.4²)/2)
    assert length_scale(G) == pytest.approx(np.sqrt(0.125), rel=1e-15)
    # all normals through the origin: round-off arms below tol.min_arm give 1 m
    G0 = G.copy()
    G0[:, 3:] = 1e-3 * tol.min_arm
    assert length_scale(G0) == 1.0


@pytest.mark.parametrize("bad,match", [
    (np.zeros(6), "gradients must be an"), (np.zeros((0, 6)), "gradients must be an"),
    (np.zeros((2, 5)), "twist dimension must be 3"),
    (np.full((1, 6), np.nan), "gradients must be finite")])
def test_as_gradients_refuses_bad_input(bad, match):
    with pytest.raises(InvalidInput, match=match):
        as_gradients(bad)


def test_bad_length_and_dimension_are_refused():
    with pytest.raises(InvalidInput, match="length scale must be a positive number"):
        length_scale(np.zeros((1, 6)), length=-1.0)
    with pytest.raises(InvalidInput, match="twist dimension must be 3"):
        n_translation(4)
