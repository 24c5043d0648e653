"""Stress limits: the sub-surface factor c(b/a, ν), and what the old rule cost the example plans.

(a) The largest principal shear τ1/p0 (Tresca) and von Mises stress σ_vM/p0 on the axis under
    elliptical Hertz pressure, and the depth of the maximum, against b/a for ν = 0.25, 0.30,
    0.35 (hertzfix.contact.subsurface, docs/theory.md §6b); plot
    benchmarks/results/shear_factor.png.
(b) Before/after: preload forces and lowest natural frequency of the example grasps and plans
    with the first version's rule (τ = 0.31 p_max ≤ 0.6 σ_a, 'steel' tips with σ_a = 140 MPa;
    figures measured on commit c1d7f49, stored with their commands in
    benchmarks/results/stress_before.json) and with first yield / 1.5 (Tresca) and hardened
    tips (bearing-steel, AISI 52100 at 60 HRC), measured now:
    - the example grasps, ``hertzfix analyze <grasp> --preload stiffest``;
    - the before plans' own contacts with bearing-steel tips (the same contacts: the rule alone);
    - with ``--plans``, fresh plans, ``hertzfix plan ... --tip-material bearing-steel``: they
      differ from the before plans by the time-limited search too (on a loaded machine by far
      more than by the rule: the before l_bracket plan gave 402 Hz once and 1464 Hz repeated),
      so they are not part of the default comparison.

    python benchmarks/bench_stress.py [--quick] [--plans] [--json] [--out DIR]
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from hertzfix.contact import subsurface
from hertzfix.files import write_bytes_atomic

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BEFORE = HERE / "results" / "stress_before.json"
NUS = (0.25, 0.30, 0.35)
RATIOS = (1.0, 0.8, 0.6, 0.4, 0.3, 0.2, 0.1, 0.05, 0.02, 0.0)
PLAN_ARGS = ["--contacts", "7", "--tip-radius", "10", "--units", "mm", "--part-material",
             "aluminium-6061", "--tip-material", "bearing-steel", "--time-limit", "20", "--quiet"]


def factor_table():
    rows = []
    for r in RATIOS:
        row = {"b_over_a": r}
        for nu in NUS:
            c, d = subsurface.stress_factor(r, nu, "tresca")
            cm, dm = subsurface.stress_factor(r, nu, "von-mises")
            row[f"{nu:.2f}"] = {"tresca": float(c), "depth_b": float(d), "von_mises": float(cm),
                                "depth_b_von_mises": float(dm)}
        rows.append(row)
    return rows


def plot(path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    x = np.linspace(0.0, 1.0, 201)
    for nu, color in zip(NUS, ("C0", "C1", "C2"), strict=True):
        c, d = subsurface.stress_factor(x, nu, "tresca")
        cm, _ = subsurface.stress_factor(x, nu, "von-mises")
        ax1.plot(x, c, color=color, label=f"Tresca τ1/p0, ν = {nu}")
        ax1.plot(x, cm / 2, color=color, ls="--", label=f"von Mises σ_vM/(2 p0), ν = {nu}")
        ax2.plot(x, d, color=color, label=f"ν = {nu}")
    ax1.set_xlabel("b/a (0: line contact)")
    ax1.set_ylabel("factor c")
    ax1.set_title("largest sub-surface stress on the axis")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("b/a")
    ax2.set_ylabel("depth of the Tresca maximum, z/b")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())


def cli(args):
    """Run ``hertzfix`` in a fresh process (its time limit counts from its own start)."""
    cmd = [sys.executable, "-m", "hertzfix.app.cli", *args]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: {p.stderr.strip()}")
    return "hertzfix " + " ".join(args)


def summary(analysis):
    c = analysis["contacts"]
    crit = max(c, key=lambda x: x["stress_ratio"] if x["stress_ratio"] is not None else -1)
    return {"forces": [x["force"] for x in c], "p_max": [x["p_max"] for x in c],
            "lowest_frequency_hz": analysis["quality"]["lowest_frequency_hz"],
            "natural_frequencies_hz": analysis["quality"]["natural_frequencies_hz"],
            "governing": crit["governing"], "limit": crit["limit"],
            "depth_of_max_m": crit["depth_of_max_m"]}


def after_cases(before, plans, tmp):
    out = []
    for case in before["cases"]:
        name = case["name"]
        res = tmp / f"{name}.json"
        if case["kind"] == "example":
            cmd = cli(["analyze", f"examples/grasps/{name}.json", "--preload", "stiffest",
                       "--json", str(res)])
            out.append({"name": name, "variant": "example, stiffest preload",
                        "command": cmd.replace(str(tmp) + "/", ""),
                        **summary(json.loads(res.read_text()))})
            continue
        grasp = json.loads(json.dumps(case["grasp"]))
        for c in grasp["contacts"]:
            c["finger"]["material"] = "bearing-steel"
            c.pop("force", None), c.pop("overlap", None)
        src = tmp / f"{name}_grasp.json"
        src.write_text(json.dumps(grasp))
        cmd = cli(["analyze", str(src), "--preload", "stiffest", "--json", str(res)])
        out.append({"name": name, "variant": "same contacts, bearing-steel tips",
                    "command": cmd.replace(str(tmp) + "/", ""),
                    **summary(json.loads(res.read_text()))})
        if plans:
            plan_dir = tmp / f"plan_{name}"
            cmd = cli(["plan", f"examples/parts/{name}.stl", *PLAN_ARGS, "--out", str(plan_dir)])
            plan = json.loads((plan_dir / "plan.json").read_text())
            out.append({"name": name, "variant": "new plan, bearing-steel tips",
                        "command": cmd.replace(str(tmp) + "/", ""),
                        **summary(plan["analysis"])})
    return out


def fmt_forces(f):
    f = np.asarray(f)
    return f"Σ {f.sum():.4g} ({f.min():.3g}–{f.max():.3g})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="accepted for report.py (the default "
                    "run is already quick: no fresh plans)")
    ap.add_argument("--plans", action="store_true", help="also make fresh plans (see above)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    ap.add_argument("--out", type=Path, default=HERE / "results", help="folder of the PNG")
    a = ap.parse_args(argv)
    table = factor_table()
    png = a.out / "shear_factor.png"
    plot(png)
    before = json.loads(BEFORE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        after = after_cases(before, a.plans, Path(tmp))
    data = {"factors": table, "nus": list(NUS), "plot": str(png.relative_to(ROOT))
            if png.is_relative_to(ROOT) else str(png),
            "before": [{k: v for k, v in c.items() if k != "grasp"} for c in before["cases"]],
            "before_code": before["code"], "after": after, "repeat": before.get("repeat")}
    if a.json:
        print(json.dumps(data))
        return 0
    print("(a) largest sub-surface stress on the axis / p0 (Tresca τ1, von Mises σ_vM) and depth "
          "z/b of the Tresca maximum")
    print("  b/a  " + "".join(f"|  ν={nu:.2f}: τ1    z/b   σ_vM " for nu in NUS))
    for row in table:
        print(f"  {row['b_over_a']:4.2f} " + "".join(
            f"|        {row[f'{nu:.2f}']['tresca']:.4f} {row[f'{nu:.2f}']['depth_b']:.3f} "
            f"{row[f'{nu:.2f}']['von_mises']:.4f} " for nu in NUS))
    print(f"  plot: {png}")
    print(f"\n(b) before ({before['code']}) and after (first yield / 1.5, Tresca, bearing-steel "
          "tips)")
    b = {c["name"]: c for c in before["cases"]}
    for c in after:
        old = b[c["name"]]
        print(f"  {c['name']:13s} before: forces N {fmt_forces(old['forces'])}, f1 "
              f"{old['lowest_frequency_hz']:.5g} Hz")
        print(f"  {'':13s} after ({c['variant']}): forces N {fmt_forces(c['forces'])}, f1 "
              f"{c['lowest_frequency_hz']:.5g} Hz; critical contact: {c['governing']} governs, "
              f"{c['limit']} limit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
