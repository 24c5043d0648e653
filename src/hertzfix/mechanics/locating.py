"""Locating error: how a locator's position error moves the part (docs/theory.md §11; Asada & By).

A tip displaced by ε_i along its normal (into the part) raises its overlap by ε_i; to first
order the part moves by q = −K⁻¹ Σ_i f′_i ∇δ_i ε_i, and a material point x by
u = t + θ × (x − o). Deterministic locating needs the contact normals' wrench matrix to have
full rank 6; the twists it does not restrain are named (:mod:`hertzfix.mechanics.grasp.motions`).

Only locators locate (docs/theory.md §21): a force-controlled clamp (``Grasp.ideal_clamps``, ideal
or on an actuator spring) sets its force, not its position, so it adds no row to the wrench
matrix, its position error changes no force (its column of the sensitivity is zero) and the
worst case runs over the locators' errors only; a locked clamp is a locator. K is the grasp's
whole K (the clamps' curvature terms and actuator springs included).

K is never inverted unchecked: a K that is not positive definite (a part the grasp does not
hold, ``Analysis.stable`` False) has no sensitivity — a locator error then moves the part by
an undetermined amount along its free motions — and the report says so instead of giving
numbers.

Array convention: rows over the m contacts; twists translation first; SI units (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from hertzfix.geometry.surface import skew
from hertzfix.mechanics.frames import inverse_scale_diagonal, length_scale
from hertzfix.mechanics.grasp.motions import Motion, motions_of, motions_to_dict
from hertzfix.mechanics.stiffness import is_positive_definite, scaled_stiffness
from hertzfix.tol import tol

__all__ = ["pose_sensitivity", "unlocated_twists", "point_sensitivity", "rss_error",
           "worst_error", "LocatingReport", "locating_report", "locating_to_dict", "locators",
           "MICRON", "EXACT_WORST_MAX"]

#: The error size reported: 1 µm per locator.
MICRON = 1e-6
#: Up to this many contacts the worst case over the box |ε_i| <= 1 µm is found exactly by
#: enumerating its 2^(m−1) vertex pairs (a convex function's maximum over a box is at a vertex);
#: beyond, the triangle-inequality bound Σ_i |B_i| is reported (and flagged).
EXACT_WORST_MAX = 20


def pose_sensitivity(K, gradients, stiffness, length=None):
    """Pose sensitivity to tip position errors, dq/dε = −K⁻¹ Gᵀ diag(f′) (docs/theory.md §11).

    K is checked first: positive definite beyond round-off on the scaled K̄ (the test of
    ``Analysis.stable``, tol.stable_rel), then factored by Cholesky, which fails on anything
    else.

    Parameters
    ----------
    K : (6, 6) float
        Stiffness, N/m | N | N·m/rad blocks (Eq. 10).
    gradients : (m, 6) float
        ∇δ_i (Eq. 9).
    stiffness : (m,) float, N/m
        f′_i.
    length : float, m, optional
        ℓ of the scaling for the check (default :func:`hertzfix.mechanics.frames.length_scale` of
        G).

    Returns
    -------
    S : (6, m) float or None
        (m, rad) of pose per m of tip error; None when K is not positive definite (the part
        is not held: no sensitivity exists).
    """
    K = np.asarray(K, float)
    G = np.asarray(gradients, float).reshape(-1, 6)
    ell = length_scale(G, length=length)
    if not np.all(np.isfinite(K)) or not is_positive_definite(scaled_stiffness(K, ell, 1.0)):
        return None
    try:
        factor = cho_factor(K)
    except np.linalg.LinAlgError:
        return None
    return -cho_solve(factor, G.T * np.asarray(stiffness, float))


def unlocated_twists(gradients, length):
    """The twists the contact normals do not restrain to first order: the null space of the
    scaled wrench matrix G S⁻¹ (docs/theory.md §8, §11), and its rank.

    Parameters
    ----------
    gradients : (m, 6) float
        ∇δ_i (Eq. 9).
    length : float, m
        ℓ of S = diag(I, ℓ I).

    Returns
    -------
    rank : int
        Singular values above tol.rank_rel of the largest.
    null : (6 − rank, 6) float
        Orthonormal scaled twists (v, ℓω) with G S⁻¹ ξ = 0.
    condition_number : float or None
        σ_max/σ_min at rank 6, else None.
    """
    Gs = np.asarray(gradients, float).reshape(-1, 6) * inverse_scale_diagonal(length, 6)
    _, sv, vt = np.linalg.svd(Gs, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(6 - len(sv))])[:6]
    top = sv[0] if sv[0] > 0 else 1.0
    ok = sv > tol.rank_rel * top
    rank = int(np.sum(ok))
    cond = float(sv[0] / sv[-1]) if rank == 6 else None
    return rank, vt[~ok], cond


def point_sensitivity(S, origin, x):
    """Sensitivity du/dε of the displacement of a material point (docs/theory.md §11).

    u = t + θ × (x − o) = [I, −(x − o)^] q.

    Parameters
    ----------
    S : (6, m) float
        From :func:`pose_sensitivity`.
    origin : (3,) float, m
        The twists' reference point o.
    x : (3,) float, m
        The material point.

    Returns
    -------
    B : (3, m) float
        m per m of tip error.
    """
    A = np.hstack([np.eye(3), -skew(np.asarray(x, float) - origin)])
    return A @ S


def rss_error(B, eps=MICRON):
    """RSS displacement sqrt(E|u|²) = ‖B‖_F eps for independent tip errors of standard size eps.

    Parameters
    ----------
    B : (3, m) float
        From :func:`point_sensitivity`.
    eps : float, m
        Standard size of each contact's error (default 1 µm).

    Returns
    -------
    float, m
    """
    return float(np.linalg.norm(B) * eps)


def worst_error(B, eps=MICRON):
    """Worst displacement max |B ε| over |ε_i| <= eps.

    Exact by vertex enumeration up to EXACT_WORST_MAX contacts, else the bound eps Σ_i |B_i|.

    Parameters
    ----------
    B : (3, m) float
    eps : float, m

    Returns
    -------
    value : float, m
    exact : bool
        Whether ``value`` is the maximum (else an upper bound).
    """
    B = np.asarray(B, float)
    m = B.shape[1]
    if m == 0:
        return 0.0, True
    if m > EXACT_WORST_MAX:
        return float(eps * np.linalg.norm(B, axis=0).sum()), False
    best = 0.0
    # fix ε_0 = +1 (ε and −ε give the same |Bε|); enumerate the rest in chunks of sign patterns
    rest = m - 1
    chunk = 1 << min(rest, 14)
    base = B[:, 0]
    for start in range(0, 1 << rest, chunk):
        idx = np.arange(start, min(start + chunk, 1 << rest))
        signs = 1.0 - 2.0 * ((idx[:, None] >> np.arange(rest)) & 1)
        u = base + signs @ B[:, 1:].T
        best = max(best, float(np.sqrt((u * u).sum(axis=1)).max()))
    return best * eps, True


@dataclass(frozen=True)
class LocatingReport:
    """points: name -> (rss m, worst m, worst exact) for 1 µm errors, (None, None, None) when
    the part is not held; sensitivity (6, m) dq/dε or None (not held); rank and condition
    number of the locators' scaled wrench matrix [n_i; (ρ_i × n_i)/ℓ] (None when it is
    rank-deficient);
    held: K is positive definite; unlocated: the motions the normals do not restrain to first
    order (empty at rank 6); free: the motions K does not hold (empty when held); locators: the
    contacts that locate (0-based; the force-controlled clamps left out, §21), None: all."""

    points: dict
    sensitivity: np.ndarray | None
    rank: int
    condition_number: float | None
    held: bool = True
    unlocated: tuple[Motion, ...] = ()
    free: tuple[Motion, ...] = ()
    locators: tuple[int, ...] | None = None


def locating_report(grasp, analysis, points: dict) -> LocatingReport:
    """Locating errors at the named points and the centre of mass when known (§11).

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        Of ``grasp``.
    points : dict
        name -> (3,) m material points.

    Returns
    -------
    LocatingReport
    """
    G = np.array([c.gradient for c in analysis.contacts]).reshape(-1, 6)
    loc = locators(grasp)
    # a force-controlled clamp's position error changes no force: its column is zero
    fp = np.where(loc, np.array([c.stiffness for c in analysis.contacts], dtype=float), 0.0)
    S = pose_sensitivity(analysis.K, G, fp, analysis.length) if analysis.stable else None
    named = dict(points)
    if grasp.mass_properties is not None and "center_of_mass" not in named:
        named["center_of_mass"] = grasp.mass_properties.center_of_mass
    out: dict = {}
    for name, x in named.items():
        if S is None:
            out[name] = (None, None, None)
            continue
        B = point_sensitivity(S, grasp.origin, x)[:, loc]
        worst, exact = worst_error(B)
        out[name] = (rss_error(B), worst, exact)
    rank, null, cond = unlocated_twists(G[loc], analysis.length)
    unlocated = motions_of(null, analysis.length, grasp.origin, "unlocated")
    return LocatingReport(out, S, rank, cond, S is not None, unlocated,
                          () if S is not None else tuple(analysis.free_motions),
                          tuple(int(i) for i in np.flatnonzero(loc)))


def locators(grasp):
    """(m,) bool: the contacts that locate (docs/theory.md §21): the locators and the locked
    clamps, not the force-controlled clamps (``Grasp.ideal_clamps``).

    Parameters
    ----------
    grasp : Grasp

    Returns
    -------
    (m,) bool
    """
    return ~np.asarray(grasp.ideal_clamps, dtype=bool)


def locating_to_dict(rep: LocatingReport) -> dict:
    """The analysis JSON's ``locating`` object (docs/formats.md).

    Parameters
    ----------
    rep : LocatingReport

    Returns
    -------
    dict
    """
    return {"held": rep.held,
            "points": {k: {"rss_per_um": r, "worst_per_um": w, "worst_exact": e}
                       for k, (r, w, e) in rep.points.items()},
            "rank": rep.rank, "condition_number": rep.condition_number,
            "deterministic": rep.rank == 6,
            "sensitivity_per_m": None if rep.sensitivity is None else rep.sensitivity.tolist(),
            "unlocated_motions": motions_to_dict(rep.unlocated),
            "free_motions": motions_to_dict(rep.free),
            "locators": None if rep.locators is None else list(rep.locators)}

