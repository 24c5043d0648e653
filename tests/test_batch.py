"""The batched spherical-tip path (batch.py, hertz/table.py) against the generic path."""

import numpy as np
import pytest

from hertzfix import contact as hertz
from hertzfix.errors import InvalidInput
from hertzfix.geometry.surface import (
    relative_curvature,
    shrunk_weingarten,
    sphere_weingarten,
    weingarten,
)
from hertzfix.mechanics.batch import StiffnessFactors, contact_terms, fixture_stiffness
from hertzfix.mechanics.stiffness import overlap_gradient, overlap_hessian, stiffness_matrix


def random_fixtures(B, m, seed):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(B, m, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    t = np.cross(n, rng.normal(size=(B, m, 3)))
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    # left-handed second direction on purpose: the batch path must not depend on the sign
    d = np.stack([t, -np.cross(n, t)], axis=-2)
    k = rng.uniform(-40, 60, size=(B, m, 2))        # convex, concave and saddle faces
    p = rng.normal(scale=0.05, size=(B, m, 3))
    r = rng.uniform(0.004, 0.012, size=(B, m))      # tips more curved than any face (1/r > 40)
    E = rng.uniform(5e10, 2e11, size=(B, m))
    delta = rng.uniform(1e-7, 5e-6, size=(B, m))
    return p, n, k, d, r, E, delta


def generic(p, n, k, d, r, E, delta, origin):
    L_B = weingarten(k, d)
    L_A = sphere_weingarten(r, n)
    _, _, kr, _ = relative_curvature(L_A, L_B, n)
    law = hertz.point_contact(1 / kr[:, 0], 1 / kr[:, 1], E)
    L_At = shrunk_weingarten(L_A, delta)
    _, Li, _, _ = relative_curvature(L_At, L_B, n)
    rho = p - origin
    psi = overlap_hessian(L_At, L_B, Li, n, rho)
    g = overlap_gradient(rho, n)
    return stiffness_matrix(law.stiffness(delta), law.force(delta), g, psi), psi, law


def test_fixture_stiffness_equals_generic_path():
    p, n, k, d, r, E, delta = random_fixtures(6, 7, 0)
    origin = np.array([0.01, -0.02, 0.03])
    K, K1, K2, F = fixture_stiffness(p, n, k, d, r, E, delta, origin, chunk=4)
    for b in range(6):
        (Kg, K1g, K2g), psi, law = generic(p[b], n[b], k[b], d[b], r[b], E[b], delta[b], origin)
        # 1e-9 relative: the batch path uses tabulated β1 (error < 1e-10) and other round-off.
        for x, y in [(K[b], Kg), (K1[b], K1g), (K2[b], K2g)]:
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * np.abs(y).max())
        np.testing.assert_allclose(F[b], law.force(delta[b]), rtol=1e-9)
        terms = contact_terms(p[b], n[b], k[b], d[b], r[b], E[b], delta[b], origin)
        np.testing.assert_allclose(terms.hessians, psi, rtol=0, atol=1e-9 * np.abs(psi).max())
        np.testing.assert_allclose(terms.eccentricity, law.e, atol=1e-9)


# ---------------------------------------------------------------- fast path: StiffnessFactors


def candidate_pool(count, seed):
    """``count`` candidate contacts (rows of random_fixtures) with their terms and factors."""
    geom = tuple(a[0] for a in random_fixtures(1, count, seed))
    origin = np.array([0.01, -0.02, 0.03])
    t = contact_terms(*geom, origin=origin)
    return geom, origin, t, StiffnessFactors.from_terms(t.gradients, t.hessians, t.c)


@pytest.mark.parametrize("m", [3, 7, 12])
def test_fast_path_equals_fixture_stiffness_and_the_generic_path(m):
    geom, origin, t, fac = candidate_pool(40, 3)
    rng = np.random.default_rng(m)
    idx = np.sort(np.argsort(rng.random((25, 40)), axis=1)[:, :m], axis=1)
    K = fac.stiffness(idx, t.force[idx])
    Kb, *_ = fixture_stiffness(*(a[idx] for a in geom), origin)
    # the same terms summed in another order: round-off only
    np.testing.assert_allclose(K, Kb, rtol=0, atol=1e-13 * np.abs(Kb).max())
    for b in (0, 24):
        (Kg, _, _), _, _ = generic(*(a[idx[b]] for a in geom), origin)
        np.testing.assert_allclose(K[b], Kg, rtol=0, atol=1e-9 * np.abs(Kg).max())
    lam = fac.lambda_min(idx, t.force[idx])
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(Kb)[:, 0], rtol=0,
                               atol=1e-12 * np.abs(Kb).max())


def test_fast_path_properties():
    geom, origin, t, fac = candidate_pool(30, 4)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, 30, size=(10, 7))
    f = rng.uniform(1.0, 50.0, size=(10, 7))
    K = fac.stiffness(idx, f)
    np.testing.assert_allclose(K, np.swapaxes(K, 1, 2), rtol=0, atol=1e-14 * np.abs(K).max())
    # the order of the contacts in a fixture does not matter
    perm = rng.permutation(7)
    np.testing.assert_allclose(fac.stiffness(idx[:, perm], f[:, perm]), K, rtol=1e-13,
                               atol=1e-14 * np.abs(K).max())
    # f' = (3/2) c^(2/3) f^(1/3): against a central difference of F(δ) = c δ^1.5
    delta = (f / t.c[idx]) ** (2 / 3)
    h = 1e-6 * delta
    fd = t.c[idx] * ((delta + h) ** 1.5 - (delta - h) ** 1.5) / (2 * h)
    np.testing.assert_allclose(fac.fprime(idx, f), fd, rtol=1e-9)
    # K is linear in (f', f): each contact's explicit terms, summed by hand
    fp = fac.fprime(idx, f)
    b = 3
    ref = sum(fp[b, i] * np.outer(t.gradients[j], t.gradients[j]) + f[b, i] * t.hessians[j]
              for i, j in enumerate(idx[b]))
    np.testing.assert_allclose(K[b], ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    # a repeated candidate counts twice; the linear model uses its constant springs
    two = fac.stiffness(np.array([[5, 5]]), np.array([[2.0, 2.0]]))
    np.testing.assert_allclose(two[0], 2 * fac.stiffness(np.array([[5]]), np.array([[2.0]]))[0])
    lin = StiffnessFactors.from_terms(t.gradients, t.hessians, t.c, k_linear=np.full(30, 7.0))
    np.testing.assert_array_equal(lin.fprime(idx, f), np.full((10, 7), 7.0))


def test_fast_path_refuses_misshapen_terms():
    with pytest.raises(InvalidInput, match="gradients must be"):
        StiffnessFactors.from_terms(np.zeros((3, 5)), np.zeros((3, 6, 6)), np.ones(3))


def test_a_table_handed_over_from_another_process_is_the_one_built_here():
    """hertz.table: the table a child process built and handed back (table_state) is installed
    where none was built (install_table) and gives the same coefficients, bit for bit; one of
    the wrong shape, or None, is ignored, and an installed table is not replaced."""
    from hertzfix.contact import table
    from hertzfix.processes import ForkedCall

    with ForkedCall(lambda: (table.tabulated_beta1(np.ones(1)), table.table_state())[1]) as c:
        state = c.result()
    ratios = np.geomspace(1.0, 1e5, 50)
    saved = table.table_state()
    try:
        table._TABLE = None
        table.install_table(None)
        table.install_table((state[0][:10], state[1][:10]))
        assert table.table_state() is None
        table.install_table(state)
        assert all(a is b for a, b in zip(table.table_state(), state, strict=True))
        handed = table.tabulated_coefficients(ratios)
        table.install_table((state[0].copy(), state[1] + 1.0))     # not replaced
        assert table.table_state()[1] is state[1]
        table._TABLE = None
        built = table.tabulated_coefficients(ratios)
    finally:
        table._TABLE = saved
    for a, b in zip(handed, built, strict=True):
        np.testing.assert_array_equal(a, b)
