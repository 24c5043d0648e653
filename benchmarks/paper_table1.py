"""Reproduce Table 1 of Lin, Burdick & Rimon (Sec. 6, Ex. 6.2) and the value of Ex. 6.1.

Prints the table twice: with the paper's three simplifications (equal to every printed digit) and
with exact geometry (docs/theory.md §9; the computation lives in :mod:`hertzfix.mechanics.paper`).
``--json`` prints one JSON object instead.

    python benchmarks/paper_table1.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from hertzfix.mechanics import paper

COLUMNS = [("eps", "ε", "{:.2f}"), ("A", "A", "{:.3f}"), ("k_bar", "k̄", "{:.3f}"),
           ("xi_T", "ξ_T", "{:.4f}"), ("xi_R", "ξ_R", "{:.3f}"),
           ("delta0_over_dr", "δ0/Δr", "{:.4f}"), ("phi_deg", "φ", "{:.1f}°")]
EX61_R_BARS = (0.1, 1.0, 15.0)


def _format_table(rows, extra=()) -> str:
    cols = COLUMNS + list(extra)
    lines = ["  ".join(f"{head:>8}" for _, head, _ in cols)]
    for row in rows:
        lines.append("  ".join(f"{fmt.format(row[key]):>8}" for key, _, fmt in cols))
    return "\n".join(lines)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def results() -> dict:
    """Both variants of Table 1 and Ex. 6.1, as plain data."""
    ex61 = []
    for r_bar in EX61_R_BARS:
        d = paper.example61(r_bar)
        ex61.append({"r_bar": r_bar, "k_bar": d["k_bar"], "xi_T": d["xi_T"],
                     "xi_R_simplified": paper.example61(r_bar, simplified=True)["xi_R"],
                     "xi_R": d["xi_R"], "xi_R_matrix": d["xi_R_matrix"],
                     "eig_first_order": d["eig_first"], "eig": d["eig"]})
    return _jsonable({
        "source": "Lin, Burdick & Rimon, Computation and analysis of compliance in grasping "
                  "and fixturing, Sec. 6, Table 1; docs/theory.md §9",
        "setup": vars(paper.PAPER_SETUP) | {"rho_bar": paper.rho_bar_curved_triangle(
            paper.PAPER_SETUP.r_bar)},
        "table1_simplified": paper.table1_rows(simplified=True),
        "table1_exact": paper.table1_rows(simplified=False),
        "example_6_1": ex61,
    })


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    res = results()
    if args.json:
        json.dump(res, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    s = res["setup"]
    print(f"Steel E = {s['E'] / 1e9:g} GPa, ν = {s['nu']}, σ_a = {s['allowable_stress'] / 1e6:g} "
          f"MPa, γ = {s['gamma']}, r̄ = {s['r_bar']:g}, ρ̄ = {s['rho_bar']:.6f}")
    print("\nTable 1, paper's simplifications (r_rel = r/ε, r; (r̄+ρ̄)²; φ = asin(sqrt(ab)/r)):")
    print(_format_table(res["table1_simplified"]))
    print("\nTable 1, exact geometry (finger r − Δr; Cor. 4.2 K̄; φ = asin(a/r), φ_c = "
          "asin(sqrt(ab)/r)):")
    print(_format_table(res["table1_exact"], [("phi_c_deg", "φ_c", "{:.1f}°")]))
    print("\nRelative difference exact/simplified − 1:")
    keys = ["A", "k_bar", "xi_T", "xi_R", "delta0_over_dr", "phi_c_deg"]
    print("  ".join(f"{k:>14}" for k in ["eps"] + keys))
    for a, b in zip(res["table1_simplified"], res["table1_exact"], strict=True):
        print("  ".join([f"{a['eps']:>14.2f}"] + [f"{b[k] / a[k] - 1:>+14.2%}" for k in keys]))
    print("\nEx. 6.1 (flat faces, fingers of radius r̄ ℓ, ρ̄ = 1/2): ξ_T = 0")
    print(f"{'r̄':>6} {'k̄':>10} {'ξ_R simpl.':>12} {'ξ_R exact':>12} {'λ(K̄₁)':>30} {'λ(K̄)':>30}")
    for d in res["example_6_1"]:
        e1 = " ".join(f"{v:.2e}" for v in d["eig_first_order"])
        e2 = " ".join(f"{v:.2e}" for v in d["eig"])
        print(f"{d['r_bar']:>6g} {d['k_bar']:>10.4g} {d['xi_R_simplified']:>12.4e} "
              f"{d['xi_R']:>12.4e} {e1:>30} {e2:>30}")
    print("First order is singular in rotation (λ = 0); the second-order term makes it stable.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
