"""quality.py: the spatial inertia and the frame-invariant quality (docs/theory.md §10)."""

import numpy as np

from hertzfix.mechanics.quality import adjoint, spatial_inertia


def test_spatial_inertia_transforms_like_stiffness():
    rng = np.random.default_rng(0)
    m, c = 2.0, rng.normal(size=3)
    A = rng.normal(size=(3, 3))
    Ic = A @ A.T + np.eye(3)
    t = rng.normal(size=3)
    M0 = spatial_inertia(m, c, Ic)
    M1 = spatial_inertia(m, c - t, Ic)     # about the new origin o + t
    Ad = adjoint(np.eye(3), t)
    np.testing.assert_allclose(M1, Ad.T @ M0 @ Ad, atol=1e-12)
