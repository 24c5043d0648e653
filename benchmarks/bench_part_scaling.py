"""Benchmark: part preparation against mesh size (load + validation + regions and surface
recognition + sampling with normals, curvatures and edge distances).

Meshes of about 10k, 100k and 1M faces are made in one of two ways and written as binary STL:
``--source cad`` (the default) builds a perforated plate with manifold3d — 200 x 160 x 12 mm,
a grid of Ø6 holes (finer grids of smaller holes past MAX_SEGMENTS segments a circle) and a Ø40
bore, each circle in enough segments to reach the size, the count checked on the STL as
written — so that,
as in a CAD export, every vertex lies on the true surface and the holes are long sliver strips;
``--source subdivide`` subdivides an example part (trimesh.remesh.subdivide_to_size: the new
vertices lie on the facets, not on the curved surfaces). Each size is then prepared in a
fresh Python process (so that peak memory is that size's own): hertzfix.geometry.part.load_part,
then sample_candidates (regions and recognized surfaces, then candidates with normals, curvatures
and edge distances). Reported per size:
wall time of each stage, peak resident memory of the process (VmHWM; tracemalloc is not
used: its per-allocation bookkeeping quadruples the peak on a 1M-face mesh), and the growth
exponents of time and memory from log-log fits.

    python benchmarks/bench_part_scaling.py [--sizes 1e4,1e5,1e6] [--source cad|subdivide]
        [--part PATH] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PART = ROOT / "examples" / "parts" / "l_bracket.stl"

CHILD = r"""
import json, sys, time
from hertzfix.geometry.part import load_part, sample_candidates
def hwm_mib():
    # VmHWM: this process's peak RSS. (ru_maxrss is inherited across fork+exec on Linux and
    # would report the parent's peak.)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
path, n = sys.argv[1], int(sys.argv[2])
t0 = time.perf_counter()
part = load_part(path, units="mm")
t1 = time.perf_counter()
cands = sample_candidates(part, n=n, seed=0)
t2 = time.perf_counter()
print(json.dumps({"faces": int(len(part.mesh.faces)), "load_s": t1 - t0, "sample_s": t2 - t1,
                  "total_s": t2 - t0, "candidates": int(len(cands)),
                  "maxrss_mib": hwm_mib()}))
"""


def make_mesh(source: Path, faces: int, out: Path) -> int:
    """Subdivide ``source`` to about ``faces`` faces and write binary STL (mm, like the source)."""
    mesh = trimesh.load(source, force="mesh")
    edge = math.sqrt(4 * mesh.area / (math.sqrt(3) * faces))
    for _ in range(4):     # subdivide_to_size splits below max_edge: calibrate the edge length
        v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=edge)
        if 0.7 * faces <= len(f) <= 1.4 * faces or len(f) < faces:
            break
        edge *= math.sqrt(len(f) / faces)
    sub = trimesh.Trimesh(v, f, process=True)
    sub.export(out)
    return len(sub.faces)


#: Most segments a hole's circle gets: finer, and a binary STL's float32 coordinates (~6e-6 mm
#: apart at 100 mm) merge the vertices of chords of a few µm, so the mesh stops growing (this
#: capped the "1M" plate at 420,196 faces). Beyond it the plate gets more holes.
MAX_SEGMENTS = 512


def _plate(holes_scale: float, segments: int):
    """The plate of :func:`make_plate` with a grid ``holes_scale`` times finer than 9 x 7 and
    every circle in ``segments`` segments, as a trimesh.Trimesh."""
    import manifold3d as m3

    nx, ny = max(9, round(9 * holes_scale)), max(7, round(7 * holes_scale))
    spacing = min(160.0 / (nx - 1), 120.0 / (ny - 1))
    radius = min(3.0, 0.3 * spacing)
    holes = [(x, y) for x in np.linspace(-80, 80, nx) for y in np.linspace(-60, 60, ny)
             if abs(x) > 20 + 1.5 * radius or abs(y) > 20 + 1.5 * radius]
    plate = m3.Manifold.cube([200.0, 160.0, 12.0], True)
    cut = [m3.Manifold.cylinder(14.0, radius, radius, segments, True).translate([x, y, 0.0])
           for x, y in holes]
    cut.append(m3.Manifold.cylinder(14.0, 20.0, 20.0, segments, True))
    plate = plate - m3.Manifold.batch_boolean(cut, m3.OpType.Add)
    mesh = plate.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts),
                           process=True), len(holes)


def make_plate(faces: int, out: Path) -> int:
    """A perforated plate (mm) of about ``faces`` faces, every vertex on the true surface: 200 x
    160 x 12 with a grid of holes (9 x 7 of Ø6 up to MAX_SEGMENTS segments a circle, finer
    grids of smaller holes beyond) and a central Ø40 bore (manifold3d CSG), each circle in
    enough segments that the side strips and the plate's triangulated faces reach the size
    (calibrated on the mesh as written: binary STL, read back)."""
    # each hole: 2 strips per segment on its side + about 1 triangle per segment on each face
    per_circle = faces / 4.0
    scale = max(1.0, np.sqrt(per_circle / MAX_SEGMENTS / 55.0))
    segments = None
    for _ in range(3):
        if segments is None:
            _, n_holes = _plate(scale, 12)
            segments = int(min(MAX_SEGMENTS, max(12, per_circle / (n_holes + 1))))
        tm, n_holes = _plate(scale, segments)
        tm.export(out)
        got = len(trimesh.load(out, force="mesh").faces)
        if 0.9 * faces <= got <= 1.1 * faces or segments <= 12:
            break
        wanted = segments * faces / got
        if wanted > MAX_SEGMENTS:          # more holes instead
            scale *= np.sqrt(wanted / MAX_SEGMENTS)
            wanted = MAX_SEGMENTS
        segments = int(max(12, wanted))
    return got


def run(sizes, part=DEFAULT_PART, candidates=2000, source="cad"):
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for target in sizes:
            path = Path(tmp) / f"part_{int(target)}.stl"
            faces = (make_plate(int(target), path) if source == "cad"
                     else make_mesh(Path(part), int(target), path))
            out = subprocess.run([sys.executable, "-c", CHILD, str(path), str(candidates)],
                                 capture_output=True, text=True)
            if out.returncode != 0:
                raise RuntimeError(f"preparing {faces} faces failed: {out.stderr[-2000:]}")
            row = json.loads(out.stdout.strip().splitlines()[-1])
            row["target_faces"] = int(target)
            row["file_mib"] = path.stat().st_size / 2**20
            rows.append(row)
            print(f"  {faces:>9,d} faces: {row['total_s']:.2f} s, {row['maxrss_mib']:.0f} MiB",
                  file=sys.stderr)
    f = np.array([r["faces"] for r in rows], float)
    t = np.array([r["total_s"] for r in rows], float)
    mem = np.array([r["maxrss_mib"] for r in rows], float)
    fit = len(rows) > 1
    slope = float(np.polyfit(np.log(f), np.log(t), 1)[0]) if fit else float("nan")
    mslope = float(np.polyfit(np.log(f), np.log(mem), 1)[0]) if fit else float("nan")
    name = "perforated plate (manifold3d)" if source == "cad" else f"{Path(part).name} subdivided"
    return {"part": name, "candidates": candidates, "rows": rows,
            "time_exponent": slope, "memory_exponent": mslope}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6", help="target face counts")
    ap.add_argument("--part", default=str(DEFAULT_PART), help="the part --source subdivide uses")
    ap.add_argument("--source", choices=("cad", "subdivide"), default="cad")
    ap.add_argument("--candidates", type=int, default=2000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="sizes 3e3 and 1e4, 300 candidates")
    a = ap.parse_args(argv)
    sizes = [float(x) for x in a.sizes.split(",")]
    if a.quick:
        sizes, a.candidates = [3e3, 1e4], 300
    res = run(sizes, a.part, a.candidates, a.source)
    if a.json:
        print(json.dumps(res))
        return res
    print(f"part preparation ({res['part']}; {res['candidates']} candidates)")
    print(f"{'faces':>10} {'load s':>8} {'sample+curv s':>14} {'total s':>8} "
          f"{'peak RSS MiB':>13}")
    for r in res["rows"]:
        print(f"{r['faces']:>10,d} {r['load_s']:8.2f} {r['sample_s']:14.2f} {r['total_s']:8.2f} "
              f"{r['maxrss_mib']:13.0f}")
    print(f"growth exponents (log-log fit): time {res['time_exponent']:.2f}, peak memory "
          f"{res['memory_exponent']:.2f}")
    print("aim: 1M faces in <= 20 s and <= 2 GiB peak")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
