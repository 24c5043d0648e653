"""Analysis of a preloaded grasp: stiffness, contact mechanics, stability (docs/theory.md §2–10).

:func:`analyze` evaluates the Hertzian stiffness matrix with its first- and second-order parts
(Eq. 10) — with friction also Mindlin's tangential and torsional springs and the tangential
preloads' term (docs/theory.md §17) — the contact mechanics of every contact (docs/theory.md §6)
and the stability diagnostics (§8, §10); :func:`hessians_at` gives the Hessians Ψ_i at given
overlaps for the preload programs; :func:`tangent_directions` the contacts' tangent axes (§17).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hertzfix import contact as hertz
from hertzfix.contact import flat as flat_law
from hertzfix.contact import limits, mindlin
from hertzfix.contact.validity import HERTZ_VALID_RATIO, valid_radius
from hertzfix.errors import InvalidGrasp
from hertzfix.geometry.surface import (
    classify_contacts,
    relative_curvature,
    shrunk_weingarten,
    tangent_eigen,
    tangent_pseudo_inverse,
    weingarten,
)
from hertzfix.mechanics.frames import scaled_wrench
from hertzfix.mechanics.grasp.model import Grasp
from hertzfix.mechanics.grasp.motions import Motion, free_motions
from hertzfix.mechanics.quality import characteristic_length, natural_frequencies_about_com
from hertzfix.mechanics.stiffness import (
    equilibrium_residual,
    flat_overlap_hessian,
    frictional_stiffness,
    is_positive_definite,
    overlap_gradient,
    overlap_hessian,
    overlap_hessian_split,
    rocking_stiffness_matrix,
    scaled_hessian,
    scaled_stiffness,
    series_stiffness,
    stiffness_matrix,
    tangential_gradients,
    tangential_hessians,
)
from hertzfix.tol import tol

__all__ = ["ContactReport", "Analysis", "analyze", "contact_type", "hessians_at",
           "tangent_directions", "flat_force_limits"]


@dataclass(frozen=True)
class ContactReport:
    """Mechanics of one contact (docs/theory.md §6, §6b, §7).

    overlap m, force N, stiffness f' N/m, gradient (6,), hessian (6, 6) Ψ, r_rel (r1, r2) m
    (r1 = inf for a line contact), eccentricity (1 for a line), semi_axes (a, b) m (a line
    contact: half its length, half-width), p_max Pa; validity a/r_rel2, a/(smallest radius of
    either body) and the flag; contact type; Prop. 5.3 indicators δ0‖L_Ã‖ and δ0‖L_B‖.

    Stress (§6b): law "point" | "line"; criterion; safety_factor; stress_ratios (part, finger)
    p_max over each body's first-yield pressure / SF (NaN: that body's yield strength unknown);
    stress_ratio the governing one (NaN if either is unknown); governing "part" | "finger" |
    None; stress_factor c(b/a, ν) and depth_of_max (m) of the governing body; force_limit N, the
    smaller of force_limit_stress and force_limit_validity (NaN if the stress limit is
    unknown), limit "stress" | "validity" (None if unknown); a_over_r = a (b for a line) over
    the smaller relevant radius, valid = a_over_r <= 0.1. line: for line contacts {contact_length,
    depth_finger, depth_part, depth_part_source, direction} (Eq. 6), else None.

    Friction (§17): friction μ (0: frictionless); tangential_directions (2, 3) unit, the contact
    ellipse's axes (major, minor; a line contact: along, across the line), world-fixed;
    tangential_stiffness (k1, k2) N/m along them (0, 0 when frictionless); torsional_stiffness
    N·m/rad (None without torsion); tangential_force (3,) N on the part; friction_ratio
    |T|/(μN) (None when frictionless; > 1: the contact slides).

    Roles and flat pads (§21): role "locator" | "clamp", actuator_stiffness N/m, locked;
    ``stiffness`` is the normal spring in K — f′ for a locator or a locked clamp, 0 for an ideal
    clamp, f′ k_a/(f′ + k_a) with an actuator — and contact_stiffness the contact's own f′. A
    flat pad (law "flat"): semi_axes (a0, a0), r_rel (inf, inf), rocking_stiffness (4/3) E* a0³
    N·m/rad and liftoff_moment f a0/3 N·m (None for other contacts); p_max the rounded rim's
    peak pressure (NaN for a sharp rim: singular) and its stress ratio against the rule
    p_max <= Y/SF (Eq. 21.10).
    """

    overlap: float
    force: float
    stiffness: float
    gradient: np.ndarray
    hessian: np.ndarray
    r_rel: tuple[float, float]
    eccentricity: float
    semi_axes: tuple[float, float]
    p_max: float
    stress_ratio: float
    a_over_r_rel2: float
    a_over_r_body: float
    hertz_valid: bool
    contact_type: str
    delta_L_finger: float
    delta_L_part: float
    law: str = "point"
    criterion: str = "tresca"
    safety_factor: float = 1.5
    stress_ratios: tuple[float, float] = (float("nan"), float("nan"))
    governing: str | None = None
    stress_factor: float = float("nan")
    depth_of_max: float = float("nan")
    force_limit: float = float("nan")
    force_limit_stress: float = float("nan")
    force_limit_validity: float = float("nan")
    limit: str | None = "stress"
    a_over_r: float = float("nan")
    valid: bool = True
    line: dict | None = None
    friction: float = 0.0
    tangential_directions: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    tangential_stiffness: tuple[float, float] = (0.0, 0.0)
    torsional_stiffness: float | None = None
    tangential_force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    friction_ratio: float | None = None
    role: str = "locator"
    actuator_stiffness: float = 0.0
    locked: bool = False
    contact_stiffness: float = float("nan")
    rocking_stiffness: float | None = None
    liftoff_moment: float | None = None


@dataclass(frozen=True)
class Analysis:
    """The stiffness of a grasp and its diagnostics (DESIGN.md `hertzfix.analysis/1`).

    K, K_first_order, K_second_order (6, 6) in (N/m, N, N·m/rad) (with friction: the springs in
    the first, −Σ T0 D²u in the second order, docs/theory.md §17); eigenvalues (6,) of K;
    scaled K̄ (6, 6) with ``length`` m and ``k0`` N/m; stable flags (from K̄); equilibrium
    residual (6,) (N, N·m), Σ f ∇δ − Σ T0 g (Eq. 17.6); natural_frequencies (6,) Hz or None
    (an unstable mode, λ < 0, is reported as −sqrt(−λ)/2π); scaled_lambda_min; psi_bar_norm
    (Prop. 5.1 indicator, max_i ‖Ψ̄_i‖); destabilizing_lambda, λ_min of the scaled Σ f_i Ψ_b,i
    (the only part of the normal second-order term that can destabilize, Prop. 5.3); contacts;
    free_motions, the motions K does not hold when it is not positive definite (``stable``
    False): free (no stiffness) and unstable (negative stiffness) twists, named
    (:mod:`.motions`); empty when stable.
    """

    K: np.ndarray
    K_first_order: np.ndarray
    K_second_order: np.ndarray
    eigenvalues: np.ndarray
    K_scaled: np.ndarray
    length: float
    k0: float
    stable_first_order: bool
    stable: bool
    equilibrium_residual: np.ndarray
    equilibrium_relative: float
    natural_frequencies: np.ndarray | None
    scaled_lambda_min: float
    psi_bar_norm: float
    destabilizing_lambda: float
    contacts: tuple[ContactReport, ...]
    free_motions: tuple[Motion, ...] = ()


def contact_type(L_finger, L_part, n):
    """Contact-type reading of docs/theory.md §8 from the definiteness of the two maps on T.

    Parameters
    ----------
    L_finger, L_part : (3, 3) float, 1/m
        Weingarten maps of the finger and of the part at the contact.
    n : (3,) float
        Unit contact normal (its tangent plane T is where the maps are read).

    Returns
    -------
    str
        One of "convex-convex", "convex-concave", "convex-saddle", "saddle-saddle",
        "convex-flat", "other".
    """
    def kind(L):
        w, _ = tangent_eigen(L, n)
        scale = max(np.abs(w).max(), 1e-300)
        w = np.where(np.abs(w) < tol.flat_rel * scale, 0.0, w)
        if np.all(w == 0):
            return "flat"
        if np.all(w >= 0):
            return "convex"
        if np.all(w <= 0):
            return "concave"
        return "saddle"

    a, b = kind(L_finger), kind(L_part)
    pair = {a, b}
    if pair == {"convex"}:
        return "convex-convex"
    if pair == {"convex", "concave"}:
        return "convex-concave"
    if pair == {"convex", "saddle"}:
        return "convex-saddle"
    if pair == {"saddle"}:
        return "saddle-saddle"
    if pair in ({"convex", "flat"}, {"flat"}):
        return "convex-flat"
    return "other"


def _line_data(grasp: Grasp, i, line_dir, L_A, L_B, labels):
    """Contact length, depths ℓ_A, ℓ_B and the source of ℓ_B of line contact i (Eq. 6)."""
    f = grasp.fingers[i]
    if f.length is None:
        raise InvalidGrasp(f"{labels[i]}: a line contact (relative curvature zero along "
                           f"{np.round(line_dir, 6).tolist()}) needs the contact length: give the "
                           "finger as shape 'cylinder' with 'length' (or 'length' on a general "
                           "finger)")
    across = np.cross(grasp.normals[i], line_dir)
    k_A = float(across @ L_A[i] @ across)
    k_B = float(across @ L_B[i] @ across)
    if f.depth_finger is not None:
        dA = f.depth_finger
    elif k_A > 0:
        dA = 1.0 / k_A
    else:
        raise InvalidGrasp(f"{labels[i]}: a line contact with a flat finger needs "
                           "'depth_finger' (the reference depth of Eq. 6, m)")
    if f.depth_part is not None:
        dB, src = f.depth_part, "given"
    elif abs(k_B) > 0:
        dB, src = 1.0 / abs(k_B), "part radius"
    else:
        dB, src = dA, "finger depth (flat part)"
    return {"contact_length": float(f.length), "depth_finger": float(dA),
            "depth_part": float(dB), "depth_part_source": src,
            "depth_finger_source": "given" if f.depth_finger is not None else "finger radius",
            "direction": line_dir.tolist()}


#: Relative difference of the two principal relative curvatures below which a contact is
#: circular: its tangent directions are then the part's principal directions (§17).
CIRCULAR_REL = 1e-9


def tangent_directions(L_rel, n, part_directions, kinds, line_dirs):
    """The world-fixed tangent directions d_i1, d_i2 of every contact (docs/theory.md §17): the
    contact ellipse's major then minor axis (the eigenvectors of the relative curvature L_rel on
    T, smallest curvature first); a circular contact (curvatures equal to CIRCULAR_REL) takes the
    part's principal directions; a line contact: along the line, then across it. Right-handed:
    d_i2 = n_i × d_i1.

    Parameters
    ----------
    L_rel : (m, 3, 3) float, 1/m
        L_A + L_B.
    n : (m, 3) float
        Unit normals.
    part_directions : (m, 2, 3) float
        The part's principal directions.
    kinds : (m,) str
        "point" or "line".
    line_dirs : (m, 3) float
        Unit line directions (line contacts).

    Returns
    -------
    (m, 2, 3) float
        Unit rows ⟂ n_i.
    """
    values, vecs = tangent_eigen(L_rel, n)
    values, vecs = np.atleast_2d(values), np.asarray(vecs).reshape(-1, 2, 3)
    circular = np.abs(values[:, 1] - values[:, 0]) <= CIRCULAR_REL * np.abs(values).max(axis=1)
    d1 = np.where(circular[:, None], np.asarray(part_directions, dtype=float)[:, 0], vecs[:, 0])
    d1 = np.where((np.asarray(kinds) == "line")[:, None], line_dirs, d1)
    d1 = d1 - np.einsum("ij,ij->i", d1, n)[:, None] * n
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    return np.stack([d1, np.cross(n, d1)], axis=1)


def _friction_terms(grasp: Grasp, kinds, f, a, b, d):
    """Per contact: tangential springs k_t (m, 2) N/m along d, torsional k_θ (m,) N·m/rad, the
    preload T0 (m, 2) N along d and the friction ratio |T0|/(μN) (NaN frictionless), §16–17.

    Raises
    ------
    InvalidGrasp
        A line contact with friction (no tangential law for it) or a tangential force on a
        frictionless contact, naming the contact.
    """
    m = grasp.m
    mu, T = grasp.friction, grasp.tangential_forces
    T0 = np.einsum("ijk,ik->ij", d, T)
    fric = mu > 0
    bad = np.flatnonzero(fric & (np.asarray(kinds) == "line"))
    if len(bad):
        raise InvalidGrasp(f"contact {bad[0]} is a line contact (Eq. 6) with friction: hertzfix "
                           "has no tangential stiffness law for a line contact; give it "
                           "friction 0 or a point-contact finger (a sphere)")
    bad = np.flatnonzero(~fric & np.any(T != 0, axis=1))
    if len(bad):
        raise InvalidGrasp(f"contact {bad[0]}: a tangential_force needs friction > 0 (give the "
                           "contact 'friction', or --friction)")
    k_t, k_theta, ratio = np.zeros((m, 2)), np.zeros(m), np.full(m, np.nan)
    F = np.flatnonzero(fric)
    if len(F):
        Gp = mindlin.shear_modulus(grasp.part_material.E, grasp.part_material.nu)
        mats = [grasp.fingers[i].material for i in F]
        Ef, nuf = np.array([x.E for x in mats]), np.array([x.nu for x in mats])
        Gf = mindlin.shear_modulus(Ef, nuf)
        k_t[F, 0], k_t[F, 1] = mindlin.tangential_stiffness(a[F], b[F], Gp,
                                                            grasp.part_material.nu, Gf, nuf)
        tors = grasp.torsion[F]
        if np.any(tors):
            k_theta[F[tors]] = mindlin.torsional_stiffness(a[F[tors]], b[F[tors]], Gp, Gf[tors])
        ratio[F] = np.linalg.norm(T[F], axis=1) / (mu[F] * f[F])
    return k_t, k_theta, T0, ratio


def _classify(grasp: Grasp, L_A, L_B, labels):
    """:func:`classify_contacts` of the contacts that are not flat pads; a flat pad is kind
    "flat" (docs/theory.md §21) with zero relative curvatures and no line direction."""
    m = grasp.m
    kinds = np.full(m, "flat", dtype="<U5")
    line_dirs, kr = np.zeros((m, 3)), np.zeros((m, 2))
    rest = np.flatnonzero(~grasp.flat)
    if len(rest):
        k, ld, c = classify_contacts(L_A[rest], L_B[rest], grasp.normals[rest],
                                     [labels[i] for i in rest])
        kinds[rest], line_dirs[rest], kr[rest] = k, ld, c
    return kinds, line_dirs, kr


def _normal_springs(grasp: Grasp, fp):
    """The normal spring of every contact in K (docs/theory.md §21, Eq. 21.14–21.15): f′ for
    locators and locked clamps, 0 for an ideal clamp, f′ k_a/(f′ + k_a) with an actuator."""
    ideal = grasp.ideal_clamps
    return np.where(ideal, series_stiffness(fp, grasp.actuator_stiffness), fp)


def _flat_stress(grasp: Grasp, idx, f, E_star, yl):
    """Peak pressure (Pa), the first-yield pressures of the rule (m, 2) Pa and the
    stress-limited force (N) of flat pads (docs/theory.md §21, Eq. 21.9–21.10): a rounded rim's
    Sneddon peak pressure against p_max <= Y/SF for each body; a sharp rim (no edge_radius) has
    a singular pressure: NaN (no stress limit)."""
    n = len(idx)
    p_max, p_lim, f_lim = np.full(n, np.nan), np.full((n, 2), np.nan), np.full(n, np.nan)
    ys = yl.take(idx).yield_strength / yl.safety_factor          # (n, 2) Pa, (part, finger)
    for j, i in enumerate(idx):
        fg = grasp.fingers[i]
        if fg.edge_radius is None:
            continue
        if f[j] > 0:
            p_max[j] = flat_law.rounded_max_pressure(f[j], fg.radius, fg.edge_radius,
                                                     E_star[j])[0]
        p_lim[j] = ys[j]
        if np.all(np.isfinite(ys[j])):
            f_lim[j] = flat_law.rounded_force_limit(float(np.min(ys[j])), fg.radius,
                                                    fg.edge_radius, E_star[j])
    return p_max, p_lim, f_lim


def flat_force_limits(grasp: Grasp, criterion: str = "tresca", safety_factor: float = 1.5):
    """The stress-limited force of every flat pad (docs/theory.md §21, Eq. 21.10): the largest
    force whose rounded-rim peak pressure stays within min(Y_part, Y_pad)/SF; NaN for a sharp
    rim (no edge_radius: a singular pressure), an unknown yield strength, or a contact that is
    not a flat pad. The preload is not needed.

    Parameters
    ----------
    grasp : Grasp
    criterion : {"tresca", "von-mises"}
        Checked; the rule uses the yield strength Y whatever the criterion.
    safety_factor : float

    Returns
    -------
    (m,) float, N
    """
    yl = limits.YieldLimit.of(grasp.part_material, [f.material for f in grasp.fingers],
                              criterion, safety_factor)
    idx = np.flatnonzero(grasp.flat)
    out = np.full(grasp.m, np.nan)
    if len(idx):
        E_star = grasp.effective_moduli()[idx]
        _, _, out[idx] = _flat_stress(grasp, idx, np.zeros(len(idx)), E_star, yl)
    return out


def _flat_friction_terms(grasp: Grasp, idx, k_t, k_theta):
    """A flat pad with friction: its face's no-slip tangential springs 8 a0 / Σ(2 − ν)/G along
    both tangent axes and its torsional spring (16/3) a0³ / Σ 1/G, always (the face resists
    twisting by friction), docs/theory.md §21, Eq. 21.2, 21.4."""
    idx = np.asarray(idx, dtype=int)
    idx = idx[grasp.friction[idx] > 0]
    if not len(idx):
        return k_t, k_theta
    k_t, k_theta = k_t.copy(), k_theta.copy()
    Gp = mindlin.shear_modulus(grasp.part_material.E, grasp.part_material.nu)
    for i in idx:
        fm = grasp.fingers[i].material
        Gf = mindlin.shear_modulus(fm.E, fm.nu)
        a0 = grasp.fingers[i].radius
        k_t[i] = flat_law.tangential_stiffness(a0, Gp, grasp.part_material.nu, Gf, fm.nu)
        k_theta[i] = flat_law.torsional_stiffness(a0, Gp, Gf)
    return k_t, k_theta


def analyze(grasp: Grasp, length: float | None = None, criterion: str = "tresca",
            safety_factor: float = 1.5) -> Analysis:
    """Stiffness matrix and diagnostics of a preloaded grasp (docs/theory.md §2–§10).

    Every contact needs an overlap or a force. Contacts whose relative curvature is positive
    definite are Hertz point contacts (Eq. 3–5); those singular along one direction (a cylinder
    on a flat) are line contacts (Eq. 6) of the finger's length, whose first-order stiffness
    includes the tilt resistance f' ℓ²/12 of the distributed load and whose Ψ uses the inverse
    of L_rel across the line only. The Hessian Ψ uses the imaginary finger Ã shrunk by the
    preload overlap (§3, §4). A contact with friction μ > 0 adds its no-slip tangential springs
    along the contact ellipse's axes, its torsional spring (``torsion``) and its tangential
    preload's term −Σ T0_ij D²u_ij (docs/theory.md §17, Eq. 17.4): the springs to
    K_first_order, the preload term to K_second_order; the residual includes T0 (17.6).

    Parameters
    ----------
    grasp : Grasp
        Its contacts with their overlaps (m) or forces (N).
    length : float, m, optional
        ℓ of the scaled K̄ (§8). Default: the part's radius of gyration when mass properties are
        given, else the RMS distance of the contacts from their centroid; k0 = mean E* · ℓ.
    criterion : {"tresca", "von-mises"}
        First-yield criterion of the stresses and force limits (§6b).
    safety_factor : float
        Divides the first-yield stress (§6b).

    Returns
    -------
    Analysis
        K (6, 6) and its parts, the scaled K̄, stability flags, natural frequencies (with mass
        properties), the second-order indicators and one ContactReport per contact.

    Raises
    ------
    InvalidGrasp
        A contact without overlap or force, a non-positive overlap, a line contact without its
        length, or an input out of range (non-finite stiffness); a line contact with friction,
        or a tangential_force on a frictionless contact.
    """
    m = grasp.m
    labels = [f"contact {i}" for i in range(m)]
    rho = grasp.points - grasp.origin
    grads = overlap_gradient(rho, grasp.normals)
    L_B = weingarten(grasp.part_curvatures, grasp.part_directions)
    L_A = np.stack([f.weingarten(n) for f, n in zip(grasp.fingers, grasp.normals, strict=True)])
    kinds, line_dirs, kr = _classify(grasp, L_A, L_B, labels)
    E_star = grasp.effective_moduli()
    yl = limits.YieldLimit.of(grasp.part_material, [f.material for f in grasp.fingers],
                              criterion, safety_factor)
    P = np.flatnonzero(kinds == "point")
    Q = np.flatnonzero(kinds == "line")
    Fl = np.flatnonzero(kinds == "flat")
    kappa_A = np.abs(np.linalg.eigvalsh(L_A)).max(axis=-1)
    with np.errstate(divide="ignore"):
        r_valid = valid_radius(1.0 / kr[:, 1], L_A, L_B)    # r_rel2 (point) or r_rel (line)

    delta = np.asarray(grasp.overlaps, dtype=float).copy()
    forces = np.asarray(grasp.forces, dtype=float)
    need = np.isnan(delta)
    if np.any(need & np.isnan(forces)):
        i = int(np.flatnonzero(need & np.isnan(forces))[0])
        raise InvalidGrasp(f"contact {i}: needs an 'overlap' or a 'force' (or choose a preload)")
    f, fp = np.zeros(m), np.zeros(m)
    p_max, a, b = np.zeros(m), np.zeros(m), np.zeros(m)
    ecc, r1, r2 = np.ones(m), np.full(m, np.inf), np.zeros(m)
    factor, depth, p0_lim = np.zeros((m, 2)), np.zeros((m, 2)), np.zeros((m, 2))
    f_stress, f_valid = np.zeros(m), np.zeros(m)
    line_info: list[dict | None] = [None] * m
    if len(P):
        law = hertz.point_contact(1.0 / kr[P, 0], 1.0 / kr[P, 1], E_star[P])
        nP = need[P]
        if np.any(nP):
            delta[P[nP]] = hertz.point_overlap(forces[P[nP]], law.c[nP])
        dP = np.maximum(delta[P], 0.0)
        f[P], fp[P], p_max[P] = law.force(dP), law.stiffness(dP), law.p_max(dP)
        a[P], b[P] = law.semi_axes(dP)
        ecc[P], r1[P], r2[P] = law.e, law.r_rel1, law.r_rel2
        pl = limits.point_limits(law, yl.take(P), r_valid[P])
        factor[P], depth[P], p0_lim[P] = pl.factor, pl.depth, pl.p0_limit
        f_stress[P], f_valid[P] = pl.force_stress, pl.force_validity
    if len(Q):
        info = [_line_data(grasp, i, line_dirs[i], L_A, L_B, labels) for i in Q]
        Lc = np.array([d["contact_length"] for d in info])
        dA = np.array([d["depth_finger"] for d in info])
        dB = np.array([d["depth_part"] for d in info])
        fm = [grasp.fingers[i].material for i in Q]
        args = (np.array([x.E for x in fm]), np.array([x.nu for x in fm]),
                grasp.part_material.E, grasp.part_material.nu, 1.0 / kr[Q, 1], dA, dB)
        nQ = need[Q]
        if np.any(nQ):
            sub = tuple(np.broadcast_to(x, len(Q))[nQ] for x in args)
            delta[Q[nQ]] = hertz.line_overlap(forces[Q[nQ]] / Lc[nQ], *sub)
        dQ = np.maximum(delta[Q], 0.0)
        load = hertz.line_force(dQ, *args)                    # N/m
        f[Q], fp[Q] = load * Lc, hertz.line_stiffness(dQ, *args) * Lc
        r2[Q] = 1.0 / kr[Q, 1]
        p_max[Q] = limits.line_max_pressure(load, r2[Q], E_star[Q])
        a[Q], b[Q] = 0.5 * Lc, limits.line_half_width(load, r2[Q], E_star[Q])
        ylQ = yl.take(Q)
        factor[Q], depth[Q] = ylQ.factors(np.zeros(len(Q)))
        p0_lim[Q] = ylQ.pressures(np.zeros(len(Q)))
        p_gov = np.where(np.all(np.isfinite(p0_lim[Q]), axis=1), p0_lim[Q].min(axis=1), np.nan)
        f_stress[Q] = limits.line_stress_limited_load(p_gov, r2[Q], E_star[Q]) * Lc
        F_crit, _ = hertz.line_overlap_limit(*args)
        f_valid[Q] = np.minimum(limits.line_validity_limited_load(r_valid[Q], r2[Q], E_star[Q]),
                                F_crit) * Lc
        for j, q in enumerate(Q):
            line_info[q] = info[j]
    k_rock, lift_m = np.zeros(m), np.full(m, np.nan)
    if len(Fl):
        a0 = np.array([grasp.fingers[i].radius for i in Fl])
        nF = need[Fl]
        if np.any(nF):
            delta[Fl[nF]] = flat_law.normal_overlap(forces[Fl[nF]], a0[nF], E_star[Fl[nF]])
        f[Fl] = flat_law.normal_force(delta[Fl], a0, E_star[Fl])
        fp[Fl] = flat_law.normal_stiffness(a0, E_star[Fl])
        k_rock[Fl] = flat_law.rocking_stiffness(a0, E_star[Fl])
        lift_m[Fl] = flat_law.liftoff_moment(f[Fl], a0)
        a[Fl], b[Fl], ecc[Fl], r1[Fl], r2[Fl] = a0, a0, 0.0, np.inf, np.inf
        p_max[Fl], p0_lim[Fl], f_stress[Fl] = _flat_stress(grasp, Fl, f[Fl], E_star[Fl], yl)
        factor[Fl], depth[Fl], f_valid[Fl] = np.nan, np.nan, np.inf
    if np.any(delta <= 0):
        i = int(np.flatnonzero(delta <= 0)[0])
        raise InvalidGrasp(f"contact {i}: overlap must be > 0 for a loaded contact, got "
                           f"{delta[i]:.6g} m")
    if np.any(delta * kappa_A >= 1):
        i = int(np.flatnonzero(delta * kappa_A >= 1)[0])
        raise InvalidGrasp(f"contact {i}: overlap {delta[i]:.6g} m is not smaller than the tip's "
                           f"radius of curvature {1 / kappa_A[i]:.6g} m")
    L_At = shrunk_weingarten(L_A, delta)
    L_inv = np.zeros((m, 3, 3))
    if len(P):
        _, L_inv[P], _, _ = relative_curvature(L_At[P], L_B[P], grasp.normals[P],
                                               [labels[i] for i in P])
    if len(Q):
        L_inv[Q] = tangent_pseudo_inverse(L_At[Q] + L_B[Q], grasp.normals[Q])
    psi = overlap_hessian(L_At, L_B, L_inv, grasp.normals, rho)
    if len(Fl):
        psi[Fl] = flat_overlap_hessian(grasp.normals[Fl], rho[Fl], delta[Fl])
    k_normal = _normal_springs(grasp, fp)
    K, K1, K2 = stiffness_matrix(k_normal, f, grads, psi)
    if len(Fl):                # the pads' rocking springs (§21, Eq. 21.13)
        rock = rocking_stiffness_matrix(k_rock, grasp.normals)
        K1, K = K1 + rock, K + rock
    for j, q in enumerate(Q):  # tilt resistance of the distributed line load: f' ∫ s² ds / ℓ
        h = np.concatenate([np.zeros(3), np.cross(line_dirs[q], grasp.normals[q])])
        tilt = fp[q] * Lc[j] ** 2 / 12.0 * np.outer(h, h)
        K1, K = K1 + tilt, K + tilt
    d_t = tangent_directions(L_A + L_B, grasp.normals, grasp.part_directions, kinds, line_dirs)
    k_t, k_theta, T0, f_ratio = _friction_terms(grasp, kinds, f, a, b, d_t)
    k_t, k_theta = _flat_friction_terms(grasp, Fl, k_t, k_theta)
    g_t = tangential_gradients(rho, d_t)
    if grasp.has_friction:     # §17: springs first order, −Σ T0 D²u second order
        _, Kf1, Kf2 = frictional_stiffness(k_t, T0, g_t, tangential_hessians(rho, d_t),
                                           k_theta, grasp.normals)
        K1, K2 = K1 + Kf1, K2 + Kf2
        K = K1 + K2
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(f))):
        raise InvalidGrasp(
            f"the stiffness is not finite: an input is out of range (largest force "
            f"{np.max(f):.3g} N, overlap {np.max(delta):.3g} m, lever arm "
            f"{np.max(np.linalg.norm(rho, axis=1)):.3g} m)")

    mp = grasp.mass_properties
    if length is None:
        length = characteristic_length(grasp.points, mp)
    k0 = float(np.mean(E_star)) * length
    Ks, K1s = scaled_stiffness(K, length, k0), scaled_stiffness(K1, length, k0)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(Ks)) and np.all(np.isfinite(K1s))):
        raise InvalidGrasp(f"the stiffness matrix is not finite (length ℓ = {length:.3g} m, "
                           f"k0 = {k0:.3g} N/m): an input is out of range for its unit (SI: m, "
                           "N, kg, kg·m²)")
    residual = equilibrium_residual(f, grads, T0, g_t) if grasp.has_friction \
        else equilibrium_residual(f, grads)
    res_rel = float(np.linalg.norm(scaled_wrench(residual, length))
                    / (np.sum(f) + np.sum(np.linalg.norm(grasp.tangential_forces, axis=1))))
    freqs = None
    if mp is not None:
        freqs = natural_frequencies_about_com(K, mp.mass, mp.center_of_mass - grasp.origin,
                                              mp.inertia)
    delta_bar = np.sum(f) / k0
    psi_bar = scaled_hessian(psi, length, delta_bar)
    psi_bar_norm = float(np.linalg.norm(psi_bar, ord=2, axis=(-2, -1)).max())
    _, psi_b = overlap_hessian_split(L_At, L_B, L_inv, grasp.normals, rho)
    psi_b[Fl] = psi[Fl]        # a flat pad's Ψ counted whole as what may destabilize
    k_b = scaled_stiffness(np.einsum("i,ijk->jk", f, psi_b), length, k0)

    # the contact must also be small against each body's own radii (docs/theory.md §6)
    kappa_body = np.maximum(kappa_A, np.abs(np.linalg.eigvalsh(L_B)).max(axis=-1))
    with np.errstate(invalid="ignore"):
        ratios = p_max[:, None] / p0_lim                           # NaN where yield unknown
    known = np.all(np.isfinite(p0_lim), axis=1)
    gov = np.argmin(np.where(np.isfinite(p0_lim), p0_lim, np.inf), axis=1)
    a_major = np.where(kinds == "line", b, a)      # the size that validity is about
    reports = []
    for i in range(m):
        n = grasp.normals[i]
        g = int(gov[i])
        a_over_r = float(a_major[i] / r_valid[i])
        f_lim = float(min(f_stress[i], f_valid[i])) if known[i] else float("nan")
        reports.append(ContactReport(
            overlap=float(delta[i]), force=float(f[i]), stiffness=float(k_normal[i]),
            gradient=grads[i], hessian=psi[i],
            r_rel=(float(r1[i]), float(r2[i])),
            eccentricity=float(ecc[i]), semi_axes=(float(a[i]), float(b[i])),
            p_max=float(p_max[i]),
            stress_ratio=float(ratios[i, g]) if known[i] else float("nan"),
            a_over_r_rel2=float(a_major[i] / r2[i]),
            a_over_r_body=float(a_major[i] * kappa_body[i]),
            hertz_valid=bool(a_over_r <= HERTZ_VALID_RATIO),
            contact_type="flat-flat" if kinds[i] == "flat" else contact_type(L_A[i], L_B[i], n),
            delta_L_finger=float(delta[i] * np.abs(np.linalg.eigvalsh(L_At[i])).max()),
            delta_L_part=float(delta[i] * np.abs(np.linalg.eigvalsh(L_B[i])).max()),
            law=str(kinds[i]), criterion=criterion, safety_factor=float(safety_factor),
            stress_ratios=(float(ratios[i, 0]), float(ratios[i, 1])),
            governing=limits.BODIES[g] if known[i] else None,
            stress_factor=float(factor[i, g]) if known[i] else float("nan"),
            depth_of_max=float(depth[i, g] * b[i]) if known[i] else float("nan"),
            force_limit=f_lim, force_limit_stress=float(f_stress[i]),
            force_limit_validity=float(f_valid[i]),
            limit=(("validity" if f_valid[i] < f_stress[i] else "stress") if known[i]
                   else None),
            a_over_r=a_over_r, valid=bool(a_over_r <= HERTZ_VALID_RATIO), line=line_info[i],
            friction=float(grasp.friction[i]), tangential_directions=d_t[i],
            tangential_stiffness=(float(k_t[i, 0]), float(k_t[i, 1])),
            torsional_stiffness=float(k_theta[i]) if k_theta[i] > 0 else None,
            tangential_force=np.array(grasp.tangential_forces[i]),
            friction_ratio=float(f_ratio[i]) if np.isfinite(f_ratio[i]) else None,
            role=str(grasp.role[i]), actuator_stiffness=float(grasp.actuator_stiffness[i]),
            locked=bool(grasp.locked[i]), contact_stiffness=float(fp[i]),
            rocking_stiffness=float(k_rock[i]) if kinds[i] == "flat" else None,
            liftoff_moment=float(lift_m[i]) if kinds[i] == "flat" else None,
        ))
    stable = bool(is_positive_definite(Ks))
    return Analysis(
        K=K, K_first_order=K1, K_second_order=K2, eigenvalues=np.linalg.eigvalsh(K),
        K_scaled=Ks, length=float(length), k0=k0,
        stable_first_order=bool(is_positive_definite(K1s)), stable=stable,
        equilibrium_residual=residual, equilibrium_relative=res_rel,
        natural_frequencies=freqs, scaled_lambda_min=float(np.linalg.eigvalsh(Ks)[0]),
        psi_bar_norm=psi_bar_norm, destabilizing_lambda=float(np.linalg.eigvalsh(k_b)[0]),
        contacts=tuple(reports),
        free_motions=() if stable else free_motions(Ks, float(length), grasp.origin))


def hessians_at(grasp: Grasp, delta):
    """The Hessians Ψ_i of the overlaps at given overlaps (docs/theory.md §3, §4, Prop. 4.1).

    For preload programs that iterate Ψ(δ): the imaginary finger is shrunk by ``delta``.

    Parameters
    ----------
    grasp : Grasp
    delta : (m,) float, m
        Overlaps of the contacts.

    Returns
    -------
    psi : (m, 6, 6) float
        Blocks in 1/m, 1 and m (translation first).
    """
    rho = grasp.points - grasp.origin
    L_B = weingarten(grasp.part_curvatures, grasp.part_directions)
    L_A = np.stack([f.weingarten(n) for f, n in zip(grasp.fingers, grasp.normals, strict=True)])
    delta = np.asarray(delta, dtype=float)
    L_At = shrunk_weingarten(L_A, delta)
    fl = grasp.flat
    L_inv = np.zeros_like(L_At)
    if np.any(~fl):
        _, L_inv[~fl], _, _ = relative_curvature(L_At[~fl], L_B[~fl], grasp.normals[~fl])
    psi = overlap_hessian(L_At, L_B, L_inv, grasp.normals, rho)
    if np.any(fl):             # a flat pad: the plane's Ψ at the pad's centre (§21, Eq. 21.12)
        psi[fl] = flat_overlap_hessian(grasp.normals[fl], rho[fl], delta[fl])
    return psi
