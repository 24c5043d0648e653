"""Benchmark: plan every real CAD export of the realparts library, each verified or refused.

The library (meshes exported by SolidWorks, Fusion 360, Onshape, Inventor, FreeCAD, OpenSCAD...;
its SOURCES.md describes them) is read from ``$HERTZFIX_REALPARTS`` or ``../shared/realparts``
relative to the repository root; if it is missing the benchmark says so and stops. Each part is
planned with the default settings (7 contacts, 5 mm steel tips on aluminium, the default time
limit) in a fresh process, and per part the table gives: faces, wall time, lowest natural
frequency, the surface types of the contacts, the worst clearance / standoff / normal change /
edge distance of the verification, and whether the part was refused and why. The machine's load
average is printed with the table (the timings depend on it).

    python benchmarks/bench_realparts.py [--json] [--quick] [--time-limit S] [--parts A,B]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: File units of the library's parts (SOURCES.md): everything else is mm.
UNITS = {"plate_onshape_metres.stl": "m", "laserstage_inventor_cm.stl": "cm",
         "camerabase_x1000_pair.stl": "um"}

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from hertzfix.errors import HertzfixError
from hertzfix.materials import parse_material
from hertzfix.geometry.part import UNITS
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part
path, units, limit = sys.argv[1], sys.argv[2], float(sys.argv[3])
s = PlanSettings(contacts=7, tip_radius=5e-3, tip_material=parse_material("steel"),
                 part_material=parse_material("aluminium-6061"), time_limit=limit)
out = {"file": path.rsplit("/", 1)[-1], "units": units}
try:
    r = plan_part(path, s, units=units, started=t0)
    v = r.verification
    out.update(status="planned", faces=len(r.problem.part.mesh.faces),
               frequency_hz=r.quality, surfaces=[c["surface"] for c in v["contacts"]],
               worst=v["worst"], passed=v["passed"], replaced=len(v.get("replaced", [])),
               regions=len(r.problem.geometry.params), timings=r.timings)
except HertzfixError as exc:
    out.update(status="refused", reason=str(exc))
out["time_s"] = time.perf_counter() - t0
print(json.dumps(out))
"""


def library() -> Path | None:
    env = os.environ.get("HERTZFIX_REALPARTS")
    path = Path(env) if env else ROOT.parent / "shared" / "realparts"
    return path if path.is_dir() else None


def run(paths, time_limit):
    rows = []
    for p in paths:
        units = UNITS.get(p.name, "mm")
        proc = subprocess.run([sys.executable, "-c", CHILD, str(p), units, str(time_limit)],
                              capture_output=True, text=True, timeout=20 * time_limit + 300)
        if proc.returncode != 0 or not proc.stdout.strip():
            rows.append({"file": p.name, "status": "crashed",
                         "reason": (proc.stderr.strip().splitlines() or ["?"])[-1]})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return rows


def table(rows) -> str:
    lines = ["| part | faces | time s | lowest Hz | contacts on | worst clearance µm | worst "
             "standoff µm | worst normal change ° | min edge distance mm | result |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "planned":
            w = r["worst"]
            kinds = {}
            for k in r["surfaces"]:
                kinds[k] = kinds.get(k, 0) + 1
            lines.append(f"| {r['file']} | {r['faces']} | {r['time_s']:.1f} | "
                         f"{r['frequency_hz']:.4g} | "
                         + ", ".join(f"{v} {k}" for k, v in kinds.items())
                         + f" | {w['clearance_m'] * 1e6:+.3g} | "
                         f"{w.get('standoff_m', float('nan')) * 1e6:+.3g} | "
                         f"{w['normal_change_deg']:.2g} | "
                         f"{w['edge_distance_m'] * 1e3:.3g} | verified"
                         + (f" ({r['replaced']} replacement rounds)" if r["replaced"] else "")
                         + " |")
        else:
            reason = r.get("reason", "").replace("|", "/")
            lines.append(f"| {r['file']} | | {r.get('time_s', float('nan')):.1f} | | | | | | | "
                         f"{r['status']}: {reason} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="two small parts, 10 s limit")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--parts", default=None, help="comma-separated file names")
    args = ap.parse_args(argv)
    lib = library()
    if lib is None:
        msg = ("the realparts library is missing (set HERTZFIX_REALPARTS or put it at "
               "../shared/realparts); nothing to do")
        print(json.dumps({"missing": msg, "load_average": os.getloadavg(), "time_limit": 0,
                          "parts": []}) if args.json else f"bench_realparts: {msg}")
        return 0
    paths = sorted(lib.glob("*.stl"))
    if args.parts:
        want = set(args.parts.split(","))
        paths = [p for p in paths if p.name in want]
    limit = args.time_limit
    if args.quick:
        paths = [p for p in paths if p.name in ("adapterplate_solidworks.stl",
                                                "flange_solidworks_pair.stl")]
        limit = 10.0
    load = os.getloadavg()
    with tempfile.TemporaryDirectory():
        rows = run(paths, limit)
    if args.json:
        print(json.dumps({"load_average": load, "time_limit": limit, "parts": rows}, indent=1))
    else:
        print(f"realparts: {len(rows)} parts, time limit {limit:g} s, load average "
              f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
