"""The Ferrari–Canny ε grasp metric (docs/theory.md §20).

ε is the radius of the largest ball centred at the origin of wrench space inside the convex hull
of the contacts' primitive wrenches (Ferrari & Canny 1992, the L1 metric: the total normal force
Σ N_i ≤ 1): every load wrench of size ≤ ε can be resisted with a total normal force of at most
1 N, and some load of size ε + 0 cannot. Each contact's friction cone with unit normal force is
linearized by a regular polygon of ``edges`` edges inscribed in its circle (so ε is a lower bound
of the exact cones' ε, within the factor cos(π/edges), Eq. 20.4). Wrenches are scaled as
(f, τ/ℓ), both in N, with τ about the grasp origin: ε is in N per N of total normal force. The
convex hull is qhull's (scipy.spatial.ConvexHull). A flat pad adds its spin and rocking
moments (to edge lift-off) per unit normal force as further primitive wrenches (docs/theory.md
§21, Eq. 21.19). SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hertzfix.errors import InvalidInput

__all__ = ["Epsilon", "cone_edges", "primitive_wrenches", "epsilon", "grasp_epsilon",
           "RANK_REL", "CLOSURE_REL"]

#: Singular values of the primitive wrench matrix below RANK_REL times the largest count as zero
#: (the wrenches then span fewer than 6 dimensions: no force closure). Primitive wrenches are
#: O(1) sums of O(1) terms, exact to ~1e-16; 1e-9 leaves margin for lever arms given to ~1e-12 m
#: relative and still flags a configuration that is degenerate to 9 digits.
RANK_REL = 1e-9

#: The origin is strictly inside the hull (force closure) when the nearest facet is farther than
#: CLOSURE_REL times the largest primitive wrench: qhull's facet offsets are exact to ~1e-15 of
#: the points' size, so a facet through the origin reads as |offset| ≲ 1e-14; 1e-10 decides.
CLOSURE_REL = 1e-10


@dataclass(frozen=True, eq=False)   # arrays inside: == is identity, never raises
class Epsilon:
    """The Ferrari–Canny ε of a grasp (docs/theory.md §20).

    eps : float, N per N of total normal force
        Radius of the largest origin-centred ball in the hull of the primitive wrenches (f, τ/ℓ);
        0 when the grasp is not force closure.
    force_closure : bool
        The origin is strictly inside the hull (every load can be resisted).
    weakest_direction : (6,) float, unit, (force, torque/ℓ)
        The load wrench direction resisted worst: the contacts' wrenches reach only ε along its
        opposite (the nearest facet's outward normal). Without force closure a load along it
        cannot be resisted at all (with fewer than 6 dimensions spanned the sign is arbitrary).
    facets : int
        Distinct facets of the hull (0 when it was not built: the wrenches span < 6 dimensions).
    length : float, m
        ℓ, the torque scale.
    edges : int
        Edges of each linearized friction cone.
    rank : int
        Dimension spanned by the primitive wrenches (6 unless degenerate).
    primitives : int
        Number of primitive wrenches.
    reason : str
        Why ε = 0 ("" with force closure).
    """

    eps: float
    force_closure: bool
    weakest_direction: np.ndarray
    facets: int
    length: float
    edges: int
    rank: int
    primitives: int
    reason: str = ""


def _rows(x, name, shape_tail, m=None):
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or (m is not None
                                                                     and len(a) != m):
        want = ("m",) + shape_tail if m is None else (m,) + shape_tail
        raise InvalidInput(f"epsilon: {name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"epsilon: {name} must be finite, got {a.tolist()}")
    return a


def _first_tangents(normals, tangent):
    """Unit t1 ⟂ n per contact: ``tangent`` projected on the tangent plane, or (default) the
    coordinate axis least aligned with n projected."""
    if tangent is None:
        axes = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    else:
        axes = tangent
    t1 = axes - np.einsum("ij,ij->i", axes, normals)[:, None] * normals
    norm = np.linalg.norm(t1, axis=1)
    bad = np.flatnonzero(norm < 1e-6 * np.maximum(np.linalg.norm(axes, axis=1), 1e-300))
    if len(bad):
        raise InvalidInput(f"epsilon: tangent of contact {bad[0]} must not be parallel to its "
                           f"normal, got {axes[bad[0]].tolist()}")
    return t1 / norm[:, None]


def cone_edges(normals, mu, edges=8, tangent=None):
    """The edges of the linearized friction cones with unit normal force (docs/theory.md Eq.
    20.1): f_ik = n_i + μ_i (cos φ_k t_i1 + sin φ_k t_i2), φ_k = 2πk/edges, t_i2 = n_i × t_i1
    (the polygon inscribed in the cone's circle, its first vertex along t_i1). A frictionless
    contact (μ_i = 0) gives its normal only.

    Parameters
    ----------
    normals : (m, 3) float
        Unit contact normals, into the part (the direction of the normal force on it).
    mu : (m,) float, 1
        Coulomb coefficients, ≥ 0.
    edges : int
        Edges per cone, ≥ 3.
    tangent : (m, 3) float, optional
        The first tangent direction t_i1 of each contact (projected on its tangent plane).

    Returns
    -------
    forces : (P, 3) float, N
        The primitive contact forces on the part (unit normal component).
    contact : (P,) int
        The contact of each.
    """
    n = _rows(normals, "normals", (3,))
    m = len(n)
    norms = np.linalg.norm(n, axis=1)
    if m == 0 or np.any(np.abs(norms - 1) > 1e-6):
        raise InvalidInput("epsilon: normals must be unit 3-vectors (at least one contact), got "
                           f"norms {norms.tolist()}")
    mu = _rows(mu, "mu", (), m)
    if np.any(mu < 0):
        raise InvalidInput(f"epsilon: mu must be >= 0, got {mu.tolist()}")
    if not isinstance(edges, (int, np.integer)) or isinstance(edges, bool) or edges < 3:
        raise InvalidInput(f"epsilon: edges must be an integer >= 3, got {edges!r}")
    t1 = _first_tangents(n, None if tangent is None else _rows(tangent, "tangent", (3,), m))
    t2 = np.cross(n, t1)
    phi = 2 * np.pi * np.arange(edges) / edges
    ring = (np.cos(phi)[None, :, None] * t1[:, None, :]
            + np.sin(phi)[None, :, None] * t2[:, None, :])            # (m, edges, 3)
    cones = n[:, None, :] + mu[:, None, None] * ring
    forces, contact = [], []
    for i in range(m):
        f = cones[i] if mu[i] > 0 else n[i:i + 1]
        forces.append(f)
        contact.append(np.full(len(f), i))
    return np.concatenate(forces), np.concatenate(contact)


def primitive_wrenches(points, normals, mu, origin, length, edges=8, tangent=None,
                       torsion_limit=None, rocking_limit=None):
    """The primitive wrenches (f, τ/ℓ) of the contacts (docs/theory.md Eq. 20.2): each cone
    edge f_ik at x_i gives (f_ik, (r_i × f_ik)/ℓ), r_i = x_i − o; a soft finger with torsion
    limit γ_i > 0 adds (n_i, (r_i × n_i ± γ_i n_i)/ℓ), its normal force with the largest spin
    moment about the normal per unit normal force; a flat pad with rocking limit ρ_i > 0 adds
    (n_i, (r_i × n_i + ρ_i (cos φ_k t_i1 + sin φ_k t_i2))/ℓ), k < edges, its normal force with
    the largest rocking moment before edge lift-off (the polygon inscribed in the disc
    |M| ≤ ρ_i of the tangent plane, Eq. 21.19).

    Parameters
    ----------
    points : (m, 3) float, m
    normals : (m, 3) float
        Unit, into the part.
    mu : (m,) float, 1
    origin : (3,) float, m
        The torque reference point o.
    length : float, m
        ℓ, the torque scale (> 0).
    edges : int
        Edges per friction cone.
    tangent : (m, 3) float, optional
        First tangent of each cone's polygon.
    torsion_limit : (m,) float, m, optional
        γ_i: the spin moment capacity per unit normal force (N·m per N), 0 for no torsion.
    rocking_limit : (m,) float, m, optional
        ρ_i: a flat pad's rocking moment capacity per unit normal force (N·m per N, a0/3 until
        edge lift-off, Eq. 21.6), 0 for a point contact.

    Returns
    -------
    (P, 6) float, N
        Rows (f, τ/ℓ) per unit normal force.
    """
    forces, contact = cone_edges(normals, mu, edges, tangent)
    n = np.asarray(normals, dtype=float)
    m = len(n)
    x = _rows(points, "points", (3,), m)
    o = _rows(np.asarray(origin, dtype=float)[None, :] if np.ndim(origin) == 1 else origin,
              "origin", (3,), 1)[0]
    if not (np.isfinite(length) and length > 0):
        raise InvalidInput(f"epsilon: length must be a finite number > 0 (m), got {length!r}")
    r = x - o
    W = np.hstack([forces, np.cross(r[contact], forces) / length])
    if torsion_limit is not None:
        g = _rows(torsion_limit, "torsion_limit", (), m)
        if np.any(g < 0):
            raise InvalidInput(f"epsilon: torsion_limit must be >= 0 (m), got {g.tolist()}")
        T = np.flatnonzero(g > 0)
        if len(T):
            base = np.cross(r[T], n[T])
            spin = (g[T, None] * n[T])
            extra = np.concatenate([np.hstack([n[T], (base + spin) / length]),
                                    np.hstack([n[T], (base - spin) / length])])
            W = np.vstack([W, extra])
    if rocking_limit is not None:
        rho = _rows(rocking_limit, "rocking_limit", (), m)
        if np.any(rho < 0):
            raise InvalidInput(f"epsilon: rocking_limit must be >= 0 (m), got {rho.tolist()}")
        P = np.flatnonzero(rho > 0)
        if len(P):
            t1 = _first_tangents(n, None if tangent is None else
                                 _rows(tangent, "tangent", (3,), m))[P]
            t2 = np.cross(n[P], t1)
            phi = 2 * np.pi * np.arange(edges) / edges
            disc = rho[P, None, None] * (np.cos(phi)[None, :, None] * t1[:, None, :]
                                         + np.sin(phi)[None, :, None] * t2[:, None, :])
            tau = np.cross(r[P], n[P])[:, None, :] + disc                  # (p, edges, 3)
            f = np.broadcast_to(n[P][:, None, :], tau.shape)
            W = np.vstack([W, np.concatenate([f, tau / length], axis=2).reshape(-1, 6)])
    return W


def _hull_epsilon(W):
    """ε, the facet normal u of the nearest facet (outward), the facet count and the reason, of
    conv(W ∪ {0}) (Eq. 20.3): equal to conv(W) when the origin is strictly inside it, and with
    a facet through the origin (ε = 0) otherwise, so that the hull is full-dimensional as soon
    as W spans 6 dimensions."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(np.vstack([W, np.zeros(W.shape[1])]))
    except QhullError as exc:        # rank checked first: only a near-degenerate set gets here
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "QhullError"
        return 0.0, None, 0, f"the hull of the contact wrenches is degenerate (qhull: {first})"
    eq = hull.equations                       # rows (u, c): u·w + c <= 0 inside, |u| = 1
    dist = -eq[:, -1]
    k = int(np.argmin(dist))
    facets = len(np.unique(np.round(eq, 9), axis=0))
    scale = float(np.max(np.linalg.norm(W, axis=1)))
    if dist[k] > CLOSURE_REL * scale:
        return float(dist[k]), eq[k, :-1], facets, ""
    return 0.0, eq[k, :-1], facets, (
        "not force closure: the origin is not strictly inside the hull of the contact "
        "wrenches, so no contact forces resist a load along the weakest direction")


def epsilon(points, normals, mu, origin, length, edges=8, tangent=None,
            torsion_limit=None, rocking_limit=None) -> Epsilon:
    """The Ferrari–Canny ε of contacts (docs/theory.md §20, Eq. 20.3): the radius of the largest
    ball centred at the origin inside the convex hull of the primitive wrenches (f, τ/ℓ) of
    :func:`primitive_wrenches` (friction cones with unit normal force linearized with ``edges``
    edges; the L1 metric, Σ N_i ≤ 1).

    Parameters
    ----------
    points : (m, 3) float, m
    normals : (m, 3) float
        Unit, into the part.
    mu : (m,) float, 1
        Coulomb coefficients (0: a frictionless contact, its normal wrench only).
    origin : (3,) float, m
        Torque reference point.
    length : float, m
        ℓ: torques are divided by it.
    edges : int
        Edges per friction cone (≥ 3).
    tangent : (m, 3) float, optional
        First tangent of each polygon (default: the coordinate axis least aligned with n).
    torsion_limit : (m,) float, m, optional
        Soft-finger spin moment per unit normal force (0: none).
    rocking_limit : (m,) float, m, optional
        A flat pad's rocking moment per unit normal force (0: none; Eq. 21.19).

    Returns
    -------
    Epsilon
        ε in N per N of total normal force (0 without force closure, with the reason), the
        weakest load direction, the hull's facet count.
    """
    W = primitive_wrenches(points, normals, mu, origin, length, edges, tangent, torsion_limit,
                           rocking_limit)
    common: dict = {"length": float(length), "edges": int(edges), "primitives": len(W)}
    _, s, Vt = np.linalg.svd(W, full_matrices=True)
    rank = int(np.sum(s > RANK_REL * s[0])) if len(s) else 0
    if rank < 6:
        v = Vt[-1]
        v = v * np.sign(v[np.argmax(np.abs(v))])
        return Epsilon(0.0, False, v, 0, rank=rank, reason=(
            f"not force closure: the {len(W)} contact wrenches span only {rank} of 6 "
            "dimensions, so no contact forces resist a load along the weakest direction"),
            **common)
    eps, u, facets, reason = _hull_epsilon(W)
    if u is None:
        return Epsilon(0.0, False, Vt[-1], 0, rank=rank, reason=reason, **common)
    return Epsilon(eps, not reason, -u, facets, rank=rank, reason=reason, **common)


def grasp_epsilon(grasp, analysis, edges=8) -> Epsilon:
    """ε of an analysed grasp (docs/theory.md §20): its contacts' points, normals and μ about the
    grasp origin, torques over the analysis' ℓ, each polygon's first edge along the contact
    ellipse's major axis (``tangential_directions[0]``), and for contacts with torsion the spin
    limit per unit normal force γ = (3π/16) μ √(ab) at the preload's semi-axes (Eq. 16.5). A
    line contact (§7) counts as its two ends, x ± (L/2) d: any non-negative pressure along the
    line has a wrench in their hull (Eq. 20.5). A flat pad (§21) of face radius a0 has the spin
    limit γ = (π/4) μ a0 (Eq. 21.11, with μ > 0) and the rocking limit a0/3 until its rim
    lifts off (Eq. 21.6), both per unit normal force (Eq. 21.19).

    Parameters
    ----------
    grasp : Grasp
    analysis : Analysis
        :func:`hertzfix.mechanics.grasp.analyze` of it.
    edges : int
        Edges per friction cone.

    Returns
    -------
    Epsilon
    """
    from hertzfix.contact.mindlin import spin_limit

    mu = np.asarray(grasp.friction, dtype=float)
    tangent = np.array([c.tangential_directions[0] for c in analysis.contacts])
    gamma, rock = np.zeros(grasp.m), np.zeros(grasp.m)
    flat = np.asarray(grasp.flat, dtype=bool)
    T = np.flatnonzero(np.asarray(grasp.torsion, dtype=bool) & ~flat & (mu > 0))
    if len(T):
        ab = np.array([analysis.contacts[i].semi_axes for i in T])
        gamma[T] = spin_limit(mu[T], np.ones(len(T)), ab[:, 0], ab[:, 1])
    if np.any(flat):
        from hertzfix.contact.flat import liftoff_moment
        from hertzfix.contact.flat import spin_limit as pad_spin_limit

        P = np.flatnonzero(flat)
        a0 = np.array([grasp.fingers[i].radius for i in P], dtype=float)
        gamma[P] = pad_spin_limit(mu[P], np.ones(len(P)), a0)
        rock[P] = liftoff_moment(np.ones(len(P)), a0)
    points, normals = np.asarray(grasp.points, float), np.asarray(grasp.normals, float)
    rows = []          # a line contact: its two ends (any pressure along it: their hull)
    for i, c in enumerate(analysis.contacts):
        if c.law == "line" and c.line is not None:
            half = 0.5 * float(c.line["contact_length"]) * tangent[i]
            rows += [(points[i] - half, i), (points[i] + half, i)]
        else:
            rows.append((points[i], i))
    idx = np.array([i for _, i in rows])
    return epsilon(np.array([x for x, _ in rows]), normals[idx], mu[idx], grasp.origin,
                   analysis.length, edges, tangent[idx], gamma[idx],
                   rock[idx] if np.any(rock > 0) else None)
