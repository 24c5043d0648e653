"""Sub-surface stress under a Hertz contact and first yield of each body (docs/theory.md §6b).

Under the elliptical Hertz pressure p = p0 sqrt(1 − x²/a² − y²/b²) (semi-axes a ≥ b along x, y)
the stresses on the axis x = y = 0 are principal (the shear components vanish by symmetry). Their
largest principal shear τ1 = (σ_max − σ_min)/2 (Tresca) and von Mises stress σ_vM, maximized over
the depth z, are c(b/a, ν) p0. This module computes them by quadrature of the Boussinesq point-load
field over the ellipse (:func:`elliptic_axis_stresses`), checks them against the closed forms of
the circular contact (:func:`circular_axis_stresses`) and of the line contact
(:func:`line_axis_stresses`, the limit b/a → 0), tabulates c and the depth of the maximum once
(``data/subsurface_table.json``, written by :func:`make_table` via
``benchmarks/make_subsurface_table.py``) and interpolates the table (:func:`stress_factor`).

A body yields first where its own criterion is reached with its own ν and yield strength σY:
Tresca 2 c_T p0 = σY, von Mises c_M p0 = σY (:func:`first_yield_pressure`). Stresses are
compression-negative; p0, σ in Pa; depths in units of the minor semi-axis b.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import numpy as np
from scipy.interpolate import CubicSpline, RegularGridInterpolator

from hertzfix.errors import InvalidInput

__all__ = [
    "CRITERIA",
    "circular_axis_stresses",
    "line_axis_stresses",
    "elliptic_axis_stresses",
    "tresca_stress",
    "von_mises_stress",
    "equivalent_stress",
    "max_over_depth",
    "make_table",
    "load_table",
    "stress_factor",
    "yield_factor",
    "first_yield_pressure",
    "stress_ratio",
]

#: Yield criteria: "tresca" (largest principal shear, the default) and "von-mises".
CRITERIA = ("tresca", "von-mises")

#: The tabulated range of Poisson's ratio (materials outside it have no tabulated limit).
NU_RANGE = (0.0, 0.5)

# Quadrature: Gauss–Legendre panels in φ (r = R(α) sin φ, which absorbs the square root of the
# pressure at the rim) with breakpoints at r = z × these multipliers, so the peak of the kernel
# (width ~ z) is resolved whatever R/z (up to 4096, i.e. b/a down to ~1e-3 at z = 0.25 b).
_R_MULTIPLIERS = np.array([0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0,
                           512.0, 1024.0, 2048.0, 4096.0])
_GL_NODES = 12
_N_ANGLE = 96


def _check_nu(nu):
    nu = np.asarray(nu, dtype=float)
    if np.any((nu < NU_RANGE[0]) | (nu > NU_RANGE[1])) or not np.all(np.isfinite(nu)):
        raise InvalidInput(f"Poisson's ratio must be in [{NU_RANGE[0]}, {NU_RANGE[1]}] for the "
                           f"sub-surface stress table, got {nu!r}")
    return nu


def circular_axis_stresses(zeta, nu):
    """Principal stresses on the axis under a circular Hertz pressure (docs/theory.md §6b).

    σz = −p0 / (1 + ζ²),  σr = σθ = p0 [−(1 + ν)(1 − ζ atan(1/ζ)) + 1 / (2 (1 + ζ²))],
    ζ = z / a (docs/theory.md §6b; Johnson, Contact Mechanics, ch. 3–4).

    Parameters
    ----------
    zeta : (n,) float, 1
        Depth over the contact radius, z / a > 0.
    nu : float, 1

    Returns
    -------
    stresses : (n, 3) float, in units of p0
        (σr, σθ, σz), compression negative.
    """
    z = np.asarray(zeta, dtype=float)
    sz = -1.0 / (1.0 + z * z)
    sr = -(1.0 + nu) * (1.0 - z * np.arctan2(1.0, z)) + 0.5 / (1.0 + z * z)
    return np.stack([sr, sr, sz], axis=-1)


def line_axis_stresses(zeta, nu):
    """Principal stresses on the axis under a Hertz line contact, plane strain (§6b, §7).

    σx = −p0 [(1 + 2ζ²)/sqrt(1 + ζ²) − 2ζ],  σz = −p0 / sqrt(1 + ζ²),  σy = ν (σx + σz),
    ζ = z / b with b the half-width (McEwen 1949; Johnson, Contact Mechanics, ch. 4).
    The limit b/a → 0 of the elliptical contact.

    Parameters
    ----------
    zeta : (n,) float, 1
        Depth over the half-width, z / b ≥ 0.
    nu : float, 1

    Returns
    -------
    stresses : (n, 3) float, in units of p0
        (σx across the line, σy along it, σz), compression negative.
    """
    z = np.asarray(zeta, dtype=float)
    s = np.sqrt(1.0 + z * z)
    sx = -((1.0 + 2.0 * z * z) / s - 2.0 * z)
    sz = -1.0 / s
    return np.stack([sx, nu * (sx + sz), sz], axis=-1)


def _axis_parts(ratio, zeta):
    """(σx, σy) = part0 + ν part1 and σz on the axis, in units of p0, by quadrature.

    Boussinesq's point load P at the origin (Johnson, Contact Mechanics, ch. 3), field point
    (X, Y, z), r² = X² + Y², ρ² = r² + z², with (1 − z/ρ)/r² = 1/(ρ(ρ + z)) (no cancellation):

        σx = P/(2π) [(1 − 2ν)((X² − Y²)/(r² ρ(ρ + z)) + z Y²/(r² ρ³)) − 3 z X²/ρ⁵]
        σz = −3 P z³ / (2π ρ⁵)        (σy: X and Y swapped)

    integrated over the ellipse in polar coordinates (r, α) about the axis, r = R(α) sin φ,
    R(α) = (cos²α/a² + sin²α/b²)^(−1/2), α = atan((b/a) tan ψ) with ψ uniform (midpoint rule on
    the even, periodic integrand) up to α_c = atan(4 b/a), Gauss–Legendre beyond; Gauss–Legendre
    panels in φ.
    """
    zeta = np.atleast_1d(np.asarray(zeta, dtype=float))
    b, a = 1.0, 1.0 / ratio                        # lengths in units of b
    # angles near the major axis, where R(α) falls from a to ~b within α ~ b/a: the eccentric
    # anomaly ψ (tan α = (b/a) tan ψ), midpoint rule; beyond α_c = atan(4 b/a): Gauss–Legendre
    psi_c = np.arctan(4.0)
    psi = (np.arange(_N_ANGLE) + 0.5) * (psi_c / _N_ANGLE)
    alpha1 = np.arctan2(b * np.sin(psi), a * np.cos(psi))
    dalpha1 = (a * b) / (a * a * np.cos(psi) ** 2 + b * b * np.sin(psi) ** 2) * (psi_c / _N_ANGLE)
    alpha_c = np.arctan(4.0 * ratio)
    xg, wg = np.polynomial.legendre.leggauss(_N_ANGLE)
    half_c = 0.5 * (0.5 * np.pi - alpha_c)
    alpha = np.concatenate([alpha1, alpha_c + half_c * (1.0 + xg)])
    dalpha = np.concatenate([dalpha1, half_c * wg])
    R = 1.0 / np.sqrt(np.cos(alpha) ** 2 / a**2 + np.sin(alpha) ** 2 / b**2)
    cx, cy = np.cos(alpha) ** 2, np.sin(alpha) ** 2
    x_gl, w_gl = np.polynomial.legendre.leggauss(_GL_NODES)
    out = np.zeros((len(zeta), 5))
    for k, z in enumerate(zeta):
        # panel breakpoints in φ, per angle: (N_angle, P + 1); empty panels have zero width
        s = np.clip(z * _R_MULTIPLIERS[None, :] / R[:, None], 0.0, 1.0)
        s = np.concatenate([s, np.ones((len(R), 1))], axis=1)
        phi_b = np.arcsin(s)
        lo, hi = phi_b[:, :-1], phi_b[:, 1:]
        half = 0.5 * (hi - lo)
        phi = (lo + half)[..., None] + half[..., None] * x_gl           # (A, P, G)
        w = half[..., None] * w_gl
        sphi, cphi = np.sin(phi), np.cos(phi)
        Rr = R[:, None, None]
        r = Rr * sphi
        # p dA = p0 sqrt(1 − r²/R²) r dr dα = p0 R² sin φ cos² φ dφ dα
        weight = (Rr**2 * sphi * cphi**2 * w) * dalpha[:, None, None] * 4.0 / (2.0 * np.pi)
        rho = np.sqrt(r * r + z * z)
        u = 1.0 / (rho * (rho + z))
        c_x, c_y = cx[:, None, None], cy[:, None, None]
        t1 = z / rho**3
        t3 = 3.0 * z * r * r / rho**5
        # σx = (1 − 2ν) A_x − B_x  ->  part0 = A_x − B_x, part1 = −2 A_x
        Ax = u * (c_x - c_y) + t1 * c_y
        Ay = u * (c_y - c_x) + t1 * c_x
        Bx, By = t3 * c_x, t3 * c_y
        sz = -3.0 * z**3 / rho**5
        out[k] = [np.sum(weight * (Ax - Bx)), np.sum(weight * (-2.0 * Ax)),
                  np.sum(weight * (Ay - By)), np.sum(weight * (-2.0 * Ay)), np.sum(weight * sz)]
    return out


def elliptic_axis_stresses(ratio, zeta, nu):
    """Principal stresses on the axis under an elliptical Hertz pressure, by quadrature (§6b).

    Parameters
    ----------
    ratio : float, 1
        b / a in (0, 1] (a along x, b along y).
    zeta : (n,) float, 1
        Depth over the minor semi-axis, z / b > 0.
    nu : float, 1

    Returns
    -------
    stresses : (n, 3) float, in units of p0
        (σx, σy, σz), compression negative.
    """
    if not 0.0 < ratio <= 1.0:
        raise InvalidInput(f"b/a must be in (0, 1], got {ratio!r}")
    p = _axis_parts(ratio, zeta)
    return np.stack([p[:, 0] + nu * p[:, 1], p[:, 2] + nu * p[:, 3], p[:, 4]], axis=-1)


def tresca_stress(stresses):
    """Largest principal shear τ1 = (σ_max − σ_min)/2 (docs/theory.md §6b).

    Parameters
    ----------
    stresses : (..., 3) float
        Principal stresses (any unit).

    Returns
    -------
    (...) float, the same unit
    """
    s = np.asarray(stresses, dtype=float)
    return 0.5 * (s.max(axis=-1) - s.min(axis=-1))


def von_mises_stress(stresses):
    """σ_vM = sqrt(((σ1 − σ2)² + (σ2 − σ3)² + (σ3 − σ1)²)/2) (docs/theory.md §6b).

    Parameters
    ----------
    stresses : (..., 3) float
        Principal stresses (any unit).

    Returns
    -------
    (...) float, the same unit
    """
    s = np.asarray(stresses, dtype=float)
    d = s - np.roll(s, 1, axis=-1)
    return np.sqrt(0.5 * np.sum(d * d, axis=-1))


def equivalent_stress(stresses, criterion):
    """τ1 ("tresca") or σ_vM ("von-mises") of principal stresses (docs/theory.md §6b).

    Parameters
    ----------
    stresses : (..., 3) float
    criterion : {"tresca", "von-mises"}

    Returns
    -------
    (...) float, the unit of ``stresses``
    """
    if criterion == "tresca":
        return tresca_stress(stresses)
    if criterion == "von-mises":
        return von_mises_stress(stresses)
    raise InvalidInput(f"criterion must be 'tresca' or 'von-mises', got {criterion!r}")


def _maximize(func, lo=0.05, hi=3.0, n=120):
    """Maximum of a smooth one-peaked function of ζ: a grid, then a bounded scalar search."""
    # scipy.optimize (~1 s): only the exact maximization (building or checking the table) needs
    # it; `hertzfix analyze` reads the table, and its start-up should not pay for this import
    from scipy.optimize import minimize_scalar

    grid = np.linspace(lo, hi, n)
    vals = func(grid)
    i = int(np.argmax(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, n - 1)]
    res = minimize_scalar(lambda z: -float(func(np.array([z]))[0]), bounds=(a, b),
                          method="bounded", options={"xatol": 1e-7})
    return -float(res.fun), float(res.x)


def max_over_depth(ratio, nu, criterion="tresca"):
    """c(b/a, ν) and the depth of the maximum on the axis (docs/theory.md §6b).

    Parameters
    ----------
    ratio : float
        b/a in [0, 1]; 0 is the line contact (:func:`line_axis_stresses`), 1 uses the circular
        closed form, anything between the quadrature.
    nu : float
        Poisson's ratio of the body.
    criterion : {"tresca", "von-mises"}

    Returns
    -------
    c : float, 1
        max_z τ1 / p0 (Tresca) or max_z σ_vM / p0 (von Mises).
    depth : float, 1
        z / b where the maximum is.
    """
    if ratio == 0.0:
        def field(z):
            return line_axis_stresses(z, nu)
    elif ratio == 1.0:
        def field(z):
            return circular_axis_stresses(z, nu)
    else:
        def field(z):
            return elliptic_axis_stresses(ratio, z, nu)
    return _maximize(lambda z: equivalent_stress(field(z), criterion))


#: The grid of the table: b/a (denser towards the line limit) and ν.
TABLE_RATIOS = tuple(float(x) for x in np.concatenate([
    [0.0, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08],
    np.round(np.arange(0.1, 1.0001, 0.05), 4)]))
TABLE_NUS = tuple(float(x) for x in np.round(np.arange(0.0, 0.50001, 0.025), 4))


def make_table(ratios=TABLE_RATIOS, nus=TABLE_NUS):
    """The factor table: c and depth for every (b/a, ν) and criterion (docs/theory.md §6b).

    The quadrature is affine in ν, so it runs once per b/a on a depth grid; the maximum over
    depth is then found per ν on a cubic spline of the stress components (smooth in ζ).

    Parameters
    ----------
    ratios : sequence of float
        b/a nodes in [0, 1].
    nus : sequence of float
        Poisson's ratio nodes.

    Returns
    -------
    dict
        JSON-ready ``hertzfix.subsurface/1`` table (data/subsurface_table.json).
    """
    zg = np.linspace(0.05, 3.0, 119)
    out = {"format": "hertzfix.subsurface/1", "ratios": list(ratios), "nus": list(nus),
           "depth_unit": "minor semi-axis b", "source": "hertzfix.contact.subsurface.make_table"}
    for crit in CRITERIA:
        out[crit] = {"factor": [], "depth": []}
    for ratio in ratios:
        if 0.0 < ratio < 1.0:
            parts = _axis_parts(ratio, zg)
            spline = CubicSpline(zg, parts, axis=0)
        rows = {crit: ([], []) for crit in CRITERIA}
        for nu in nus:
            if ratio in (0.0, 1.0):
                for crit in CRITERIA:
                    c, d = max_over_depth(ratio, nu, crit)
                    rows[crit][0].append(c), rows[crit][1].append(d)
                continue

            def field(z, nu=nu, spline=spline):
                p = spline(z)
                return np.stack([p[:, 0] + nu * p[:, 1], p[:, 2] + nu * p[:, 3], p[:, 4]],
                                axis=-1)
            for crit in CRITERIA:
                c, d = _maximize(lambda z, crit=crit: equivalent_stress(field(z), crit))
                rows[crit][0].append(c), rows[crit][1].append(d)
        for crit in CRITERIA:
            out[crit]["factor"].append(rows[crit][0])
            out[crit]["depth"].append(rows[crit][1])
    return out


@lru_cache(maxsize=1)
def load_table():
    """The packaged table as interpolators {criterion: (factor, depth)} over (b/a, ν)."""
    text = (resources.files("hertzfix.contact").joinpath("data/subsurface_table.json")
            .read_text("utf-8"))
    data = json.loads(text)
    grid = (np.array(data["ratios"]), np.array(data["nus"]))
    out = {}
    for crit in CRITERIA:
        out[crit] = tuple(RegularGridInterpolator(grid, np.array(data[crit][key]),
                                                  method="cubic")
                          for key in ("factor", "depth"))
    return out


def stress_factor(ratio, nu, criterion="tresca", depth=True):
    """Interpolated c(b/a, ν) and depth z/b of the maximum (docs/theory.md §6b).

    Parameters
    ----------
    ratio : (n,) float, 1
        b / a in [0, 1]; 0 for a line contact.
    nu : (n,) float, 1
        Poisson's ratio of the body, in [0, 0.5].
    criterion : "tresca" | "von-mises"
    depth : bool
        Also interpolate the depth (else None is returned for it).

    Returns
    -------
    c : (n,) float, 1
        max τ1 / p0 (Tresca) or max σ_vM / p0 (von Mises).
    depth : (n,) float, 1
        Depth of the maximum over b.
    """
    if criterion not in CRITERIA:
        raise InvalidInput(f"criterion must be 'tresca' or 'von-mises', got {criterion!r}")
    r = np.asarray(ratio, dtype=float)
    if np.any((r < 0) | (r > 1)) or not np.all(np.isfinite(r)):
        raise InvalidInput(f"b/a must be in [0, 1], got {ratio!r}")
    nu = _check_nu(nu)
    r, nu = np.broadcast_arrays(r, nu)
    pts = np.stack([r.ravel(), nu.ravel()], axis=-1)
    fac, dep = load_table()[criterion]
    return fac(pts).reshape(r.shape), (dep(pts).reshape(r.shape) if depth else None)


def yield_factor(c, criterion):
    """k with first yield at k p0 = σY: 2 c (Tresca, τ1 = σY/2) or c (von Mises) (§6b).

    Parameters
    ----------
    c : float or array, 1
        From :func:`max_over_depth`.
    criterion : {"tresca", "von-mises"}

    Returns
    -------
    k : float or array, 1
    """
    return 2.0 * np.asarray(c, dtype=float) if criterion == "tresca" else np.asarray(c, float)


def first_yield_pressure(yield_strength, c, criterion="tresca", safety_factor=1.0):
    """Largest peak pressure p0 of a body: σY / (k SF), k from :func:`yield_factor` (§6b).

    Parameters
    ----------
    yield_strength : (n,) float, Pa
        σY of the body (NaN: unknown, gives NaN).
    c : (n,) float, 1
        From :func:`stress_factor` for the body's ν and the contact's b/a.
    criterion : "tresca" | "von-mises"
    safety_factor : float, 1
        SF ≥ 1 is usual; must be > 0.

    Returns
    -------
    p0 : (n,) float, Pa
    """
    if not safety_factor > 0:
        raise InvalidInput(f"safety factor must be > 0, got {safety_factor!r}")
    return np.asarray(yield_strength, dtype=float) / (yield_factor(c, criterion) * safety_factor)


def stress_ratio(p0, yield_strength, c, criterion="tresca", safety_factor=1.0):
    """p0 over the body's :func:`first_yield_pressure`: 1 at first yield / SF (§6b).

    Parameters
    ----------
    p0 : float or array, Pa
        Peak contact pressure.
    yield_strength : float or array, Pa
        σY (NaN: unknown, gives NaN).
    c : float or array, 1
    criterion : {"tresca", "von-mises"}
    safety_factor : float

    Returns
    -------
    float or array, 1
    """
    return np.asarray(p0, dtype=float) / first_yield_pressure(yield_strength, c, criterion,
                                                              safety_factor)
