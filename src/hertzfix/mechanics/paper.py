"""The paper's planar examples (Lin, Burdick & Rimon, Sec. 6) and its Table 1 (docs/theory.md §9).

Three identical contacts 120° apart, normals concurrent at the origin (the part's reference point),
spherical fingers with the 3-D Hertz law, planar stiffness on (vx, vy, ω). All bodies of one
material: E* = E / (2 (1 − ν²)), k0 = E* ℓ with ℓ the vertex distance. Preload to the stress limit
τ_max = 0.31 p_max = γ σ_a; μ = (π p_max / (2 E*))². Then (docs/theory.md §8, §9)

    K̄ = k̄ { diag(I, 0) + diag(ξ_T I, ξ_R) },   k̄ = (3/2) f'(δ0)/k0 = 3 (β1/β2) sqrt(μ) r_rel/ℓ,
    δ0 = r_rel μ / β2²,   δ̄0 = 3 F / k0,   x = δ0/Δr,   A = r̄² x,

and with Cor. 4.2 (r_B = −r for the concave face, r_Ã = r − Δr − δ0, ρ = ρ̄ ℓ):

    ξ_T = (2/3) x/(1 + x),   ξ_R = (4/3) x/(1 + x) (r̄ + ρ̄)(r̄ + ρ̄ − (Δr + δ0)/ℓ).

Two variants (docs/theory.md §9):

- ``simplified=True`` — the paper's three simplifications, which reproduce every printed digit:
  r_rel1 = r/ε, r_rel2 = r; (r̄ + ρ̄)² in ξ_R; φ = arcsin(c/r) with c = sqrt(ab).
- ``simplified=False`` — exact geometry: relative radii from the real finger radius r − Δr
  (in plane 1/r_rel = 1/(r − Δr) − 1/r, out of plane 1/(r − Δr): the face is straight along the
  cylinder axis), K̄ assembled from Eq. 10 with the planar Hessian of Cor. 4.2
  (:func:`hertzfix.mechanics.stiffness.planar_overlap_hessian`), and φ = arcsin(a/r) with a the
  major semi-axis, as the paper's text defines it.

Every row also carries both φ_c = arcsin(c/r) and φ_a = arcsin(a/r).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hertzfix import contact as hertz
from hertzfix.errors import InvalidInput
from hertzfix.mechanics import stiffness

__all__ = [
    "TAU_MAX_OVER_P_MAX",
    "paper_pressure",
    "Setup",
    "PAPER_SETUP",
    "TABLE1_EPSILONS",
    "effective_modulus_same_material",
    "rho_bar_curved_triangle",
    "symmetric_contacts",
    "example62_row",
    "example62_matrices",
    "table1_rows",
    "example61",
]


@dataclass(frozen=True)
class Setup:
    """Material, preload and size of the paper's examples (Sec. 6).

    Attributes
    ----------
    E : float, Pa            Young's modulus of every body.
    nu : float, 1            Poisson's ratio.
    allowable_stress : float, Pa
    gamma : float, 1         Preload factor, τ_max = γ σ_a.
    r_bar : float, 1         Face radius over vertex distance, r/ℓ (Ex. 6.2).
    length : float, m        Vertex distance ℓ (the results are dimensionless; any ℓ > 0).
    """

    E: float = 207e9
    nu: float = 0.3
    allowable_stress: float = 140e6
    gamma: float = 0.6
    r_bar: float = 15.0
    length: float = 0.1


#: Steel, σ_a = 140 MPa, γ = 0.6, r̄ = 15 (Ex. 6.2).
PAPER_SETUP = Setup()
#: The ε = Δr/r of Table 1.
TABLE1_EPSILONS = (0.01, 0.02, 0.03, 0.04, 0.05)


def effective_modulus_same_material(E, nu):
    """E* = E / (2 (1 − ν²)) for two bodies of one material (docs/theory.md §6, §9).

    Parameters
    ----------
    E : float, Pa
    nu : float

    Returns
    -------
    float, Pa
    """
    return E / (2.0 * (1.0 - nu**2))


def rho_bar_curved_triangle(r_bar):
    """Lever arm ρ̄ = ρ/ℓ of Ex. 6.2: (sqrt(4 r̄² − 3) − 2 r̄ + 1)/2 (docs/theory.md §9).

    Distance from the centre to the middle of a concave circular face of radius r̄ through two
    vertices at unit distance, 120° apart.

    Parameters
    ----------
    r_bar : float or array, 1
        r̄ = r/ℓ ≥ sqrt(3)/2.

    Returns
    -------
    float or array, 1
    """
    return 0.5 * (np.sqrt(4.0 * r_bar**2 - 3.0) - 2.0 * r_bar + 1.0)


def symmetric_contacts(rho):
    """Three contacts 120° apart at distance ρ from the origin, normals into the part.

    Parameters
    ----------
    rho : float, m
        Distance of the contact points from the origin.

    Returns
    -------
    points : (3, 2) float, m     Lever arms ρ_vec (contact points).
    normals : (3, 2) float, 1    Unit normals into the part (towards the origin).
    """
    ang = np.pi / 2 + 2.0 * np.pi / 3.0 * np.arange(3)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return rho * u, -u


#: τ_max / p_max of the paper's stress rule (Sec. 6, after Johnson): the circular value for
#: ν ≈ 0.3. Only Table 1 uses it; the product's limit is first yield / SF (docs/theory.md §6b).
TAU_MAX_OVER_P_MAX = 0.31


def paper_pressure(allowable_stress, gamma):
    """Peak pressure of the paper's rule τ_max = 0.31 p_max = γ σ_a: p = γ σ_a / 0.31 (§6, §9).

    Mixes a shear stress with a tensile-type allowable and ignores b/a and ν — kept here only
    to reproduce Table 1.

    Parameters
    ----------
    allowable_stress : float, Pa
        σ_a (140 MPa for the paper's steel).
    gamma : float, 1
        Preload factor, 0 < γ ≤ 1.

    Returns
    -------
    p_max : float, Pa
    """
    if not allowable_stress > 0:
        raise InvalidInput(f"allowable stress must be > 0 Pa, got {allowable_stress!r}")
    if not 0 < gamma <= 1:
        raise InvalidInput(f"preload factor gamma must be in (0, 1], got {gamma!r}")
    return gamma * allowable_stress / TAU_MAX_OVER_P_MAX


def _preload(setup: Setup):
    E_star = effective_modulus_same_material(setup.E, setup.nu)
    p_max = float(paper_pressure(setup.allowable_stress, setup.gamma))
    mu = (np.pi * p_max / (2.0 * E_star)) ** 2
    return E_star, p_max, mu


def _relative_radii(eps, setup: Setup, simplified: bool):
    r = setup.r_bar * setup.length
    if simplified:
        return r / eps, r
    r_finger = r - eps * r
    in_plane = 1.0 / (1.0 / r_finger - 1.0 / r)
    out_of_plane = r_finger
    return max(in_plane, out_of_plane), min(in_plane, out_of_plane)


def example62_matrices(eps, setup: Setup = PAPER_SETUP):
    """K̄, K̄_first and K̄_second (3x3) of Ex. 6.2 with exact geometry (Eq. 10, Cor. 4.2).

    Parameters
    ----------
    eps : float, 1
        Δr / r.
    setup : Setup

    Returns
    -------
    dict with ``K_bar``, ``K_bar_first``, ``K_bar_second`` ((3, 3) float, 1), ``contact``
    (:class:`hertzfix.contact.PointContact`), ``delta0`` (m), ``force`` (N), ``stiffness`` (N/m).
    """
    ell = setup.length
    r = setup.r_bar * ell
    dr = eps * r
    E_star, p_max, _ = _preload(setup)
    r1, r2 = _relative_radii(eps, setup, simplified=False)
    pc = hertz.point_contact(r1, r2, E_star)
    d0 = float(pc.overlap_limit(p_max))
    F = float(pc.force(d0))
    kp = float(pc.stiffness(d0))
    rho_vec, n = symmetric_contacts(rho_bar_curved_triangle(setup.r_bar) * ell)
    grads = stiffness.planar_overlap_gradient(rho_vec, n)
    hess = stiffness.planar_overlap_hessian(np.full(3, r - dr - d0), np.full(3, -r), n, rho_vec)
    K, K1, K2 = stiffness.stiffness_matrix(np.full(3, kp), np.full(3, F), grads, hess)
    k0 = E_star * ell
    return {
        "K_bar": stiffness.scaled_stiffness(K, ell, k0),
        "K_bar_first": stiffness.scaled_stiffness(K1, ell, k0),
        "K_bar_second": stiffness.scaled_stiffness(K2, ell, k0),
        "contact": pc, "delta0": d0, "force": F, "stiffness": kp,
    }


def example62_row(eps, simplified: bool, setup: Setup = PAPER_SETUP) -> dict:
    """One row of Table 1 (docs/theory.md §9): ε, A, k̄, ξ_T, ξ_R, δ0/Δr, φ and diagnostics.

    Simplified: closed forms with the paper's three simplifications. Exact: k̄, ξ_T, ξ_R read off
    the assembled K̄ of :func:`example62_matrices`; ``*_closed`` entries hold the exact closed
    forms for comparison.

    Parameters
    ----------
    eps : float, 1
        ε = Δr/r.
    simplified : bool
    setup : Setup

    Returns
    -------
    dict
    """
    ell = setup.length
    r_bar = setup.r_bar
    r = r_bar * ell
    dr = eps * r
    rho_bar = float(rho_bar_curved_triangle(r_bar))
    E_star, p_max, mu = _preload(setup)
    r1, r2 = _relative_radii(eps, setup, simplified)
    pc = hertz.point_contact(r1, r2, E_star)
    b1, b2 = float(pc.beta1), float(pc.beta2)
    r_rel = float(pc.r_rel)
    d0 = float(pc.overlap_limit(p_max))
    x = d0 / dr
    k_bar = 3.0 * (b1 / b2) * np.sqrt(mu) * r_rel / ell
    xi_T = 2.0 / 3.0 * x / (1.0 + x)
    arm = (r_bar + rho_bar) if simplified else (r_bar + rho_bar - (dr + d0) / ell)
    xi_R = 4.0 / 3.0 * x / (1.0 + x) * (r_bar + rho_bar) * arm
    a, b = (float(v) for v in pc.semi_axes(d0))
    phi_c = np.degrees(np.arcsin(np.sqrt(a * b) / r))
    phi_a = np.degrees(np.arcsin(a / r))
    row = {
        "eps": eps, "A": r_bar**2 * x, "k_bar": k_bar, "xi_T": xi_T, "xi_R": xi_R,
        "delta0_over_dr": x, "phi_deg": phi_c if simplified else phi_a,
        "phi_c_deg": phi_c, "phi_a_deg": phi_a,
        "e": float(pc.e), "r_rel1_over_r": r1 / r, "r_rel2_over_r": r2 / r,
        "beta1": b1, "beta2": b2, "beta3": float(pc.beta3), "mu": mu, "rho_bar": rho_bar,
        "a_over_r_rel2": a / r2,
    }
    if not simplified:
        mats = example62_matrices(eps, setup)
        Kb, K1 = mats["K_bar"], mats["K_bar_first"]
        k_mat = K1[0, 0]
        row.update({"k_bar_closed": k_bar, "xi_T_closed": xi_T, "xi_R_closed": xi_R,
                    "k_bar": k_mat, "xi_T": Kb[0, 0] / k_mat - 1.0, "xi_R": Kb[2, 2] / k_mat})
    return row


def table1_rows(simplified: bool, epsilons=TABLE1_EPSILONS, setup: Setup = PAPER_SETUP):
    """Table 1 of the paper (docs/theory.md §9).

    Parameters
    ----------
    simplified : bool
    epsilons : sequence of float
    setup : Setup

    Returns
    -------
    list of dict
        :func:`example62_row` of each ε.
    """
    return [example62_row(float(eps), simplified, setup) for eps in epsilons]


def example61(r_bar, simplified: bool = False, setup: Setup = PAPER_SETUP) -> dict:
    """Ex. 6.1: equilateral prism with flat faces, spherical fingers of radius r = r̄ ℓ.

    e = 0, β = 1, δ0 = r μ, k̄ = 3 sqrt(μ) r̄, ξ_T = 0 and ξ_R = (4/3) μ r̄ (r̄ + ρ̄) (simplified,
    r_Ã ≈ r) or (4/3) μ r̄ (r̄ + ρ̄ − μ r̄) (exact, r_Ã = r − δ0), ρ̄ = 1/2 (apothem of the
    triangle with vertices at unit distance). The matrices use Cor. 4.2 with a flat face (r_B = ∞)
    and r_Ã = r − δ0, so they match the exact variant.

    Returns
    -------
    dict with ``k_bar``, ``xi_T``, ``xi_R``, ``xi_R_matrix``, ``K_bar``, ``K_bar_first``
    ((3, 3)), and the eigenvalues ``eig_first``, ``eig`` (ascending).
    """
    ell = setup.length
    r = r_bar * ell
    E_star, p_max, mu = _preload(setup)
    pc = hertz.point_contact(r, r, E_star)
    d0 = float(pc.overlap_limit(p_max))
    rho_bar = 0.5
    k_bar = 3.0 * np.sqrt(mu) * r_bar
    arm = r_bar + rho_bar if simplified else r_bar + rho_bar - d0 / ell
    xi_R = 4.0 / 3.0 * (d0 / ell) * arm
    rho_vec, n = symmetric_contacts(rho_bar * ell)
    grads = stiffness.planar_overlap_gradient(rho_vec, n)
    hess = stiffness.planar_overlap_hessian(np.full(3, r - d0), np.full(3, np.inf), n, rho_vec)
    K, K1, _ = stiffness.stiffness_matrix(np.full(3, float(pc.stiffness(d0))),
                                          np.full(3, float(pc.force(d0))), grads, hess)
    Kb = stiffness.scaled_stiffness(K, ell, E_star * ell)
    K1b = stiffness.scaled_stiffness(K1, ell, E_star * ell)
    return {"r_bar": r_bar, "mu": mu, "k_bar": k_bar, "xi_T": 0.0, "xi_R": xi_R,
            "k_bar_matrix": K1b[0, 0], "xi_T_matrix": Kb[0, 0] / K1b[0, 0] - 1.0,
            "xi_R_matrix": Kb[2, 2] / K1b[0, 0], "K_bar": Kb, "K_bar_first": K1b,
            "eig_first": np.linalg.eigvalsh(K1b), "eig": np.linalg.eigvalsh(Kb),
            "setup": asdict(setup)}
