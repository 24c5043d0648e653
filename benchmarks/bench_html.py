"""Benchmark: plan.html size and load time in headless Chromium, for the demo part and a
~100k-face part.

Each part is planned with ``hertzfix plan`` (which writes plan.html); the page is then opened
``--repeats`` times in headless Chromium (hertzfix.app.browser, fresh browser each time). Reported
per part: faces of the part and of the display mesh, page size, time to build the page in
Python, and in the browser the wall time from navigation until the page reports itself drawn
(``data-status="ready"``: both plots resolved, two animation frames later) and the main
thread's task and script time (DevTools ``TaskDuration``/``ScriptDuration``), and the CPU time
of all the browser's processes for the whole visit (start-up, page, software WebGL, shut-down;
from getrusage of the reaped children: the figure least sensitive to other load on the
machine). Medians over the repeats.

The ~100k-face part is a real CAD export from the shared parts folder (``../shared/realparts``
relative to the repository, or ``$HERTZFIX_REALPARTS``), subdivided to about 100k faces; without
that folder the example bracket is subdivided instead (and the script says so).

    python benchmarks/bench_html.py [--faces 100000] [--repeats 2] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from hertzfix.app.browser import find_chromium, load_page
from hertzfix.app.cli import main as hertzfix_main
from hertzfix.app.html import build_page
from hertzfix.geometry.part import load_part

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "examples" / "parts" / "l_bracket.stl"
#: A real part (Prusa i3 X-end idler, OpenSCAD export, 5,944 faces, mm; GPL-2.0, used here as a
#: benchmark input only, not copied into the repository).
REAL = "xend_idler_openscad.stl"
#: The planner settings of tests/test_cli_plan.py: the page, not the plan, is measured here.
FAST = ["--candidates", "300", "--restarts", "2", "--time-limit", "20", "--quiet"]


def realparts() -> Path | None:
    env = os.environ.get("HERTZFIX_REALPARTS")
    folder = Path(env) if env else ROOT.parent / "shared" / "realparts"
    return folder if folder.is_dir() else None


def subdivided(source: Path, faces: int, out: Path) -> int:
    """Write ``source`` subdivided to about ``faces`` faces as binary STL; returns the count."""
    mesh = trimesh.load(source, force="mesh")
    edge = math.sqrt(4 * mesh.area / (math.sqrt(3) * faces))
    for _ in range(6):     # subdivide_to_size splits every edge above max_edge: calibrate
        v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=edge)
        if 0.85 * faces <= len(f) <= 1.3 * faces:
            break
        edge *= math.sqrt(len(f) / faces)
    trimesh.Trimesh(v, f, process=False).export(out)
    return int(len(f))


def measure(label, part_file, tip_mm, work: Path, repeats: int) -> dict:
    out = work / label
    code = hertzfix_main(["plan", str(part_file), "--contacts", "7", "--tip-radius", str(tip_mm),
                          "--units", "mm", "--out", str(out), "--force", *FAST])
    if code != 0:
        raise SystemExit(f"bench_html: planning {part_file} failed (exit {code})")
    page = out / "plan.html"
    plan = json.loads((out / "plan.json").read_text())
    mesh = load_part(part_file, units="mm").mesh
    t = time.perf_counter()
    build_page(plan, mesh)
    build_s = time.perf_counter() - t
    shown = json.loads(page.read_text(encoding="utf-8").split(
        'id="hertzfix-data">', 1)[1].split("</script>", 1)[0])["scene"]["part"]["n_faces"]
    row = {"part": label, "faces": int(len(mesh.faces)), "display_faces": int(shown),
           "page_mb": page.stat().st_size / 1e6, "build_s": build_s}
    if find_chromium() is None:
        print("bench_html: chromium not found; browser times skipped", file=sys.stderr)
        return row
    loads, tasks, scripts, cpus = [], [], [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = load_page(page, timeout=180)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        if r.status != "ready" or r.errors:
            raise SystemExit(f"bench_html: {page} did not render: {r.status} {r.errors}")
        loads.append(r.load_s)
        tasks.append(r.metrics.get("TaskDuration", math.nan))
        scripts.append(r.metrics.get("ScriptDuration", math.nan))
    row.update(load_s=statistics.median(loads), task_s=statistics.median(tasks),
               script_s=statistics.median(scripts), cpu_s=statistics.median(cpus),
               repeats=repeats)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--faces", type=int, default=100_000, help="size of the big part")
    ap.add_argument("--repeats", type=int, default=2, help="browser loads per page")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--quick", action="store_true", help="a 20k-face big part, one load each")
    args = ap.parse_args(argv)
    if args.quick:
        args.faces, args.repeats = 20_000, 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rows.append(measure("demo l_bracket", DEMO, 10, work, args.repeats))
        folder = realparts()
        if folder is not None and (folder / REAL).exists():
            source, name = folder / REAL, Path(REAL).stem
        else:
            print(f"bench_html: shared real parts not found ({REAL}); subdividing the example "
                  "bracket instead", file=sys.stderr)
            source, name = DEMO, "l_bracket"
        big = work / f"{name}_{args.faces // 1000}k.stl"
        n = subdivided(source, args.faces, big)
        rows.append(measure(f"{name} subdivided ({n // 1000}k faces)", big, 5, work,
                            args.repeats))
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    if args.json:
        print(json.dumps({"rows": rows, "cpus": os.cpu_count(), "load_average": load}, indent=2))
        return 0
    print(f"plan.html in headless Chromium ({os.cpu_count()} CPUs, load average {load:.1f}; "
          "browser figures are medians)")
    head = (f"{'part':<46} {'faces':>8} {'shown':>8} {'page MB':>8} {'build s':>8} "
            f"{'load s':>7} {'task s':>7} {'script s':>8} {'CPU s':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['part']:<46} {r['faces']:>8} {r['display_faces']:>8} {r['page_mb']:>8.2f} "
              f"{r['build_s']:>8.2f} {r.get('load_s', np.nan):>7.2f} "
              f"{r.get('task_s', np.nan):>7.2f} {r.get('script_s', np.nan):>8.2f} "
              f"{r.get('cpu_s', np.nan):>6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
