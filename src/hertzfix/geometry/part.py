"""A part from a CAD mesh: loading, mass properties, contact candidates and their filters.

Repairs of the loaded mesh are in :mod:`hertzfix.geometry.mesh.repair`, distances to it in
:mod:`hertzfix.geometry.mesh.distance`, the tip's reach in :mod:`hertzfix.geometry.reach`.

Units: the mesh is scaled to metres at load (``units`` names the file's unit); everything after
that is SI. Arrays are rows: points (n, 3) m, normals (n, 3). Normals of candidates point INTO
the part and curvatures are positive where the part is convex (docs/theory.md §1, §3); the mesh
itself
keeps trimesh's outward winding.
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from hertzfix.errors import InvalidInput, InvalidPart
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.mesh.repair import repair
from hertzfix.geometry.types import (
    SHARP_ANGLE,
    Candidates,
    RegionInfo,
    radius_of_gyration,
)

__all__ = [
    "radius_of_gyration",
    "UNITS",
    "Part",
    "part_geometry",
    "Candidates",
    "RegionInfo",
    "load_part",
    "sample_candidates",
    "near_edge",
    "closest_points",
    "keep_out_normal",
    "keep_out_box",
]

#: Length of one file unit in metres.
UNITS: dict[str, float] = {"um": 1e-6, "mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}
_FORMATS = ("stl", "obj", "ply")


@dataclass(frozen=True, eq=False)
class Part:
    """A validated, watertight, outward-wound part mesh in metres.

    Attributes
    ----------
    mesh : trimesh.Trimesh    in m, outward winding, watertight.
    path : str                the file it came from.
    units : str               the file's length unit (mm, cm, m, in).
    sha256 : str              hash of the file's bytes (hex).
    repairs : tuple of str    what was repaired at load, in order (empty if nothing).
    geometry : object or None the surface model (interfaces section A: ``kind``, ``sample``,
                              ``evaluate``, ``regions``); for meshes a
                              :class:`hertzfix.geometry.regions.MeshGeometry`, built on first use by
                              :func:`part_geometry`.
    """

    mesh: trimesh.Trimesh
    path: str
    units: str
    sha256: str
    repairs: tuple[str, ...] = ()
    geometry: object | None = None

    def mass_properties(self, material) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, centre of mass and inertia about the centre of mass, for a uniform density.

        Parameters
        ----------
        material : Material or float   a material with ``.density`` (kg/m^3), or the density.

        Returns
        -------
        mass : float, kg
        center_of_mass : (3,) float, m
        inertia : (3, 3) float, kg m^2   about the centre of mass, in the part's axes.
        """
        density = float(getattr(material, "density", material))
        if not math.isfinite(density) or density <= 0:
            raise InvalidInput(f"{self.path}: mass properties need a positive finite density, "
                               f"got {density!r}")
        # [issue 13] a B-rep part integrates its exact solid instead of the tessellation
        if self.geometry is not None and hasattr(self.geometry, "mass_properties"):
            return self.geometry.mass_properties(density)
        props = trimesh.triangles.mass_properties(self.mesh.triangles, density=density)
        return (float(props["mass"]), np.asarray(props["center_mass"], dtype=float),
                np.asarray(props["inertia"], dtype=float))

    def radius_of_gyration(self, material=1.0) -> float:
        """Characteristic length ℓ = sqrt(tr(I_c) / (2 m)), m: the RMS distance of the mass from
        the centre of mass (independent of the density; docs/theory.md §8 needs some ℓ)."""
        mass, _, inertia = self.mass_properties(material)
        return radius_of_gyration(mass, inertia)


# ---------------------------------------------------------------------------------------- loading

def _header_face_count(path: Path, data_head: bytes, size: int, fmt: str) -> int | None:
    """Face count from the file header where cheap, else None. Raises on a corrupt binary STL."""
    if fmt == "stl":
        if size < 84:
            if data_head.lstrip().lower().startswith(b"solid"):
                return None  # a (tiny) ASCII STL
            raise InvalidPart(f"{path}: binary STL shorter than its 84-byte header ({size} bytes)")
        (count,) = struct.unpack("<I", data_head[80:84])
        if size == 84 + 50 * count:
            return count
        if data_head.lstrip().lower().startswith(b"solid"):
            return None  # ASCII STL; its size says nothing exact
        raise InvalidPart(f"{path}: truncated or corrupt binary STL: the header says {count} "
                          f"faces ({84 + 50 * count} bytes), the file has {size} bytes")
    if fmt == "ply":
        head = data_head.split(b"end_header")[0]
        for line in head.splitlines():
            words = line.split()
            if len(words) == 3 and words[0] == b"element" and words[1] == b"face":
                try:
                    return int(words[2])
                except ValueError:
                    raise InvalidPart(f"{path}: PLY header has a bad face count {line!r}") from None
    return None


def load_part(path, units: str = "mm", max_faces: int = 5_000_000,
              largest_body: bool = False) -> Part:
    """Load, validate and repair a part mesh (STL, OBJ or PLY), scaled to metres.

    Parameters
    ----------
    path : str or Path          the mesh file.
    units : {'mm', 'cm', 'm', 'in'}   the file's length unit.
    max_faces : int             refuse larger meshes (checked from the header where cheap).
    largest_body : bool         keep only the largest body (by area) of a mesh of several
                                bodies, instead of refusing it.

    Returns
    -------
    Part

    Raises
    ------
    InvalidPart
        The file is missing, unreadable, of an unknown type, empty, not a mesh, has non-finite
        vertices, too many faces, or is not a closed volume even after repair. The message names
        the file. Repairs made (degenerate or duplicate faces removed, winding fixed, holes filled,
        inside-out mesh inverted) are listed in ``Part.repairs``.
    """
    if units not in UNITS:
        raise InvalidInput(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in _FORMATS:
        raise InvalidPart(f"{path}: unsupported mesh format {path.suffix!r}; expected "
                          f"{', '.join('.' + f for f in _FORMATS)}")
    try:
        size = os.stat(path).st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if size == 0:
        raise InvalidPart(f"{path}: the file is empty")
    count = _header_face_count(path, head, size, fmt)
    if count is not None and count > max_faces:
        raise InvalidPart(f"{path}: {count} faces is more than max_faces={max_faces}")
    if count == 0:
        raise InvalidPart(f"{path}: the mesh has no faces")
    with open(path, "rb") as fh:
        data = fh.read()
    digest = hashlib.sha256(data).hexdigest()
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on bad input
        raise InvalidPart(f"{path}: cannot parse as {fmt.upper()}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise InvalidPart(f"{path}: does not contain a triangle mesh")
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise InvalidPart(f"{path}: the mesh is empty (no faces)")
    if len(mesh.faces) > max_faces:
        raise InvalidPart(f"{path}: {len(mesh.faces)} faces is more than max_faces={max_faces}")
    if not np.all(np.isfinite(mesh.vertices)):
        bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
        raise InvalidPart(f"{path}: {bad} vertices have NaN or infinite coordinates")
    mesh, repairs = repair(mesh, path, fmt, largest_body)
    mesh.apply_scale(UNITS[units])
    return Part(mesh=mesh, path=str(path), units=units, sha256=digest, repairs=tuple(repairs))



# ------------------------------------------------------------------------------------- candidates

def part_geometry(part: Part, sharp_angle: float | None = None):
    """The part's surface model (``part.geometry``), built on first use and kept on the part.

    A mesh part gets a :class:`hertzfix.geometry.regions.MeshGeometry` (regions and recognized
    surfaces); it is rebuilt when a different ``sharp_angle`` (rad) is asked for.
    """
    from hertzfix.geometry.regions import MeshGeometry

    geo = part.geometry
    want = SHARP_ANGLE if sharp_angle is None else float(sharp_angle)
    if geo is not None and (not isinstance(geo, MeshGeometry) or sharp_angle is None
                            or abs(geo.sharp_angle - want) < 1e-12):
        return geo
    geo = MeshGeometry(part.mesh, want)
    object.__setattr__(part, "geometry", geo)   # a cache of derived data, like trimesh's
    return geo


def sample_candidates(part: Part, n: int = 2000, seed: int = 0, radius: float | None = None,
                      sharp_angle: float | None = None, seg=None) -> Candidates:
    """Evenly spaced candidate contact points with normals, curvatures and edge distances.

    Points come from the part's surface model (``part_geometry(part).sample``: for meshes
    ``trimesh.sample.sample_surface_even``, rejection to a minimum spacing, so fewer than ``n``
    may come back; deterministic for a seed). Normals, curvatures and directions come from the
    recognized surface of each point's region (exact on planes, cylinders, cones, spheres and
    tori; a local fit of vertex positions on freeform regions; see
    :mod:`hertzfix.geometry.regions`).

    Parameters
    ----------
    part : Part
    n : int                   number of points asked for.
    seed : int                random seed.
    radius : float, m, optional    minimum spacing (default: trimesh's, from the area and n).
    sharp_angle : float, rad, optional   normal jump above which a region boundary is a sharp
                              edge (default 20°).
    seg : ignored             (kept for callers of the former facet-based estimator).

    Returns
    -------
    Candidates
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InvalidInput(f"n must be a positive integer, got {n!r}")
    geo = part_geometry(part, sharp_angle)
    if getattr(geo, "kind", None) == "mesh":
        return geo.sample(int(n), seed=seed, radius=radius)
    return geo.sample(int(n), seed)


# ---------------------------------------------------------------------------------------- filters
# Each filter returns an (n,) bool mask that is True where its name is true; combine them, e.g.
# ``keep = ~near_edge(c, a) & reach.reachable(part, c, r, L) & ~keep_out_box(c, lo, hi)``, then
# ``c.select(keep)``.

def near_edge(cands: Candidates, min_distance: float) -> np.ndarray:
    """True where a point is closer than ``min_distance`` (m) to a sharp edge.

    Use the contact radius (the semi-axis a of the Hertz ellipse, plus a margin) as
    ``min_distance``: there the contact ellipse would cross the edge.

    Returns
    -------
    (n,) bool
    """
    return np.asarray(cands.edge_distance) < float(min_distance)



def keep_out_normal(cands: Candidates, direction, angle: float) -> np.ndarray:
    """True where the OUTWARD normal (−normals) is within ``angle`` of ``direction``.

    E.g. ``direction = (0, 0, -1)``, ``angle = math.radians(30)``: the faces the part rests on.
    (The command line takes the angle in degrees and converts it.)

    Parameters
    ----------
    cands : Candidates
    direction : (3,) float       any length > 0.
    angle : float, rad           in (0, π].

    Returns
    -------
    (n,) bool
    """
    d = np.asarray(direction, dtype=float).reshape(-1)
    norm = np.linalg.norm(d) if d.shape == (3,) else 0.0
    if not (norm > 0 and np.isfinite(norm)):
        raise InvalidInput(f"direction must be a nonzero finite 3-vector, got {direction!r}")
    cos = -np.asarray(cands.normals) @ (d / norm)
    return cos >= np.cos(float(angle))


def keep_out_box(cands: Candidates, lo, hi) -> np.ndarray:
    """True where a point lies in the axis-aligned box lo <= p <= hi (m, (3,) each).

    Returns
    -------
    (n,) bool
    """
    lo = np.asarray(lo, dtype=float).reshape(-1)
    hi = np.asarray(hi, dtype=float).reshape(-1)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(lo > hi):
        raise InvalidInput(f"keep-out box needs lo <= hi, two 3-vectors in m; got {lo}, {hi}")
    p = np.asarray(cands.points)
    return np.all((p >= lo) & (p <= hi), axis=1)


def part_from_trimesh(mesh: trimesh.Trimesh, units: str = "mm",
                      max_faces: int = 5_000_000) -> Part:
    """A :class:`Part` from a mesh already in memory, validated and repaired as :func:`load_part`
    validates a file.

    The mesh goes through exactly the path a file takes (it is written to a temporary binary PLY
    with float64 vertices — trimesh's own PLY export rounds them to float32 — and loaded with
    :func:`load_part`), so every check, repair and message is the same; the caller's mesh is not
    modified.

    Parameters
    ----------
    mesh : trimesh.Trimesh      vertex coordinates in ``units``.
    units : {'mm', 'cm', 'm', 'in'}   the mesh's length unit.
    max_faces : int             refuse larger meshes.

    Returns
    -------
    Part
        ``path`` is the mesh's ``metadata['file_path']`` (or ``file_name``, else ``"<Trimesh>"``);
        ``sha256`` hashes the exported PLY (the same mesh always gives the same hash).

    Raises
    ------
    InvalidPart
        Not a ``trimesh.Trimesh``, or a mesh :func:`load_part` would refuse; the message names
        the mesh by its label instead of the temporary file.
    """
    import tempfile
    from dataclasses import replace

    if not isinstance(mesh, trimesh.Trimesh):
        raise InvalidPart(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
    meta = getattr(mesh, "metadata", None) or {}
    label = str(meta.get("file_path") or meta.get("file_name") or "<Trimesh>")
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise InvalidPart(f"{label}: the mesh is empty (no faces)")
    if len(mesh.faces) > max_faces:
        raise InvalidPart(f"{label}: {len(mesh.faces)} faces is more than max_faces={max_faces}")
    if not np.all(np.isfinite(mesh.vertices)):
        bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
        raise InvalidPart(f"{label}: {bad} vertices have NaN or infinite coordinates")
    data = _ply_float64(np.asarray(mesh.vertices, dtype="<f8"), np.asarray(mesh.faces))
    with tempfile.TemporaryDirectory(prefix="hertzfix-") as tmp:
        path = Path(tmp) / "mesh.ply"
        path.write_bytes(data)
        try:
            part = load_part(path, units=units, max_faces=max_faces)
        except InvalidPart as exc:
            raise InvalidPart(str(exc).replace(str(path), label)) from None
    return replace(part, path=label)


def _ply_float64(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """A binary little-endian PLY of a triangle mesh with double-precision vertices."""
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
            "property double x\nproperty double y\nproperty double z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    rows["n"] = 3
    rows["v"] = faces
    return head.encode("ascii") + vertices.tobytes() + rows.tobytes()



__all__.append("part_from_trimesh")   # added after the others (issue 14)
