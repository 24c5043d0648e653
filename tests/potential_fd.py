"""Finite differences of the exact overlap potential of a grasp of spherical tips, for tests.

U(q) = Σ_i ∫₀^{δ_i(q)} c δ^{3/2} dδ = Σ_i (2/5) c_i δ_i(q)^{5/2}, with δ_i(q) the exact overlap of
tip i against the part displaced by the twist q (mechanics.loads.overlap: each tip's sphere
against the contact's osculating surface, exact for planes, spheres, cylinders and tori), and
its Hessian by central second differences with Richardson's extrapolation: the overlaps are
micrometres, so steps of 20 nm leave an (h/δ)² truncation that the extrapolation cancels, while
their rounding (δ to ~1e-17 m) stays ~1e-8 of K.
"""

from __future__ import annotations

import numpy as np

from hertzfix.mechanics.loads.overlap import contact_model, overlaps, rotation_matrix


def potential_hessian(grasp, analysis, step=2e-8):
    """D²U (6, 6) at q = 0 of ``grasp`` (its ``analysis`` gives the preload overlaps and ℓ):
    translations stepped by ``step`` m, rotations by step/ℓ rad."""
    model = contact_model(grasp, analysis)

    def U(q):
        delta, _ = overlaps(model, q[:3], rotation_matrix(q[3:]))
        d = np.maximum(delta, 0.0)
        return float(np.sum(0.4 * np.asarray(model.law.force(d)) * d))

    ell = analysis.length

    def central(s):
        h = np.r_[np.full(3, s), np.full(3, s / ell)]
        H = np.empty((6, 6))
        for i in range(6):
            for j in range(6):
                ei, ej = np.eye(6)[i] * h[i], np.eye(6)[j] * h[j]
                H[i, j] = (U(ei + ej) - U(ei - ej) - U(-ei + ej) + U(-ei - ej)) \
                    / (4 * h[i] * h[j])
        return H

    return (4 * central(step) - central(2 * step)) / 3


def scaled_difference(K, H, length) -> float:
    """max |S (H − K) S| / max |S K S|, S = diag(1, 1, 1, ℓ, ℓ, ℓ) (N/m throughout)."""
    S = np.r_[np.ones(3), np.full(3, length)]
    Ks, Hs = K * S[:, None] * S[None], H * S[:, None] * S[None]
    return float(np.abs(Hs - Ks).max() / np.abs(Ks).max())
