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
    #: Lever arms (m) below this are round-off (normals through the origin leave torque rows of
    #: ~1e-19 m); a nanometre is below any real lever arm (frames.length_scale).
    min_arm: float = 1e-9
    #: A force counts as "at its bound" when within this fraction of the reference force. Clarabel
    #: returns interior-point solutions whose active bounds are met to ~1e-8 of the scale; 1e-6
    #: leaves two decades of margin and is still far below any physically meaningful difference.
    active_rel: float = 1e-6
    #: LP margin (min force / mean force) below which a strictly positive equilibrium is taken not
    #: to exist. HiGHS solves these O(1)-scaled LPs to ~1e-9; a grasp needing force ratios beyond
    #: 1e8 is useless in practice anyway.
    margin_eps: float = 1e-8
    #: Relative slack of the LP feasibility check's comparisons against f_max and the budget
    #: (HiGHS meets constraints of these O(1)-scaled LPs to ~1e-9 and better).
    lp_slack: float = 1e-9
    #: Ψ fixed point of the stiffest preload: stop when no force moves by more than this fraction
    #: of the largest bound between two solves (the conic solves are accurate to ~1e-8 of that
    #: scale; 1e-6 is well above the noise) ...
    fixed_point_rtol: float = 1e-6
    #: ... or when the optimum λ_min changes by less than this relative amount (the optimal
    #: forces need not be unique — λ_min can be flat along a face of the polytope — so they may
    #: keep wandering at solver accuracy while λ_min has converged).
    fixed_point_ttol: float = 1e-8
    #: Equilibrium residual of the load analysis, relative to the load (the issue asks for a
    #: millionth). Newton converges quadratically, so the solves end well below it (~1e-10).
    load_rtol: float = 1e-6
    #: Relative accuracy of the lift-off and stress multipliers found on the loading path
    #: (brentq): far more digits than the load data (a cutting force known to ~10 %) carries, so
    #: that a load scaled by s gets its multipliers divided by s to ~1e-8, not to the search's
    #: own tolerance; brentq converges superlinearly, so this costs a few solves.
    multiplier_rtol: float = 1e-8
    #: Load multipliers below this fraction of the bracket are reported as 0 (the grasp does not
    #: resist the load's direction at all).
    tiny_multiplier: float = 1e-6
    #: A principal curvature is zero when |κ| r_tip is below this (exact CAD planes and cylinders
    #: carry exact zeros; mesh estimates are never this small unless flat), and two curvatures
    #: equal (a sphere) when |κ1 − κ2| r_tip is below it (load analysis).
    curvature_zero: float = 1e-9
    #: Tangent-plane eigenvalues of a Weingarten map below this fraction of the largest are zero
    #: when naming a contact's type (convex, flat, ...): curvatures of CAD faces are exact zeros or
    #: O(1/size); this only separates true zeros from round-off.
    flat_rel: float = 1e-9
    #: Two contacts of a grasp file are "at the same point" within this fraction of the grasp's
    #: extent (JSON keeps ~16 digits; CAD ~1e-6), and an inertia matrix is symmetric within this
    #: relative tolerance.
    same_point_rel: float = 1e-9
    #: Relative singular-value threshold for the rank of the scaled wrench matrix (locating): below
    #: 1e-9 σ_max a direction is unrestrained to first order (inputs carry ~1e-12 round-off).
    rank_rel: float = 1e-9
    #: Band, in tessellation deflections, within which a B-rep tip clearance is measured on the
    #: exact faces (hertzfix.geometry.reach.tip_clearance): BRepMesh keeps its facets within the
    # linear  deflection of the surface at the points it checks, not everywhere; twice it bounds the
    #: facets' distance from the faces with margin, so outside the band the tessellation alone
    #: decides the sign of the clearance.
    brep_deflection_band: float = 2.0


tol = Tolerances()
