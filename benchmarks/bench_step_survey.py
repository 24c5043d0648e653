"""Survey: plan every STEP file of the realparts library; each plans or is refused, and why.

Issue 26's Done-when: "every STEP file in ../shared/realparts/step plans or is refused for a
reason that is true". Each file is planned through the CLI in a fresh process, one after the
other (``hertzfix plan FILE --contacts 7 --tip-radius 5 --units mm --time-limit 20
--no-cache``; camerabase_metre_units.step with ``--file-units mm``: it declares metres for a
drawing in millimetres). Per file the table gives the exporter (SOURCES.md), the B-rep faces, the
result, the lowest natural frequency and verification (or the refusal), whether the refusal is
true or a bug (the verdicts below, found by inspecting each part's geometry), and the wall time.

A planned file is checked independently of hertzfix's clearance code: every tip's centre is
measured against the exact solid with Open CASCADE's ``BRepExtrema_DistShapeShape`` (vertex to
solid: 0 inside it). ``exact clr`` is the smallest distance − tip radius over the contacts (≥ −1
µm: no tip enters the part) and ``touch`` the largest (≤ a few µm: every tip touches).

The library is read from ``$HERTZFIX_REALPARTS`` or ``../shared/realparts`` relative to the
repository root; if it is missing the benchmark says so and exits 0.

    python benchmarks/bench_step_survey.py [--time-limit S] [--files A,B] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIP_MM = 5.0
#: Extra options per file: the right unit where the file declares a wrong one (SOURCES.md).
EXTRA = {"camerabase_metre_units.step": ["--file-units", "mm"]}
#: Exporters (SOURCES.md, FILE_NAME of each file).
EXPORTER = {
    "camerabase_metre_units.step": "SMSTEP 2.0 (SolidWorks-format)",
    "ctc02_nist_ap242.step": "NIST (stripped), AP242",
    "flange_solidworks.step": "SolidWorks 2016",
    "gear_inventor.step": "Inventor 2023",
    "pulley_freecad.step": "FreeCAD / OCC 7.5",
    "retainer_ring_solidworks_inch.step": "SolidWorks 2019 (inch)",
    "screw_solidworks.step": "SolidWorks 2016",
    "wristmount_fusion.step": "Fusion 360",
}
#: Verdicts on the refusals, from the geometry (issue 26 session; see the notes printed below
#: the table). A refusal of a file not listed here is printed as 'unjudged'.
VERDICT = {
    "pulley_freecad.step": (
        "true", "every face that could resist the spin about the axis is out of reach of a 5 mm "
        "tip coming in straight along its normal for the default approach (0.25 x diagonal = "
        "28.6 mm): the hex-nut pockets and slots are narrower than the Ø10 tip (tip clearance "
        "-1.6..-4.9 mm); the four spoke sides are reachable for a 5-10 mm approach but the "
        "~15 mm windows block a 28.6 mm one; the rim (Ø80, no teeth in the B-rep), hub and "
        "bore are coaxial cylinders"),
    "retainer_ring_solidworks_inch.step": (
        "true", "every face is a plane normal to the axis or a cylinder/torus about it (10 "
        "faces): frictionless contacts cannot stop it turning"),
    "screw_solidworks.step": (
        "true", "the only faces with a tangential normal are the flight flanks (B-spline, 3 mm "
        "deep, 1.5 mm from edges at most) and the keyway, which a Ø10 tip cannot enter (tip "
        "clearance on the flanks -2.6..-4.8 mm by BRepExtrema); crest, root cones, shank and "
        "ends are coaxial or axial: the spin about the axis is free"),
}
#: Refusals that were bugs, fixed (the file now plans): shown in the notes.
FIXED = {
    "gear_inventor.step": "was refused ('fails its verification (contact 2: edge_margin)'): "
    "points on its hub cylinder, whose parameter domain [4.86, 7.71] rad crosses 2π, were "
    "classified outside their face (edge distance 0); fixed in hertzfix.geometry.brep "
    "(commit f53b54c)",
}

CLI = "import sys; from hertzfix.app.cli import main; sys.exit(main(sys.argv[1:]))"


def library() -> Path | None:
    env = os.environ.get("HERTZFIX_REALPARTS")
    path = Path(env) if env else ROOT.parent / "shared" / "realparts"
    return path if (path / "step").is_dir() else None


def brep_faces_and_clearance(path: Path, extra: list, contacts) -> tuple[int, list]:
    """Number of B-rep faces, and each tip's exact distance (mm) from its centre to the solid
    minus the tip radius (BRepExtrema_DistShapeShape vertex -> solid; 0 distance inside)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    from hertzfix.geometry.step import load_step

    file_units = extra[extra.index("--file-units") + 1] if "--file-units" in extra else None
    geo = load_step(path, file_units=file_units).geometry        # the solid, m per model unit
    out = []
    for c in contacts or []:
        p = [c["point"][i] - c["finger"]["radius"] * c["normal"][i] for i in range(3)]
        v = BRepBuilderAPI_MakeVertex(gp_Pnt(*(x / geo.scale for x in p))).Vertex()
        dss = BRepExtrema_DistShapeShape(v, geo.solid)
        d = dss.Value() * geo.scale if dss.IsDone() else float("nan")
        out.append((d - c["finger"]["radius"]) * 1e3)
    return len(geo.faces), out


def survey_one(path: Path, time_limit: float, workdir: Path) -> dict:
    extra = EXTRA.get(path.name, [])
    out = workdir / path.stem
    args = ["plan", str(path), "--contacts", "7", "--tip-radius", f"{TIP_MM:g}", "--units", "mm",
            *extra, "--out", str(out), "--time-limit", f"{time_limit:g}", "--no-cache",
            "--quiet"]
    env = {**os.environ, "HERTZFIX_NO_CACHE": "1"}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CLI, *args], capture_output=True, text=True,
                          env=env, timeout=20 * time_limit + 600)
    row = {"file": path.name, "exporter": EXPORTER.get(path.name, "?"),
           "options": " ".join(extra), "time_s": time.perf_counter() - t0,
           "exit": proc.returncode}
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("hertzfix: error:")]
    contacts = None
    if proc.returncode == 0 and (out / "plan.json").is_file():
        plan = json.loads((out / "plan.json").read_text())
        ver = plan["verification"]
        contacts = plan["grasp"]["contacts"]
        row.update(result="planned", frequency_hz=plan["quality"]["value"],
                   verified=bool(ver["passed"]),
                   surfaces=[c["surface"] for c in contacts],
                   worst_clearance_um=ver["worst"]["clearance_m"] * 1e6,
                   worst_standoff_um=ver["worst"]["standoff_m"] * 1e6)
    elif errors:
        row.update(result="refused", reason=errors[-1][len("hertzfix: error: "):])
    else:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        row.update(result="crashed", reason=tail)
    row["faces"], clear = brep_faces_and_clearance(path, extra, contacts)
    if clear:
        row.update(exact_clearance_um=min(clear) * 1e3, exact_touch_um=max(clear) * 1e3)
    verdict = VERDICT.get(path.name)
    if row["result"] == "planned":
        row["verdict"] = ("—" if row["verified"] and row["exact_clearance_um"] >= -1.0
                          and row["exact_touch_um"] <= 5.0 else "BUG: check the plan")
    elif row["result"] == "refused":
        row["verdict"] = verdict[0] if verdict else "unjudged"
    else:
        row["verdict"] = "BUG: crash"
    return row


def table(rows) -> str:
    lines = ["| file | exporter | faces | result | frequency or reason | true/bug | time s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["result"] == "planned":
            what = (f"{r['frequency_hz']:.4g} Hz, verification "
                    f"{'passed' if r['verified'] else 'FAILED'}; exact clr "
                    f"{r['exact_clearance_um']:+.2g} µm, touch {r['exact_touch_um']:+.2g} µm")
        else:
            reason = r["reason"].replace("|", "/")
            what = reason if len(reason) <= 90 else reason[:87] + "..."
        lines.append(f"| {r['file']} | {r['exporter']} | {r['faces']} | {r['result']} | "
                     f"{what} | {r['verdict']} | {r['time_s']:.1f} |")
    return "\n".join(lines)


def notes(rows) -> str:
    out = []
    for r in rows:
        if r.get("options"):
            out.append(f"- {r['file']}: run with {r['options']}")
        if r["result"] != "planned":
            out.append(f"- {r['file']}: {r['reason']}")
            if r["file"] in VERDICT:
                out.append(f"  verdict {VERDICT[r['file']][0]}: {VERDICT[r['file']][1]}")
        if r["file"] in FIXED:
            out.append(f"- {r['file']}: {FIXED[r['file']]}")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--files", default=None, help="comma-separated file names")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    lib = library()
    if lib is None:
        print("bench_step_survey: the realparts library is missing (set HERTZFIX_REALPARTS or "
              "put it at ../shared/realparts, with its step/ folder); nothing to do")
        return 0
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        print("bench_step_survey: Open CASCADE is not installed (pip install 'hertzfix[step]'); "
              "nothing to do")
        return 0
    paths = sorted((lib / "step").glob("*.st*p"))
    if args.files:
        want = set(args.files.split(","))
        paths = [p for p in paths if p.name in want]
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="stepsurvey") as tmp:
        rows = [survey_one(p, args.time_limit, Path(tmp)) for p in paths]
    if args.json:
        print(json.dumps({"load_average": load, "time_limit": args.time_limit, "files": rows},
                         indent=1))
        return 0
    print(f"STEP survey: {len(rows)} files in {lib / 'step'}, 7 contacts, {TIP_MM:g} mm tips, "
          f"time limit {args.time_limit:g} s, load average {load[0]:.2f} {load[1]:.2f} "
          f"{load[2]:.2f} on {os.cpu_count()} cores")
    print(table(rows))
    print(notes(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
