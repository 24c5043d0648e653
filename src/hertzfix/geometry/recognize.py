"""Analytic surfaces recognized from the vertex positions of a CAD tessellation.

CAD exporters put tessellation vertices ON the true surface; the facets between them are chords
(their normals, especially of sliver triangles a few µm wide, do not represent the surface). So
surfaces are fitted to VERTEX POSITIONS and evaluated analytically: exact normals, principal
curvatures and directions wherever a plane, cylinder, cone, sphere or torus is recognized.

Every surface is stored as one parameter row (:data:`N_PARAMS` floats) so that a whole mesh's
surfaces evaluate in one vectorized call:

========  =====  ===============================================================================
surface   kind   parameters (axis point c, unit axis a; σ = +1 convex / outward, −1 concave)
========  =====  ===============================================================================
plane     0      c: a point; a: unit OUTWARD normal
cylinder  1      c, a; r0 radius; σ
cone      2      c, a; meridian ρ = r0 + s·t (t = (x − c)·a, ρ distance to the axis); σ
sphere    3      c centre; r0 radius; σ
torus     4      c, a; tube centre circle at (t0, ρ0) in the meridian half-plane, tube radius r0; σ
freeform  5      (no analytic form: a local fit of vertex positions is used, see regions.py)
========  =====  ===============================================================================

Row layout: [kind, cx, cy, cz, ax, ay, az, r0, s, t0, rho0, sigma]. Curvatures follow
docs/theory.md §3
(positive where the part is convex); normals here are OUTWARD (the mesh's), contacts flip them.
Arrays are rows: points (n, 3) m.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "SURFACES",
    "N_PARAMS",
    "fit_plane",
    "fit_sphere",
    "fit_cone",
    "fit_torus",
    "fit_surface",
    "surface_distance",
    "evaluate_surfaces",
]

#: Surface names by kind code (the ``Candidates.surface`` strings).
SURFACES = ("plane", "cylinder", "cone", "sphere", "torus", "freeform")
PLANE, CYLINDER, CONE, SPHERE, TORUS, FREEFORM = range(6)
N_PARAMS = 12
#: A cone whose slope |dρ/dt| is below this is a cylinder (1e-6: a radius change of 1 µm over 1 m).
_CYLINDER_SLOPE = 1e-6
#: Most vertices used in one fit (evenly subsampled above): 2000 points determine 7 parameters to
#: far below the residual tolerance, and keep one fit at about a millisecond.
_FIT_POINTS = 2000
#: Fewest points for a torus fit (7 parameters, the costliest fit): fewer are left freeform.
_TORUS_MIN_POINTS = 24


def _row(kind, c=(0.0, 0.0, 0.0), a=(0.0, 0.0, 1.0), r0=0.0, s=0.0, t0=0.0, rho0=0.0, sigma=1.0):
    return np.array([kind, *c, *a, r0, s, t0, rho0, sigma], dtype=float)


def _subsample(x: np.ndarray) -> np.ndarray:
    if len(x) <= _FIT_POINTS:
        return x
    return x[np.linspace(0, len(x) - 1, _FIT_POINTS).astype(np.int64)]


def _cross3(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~30x more on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (b may be (1, 3)); np.cross's axis handling
    costs more than the arithmetic on the small arrays of the fits."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _perp_frame(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) completing the unit axis a (3,) to an orthonormal frame."""
    helper = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
    u = _cross3(a, helper)
    u /= math.sqrt(u @ u)
    return u, _cross3(a, u)


def fit_plane(x: np.ndarray) -> np.ndarray:
    """Least-squares plane through points x (k, 3) m (SVD of the centred points).

    Returns a parameter row (see the module docstring) with an arbitrary normal sign; the caller
    orients it (:func:`orient`).
    """
    c = x.mean(axis=0)
    _, _, vt = np.linalg.svd(_subsample(x) - c, full_matrices=False)
    return _row(PLANE, c, vt[-1])


def fit_sphere(x: np.ndarray) -> np.ndarray:
    """Algebraic sphere fit |x|² = 2 c·x + k (linear least squares) to points x (k, 3) m."""
    y = _subsample(x)
    m = y.mean(axis=0)
    z = y - m                                  # centred for conditioning
    A = np.column_stack([2.0 * z, np.ones(len(z))])
    sol = np.linalg.lstsq(A, np.einsum("ij,ij->i", z, z), rcond=None)[0]
    c = sol[:3]
    r2 = sol[3] + c @ c
    return _row(SPHERE, c + m, r0=float(np.sqrt(max(r2, 0.0))))


def _cone_given_axis(y: np.ndarray, a: np.ndarray, cone: bool) -> np.ndarray:
    """Cylinder (cone=False) or cone with axis direction a: linear fit of the cross-section circles
    |x⊥ − c|² = (r0 + s t)² in the coordinates (x⊥, t) along and across a."""
    u, v = _perp_frame(a)
    m = y.mean(axis=0)
    z = y - m
    p = np.column_stack([z @ u, z @ v])
    t = z @ a
    rhs = np.einsum("ij,ij->i", p, p)
    cols = [2.0 * p, np.ones(len(p))]
    if cone:
        cols += [t, t * t]
    sol = np.linalg.lstsq(np.column_stack(cols), rhs, rcond=None)[0]
    c2 = sol[:2]                               # the axis (identifiable even when the points
    if cone:                                   # lie on two cross-sections only)
        rho = np.linalg.norm(p - c2, axis=1)
        line = np.linalg.lstsq(np.column_stack([np.ones(len(t)), t]), rho, rcond=None)[0]
        r0, s = float(line[0]), float(line[1])
    else:
        s, r0 = 0.0, float(np.sqrt(max(sol[2] + c2 @ c2, 0.0)))
    centre = m + c2[0] * u + c2[1] * v
    if cone and abs(s) > _CYLINDER_SLOPE:
        return _row(CONE, centre, a, r0=r0, s=s)
    return _row(CYLINDER, centre, a, r0=r0)


def _cone_distance(y: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Distances (k,) of points y (k, 3) to a cylinder or cone row (cheap, for the fits)."""
    d = y - row[1:4]
    t = d @ row[4:7]
    rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - t * t, 0.0))
    s = row[8] if row[0] == CONE else 0.0
    return np.abs(rho - row[7] - s * t) / np.sqrt(1.0 + s * s)


def fit_cone(x: np.ndarray, face_normals: np.ndarray, face_areas: np.ndarray,
             tolerance: float = 0.0, polish: bool = True) -> list[np.ndarray]:
    """Cylinder and cone hypotheses for points x (k, 3) m, seeded by the facet normals.

    Facet normals (area-weighted: slivers have tiny area, so their noisy normals hardly count) of
    a cylinder are ⟂ its axis: the axis is the least eigenvector of Σ A n nᵀ. Those of a cone
    make a constant angle with the axis: the least eigenvector of the CENTRED covariance. Each
    axis is then used in a linear fit of the cross-section circles to the vertex positions and,
    unless that already fits within ``tolerance``, polished by Levenberg–Marquardt on the axis
    direction (scipy ``least_squares``; the rest stays the linear fit's).

    Returns
    -------
    list of parameter rows (cylinder from the first seed, cone from the second).
    """
    from scipy.optimize import least_squares

    y = _subsample(x)
    w = face_areas / max(face_areas.sum(), 1e-300)
    out = []
    raw = (face_normals * w[:, None]).T @ face_normals
    mean = w @ face_normals
    cen = raw - np.outer(mean, mean)
    for cov, cone in ((raw, False), (cen, True)):
        a = np.linalg.eigh(cov)[1][:, 0]
        row = _cone_given_axis(y, a, cone)
        err = float(_cone_distance(y, row).max()) if np.all(np.isfinite(row)) else np.inf
        # polish only what is near a fit: 100x the tolerance covers an axis seed ~1e-3 rad
        # off (noisy sliver normals) on a 50 mm long cylinder; anything worse is another kind
        # of surface
        if polish and len(y) >= 8 and tolerance < err <= 100.0 * max(tolerance, 1e-300):
            u0, v0 = _perp_frame(a)
            z = y[np.linspace(0, len(y) - 1, min(len(y), 200)).astype(np.int64)]

            def resid(q, cone=cone, a0=a, u0=u0, v0=v0, z=z):
                ax = a0 + q[0] * u0 + q[1] * v0
                return _cone_distance(z, _cone_given_axis(z, ax / np.linalg.norm(ax), cone))

            sol = least_squares(resid, np.zeros(2), method="lm", max_nfev=24, xtol=1e-12)
            ax = a + sol.x[0] * u0 + sol.x[1] * v0
            row = _cone_given_axis(y, ax / np.linalg.norm(ax), cone)
        out.append(row)
    return out


def fit_torus(x: np.ndarray, face_normals: np.ndarray, face_areas: np.ndarray) -> np.ndarray:
    """Torus (or sphere-like surface of revolution) fit to points x (k, 3) m.

    Every normal line of a surface of revolution meets its axis: with the axis (p, a),
    (x_i − p)·(a × n_i) = 0, linear in p for a given a. The axis direction is chosen among the
    facet-normal eigenvectors and a coarse set of directions by that residual, then the meridian
    circle (t0, ρ0, r) is fitted in the (t, ρ) half-plane, and all is polished by Gauss–Newton on
    the distances to the torus.
    """
    from scipy.optimize import least_squares

    y = x[np.linspace(0, len(x) - 1, min(len(x), _FIT_POINTS // 4)).astype(np.int64)]
    w = face_areas / max(face_areas.sum(), 1e-300)
    raw = (face_normals * w[:, None]).T @ face_normals
    mean = w @ face_normals
    dirs = [*np.linalg.eigh(raw)[1].T, *np.linalg.eigh(raw - np.outer(mean, mean))[1].T]
    golden = np.pi * (3.0 - np.sqrt(5.0))
    i = np.arange(30)
    zc = 1.0 - (i + 0.5) / 30.0
    rc = np.sqrt(1.0 - zc * zc)
    dirs += list(np.column_stack([rc * np.cos(golden * i), rc * np.sin(golden * i), zc]))
    best_err, row = math.inf, None
    for a in dirs:
        trial = _torus_given_axis(y, np.asarray(a) / np.linalg.norm(a))
        err = float(np.sqrt(np.mean(_torus_distance(y, trial) ** 2)))
        if row is None or err < best_err:
            best_err, row = err, trial
    assert row is not None
    q0 = np.concatenate([row[1:7], row[7:8], row[9:11]])

    def unpack(q):
        a = q[3:6] / np.linalg.norm(q[3:6])
        return _row(TORUS, q[0:3], a, r0=abs(q[6]), t0=q[7], rho0=q[8])

    z = y[np.linspace(0, len(y) - 1, min(len(y), 200)).astype(np.int64)]

    if len(y) >= 10:
        try:
            # the signed distance and its Jacobian in closed form (_torus_fit_residual): a
            # finite-difference Jacobian took 10 distance evaluations a step, ~0.06 s a fit,
            # the costliest step of preparing a part with fillets
            sol = least_squares(_torus_fit_residual, q0, jac=_torus_fit_jacobian, method="lm",
                                max_nfev=40, args=(z,))
            row = unpack(sol.x)
        except ValueError:
            pass
    # canonical: t0 = 0 (move c along the axis)
    c, a = row[1:4], row[4:7]
    row[1:4] = c + row[9] * a
    row[9] = 0.0
    return row


def _torus_fit_parts(q, z):
    """The pieces of the torus fit's residual at parameters q (9,) = (centre c (3), axis
    direction, unnormalized (3), minor radius r (its absolute value), t0, ρ0) for points z
    (k, 3): the unit axis a, d = z − c, t = d·a, ρ = |d − t a|, h = |(t − t0, ρ − ρ0)|."""
    n = float(np.linalg.norm(q[3:6]))
    a = q[3:6] / n
    d = z - q[0:3]
    t = d @ a
    rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - t * t, 0.0))
    h = np.hypot(t - q[7], rho - q[8])
    return n, a, d, t, rho, h


def _torus_fit_residual(q, z):
    """Signed distances (k,) of points z (k, 3) to the torus of parameters q (see
    _torus_fit_parts): h − |r| (their squares are _torus_distance's)."""
    return _torus_fit_parts(q, z)[5] - abs(q[6])


def _torus_fit_jacobian(q, z):
    """∂(_torus_fit_residual)/∂q, (k, 9): with e_t = (t − t0)/h and e_ρ = (ρ − ρ0)/h, the
    unit vector from the meridian circle's centre to the point, ∂t/∂c = −a,
    ∂ρ/∂c = −(d − t a)/ρ, ∂t/∂q_a = (d − t a)/|q_a|, ∂ρ/∂q_a = −(t/ρ) ∂t/∂q_a."""
    n, a, d, t, rho, h = _torus_fit_parts(q, z)
    tiny = 1e-300
    h = np.maximum(h, tiny)
    et, er = (t - q[7]) / h, (rho - q[8]) / h
    perp = d - t[:, None] * a
    inv_rho = 1.0 / np.maximum(rho, tiny)
    J = np.empty((len(z), 9))
    J[:, 0:3] = -et[:, None] * a - (er * inv_rho)[:, None] * perp
    J[:, 3:6] = ((et - er * t * inv_rho) / n)[:, None] * perp
    J[:, 6] = -1.0 if q[6] >= 0 else 1.0
    J[:, 7] = -et
    J[:, 8] = -er
    return J


def _torus_distance(y: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Distances (k,) of points y (k, 3) to a torus row (cheap, for the fits)."""
    d = y - row[1:4]
    t = d @ row[4:7]
    rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - t * t, 0.0))
    return np.abs(np.hypot(t - row[9], rho - row[10]) - row[7])


def _torus_given_axis(y: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Torus with axis direction a: axis point from the normals of a circle fit in the
    (t, ρ) half-plane after an axis-point fit of the cross-sections' centres."""
    u, v = _perp_frame(a)
    m = y.mean(axis=0)
    z = y - m
    # axis point: points at the same t are on circles about the axis; fit a cylinder-like
    # centre by least squares of |x⊥ − c|² = R(t)² with R² quadratic in t (a generic revolution)
    p = np.column_stack([z @ u, z @ v])
    t = z @ a
    A = np.column_stack([2.0 * p, np.ones(len(p)), t, t * t, t ** 3, t ** 4])
    sol = np.linalg.lstsq(A, np.einsum("ij,ij->i", p, p), rcond=None)[0]
    c2 = sol[:2]
    centre = m + c2[0] * u + c2[1] * v
    rho = np.linalg.norm(p - c2, axis=1)
    # meridian circle in (t, rho): algebraic circle fit
    B = np.column_stack([2.0 * t, 2.0 * rho, np.ones(len(t))])
    s2 = np.linalg.lstsq(B, t * t + rho * rho, rcond=None)[0]
    t0, rho0 = s2[0], s2[1]
    r = np.sqrt(max(s2[2] + t0 * t0 + rho0 * rho0, 0.0))
    return _row(TORUS, centre, a, r0=r, t0=t0, rho0=rho0)


def fit_surface(x: np.ndarray, face_normals: np.ndarray, face_areas: np.ndarray,
                tolerance: float, kinds=(PLANE, SPHERE, CYLINDER, CONE, TORUS),
                centroids: np.ndarray | None = None, polish: bool = True):
    """The analytic surface that passes through every point within ``tolerance``.

    A plane is tried first and wins if it fits. Otherwise sphere, cylinder and cone are fitted
    and, among those that fit the positions, the one whose normals agree best with the facets
    (area-weighted mean angle at the facet centroids) wins: the two rims of a cylinder also lie
    on a sphere, but the sphere's normals tilt away from the strips'. The torus (the costliest
    fit) is tried only when none of them fits.

    Parameters
    ----------
    x : (k, 3) float, m             vertex positions of a region.
    face_normals : (f, 3) float     its facets' outward unit normals (seeds and orientation).
    face_areas : (f,) float, m²
    tolerance : float, m
    centroids : (f, 3) float, m, optional   facet centroids (for the normal test and the
                                    orientation; without them the first fitting kind wins).
    polish : bool                   refine near-fitting cylinder/cone axes by least squares.

    Returns
    -------
    row : (N_PARAMS,) float or None     oriented outward (σ, plane normal) when centroids are
                                        given.
    residual : float, m                 largest distance of the points to it (inf if None).
    """
    zero = np.zeros(len(x), dtype=np.int64)

    def ok(row):
        if not np.all(np.isfinite(row)) or (row[0] != PLANE and not row[7] > 0):
            return None
        res = float(surface_distance(row[None], x, zero).max())
        return res if res <= tolerance else None

    if PLANE in kinds:
        row = fit_plane(x)
        res = ok(row)
        if res is not None:
            return (orient(row, centroids, face_normals, face_areas) if centroids is not None
                    else row), res
    rows: list[np.ndarray] = []
    if SPHERE in kinds and len(x) >= 7:
        rows.append(fit_sphere(x))
    if (CYLINDER in kinds or CONE in kinds) and len(x) >= 8:
        rows += [r for r in fit_cone(x, face_normals, face_areas, tolerance, polish)
                 if int(r[0]) in kinds]
    passing: list[tuple[np.ndarray, float]] = [(r, res) for r in rows
                                               if (res := ok(r)) is not None]
    if not passing and TORUS in kinds and len(x) >= _TORUS_MIN_POINTS:
        row = fit_torus(x, face_normals, face_areas)
        res = ok(row)
        if res is not None:
            passing = [(row, res)]
    if not passing:
        return None, float("inf")
    if centroids is None:
        return passing[0]
    best: tuple[float, np.ndarray, float] | None = None
    if len(centroids) > _FIT_POINTS:     # the normal test on evenly spread facets
        pick = np.linspace(0, len(centroids) - 1, _FIT_POINTS).astype(np.int64)
        centroids, face_normals, face_areas = centroids[pick], face_normals[pick], face_areas[pick]
    for row, res in passing:
        row = orient(row, centroids, face_normals, face_areas)
        n = evaluate_surfaces(row[None], centroids, np.zeros(len(centroids), np.int64),
                              projection_only=True)[1]
        cos = np.clip(np.einsum("ij,ij->i", n, face_normals), -1.0, 1.0)
        dev = float(np.sum(face_areas * np.arccos(cos)) / max(face_areas.sum(), 1e-300))
        if best is None or dev < best[0] - 1e-9:
            best = (dev, row, res)
    assert best is not None
    return best[1], best[2]


def orient(row: np.ndarray, centroids: np.ndarray, face_normals: np.ndarray,
           face_areas: np.ndarray) -> np.ndarray:
    """Set σ (or the plane's normal sign) so that the surface normal agrees with the facets'."""
    row = row.copy()
    if len(centroids) > _FIT_POINTS:     # a sign decided by thousands of facets is decided
        pick = np.linspace(0, len(centroids) - 1, _FIT_POINTS).astype(np.int64)
        centroids, face_normals, face_areas = centroids[pick], face_normals[pick], face_areas[pick]
    zero = np.zeros(len(centroids), dtype=np.int64)
    n = evaluate_surfaces(row[None], centroids, zero, projection_only=True)[1]
    agree = float(np.sum(face_areas * np.einsum("ij,ij->i", n, face_normals)))
    if agree < 0:
        if row[0] == PLANE:
            row[4:7] *= -1.0
        else:
            row[11] *= -1.0
    return row


def _meridian(params, x):
    """(c, a, t, e, rho) of points x (n, 3) against rows params (n, N_PARAMS)."""
    c, a = params[:, 1:4], params[:, 4:7]
    d = x - c
    t = np.einsum("ij,ij->i", d, a)
    radial = d - t[:, None] * a
    rho = np.linalg.norm(radial, axis=1)
    # on the axis itself the radial direction is undefined: any ⟂ direction will do
    fallback = _cross_rows(a, np.where((np.abs(a[:, :1]) < 0.9), [[1.0, 0, 0]], [[0, 1.0, 0]]))
    safe = rho > 1e-300
    e = np.where(safe[:, None], radial / np.where(safe, rho, 1.0)[:, None], fallback)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return c, a, t, e, rho


def surface_distance(params: np.ndarray, x: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Distance (n,) m from points x (n, 3) to the surfaces params[index] (freeform: nan)."""
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    params = np.asarray(params, dtype=float)
    if len(params) == 1:              # one surface (the fits): its closed-form distance
        return _row_distance(params[0], x)
    proj = evaluate_surfaces(params, x, index, projection_only=True)[0]
    return np.linalg.norm(x - proj, axis=1)


def _row_distance(row: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distance (n,) m from points x (n, 3) to the one surface ``row``: the same distance as
    the projection of :func:`evaluate_surfaces`, in closed form per kind (the fits evaluate
    every vertex of a region several times)."""
    kind = int(row[0])
    if kind == PLANE:
        return np.abs((x - row[1:4]) @ row[4:7])
    if kind in (CYLINDER, CONE):
        return _cone_distance(x, row)
    if kind == TORUS:
        return _torus_distance(x, row)
    if kind == SPHERE:
        return np.abs(np.linalg.norm(x - row[1:4], axis=1) - row[7])
    return np.full(len(x), np.nan)


def evaluate_surfaces(params: np.ndarray, x: np.ndarray, index: np.ndarray,
                      projection_only: bool = False):
    """Project points onto analytic surfaces and evaluate them there (docs/theory.md §3).

    Parameters
    ----------
    params : (R, N_PARAMS) float     surface rows (module docstring).
    x : (n, 3) float, m              points near their surface.
    index : (n,) int                 row of params for each point.

    Returns
    -------
    proj : (n, 3) float, m           the closest point on the surface.
    normal : (n, 3) float, 1         unit OUTWARD normal there.
    k1, k2 : (n,) float, 1/m         principal curvatures, k1 >= k2, + where convex (§3).
    d1, d2 : (n, 3) float, 1         unit principal directions (⟂ normal, ⟂ each other).
    Freeform rows give nan everywhere. With ``projection_only`` only (proj, normal) are
    computed (the curvatures and directions come back as None).
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    P = np.asarray(params, dtype=float)[np.asarray(index, dtype=np.int64)]
    n = len(x)
    kind = P[:, 0].astype(np.int64)
    sigma = P[:, 11]
    c, a, t, e, rho = _meridian(P, x)
    proj = np.full((n, 3), np.nan)
    normal = np.full((n, 3), np.nan)
    kpar = np.zeros(n)                      # curvature along the parallel (circumferential)
    kmer = np.zeros(n)                      # curvature along the meridian
    circ = _cross_rows(a, e)                # parallel direction

    m = kind == PLANE
    if m.any():
        nn = P[m, 4:7]
        proj[m] = x[m] - np.einsum("ij,ij->i", x[m] - c[m], nn)[:, None] * nn
        normal[m] = nn
    m = (kind == CYLINDER) | (kind == CONE)
    if m.any():
        r0, s = P[m, 7], np.where(kind[m] == CONE, P[m, 8], 0.0)
        h = np.sqrt(1.0 + s * s)
        # meridian line ρ = r0 + s t: direction (1, s)/h, normal (−s, 1)/h (away from the axis)
        tm, rm = t[m], rho[m]
        along = (tm + s * (rm - r0)) / h
        tp = along / h
        rp = r0 + s * tp
        proj[m] = c[m] + tp[:, None] * a[m] + rp[:, None] * e[m]
        nt, nr = -s / h, 1.0 / h
        normal[m] = sigma[m, None] * (nt[:, None] * a[m] + nr[:, None] * e[m])
        kpar[m] = sigma[m] * nr / np.maximum(rp, 1e-300)
    m = kind == TORUS
    if m.any():
        r0, t0, rho0 = P[m, 7], P[m, 9], P[m, 10]
        wt, wr = t[m] - t0, rho[m] - rho0
        wl = np.hypot(wt, wr)
        wl = np.where(wl > 1e-300, wl, 1.0)
        wt, wr = wt / wl, wr / wl
        tp, rp = t0 + r0 * wt, rho0 + r0 * wr
        proj[m] = c[m] + tp[:, None] * a[m] + rp[:, None] * e[m]
        normal[m] = sigma[m, None] * (wt[:, None] * a[m] + wr[:, None] * e[m])
        kmer[m] = sigma[m] / r0
        kpar[m] = sigma[m] * wr / np.where(np.abs(rp) > 1e-300, rp, 1e-300)
    m = kind == SPHERE
    if m.any():
        d = x[m] - c[m]
        dl = np.linalg.norm(d, axis=1)
        u = d / np.where(dl > 1e-300, dl, 1.0)[:, None]
        proj[m] = c[m] + P[m, 7, None] * u
        normal[m] = sigma[m, None] * u
        kpar[m] = kmer[m] = sigma[m] / P[m, 7]
        helper = np.where((np.abs(u[:, :1]) < 0.9), [[1.0, 0, 0]], [[0, 1.0, 0]])
        cc = _cross_rows(u, helper)
        circ[m] = cc / np.linalg.norm(cc, axis=1, keepdims=True)

    if projection_only:
        return proj, normal, None, None, None, None
    # principal directions: the parallel, and the meridian = normal × parallel
    mer = _cross_rows(normal, circ)
    plane = kind == PLANE
    if plane.any():
        nn = normal[plane]
        helper = np.where((np.abs(nn[:, :1]) < 0.9), [[1.0, 0, 0]], [[0, 1.0, 0]])
        t1 = _cross_rows(nn, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        circ[plane], mer[plane] = t1, _cross_rows(nn, t1)
    first = kpar >= kmer
    k1 = np.where(first, kpar, kmer)
    k2 = np.where(first, kmer, kpar)
    d1 = np.where(first[:, None], circ, mer)
    d2 = np.where(first[:, None], mer, circ)
    ff = kind == FREEFORM
    for arr in (k1, k2):
        arr[ff] = np.nan
    for arr in (d1, d2):
        arr[ff] = np.nan
    return proj, normal, k1, k2, d1, d2
