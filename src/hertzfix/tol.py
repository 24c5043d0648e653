"""The one tolerance object of hertzfix (trimesh's ``tol`` habit).

Each field says why its value is what it is. Import ``tol`` and read fields; do not spread magic
epsilons through the code.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tolerances", "tol"]


@dataclass(frozen=True)
class Tolerances:
    #: |‖n‖ − 1| allowed for a user-given unit normal. JSON files carry ~15 digits, but hand-written
    #: normals such as [0.7071, 0.7071, 0] are only good to ~1e-4; beyond 1e-3 it is a mistake.
    unit_norm: float = 1e-3
    #: Principal directions must be orthogonal to the normal and to each other within this (cosine).
    #: Same reasoning as ``unit_norm``.
    orthogonal: float = 1e-3
    #: Relative eigenvalue floor for "positive definite" of the relative curvature L_rel on T: an
    #: eigenvalue below ``pd_rel`` times the largest curvature magnitude involved is conforming.
    #: 1e-9 leaves 6–7 digits of the 2x2 inverse intact in double precision.
    pd_rel: float = 1e-9
    #: Eccentricity below which β1..β3 use their series limit (docs/theory.md §6): at e = 1e-4 the
    #: closed forms lose ~8 digits to cancellation in K − E, the series is exact to 1e-16.
    e_series: float = 1e-4
    #: Relative eigenvalue threshold for "positive definite" stiffness: λ_min(K̄) > stable_rel ·
    #: ‖K̄‖. Eigenvalues of a symmetric 6x6 matrix are accurate to ~1e-15 ‖K̄‖; 1e-10 leaves margin
    #: for K assembled from sums of rank-one terms.
    stable_rel: float = 1e-10
    #: Equilibrium residual, relative to Σ f_i (‖Σ f_i ∇δ_i‖ / Σ f_i, with the torque rows divided
    #: by the characteristic length) accepted as "in equilibrium". Solvers return ~1e-8.
    equilibrium_rel: float = 1e-6


tol = Tolerances()
