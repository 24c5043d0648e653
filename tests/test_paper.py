"""Table 1 and Ex. 6.1 of Lin, Burdick & Rimon (Sec. 6), via :mod:`hertzfix.mechanics.paper`
(docs/theory.md §9)."""

from __future__ import annotations

import importlib.util
import io
import json
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from hertzfix.mechanics import paper, stiffness

# Table 1 as printed in the paper (and in docs/theory.md §9): ε, A, k̄, ξ_T, ξ_R, δ0/Δr, φ (degrees)
PRINTED = [
    (0.01, "1.091", "1.422", "0.0032", "1.541", "0.0048", "1.2"),
    (0.02, "0.492", "1.039", "0.0015", "0.696", "0.0022", "0.9"),
    (0.03, "0.306", "0.865", "0.0009", "0.434", "0.0014", "0.8"),
    (0.04, "0.218", "0.759", "0.0006", "0.309", "0.0010", "0.8"),
    (0.05, "0.167", "0.686", "0.0005", "0.237", "0.0007", "0.7"),
]
KEYS = ["A", "k_bar", "xi_T", "xi_R", "delta0_over_dr", "phi_deg"]
ROOT = Path(__file__).resolve().parents[1]


def test_simplified_variant_reproduces_every_printed_digit():
    rows = paper.table1_rows(simplified=True)
    assert [r["eps"] for r in rows] == [p[0] for p in PRINTED]
    for row, printed in zip(rows, PRINTED, strict=True):
        for key, text in zip(KEYS, printed[1:], strict=True):
            decimals = len(text.split(".")[1])
            # exact string equality: the value rounded as the paper rounds it
            assert f"{row[key]:.{decimals}f}" == text, (row["eps"], key, row[key])


def test_simplified_rows_are_not_borderline():
    # how close do the values sit to a rounding boundary (half a unit of the last printed
    # digit)? The closest is δ0/Δr at ε = 0.01, 0.0048488 vs 0.00485 (1.2% of a unit, 2.5e-4
    # relative): reproducing it needs the exact Eq. 2 (the 2/3 rule flips it). 1% keeps the
    # check meaningful: a regression larger than ~1e-4 relative in β2 would trip it
    for row, printed in zip(paper.table1_rows(simplified=True), PRINTED, strict=True):
        for key, text in zip(KEYS, printed[1:], strict=True):
            unit = 10.0 ** -len(text.split(".")[1])
            frac = (row[key] / unit) % 1.0
            assert abs(frac - 0.5) > 0.01, (row["eps"], key, row[key])


def test_exact_variant_differs_by_one_to_ten_percent():
    simp = paper.table1_rows(simplified=True)
    exact = paper.table1_rows(simplified=False)
    for s, x in zip(simp, exact, strict=True):
        eps = s["eps"]
        # the real finger radius r − Δr scales r_rel by (1 − ε) and leaves r_rel1/r_rel2 = 1/ε, e
        # and β unchanged, so k̄, δ0, A and c = sqrt(ab) scale by exactly (1 − ε): rounding only
        for key in ("k_bar", "A", "delta0_over_dr"):
            assert x[key] / s[key] == pytest.approx(1 - eps, rel=1e-12), key
        sin_c = [np.sin(np.radians(v["phi_c_deg"])) for v in (x, s)]
        assert sin_c[0] / sin_c[1] == pytest.approx(1 - eps, rel=1e-12)
        assert x["e"] == pytest.approx(s["e"], rel=1e-15)
        # ξ_R loses another (Δr + δ0)/(ℓ (r̄ + ρ̄)) ≈ ε r̄/(r̄ + ρ̄) from the exact lever arm
        rel = 1 - x["xi_R"] / s["xi_R"]
        assert 0.01 < rel < 0.10
        assert rel > eps                         # both corrections reduce ξ_R
        # φ = asin(a/r) (text) vs asin(sqrt(ab)/r) (table): a/c = (1 − e²)^(−1/4) ≈ 4.3 here
        # (1 − e²) from e = 0.9985 keeps ~13 digits: 1e-11
        sin_a, sin_c = (np.sin(np.radians(x[k])) for k in ("phi_a_deg", "phi_c_deg"))
        assert sin_a / sin_c == pytest.approx((1 - x["e"] ** 2) ** -0.25, rel=1e-11)


def test_exact_matrix_matches_closed_forms():
    for row in paper.table1_rows(simplified=False):
        # K̄ assembled from Eq. 10 and Cor. 4.2 vs the closed forms of docs/theory.md §9: rounding
        # in sums of three terms of size ~1 (ξ_T is a difference of ~1e-3 of K̄_vv: 1e-12)
        assert row["k_bar"] == pytest.approx(row["k_bar_closed"], rel=1e-13)
        assert row["xi_T"] == pytest.approx(row["xi_T_closed"], rel=1e-10)
        assert row["xi_R"] == pytest.approx(row["xi_R_closed"], rel=1e-13)


@pytest.mark.parametrize("eps", [0.01, 0.05])
def test_exact_matrix_structure(eps):
    m = paper.example62_matrices(eps)
    K1, K2 = m["K_bar_first"], m["K_bar_second"]
    k = K1[0, 0]
    # symmetric three-fold arrangement: isotropic translation, decoupled rotation; off-diagonal
    # entries are sums of cancelling terms of size ~k, so ~1e-16 k
    np.testing.assert_allclose(K1, k * np.diag([1.0, 1.0, 0.0]), rtol=0, atol=1e-14 * k)
    np.testing.assert_allclose(K2 - np.diag(np.diag(K2)), 0.0, rtol=0, atol=1e-14 * k)
    assert K2[0, 0] == pytest.approx(K2[1, 1], rel=1e-13)


def _fd_hessian(fun, h):
    """Central-difference Hessian of fun: (3,) -> float at 0, step h per coordinate."""
    H = np.zeros((3, 3))
    e = np.eye(3) * h
    for i in range(3):
        for j in range(3):
            H[i, j] = (fun(e[i] + e[j]) - fun(e[i] - e[j]) - fun(-e[i] + e[j])
                       + fun(-e[i] - e[j])) / (4 * h[i] * h[j])
    return H


def test_second_order_term_against_exact_overlap():
    """Σ f_i D²δ_i from finite differences of the exact planar overlap (trusts no formula).

    Concave circular face of radius r with centre C (part frame), finger disc of radius
    r_A = r − Δr with its centre c fixed in the world: δ(q) = |y − C| + r_A − r, y = R(θ)ᵀ(c − d)
    (the finger disc protrudes through the face circle by that much).
    """
    eps = 0.01
    s = paper.PAPER_SETUP
    ell = s.length
    r = s.r_bar * ell
    r_A = r - eps * r
    m = paper.example62_matrices(eps)
    d0, F = m["delta0"], m["force"]
    rho = paper.rho_bar_curved_triangle(s.r_bar) * ell
    points, normals = paper.symmetric_contacts(rho)
    K2 = np.zeros((3, 3))
    for x, n in zip(points, normals, strict=True):
        u = -n
        C = x + r * u                             # centre of the face circle, outside the part
        c = x + (r_A - d0) * u                    # finger centre: δ(0) = δ0

        def overlap(q, C=C, c=c):
            ct, st = np.cos(q[2]), np.sin(q[2])
            y = np.array([[ct, st], [-st, ct]]) @ (c - q[:2])
            return np.hypot(*(y - C)) + r_A - r

        assert overlap(np.zeros(3)) == pytest.approx(d0, rel=1e-9)
        K2 += F * _fd_hessian(overlap, np.array([1e-5, 1e-5, 1e-5]))
    K2_bar = stiffness.scaled_stiffness(K2, ell, m["contact"].E_star * ell)
    # central differences with h = 1e-5 m on |y − C| ~ 1.5 m: truncation (h/Δr)² ~ 4e-7,
    # rounding 1e-16 · 1.5 / h² ~ 2e-6 of δ'' ~ 70 1/m: a 1e-5 relative bound
    scale = np.abs(m["K_bar_second"]).max()
    np.testing.assert_allclose(K2_bar, m["K_bar_second"], rtol=0, atol=1e-5 * scale)


@pytest.mark.parametrize("r_bar", [0.1, 1.0, 15.0])
def test_example_6_1_first_order_singular_second_order_stable(r_bar):
    d = paper.example61(r_bar)
    K1, K = d["K_bar_first"], d["K_bar"]
    # first order: K̄₁ = k̄ diag(1, 1, 0) exactly (lever arms are parallel to the normals)
    assert abs(d["eig_first"][0]) < 1e-14 * d["k_bar"]
    assert not stiffness.is_positive_definite(K1)
    # second order: ξ_T = 0 (flat face) and the rotation block k̄ ξ_R > 0 makes it stable
    assert stiffness.is_positive_definite(K)
    assert abs(d["xi_T_matrix"]) < 1e-12
    assert d["eig"][0] == pytest.approx(d["k_bar"] * d["xi_R"], rel=1e-9)
    # closed form (4/3) μ r̄ (r̄ + ρ̄ − μ r̄) vs the Cor. 4.2 assembly: rounding only
    assert d["xi_R_matrix"] == pytest.approx(d["xi_R"], rel=1e-12)
    mu = d["mu"]
    assert d["xi_R"] == pytest.approx(4 / 3 * mu * r_bar * (r_bar + 0.5 - mu * r_bar), rel=1e-12)
    simp = paper.example61(r_bar, simplified=True)["xi_R"]
    assert simp == pytest.approx(4 / 3 * mu * r_bar * (r_bar + 0.5), rel=1e-12)
    assert d["k_bar"] == pytest.approx(3 * np.sqrt(mu) * r_bar, rel=1e-12)


def test_benchmark_script_prints_tables_and_json():
    spec = importlib.util.spec_from_file_location("paper_table1",
                                                  ROOT / "benchmarks" / "paper_table1.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = io.StringIO()
    with redirect_stdout(out):
        assert mod.main([]) == 0
    text = out.getvalue()
    for printed in PRINTED:
        assert "  ".join(f"{v:>8}" for v in printed[1:-1]) in text
    out = io.StringIO()
    with redirect_stdout(out):
        assert mod.main(["--json"]) == 0
    res = json.loads(out.getvalue())
    assert set(res) >= {"table1_simplified", "table1_exact", "example_6_1", "setup"}
    assert res["table1_simplified"][0]["k_bar"] == pytest.approx(1.422, abs=5e-4)
