"""Generate the CAD-like example parts as binary STL files in millimetres, next to this script.

    python examples/parts/make_parts.py

Parts (built with manifold3d booleans, deterministic: same bytes on every run):

- ``l_bracket.stl``  80 x 60 x 40 mm L-bracket, 10 mm plates, a concave R6 fillet in the inner
  corner, convex R5 and R4 fillets on two outer edges, two ⌀8 holes in the base, one in the upright.
- ``shaft_flat.stl`` ⌀20 x 60 mm shaft with a 3 mm deep milled flat over 30 mm of its length.
- ``housing.stl``    60 x 50 x 40 mm box with every edge rounded R8 and a ⌀24 through bore.
- ``dimple_disk.stl`` ⌀60 x 20 mm disk with three spherical dimples (R6, 3 mm deep) 120° apart on
  its rim: three nearly matched balls in them hold it through curvature alone (issue 30).

Circles use 32 segments per turn (48 for the shaft and the bore), a multiple of 4 so that fillets
meet their flat faces at polygon vertices, as a CAD exporter's tangent tessellation does. Facets of
fillets turn by 11.25° (7.5°), well below the 35° sharp-edge threshold of
:mod:`hertzfix.geometry.curvature`; the plates' edges (90°) and the shaft's flat (45.6°) are above
it.
"""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

__all__ = ["l_bracket", "shaft_flat", "housing", "dimple_disk", "to_trimesh", "main"]

M = m3.Manifold
SEGMENTS = 64


def _cyl_x(radius: float, length: float, y: float, z: float, segments: int = SEGMENTS) -> M:
    """A cylinder along +x from x = -1 to length + 1 (mm) through (y, z)."""
    c = M.cylinder(length + 2.0, radius, radius, segments)
    return c.rotate((0.0, 90.0, 0.0)).translate((-1.0, y, z))


def _fillet_x(radius: float, length: float, corner_yz, toward_yz, segments: int = SEGMENTS) -> M:
    """Material between a square corner and an R ``radius`` arc, along x over [0, length] (mm).

    ``corner_yz`` is the corner's (y, z); ``toward_yz`` the signs (±1, ±1) pointing from the corner
    to the arc's centre. Union it into a concave corner, or subtract it from a convex edge.
    """
    (y0, z0), (sy, sz) = corner_yz, toward_yz
    lo = (0.0, min(y0, y0 + sy * radius), min(z0, z0 + sz * radius))
    block = M.cube((length, radius, radius)).translate(lo)
    return block - _cyl_x(radius, length, y0 + sy * radius, z0 + sz * radius, segments)


def l_bracket() -> M:
    """80 x 60 x 40 mm L-bracket (x: 80, y: 60, z: 40), mm."""
    base = M.cube((80.0, 60.0, 10.0))
    upright = M.cube((80.0, 10.0, 40.0))
    part = base + upright + _fillet_x(6.0, 80.0, (10.0, 10.0), (1, 1))   # concave inner corner
    part = part - _fillet_x(5.0, 80.0, (60.0, 10.0), (-1, -1))          # convex, base front top
    part = part - _fillet_x(4.0, 80.0, (0.0, 40.0), (1, -1))            # convex, upright back top
    for x in (20.0, 60.0):                                               # ⌀8 through the base
        part = part - M.cylinder(12.0, 4.0, 4.0, SEGMENTS).translate((x, 40.0, -1.0))
    hole = M.cylinder(12.0, 4.0, 4.0, SEGMENTS).rotate((-90.0, 0.0, 0.0))
    return part - hole.translate((40.0, -1.0, 28.0))                     # ⌀8 through the upright


def shaft_flat() -> M:
    """⌀20 x 60 mm shaft along z with a 3 mm deep flat at x = 7 mm for 15 <= z <= 45, mm."""
    shaft = M.cylinder(60.0, 10.0, 10.0, 96)
    return shaft - M.cube((10.0, 30.0, 30.0)).translate((7.0, -15.0, 15.0))


def housing() -> M:
    """60 x 50 x 40 mm box with all edges rounded R8 and a ⌀24 through bore along z, mm."""
    r = 8.0
    corners = [M.sphere(r, SEGMENTS).translate((x, y, z))
               for x in (r, 60.0 - r) for y in (r, 50.0 - r) for z in (r, 40.0 - r)]
    box = M.batch_hull(corners)
    return box - M.cylinder(42.0, 12.0, 12.0, 96).translate((30.0, 25.0, -1.0))


def dimple_disk() -> M:
    """⌀60 x 20 mm disk along z (centred) with three R6 spherical dimples, 3 mm deep, centred at
    radius 33 mm on the mid-plane at 0°, 120° and 240°, mm."""
    disk = M.cylinder(20.0, 30.0, 30.0, 128).translate((0.0, 0.0, -10.0))
    for k in range(3):
        a = 2 * np.pi * k / 3
        disk = disk - M.sphere(6.0, 128).translate((33.0 * np.cos(a), 33.0 * np.sin(a), 0.0))
    return disk


def to_trimesh(part: M) -> trimesh.Trimesh:
    """A manifold3d solid as a trimesh (same units)."""
    mesh = part.to_mesh()
    return trimesh.Trimesh(vertices=np.asarray(mesh.vert_properties)[:, :3],
                           faces=np.asarray(mesh.tri_verts), process=False)


def main(out_dir: Path | None = None) -> dict[str, int]:
    """Write the parts as binary STL (mm) into ``out_dir``; return {file name: face count}."""
    out_dir = Path(__file__).resolve().parent if out_dir is None else Path(out_dir)
    counts = {}
    for name, build in (("l_bracket", l_bracket), ("shaft_flat", shaft_flat),
                        ("housing", housing), ("dimple_disk", dimple_disk)):
        mesh = to_trimesh(build())
        if not mesh.is_watertight or mesh.volume <= 0:
            raise RuntimeError(f"{name}: boolean result is not a closed, outward solid")
        path = out_dir / f"{name}.stl"
        path.write_bytes(trimesh.exchange.stl.export_stl(mesh))
        counts[path.name] = len(mesh.faces)
    return counts


if __name__ == "__main__":
    for file_name, faces in main().items():
        print(f"{file_name}: {faces} faces")
