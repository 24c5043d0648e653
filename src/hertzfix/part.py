"""A part from a CAD mesh: loading and validation, mass properties, contact candidates and filters.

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
import weakref
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .errors import InvalidInput, InvalidPart
from .quality import radius_of_gyration

__all__ = [
    "UNITS",
    "Part",
    "part_geometry",
    "Candidates",
    "RegionInfo",
    "load_part",
    "sample_candidates",
    "near_edge",
    "reachable",
    "closest_points",
    "tip_clearance",
    "surface_points",
    "CLEARANCE_TOLERANCE",
    "keep_out_normal",
    "keep_out_box",
]

#: Length of one file unit in metres.
UNITS: dict[str, float] = {"um": 1e-6, "mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}
_FORMATS = ("stl", "obj", "ply")
#: A face whose area is below this fraction of (mesh extent)² is degenerate: 1e-14 is ~100 ulp of
#: the squared extent, far below any real facet (a 1 µm² facet on a 1 m part is 1e-12).
_DEGENERATE_AREA_REL = 1e-14
#: A part whose volume is below this fraction of its bounding-box volume is "no volume" (a sheet
#: closed on itself); real parts, even thin-walled, are above 1e-4.
_MIN_VOLUME_REL = 1e-9
#: Cracks between CAD faces are closed within this fraction of the bounding diagonal: 2e-6 (0.13 µm
#: on a 66 mm part) is 30x the float32 rounding of the coordinates, the size of the gaps
#: SolidWorks leaves (measured: 1e-7–3e-5 mm), and far below any real feature.
CRACK_TOLERANCE_REL = 2e-6
#: Meshes with more open edges than this are not searched for cracks (a real hole, not a crack).
MAX_CRACK_EDGES = 200_000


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
                              :class:`hertzfix.regions.MeshGeometry`, built on first use by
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


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate contact points on a part, as row arrays of equal length n.

    Attributes
    ----------
    points : (n, 3) float, m         on the surface.
    normals : (n, 3) float, 1        unit, pointing INTO the part.
    k1, k2 : (n,) float, 1/m         principal curvatures of the part, k1 >= k2, + where convex.
    d1, d2 : (n, 3) float, 1         unit principal directions, ⟂ normal and to each other.
    face : (n,) int                  mesh face of each point.
    edge_distance : (n,) float, m    distance to the nearest sharp edge (inf if none).
    region : (n,) int                region (one recognized surface; see hertzfix.regions).
    flat : (n,) bool                 on a plane (k1 = k2 = 0 exactly).
    surface : (n,) str               "plane", "cylinder", "cone", "sphere", "torus" or
                                     "freeform" (default: "freeform").
    boundary_distance : (n,) float, m   distance to the nearest region boundary of any kind,
                                     sharp or tangent (default: ``edge_distance``).
    """

    points: np.ndarray
    normals: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    face: np.ndarray
    edge_distance: np.ndarray
    region: np.ndarray
    flat: np.ndarray
    surface: np.ndarray | None = None
    boundary_distance: np.ndarray | None = None

    def __post_init__(self):
        if self.surface is None:
            object.__setattr__(self, "surface",
                               np.full(len(self.points), "freeform", dtype=object))
        if self.boundary_distance is None:
            object.__setattr__(self, "boundary_distance",
                               np.array(self.edge_distance, dtype=float, copy=True))

    def __len__(self) -> int:
        return len(self.points)

    def select(self, mask) -> Candidates:
        """The candidates where ``mask`` (n,) bool is True (or at integer indices ``mask``)."""
        picked: dict[str, Any] = {f.name: None if getattr(self, f.name) is None
                                  else getattr(self, f.name)[mask] for f in fields(self)}
        return Candidates(**picked)


@dataclass(frozen=True)
class RegionInfo:
    """One smooth region of a part's surface (a B-rep face, or a recognized mesh region).

    index : int; surface : str (as ``Candidates.surface``); area : float, m²; radii : tuple of
    float, m (principal radii, inf where flat); normal : (3,) outward, planes only, else None;
    axis_point, axis_direction : (3,) or None (cylinders, cones, tori, surfaces of revolution;
    a sphere has its centre as axis_point and no direction).
    """

    index: int
    surface: str
    area: float
    radii: tuple
    normal: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    axis_direction: np.ndarray | None = None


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
    mesh, repairs = _repair(mesh, path, fmt, largest_body)
    mesh.apply_scale(UNITS[units])
    return Part(mesh=mesh, path=str(path), units=units, sha256=digest, repairs=tuple(repairs))


def _bodies_and_nonmanifold(mesh: trimesh.Trimesh) -> tuple[np.ndarray, int]:
    """Body label (F,) of each face (faces joined across shared edges) and the number of
    non-manifold edges (shared by more than two faces)."""
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1).astype(np.int64)
    key = edges[:, 0] * (int(edges.max()) + 1) + edges[:, 1]   # one int per edge: a 1-D sort
    order = np.argsort(key, kind="stable")
    sk = key[order]
    first = np.r_[True, sk[1:] != sk[:-1]]
    counts = np.diff(np.r_[np.flatnonzero(first), len(sk)])
    nonmanifold = int((counts > 2).sum())
    face_of_edge = np.repeat(np.arange(len(mesh.faces)), 3)
    inv = np.cumsum(first) - 1
    first = np.r_[True, inv[1:] != inv[:-1]]
    start = np.flatnonzero(first)
    root = np.repeat(face_of_edge[order][start], np.diff(np.r_[start, len(inv)]))
    pairs = np.stack([root, face_of_edge[order]], axis=1)
    n = len(mesh.faces)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1], nonmanifold


def _repair(mesh: trimesh.Trimesh, path: Path, fmt: str,
            largest_body: bool = False) -> tuple[trimesh.Trimesh, list[str]]:
    """Merge, clean, orient and close a mesh; refuse what cannot be held -> (mesh, repairs)."""
    repairs: list[str] = []
    n_vert = len(mesh.vertices)
    if not _merge_identical_vertices(mesh):
        mesh.merge_vertices()
    if fmt != "stl" and len(mesh.vertices) < n_vert:  # STL never shares vertices: no repair
        repairs.append(f"merged {n_vert - len(mesh.vertices)} duplicate vertices")
    extent = float(np.ptp(mesh.vertices, axis=0).max())
    if extent == 0.0:
        raise InvalidPart(f"{path}: all vertices coincide; the part has no volume")
    f = mesh.faces
    area = mesh.area_faces
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    ok &= area > _DEGENERATE_AREA_REL * extent**2
    if not ok.all():
        repairs.append(f"removed {int((~ok).sum())} degenerate faces")
        mesh.update_faces(ok)
    unique = mesh.unique_faces()
    if len(unique) < len(mesh.faces):
        repairs.append(f"removed {len(mesh.faces) - len(unique)} duplicate faces")
        mask = np.zeros(len(mesh.faces), dtype=bool)
        mask[unique] = True
        mesh.update_faces(mask)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise InvalidPart(f"{path}: no faces left after removing degenerate ones")
    open_edges = _boundary(mesh)
    if len(open_edges):
        closed = _close_cracks(mesh, CRACK_TOLERANCE_REL * float(np.linalg.norm(mesh.extents)),
                               boundary=open_edges)
        if closed:
            repairs.append(closed)
        if len(mesh.faces) == 0:
            raise InvalidPart(f"{path}: no faces left after closing cracks (every face was "
                              "narrower than the crack tolerance)")
    body, nonmanifold = _bodies_and_nonmanifold(mesh)
    n_bodies = int(body.max()) + 1
    if n_bodies > 1 and largest_body:
        keep = body == np.argmax(np.bincount(body, weights=mesh.area_faces))
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
        repairs.append(f"kept the largest of {n_bodies} bodies ({int(keep.sum())} faces)")
        body, nonmanifold = _bodies_and_nonmanifold(mesh)
        n_bodies = 1
    if n_bodies > 1 or nonmanifold:
        raise InvalidPart(f"{path}: the mesh has {n_bodies} separate "
                          f"bod{'y' if n_bodies == 1 else 'ies'} and {nonmanifold} non-manifold "
                          "edges; a part must be one closed body"
                          + (" (--largest-body plans the largest one)" if n_bodies > 1 else ""))
    if not mesh.is_watertight:
        _fill_small_holes(mesh)
        if mesh.is_watertight:
            repairs.append("filled holes")
        else:
            edges = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
            raise InvalidPart(f"{path}: the mesh is not watertight ({len(edges)} open edges "
                              "after repair); a part needs a closed surface to have a mass")
    if not mesh.is_winding_consistent:
        _fix_winding(mesh)
        if not mesh.is_winding_consistent:
            raise InvalidPart(f"{path}: face winding is inconsistent and could not be fixed "
                              "(non-orientable or non-manifold surface)")
        repairs.append("fixed inconsistent winding")
    if mesh.volume < 0:
        mesh.invert()
        repairs.append("inverted inside-out winding")
    bbox = float(np.prod(np.maximum(np.ptp(mesh.vertices, axis=0), 1e-300)))
    if not mesh.volume > _MIN_VOLUME_REL * bbox:
        raise InvalidPart(f"{path}: the closed surface encloses no volume "
                          f"({mesh.volume:.3g} file units^3)")
    return mesh, repairs


def _merge_identical_vertices(mesh: trimesh.Trimesh) -> bool:
    """Merge bit-identical vertices (what an STL writes once per facet) by a hash of their
    coordinates -> False if two different vertices share a hash (the caller then uses
    trimesh's merge). A 1-D sort of 64-bit hashes instead of trimesh's rounding and row
    grouping: 3 million vertices in a fraction of a second instead of 3 s. Near-duplicates
    (different bits) are left to the crack closing (:func:`_close_cracks`)."""
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64) + 0.0    # + 0.0: −0.0 is 0.0
    bits = v.view(np.uint64)

    def mix(z):                                      # splitmix64's finalizer
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))

    with np.errstate(over="ignore"):
        h = mix(mix(mix(bits[:, 0]) + bits[:, 1]) + bits[:, 2])
    _, first, inverse = np.unique(h, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if not np.array_equal(v[first[inverse]], v):
        return False                                 # a collision: merge the slow way
    faces = inverse[np.asarray(mesh.faces)]
    order = np.argsort(first)                        # keep the first-seen order of vertices
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    mesh.vertices = v[first[order]]
    mesh.faces = rank[faces]
    return True


def _boundary(mesh: trimesh.Trimesh, subset: np.ndarray | None = None) -> np.ndarray:
    """(k, 3) int: the boundary edges (u, v) as their face traverses them, and that face.
    With ``subset`` (face indices), only among those faces (a closed set of the edges that can
    be open: see :func:`_close_cracks`)."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    ids = np.arange(len(faces)) if subset is None else np.asarray(subset, dtype=np.int64)
    if len(ids) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    directed = faces[ids][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    key = lo * (int(hi.max()) + 1) + hi                  # one int per undirected edge
    order = np.argsort(key)
    sk = key[order]
    single = np.ones(len(sk), dtype=bool)
    same = sk[1:] == sk[:-1]
    single[1:] &= ~same
    single[:-1] &= ~same
    once = order[single]
    return np.column_stack([directed[once], ids[once // 3]])


def _close_cracks(mesh: trimesh.Trimesh, tol: float, passes: int = 8,
                  boundary: np.ndarray | None = None) -> str | None:
    """Close the cracks CAD exporters leave between faces (mutates ``mesh``) -> what was done.

    Two defects make a closed CAD tessellation look open: the same point written twice a few
    float32 roundings apart, and a T-junction (a vertex of one face's tessellation lying on an
    edge of its neighbour's). Boundary vertices within ``tol`` (m or file units) of each other
    are welded; then a boundary edge with a boundary vertex within ``tol`` of its interior is
    split there (its face becomes two, winding kept), a few passes. Nothing is moved by more
    than ``tol``, so the surface is unchanged to within it; holes wider than ``tol`` stay open.
    ``boundary``: the mesh's open edges (:func:`_boundary`), if the caller has them.
    """
    b = _boundary(mesh) if boundary is None else boundary
    if len(b) == 0 or len(b) > MAX_CRACK_EDGES:
        return None
    n_open = len(b)
    x = mesh.vertices
    bv = np.unique(b[:, :2])
    pairs = cKDTree(x[bv]).query_pairs(tol, output_type="ndarray")
    welded = 0
    if len(pairs):
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                           shape=(len(bv), len(bv)))
        label = connected_components(graph, directed=False)[1]
        rep = np.full(label.max() + 1, len(x), dtype=np.int64)
        np.minimum.at(rep, label, bv)
        remap = np.arange(len(x))
        remap[bv] = rep[label]
        welded = int((remap != np.arange(len(x))).sum())
        f = remap[mesh.faces]
        ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        mesh.faces = f[ok]
    split = 0
    # a split only re-cuts faces through vertices of the open boundary found now: the edges
    # that can be open from here on are those of the faces that touch it (and the new faces)
    if welded:
        b = _boundary(mesh)
    on_boundary = np.zeros(len(mesh.vertices), dtype=bool)
    on_boundary[b[:, :2].reshape(-1)] = True
    local = np.flatnonzero(on_boundary[mesh.faces].any(axis=1))
    for _ in range(passes if len(b) else 0):
        b = _boundary(mesh, local)
        b = b[on_boundary[b[:, 0]] & on_boundary[b[:, 1]]]
        if len(b) == 0:
            break
        x = mesh.vertices
        bv = np.unique(b[:, :2])
        a, c = x[b[:, 0]], x[b[:, 1]]
        mid, half = 0.5 * (a + c), 0.5 * np.linalg.norm(c - a, axis=1)
        tree = cKDTree(x[bv])
        hits = tree.query_ball_point(mid, half + tol)
        faces = mesh.faces.copy()
        extra, done = [], set()
        for e, near in enumerate(hits):
            fi = int(b[e, 2])
            if fi in done:
                continue
            u, w = int(b[e, 0]), int(b[e, 1])
            best = None
            for j in near:
                v = int(bv[j])
                if v in (u, w):
                    continue
                ab = c[e] - a[e]
                t = float((x[v] - a[e]) @ ab) / float(ab @ ab)
                if 0.0 < t < 1.0 and np.linalg.norm(a[e] + t * ab - x[v]) <= tol and (
                        best is None or t < best[0]):
                    best = (t, v)
            if best is None:
                continue
            v = best[1]
            tri = faces[fi].tolist()
            k = [(tri[i], tri[(i + 1) % 3]) for i in range(3)].index((u, w))
            third = tri[(k + 2) % 3]
            faces[fi] = [u, v, third]
            extra.append([v, w, third])
            done.add(fi)
        if not extra:
            break
        split += len(extra)
        local = np.concatenate([local, len(faces) + np.arange(len(extra))])
        mesh.faces = np.vstack([faces, np.asarray(extra, dtype=faces.dtype)])
    if not (welded or split):
        return None
    b = _boundary(mesh, local)
    left = int((on_boundary[b[:, 0]] & on_boundary[b[:, 1]]).sum())
    return (f"closed cracks between faces: welded {welded} vertices within {tol:.2g} and split "
            f"{split} edges at T-junctions ({n_open} open edges before, {left} after)")


def _fix_winding(mesh: trimesh.Trimesh) -> None:
    """Make face winding consistent over each connected piece (what ``trimesh.repair.fix_winding``
    does, without its networkx dependency and without a Python loop over faces).

    Two adjacent faces are consistent when they traverse their shared edge in opposite
    directions. On the doubled graph with nodes f⁺ (face f as is) and f⁻ (face f flipped), a
    consistent pair links a⁺–b⁺ and a⁻–b⁻, an inconsistent one a⁺–b⁻ and a⁻–b⁺. Face f is
    flipped when f⁻ lies in the component of r⁺, r the lowest-numbered face of f's piece; a
    piece where some f⁺ and f⁻ meet is non-orientable and left as it is.
    """
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    edge = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)
    faces = mesh.faces
    n = len(faces)

    def forward(f, u, v):                    # does face f traverse edge (u, v) as u -> v?
        rolled = np.roll(faces[f], -1, axis=1)
        return np.any((faces[f] == u[:, None]) & (rolled == v[:, None]), axis=1)

    same = forward(adj[:, 0], edge[:, 0], edge[:, 1]) == forward(adj[:, 1], edge[:, 0], edge[:, 1])
    a, b = adj[:, 0], adj[:, 1]
    rows = np.concatenate([a, a + n])
    cols = np.concatenate([np.where(same, b + n, b), np.where(same, b, b + n)])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * n, 2 * n))
    _, label = connected_components(graph, directed=False)
    if np.any(label[:n] == label[n:]):
        return                               # non-orientable piece: leave it; caller refuses
    # the root of each piece: its lowest face index; flip faces whose "flipped" node shares the
    # root's "as is" component
    piece = np.minimum(label[:n], label[n:])
    root = np.full(piece.max() + 1, n, dtype=np.int64)
    np.minimum.at(root, piece, np.arange(n))
    flip = label[n:] == label[root[piece]]
    if flip.any():
        new = faces.copy()
        new[flip] = new[flip][:, ::-1]
        mesh.faces = new


def _fill_small_holes(mesh: trimesh.Trimesh, max_edges: int = 4) -> None:
    """Close boundary loops of at most ``max_edges`` edges with a fan, wound to match.

    Does what ``trimesh.repair.fill_holes`` does (it too fills only triangles and quads) without
    its networkx dependency. Larger holes are left open: guessing a surface there would invent
    geometry, and the part is refused instead.
    """
    directed = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    once = trimesh.grouping.group_rows(np.sort(directed, axis=1), require_count=1)
    boundary = directed[once]
    # reversed boundary edges: vertex -> previous vertex along the hole
    nxt = dict(zip(boundary[:, 1].tolist(), boundary[:, 0].tolist(), strict=True))
    if len(nxt) != len(boundary):
        return  # a vertex with two boundary loops through it: not a simple hole
    new: list[list[int]] = []
    seen: set[int] = set()
    for start in nxt:
        if start in seen:
            continue
        loop = [start]
        while len(loop) <= max_edges and nxt.get(loop[-1], start) != start:
            loop.append(nxt[loop[-1]])
        seen.update(loop)
        if len(loop) <= max_edges and nxt.get(loop[-1]) == start:
            new.extend([loop[0], loop[i], loop[i + 1]] for i in range(1, len(loop) - 1))
    if new:
        mesh.faces = np.vstack([mesh.faces, np.asarray(new, dtype=mesh.faces.dtype)])


# ------------------------------------------------------------------------------------- candidates

def part_geometry(part: Part, sharp_angle: float | None = None):
    """The part's surface model (``part.geometry``), built on first use and kept on the part.

    A mesh part gets a :class:`hertzfix.regions.MeshGeometry` (regions and recognized
    surfaces); it is rebuilt when a different ``sharp_angle`` (rad) is asked for.
    """
    from .regions import SHARP_ANGLE, MeshGeometry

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
    tori; a local fit of vertex positions on freeform regions; see :mod:`hertzfix.regions`).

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
# ``keep = ~near_edge(c, a) & reachable(part, c, r, L) & ~keep_out_box(c, lo, hi)``, then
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


def reachable(part: Part, cands: Candidates, tip_radius: float, approach_length: float,
              stations: int | None = None) -> np.ndarray:
    """True where a spherical tip can come in along the inward normal and touch only there.

    Two checks, both vectorized:

    1. A ray from each point outward (along −normal) hits nothing within ``approach_length``.
    2. The tip sphere, centred at ``p − tip_radius · normal`` (touching at p) and at stations up
       to ``approach_length`` further out along the approach, has a clearance of at least
       −:data:`CLEARANCE_TOLERANCE` (1 µm) to the part (:func:`tip_clearance`: the exact distance
       to the tessellation corrected by the chord error of the facet it faces): it touches the
       part at p only and the swept tip collides with nothing on the way in.

    Parameters
    ----------
    part : Part
    cands : Candidates
    tip_radius : float, m
    approach_length : float, m   free travel needed along the approach.
    stations : int, optional     sphere positions along the approach (default: spacing ≤ r/2,
                                 at most 64).

    Returns
    -------
    (n,) bool
    """
    r, length = float(tip_radius), float(approach_length)
    if not (r > 0 and math.isfinite(r)) or not (length >= 0 and math.isfinite(length)):
        raise InvalidInput(f"tip_radius must be > 0 and approach_length >= 0 (m), got {r!r}, "
                           f"{length!r}")
    mesh = part.mesh
    p = np.asarray(cands.points, dtype=float)
    out = -np.asarray(cands.normals, dtype=float)
    n = len(p)
    if n == 0:
        return np.zeros(0, dtype=bool)
    ok = np.ones(n, dtype=bool)
    scale = float(mesh.scale)
    if length > 0:
        eps = 1e-9 * scale  # step off the surface so the ray does not hit its own facet
        loc, ray_idx, _ = mesh.ray.intersects_location(p + eps * out, out, multiple_hits=True)
        if len(ray_idx):
            dist = np.einsum("ij,ij->i", loc - p[ray_idx], out[ray_idx])
            # hits within 1e-7 of the part's scale are the point's own facet (seen at ~1e-16)
            blocked = (dist > 1e-7 * scale) & (dist < length)
            ok[np.unique(ray_idx[blocked])] = False
    if stations is None:
        stations = int(min(64, max(1, math.ceil(length / (0.5 * r))) + 1)) if length > 0 else 1
    s = np.linspace(0.0, length, stations) if stations > 1 else np.zeros(1)
    # the tip touches the recognized surface: start from the point's projection onto it (a
    # point on a facet lies up to the facet's chord error off the surface)
    q = surface_points(part, p)
    centres = (q[:, None, :] + (r + s)[None, :, None] * out[:, None, :]).reshape(-1, 3)
    margin = tip_clearance(part, centres, r).reshape(n, len(s))
    ok &= (margin >= -CLEARANCE_TOLERANCE).all(axis=1)
    return ok


#: Tip clearance tolerance, m: the tip sphere may come this close beyond the part's surface
#: (after the facets' own chord error is allowed for): 1 µm, far below any locator's tolerance
#: and above the float32 rounding of CAD coordinates (~0.01 µm on a 100 mm part).
CLEARANCE_TOLERANCE: float = 1e-6


def surface_points(part: Part, points) -> np.ndarray:
    """Points (n, 3) m projected onto the recognized surface of the region of the facet
    nearest to each (freeform regions: onto their local fit)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return p.copy()
    geo = part_geometry(part)
    if getattr(geo, "kind", None) != "mesh":
        return p.copy()                      # other surface models place points on it already
    face = closest_points(part.mesh, p)[2]
    return geo.evaluate(p, geo.face_region[face], project=True, face=face).points


def tip_clearance(part: Part, centres, tip_radius: float) -> np.ndarray:
    """Clearance (m) of tip spheres of radius ``tip_radius`` centred at ``centres`` (n, 3).

    The exact distance from each centre to the tessellation (libigl AABB tree), minus the tip
    radius, plus the chord error of the facet it comes closest to (how far that facet lies
    inside the recognized surface it tessellates; see :mod:`hertzfix.regions`): the clearance
    to the part's true surface, with no slack that grows with facet size. Negative: the tip
    enters the part.

    Returns
    -------
    (n,) float, m
    """
    _, dist, face = closest_points(part.mesh, centres)
    chord = getattr(part_geometry(part), "chord_error", None)
    extra = np.asarray(chord)[face] if chord is not None else 0.0
    return dist - float(tip_radius) + extra


#: libigl AABB trees by id(mesh): (weak reference to the mesh, its trimesh hash, V, F, tree).
_TREES: dict = {}


def _aabb(mesh: trimesh.Trimesh):
    """The mesh's libigl AABB tree, built once per mesh and rebuilt if the mesh changed.

    Building the tree is the expensive part of a distance query on a large mesh (~0.3 s at
    100,000 faces); reach checks and refinement query the same mesh many times.
    """
    import igl

    key = hash(mesh)                  # trimesh's hash of vertices and faces (cached by trimesh)
    hit = _TREES.get(id(mesh))
    if hit is not None and hit[0]() is mesh and hit[1] == key:
        return hit[2], hit[3], hit[4]
    for k in [k for k, v in _TREES.items() if v[0]() is None]:
        del _TREES[k]
    V = np.ascontiguousarray(mesh.vertices, dtype=float)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    tree = igl.AABB()
    tree.init(V, F)
    _TREES[id(mesh)] = (weakref.ref(mesh), key, V, F, tree)
    return V, F, tree


def closest_points(mesh: trimesh.Trimesh, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points on the mesh surface (what ``trimesh.proximity.closest_point`` returns, via
    a cached libigl AABB tree: ~100x faster on large meshes when called repeatedly).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : (n, 3) float, m

    Returns
    -------
    closest : (n, 3) float, m    on the surface.
    distance : (n,) float, m     unsigned.
    face : (n,) int              the face each closest point lies on.
    """
    P = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    if len(P) == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64)
    V, F, tree = _aabb(mesh)
    d2, face, closest = tree.squared_distance(V, F, P)
    return (np.asarray(closest, dtype=float), np.sqrt(np.maximum(np.asarray(d2), 0.0)),
            np.asarray(face, dtype=np.int64))


def _surface_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) from points (n, 3) to the mesh surface (cached libigl AABB tree;
    no sign: the winding-number sign of ``igl.signed_distance`` cost 4x the distance itself)."""
    return closest_points(mesh, points)[1]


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
