"""Principal curvatures of a triangulated CAD part, and the distance to its sharp edges.

Arrays are rows: points (n, 3) in m, faces (F, 3) vertex indices. Curvatures are in 1/m and, as
everywhere in hertzfix (docs/theory.md §3), POSITIVE where the part is convex. This module works
with
the mesh's OUTWARD normals (trimesh winding); :mod:`hertzfix.geometry.part` flips them to point
into the part for contacts (docs/theory.md §1).

Why not libigl alone
--------------------
``igl.principal_curvature`` fits a quadric to the k-ring of each vertex. On CAD tessellations the
vertices sit on the sharp edges (a 32-section ``trimesh.creation.cylinder`` has vertices only on
its two rims), so the k-ring straddles the cap and the side and the fit is meaningless there.
Measured on that cylinder (r = 1, h = 2, radius 5 k-ring; ``tests/test_part.py::
test_igl_is_not_enough``): at the rim vertices igl gives k_max ≈ 1.285 / r (28 % high) and
k_min ≈ 0.66 / r where the truth is 0; on an icosphere of subdivision 3 it gives 1.097 / r (10 %
high). The estimate below gives 1/r and 0 to ~1e-13 on the same cylinder, 1/r to ~1e-14 on
icospheres of any subdivision, 0 exactly on flat facets, and converges at about first order in
the mesh size on a torus (mean error 0.029, 0.0096, 0.0040 / r for 32x16, 64x32, 128x64 sections).

Method
------
1. Smooth regions: faces joined across edges whose dihedral angle is below ``SHARP_ANGLE`` (35°).
   Edges at or above it are sharp; contacts measure their distance to them.
2. Planar patches inside a region: faces joined across edges with angle below ``COPLANAR_ANGLE``.
   A planar patch is a *flat facet* (a planar CAD face: curvature exactly 0) when it is planar
   and at least ``FLAT_AREA_RATIO`` times larger than every patch it bends smoothly into.
   Otherwise it is a facet of a tessellated curved surface (a cylinder's strips, a fillet's
   strips, a sphere's triangles: all about the same size as their neighbours).
3. Curved sub-regions: the non-flat faces of a region, joined across smooth edges. Each vertex of
   a curved sub-region gets the region's vertex normal (faces of the same smooth region only);
   where the vertex also lies on a flat facet of the same smooth region (the tangent line of a
   fillet) it takes the facet's normal, since a fillet is tangent to the faces it blends.
4. At each sample point p the shape operator S (dn = S dx on the tangent plane, outward normals)
   is the least-squares fit of ``N_j − n(p) = S (x_j − p)`` over the k nearest vertices x_j of the
   same curved sub-region (k = ``NEIGHBOURS``, so the neighbourhood radius follows the
   tessellation), with n(p) the barycentric interpolation of the vertex normals, NOT renormalized.
   Vertex normals use Max's weights, which are exact for vertices on a sphere and (by symmetry of
   the rectangular strips) on a cylinder. There the normal field is linear in x (n = P(x − c)/r),
   so the fit is exact whatever the facet size: that is why a coarse CAD cylinder or fillet gives
   its true radius. On a torus the vertex normals err by O(h²) and the curvature by O(h).

Accuracy on irregular triangulations
------------------------------------
Where a boolean cut leaves slivers (the shaft's side around its milled flat) or a convex hull
triangulates a rounded box, Max's normals are no longer exact. Measured on
``examples/parts`` (3000 samples): shaft side R10 median relative error 0.25 %, 95th percentile
2.6 %, worst 7 %; housing R8 edge fillets and corner spheres 0.11 %, 3.1 %, 11 %; the bracket's
R4/R5/R6 fillets and the housing bore ≤ 1.5 % everywhere (median 1e-6). An implicit-quadric fit
to positions and normals was tried and was worse on the shaft (median 3.4 %, 95th pct. > 100 %),
because its vertices lie on two rims, a degenerate set for a quadric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = [
    "SHARP_ANGLE",
    "COPLANAR_ANGLE",
    "FLAT_AREA_RATIO",
    "NEIGHBOURS",
    "Segmentation",
    "segment_surface",
    "principal_curvatures",
    "edge_distance",
    "segments_distance",
    "SegmentIndex",
    "igl_vertex_curvatures",
]

#: Dihedral angle (rad) at and above which an edge is "sharp" (a CAD edge, not a facet of a
#: tessellated curved face). 35° sits between the coarsest fillet/cylinder facets CAD exporters
#: write (≤ ~22.5°, 16 segments per turn) and chamfers/corners (≥ 45°).
SHARP_ANGLE: float = np.radians(35.0)
#: Dihedral angle (rad) below which two faces count as coplanar: 1e-3 rad is far above the
#: noise of float32 STL coordinates (~1e-6 rad) and below any facet angle of a curved surface
#: tessellated with fewer than ~6000 segments per turn.
COPLANAR_ANGLE: float = 1e-3
#: A planar patch is a flat CAD face when its area is at least this many times the area of every
#: patch it bends smoothly into. Strips of a tessellated fillet or cylinder have about equal areas
#: (ratio ~1); a flat face next to a fillet is tens of strips wide.
FLAT_AREA_RATIO: float = 4.0
#: Number of nearest same-region vertices in the curvature fit: 3 unknowns, 2 equations per vertex;
#: 12 makes the fit over-determined by 8x and still local (about 1.5 rings of vertices).
NEIGHBOURS: int = 12
#: Weight of a flat facet's faces in a vertex normal (see step 3 of the module docstring): so large
#: that the vertex normal is the facet's normal to ~1e-9 rad.
_FLAT_WEIGHT: float = 1e9


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Smooth regions, flat facets and curvature-fit data of one mesh (see the module docstring).

    Attributes
    ----------
    face_region : (F,) int          smooth region of each face (split at sharp edges).
    face_flat : (F,) bool           face belongs to a flat facet (curvature exactly 0).
    face_curved : (F,) int          curved sub-region of each face, -1 on flat facets.
    node_vertex : (N,) int          mesh vertex of each curvature node (one per curved sub-region
                                    and vertex), sorted by ``node_key``.
    node_key : (N,) int             ``face_curved * n_vertices + vertex``, sorted.
    node_normal : (N, 3) float, 1   unit outward vertex normal used in the fit.
    sharp_segments : (m, 2, 3) float, m   end points of the sharp edges.
    sharp_angle : float, rad        threshold used.
    """

    face_region: np.ndarray
    face_flat: np.ndarray
    face_curved: np.ndarray
    node_vertex: np.ndarray
    node_key: np.ndarray
    node_normal: np.ndarray
    sharp_segments: np.ndarray
    sharp_angle: float


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label (n,) of a graph on n nodes given by edge rows pairs (e, 2)."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _corner_weights(mesh: trimesh.Trimesh) -> np.ndarray:
    """Weights (F, 3) of each face's normal in its corners' vertex normals.

    Max's weights sin(α) / (|e1| |e2|) (N. Max, "Weights for computing vertex normals from facet
    normals", J. Graphics Tools 4(2), 1999): exact for vertices on a sphere.
    """
    tri = mesh.triangles
    e1 = np.roll(tri, -1, axis=1) - tri
    e2 = np.roll(tri, 1, axis=1) - tri
    cross = np.linalg.norm(np.cross(e1, e2), axis=2)
    l1sq = np.einsum("ijk,ijk->ij", e1, e1)
    l2sq = np.einsum("ijk,ijk->ij", e2, e2)
    return cross / np.maximum(l1sq * l2sq, 1e-300)


def segment_surface(mesh: trimesh.Trimesh, sharp_angle: float = SHARP_ANGLE) -> Segmentation:
    """Split a watertight, outward-wound mesh into smooth regions and flat facets.

    Parameters
    ----------
    mesh : trimesh.Trimesh       watertight, consistently and outward wound.
    sharp_angle : float, rad     dihedral angle at and above which an edge is sharp.

    Returns
    -------
    Segmentation
    """
    n_faces, n_vert = len(mesh.faces), len(mesh.vertices)
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    ang = np.asarray(mesh.face_adjacency_angles, dtype=float)
    smooth = ang < sharp_angle
    face_region = _components(n_faces, adj[smooth])

    # planar patches and which of them are flat CAD faces
    coplanar = ang < COPLANAR_ANGLE
    patch = _components(n_faces, adj[coplanar])
    n_patch = patch.max() + 1 if n_faces else 0
    area = mesh.area_faces
    normals = mesh.face_normals
    patch_area = np.bincount(patch, weights=area, minlength=n_patch)
    mean = np.stack([np.bincount(patch, weights=area * normals[:, i], minlength=n_patch)
                     for i in range(3)], axis=1)
    mean = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-300)
    cos_dev = np.einsum("ij,ij->i", normals, mean[patch])
    patch_min_cos = np.ones(n_patch)
    np.minimum.at(patch_min_cos, patch, cos_dev)
    # a chain of tiny bends is not planar: allow twice the coplanar angle overall
    patch_planar = patch_min_cos >= np.cos(2.0 * COPLANAR_ANGLE)
    bend = smooth & (patch[adj[:, 0]] != patch[adj[:, 1]])
    pa, pb = patch[adj[bend, 0]], patch[adj[bend, 1]]
    biggest_neighbour = np.zeros(n_patch)
    np.maximum.at(biggest_neighbour, pa, patch_area[pb])
    np.maximum.at(biggest_neighbour, pb, patch_area[pa])
    patch_flat = patch_planar & (patch_area >= FLAT_AREA_RATIO * biggest_neighbour)
    face_flat = patch_flat[patch]

    # curved sub-regions: non-flat faces joined by smooth edges
    both_curved = smooth & ~face_flat[adj[:, 0]] & ~face_flat[adj[:, 1]]
    labels = _components(n_faces, adj[both_curved])
    face_curved = np.full(n_faces, -1, dtype=np.int64)
    curved = ~face_flat
    if curved.any():
        face_curved[curved] = np.unique(labels[curved], return_inverse=True)[1]

    # vertex normals per (smooth region, vertex): Max's weights, flat facets dominate
    faces = np.asarray(mesh.faces, dtype=np.int64)
    w = _corner_weights(mesh) * np.where(face_flat, _FLAT_WEIGHT, 1.0)[:, None]  # (F, 3)
    rv_key = (face_region[:, None] * n_vert + faces).ravel()
    rv_unique, rv_inv = np.unique(rv_key, return_inverse=True)
    contrib = (w[:, :, None] * normals[:, None, :]).reshape(-1, 3)
    rv_normal = np.zeros((len(rv_unique), 3))
    np.add.at(rv_normal, rv_inv, contrib)
    rv_normal /= np.maximum(np.linalg.norm(rv_normal, axis=1, keepdims=True), 1e-300)

    # curvature nodes: (curved sub-region, vertex) pairs of curved faces
    cf = np.flatnonzero(curved)
    node_key_all = (face_curved[cf, None] * n_vert + faces[cf]).ravel()
    node_key, first = np.unique(node_key_all, return_index=True)
    node_vertex = node_key % n_vert if len(node_key) else node_key
    region_of_node = np.repeat(face_region[cf], 3)[first]
    node_normal = rv_normal[np.searchsorted(rv_unique, region_of_node * n_vert + node_vertex)]

    edges = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)[~smooth]
    sharp_segments = mesh.vertices[edges].reshape(-1, 2, 3)
    return Segmentation(face_region, face_flat, face_curved, node_vertex, node_key,
                        node_normal, sharp_segments, float(sharp_angle))


def _tangent_frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit rows t1, t2 (n, 3) with (t1, t2, n) right-handed and orthonormal."""
    helper = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


def principal_curvatures(mesh: trimesh.Trimesh, points: np.ndarray, face_index: np.ndarray,
                         seg: Segmentation | None = None, neighbours: int = NEIGHBOURS):
    """Outward normals, principal curvatures and directions at points on the mesh surface.

    Parameters
    ----------
    mesh : trimesh.Trimesh          watertight, outward wound, in m.
    points : (n, 3) float, m        points on the surface.
    face_index : (n,) int           face containing each point.
    seg : Segmentation, optional    from :func:`segment_surface` (computed if not given).
    neighbours : int                vertices in each fit (see the module docstring).

    Returns
    -------
    normals : (n, 3) float, 1       unit OUTWARD normals (the smoothed field used in the fit).
    k1, k2 : (n,) float, 1/m        principal curvatures, k1 >= k2, positive where convex.
    d1, d2 : (n, 3) float, 1        unit principal directions, orthogonal to the normal and to
                                    each other (arbitrary but orthonormal where k1 == k2).
    flat : (n,) bool                point lies on a flat facet (k1 = k2 = 0 exactly).
    """
    if seg is None:
        seg = segment_surface(mesh)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    face_index = np.asarray(face_index, dtype=np.int64).reshape(-1)
    n = len(points)
    n_vert = len(mesh.vertices)
    flat = seg.face_flat[face_index]
    normals = mesh.face_normals[face_index].copy()
    k1, k2 = np.zeros(n), np.zeros(n)
    t1, t2 = _tangent_frame(normals)
    d1, d2 = t1.copy(), t2.copy()

    cur = np.flatnonzero(~flat)
    if len(cur):
        fidx = face_index[cur]
        region = seg.face_curved[fidx]
        tri_v = np.asarray(mesh.faces, dtype=np.int64)[fidx]  # (c, 3)
        node_of_corner = np.searchsorted(seg.node_key, region[:, None] * n_vert + tri_v)
        bary = trimesh.triangles.points_to_barycentric(mesh.vertices[tri_v], points[cur])
        n_raw = np.einsum("ij,ijk->ik", bary, seg.node_normal[node_of_corner])
        n_unit = n_raw / np.linalg.norm(n_raw, axis=1, keepdims=True)
        nb = np.empty((len(cur), neighbours), dtype=np.int64)
        valid = np.zeros((len(cur), neighbours), dtype=bool)
        node_region = seg.node_key // n_vert
        order = np.argsort(region, kind="stable")
        bounds = np.searchsorted(region[order], np.arange(region.max() + 2))
        for r in np.unique(region):  # one loop per curved region (vectorized inside)
            rows = order[bounds[r]:bounds[r + 1]]
            nodes = np.flatnonzero(node_region == r)
            k = min(neighbours, len(nodes))
            tree = cKDTree(mesh.vertices[seg.node_vertex[nodes]])
            _, idx = tree.query(points[cur[rows]], k=k)
            nb[rows, :k] = nodes[np.asarray(idx).reshape(len(rows), k)]
            nb[rows, k:] = nb[rows, :1]
            valid[rows, :k] = True
        s1, s2, e1, e2 = _fit_normal_field(mesh.vertices[seg.node_vertex[nb]],
                                           seg.node_normal[nb], valid, points[cur], n_raw, n_unit)
        k1[cur], k2[cur], d1[cur], d2[cur], normals[cur] = s1, s2, e1, e2, n_unit
    return normals, k1, k2, d1, d2, flat


def _fit_normal_field(x, nrm, valid, p, n_raw, n_unit):
    """Least-squares shape operator S with N_j − n_raw(p) = S (x_j − p) on the tangent plane.

    Parameters
    ----------
    x : (c, k, 3) float, m     neighbour positions.
    nrm : (c, k, 3) float, 1   their unit outward normals.
    valid : (c, k) bool        which neighbours to use.
    p : (c, 3) float, m        sample points.
    n_raw : (c, 3) float, 1    interpolated (not renormalized) normal at p.
    n_unit : (c, 3) float, 1   its unit vector (defines the tangent plane).

    Returns
    -------
    k1, k2 : (c,) float, 1/m and d1, d2 : (c, 3) float, 1.
    """
    dx = x - p[:, None, :]
    dn = nrm - n_raw[:, None, :]
    ct1, ct2 = _tangent_frame(n_unit)
    u1, u2 = np.einsum("ijk,ik->ij", dx, ct1), np.einsum("ijk,ik->ij", dx, ct2)
    w1, w2 = np.einsum("ijk,ik->ij", dn, ct1), np.einsum("ijk,ik->ij", dn, ct2)
    wt = valid.astype(float)
    # unknowns (a, b, c) of S = [[a, b], [b, c]]; rows [u1, u2, 0] -> w1, [0, u1, u2] -> w2
    zero = np.zeros_like(u1)
    r1 = np.stack([u1, u2, zero], axis=-1)
    r2 = np.stack([zero, u1, u2], axis=-1)
    ata = np.einsum("ij,ijk,ijl->ikl", wt, r1, r1) + np.einsum("ij,ijk,ijl->ikl", wt, r2, r2)
    atb = np.einsum("ij,ijk,ij->ik", wt, r1, w1) + np.einsum("ij,ijk,ij->ik", wt, r2, w2)
    abc = np.einsum("ikl,il->ik", np.linalg.pinv(ata), atb)
    s = np.stack([np.stack([abc[:, 0], abc[:, 1]], -1), np.stack([abc[:, 1], abc[:, 2]], -1)],
                 axis=1)
    evals, evecs = np.linalg.eigh(s)  # ascending
    d1 = evecs[:, 0, 1, None] * ct1 + evecs[:, 1, 1, None] * ct2
    d2 = evecs[:, 0, 0, None] * ct1 + evecs[:, 1, 0, None] * ct2
    return evals[:, 1], evals[:, 0], d1, d2


def edge_distance(seg: Segmentation, points: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Distance from each point to the nearest sharp edge of a Segmentation (see
    :func:`segments_distance`)."""
    return segments_distance(seg.sharp_segments, points, scale)


class SegmentIndex:
    """Nearest-segment queries against a fixed set of line segments (e.g. sharp edges).

    Segments are cut into pieces no longer than ``scale``; a k-d tree on the piece midpoints
    picks 8 candidates per point and the exact point-to-segment distance is taken over them. The
    result is exact unless more than 8 pieces are nearer by midpoint than the nearest piece, and
    never more than ``scale / 2`` too large. Built once, queried many times (the refinement asks
    for the edge distance of 7 points hundreds of times).

    Parameters
    ----------
    segs : (m, 2, 3) float, m       end points of the segments.
    scale : float, m, optional      longest piece (default: 1/500 of the segments' extent).
    """

    def __init__(self, segs: np.ndarray, scale: float | None = None):
        segs = np.asarray(segs, dtype=float).reshape(-1, 2, 3)
        self.empty = len(segs) == 0
        if self.empty:
            return
        a, b = segs[:, 0], segs[:, 1]
        if scale is None:
            scale = max(np.ptp(segs.reshape(-1, 3), axis=0).max() / 500.0, 1e-12)
        length = np.linalg.norm(b - a, axis=1)
        pieces = np.maximum(np.ceil(length / scale).astype(np.int64), 1)
        owner = np.repeat(np.arange(len(segs)), pieces)
        start = np.cumsum(pieces) - pieces
        local = np.arange(len(owner)) - np.repeat(start, pieces)
        s0 = local / pieces[owner]
        s1 = (local + 1) / pieces[owner]
        d = b - a
        self.pa = a[owner] + s0[:, None] * d[owner]
        self.pb = a[owner] + s1[:, None] * d[owner]
        self.tree = cKDTree(0.5 * (self.pa + self.pb))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(n,) float, m: distance of each point (n, 3) to the nearest segment (+inf if none)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self.empty:
            return np.full(len(points), np.inf)
        k = min(8, len(self.pa))
        _, idx = self.tree.query(points, k=k)
        idx = np.asarray(idx).reshape(len(points), k)
        qa, qb = self.pa[idx], self.pb[idx]  # (n, k, 3)
        e = qb - qa
        t = np.einsum("ijk,ijk->ij", points[:, None, :] - qa, e) / np.maximum(
            np.einsum("ijk,ijk->ij", e, e), 1e-300)
        closest = qa + np.clip(t, 0.0, 1.0)[..., None] * e
        return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


def segments_distance(segs: np.ndarray, points: np.ndarray,
                      scale: float | None = None) -> np.ndarray:
    """Distance from each point to the nearest of a set of line segments (see
    :class:`SegmentIndex`, built for this one query).

    Parameters
    ----------
    segs : (m, 2, 3) float, m       end points of the segments.
    points : (n, 3) float, m
    scale : float, m, optional      longest piece (default: 1/500 of the segments' extent).

    Returns
    -------
    (n,) float, m       +inf when there is no segment.
    """
    return SegmentIndex(segs, scale).distance(points)


def igl_vertex_curvatures(mesh: trimesh.Trimesh, radius: int = 5):
    """libigl's quadric-fit principal curvatures at the mesh vertices, for comparison only.

    Returns
    -------
    k_max, k_min : (V,) float, 1/m   igl's ``PV1``, ``PV2`` with the sign flipped to hertzfix's
                                     convention (positive where convex for an outward mesh).
    """
    import igl

    v = np.ascontiguousarray(mesh.vertices, dtype=float)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    _, _, pv1, pv2, _ = igl.principal_curvature(v, f, radius)
    # igl's PV1 >= PV2, positive where convex for an outward-wound mesh (checked on a sphere)
    a, b = np.asarray(pv1), np.asarray(pv2)
    return np.maximum(a, b), np.minimum(a, b)
