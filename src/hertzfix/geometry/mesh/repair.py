"""Repairs of a loaded triangle mesh, so that it is one closed, consistently wound body.

What CAD exports need (docs/theory.md §12): bit-identical vertices merged, degenerate and
duplicate faces removed, the cracks between CAD faces closed (vertices a few float32 roundings
apart welded, T-junctions split), winding made consistent and outward, small holes filled. A
mesh that is still not one closed body is refused with the numbers that say why (bodies,
non-manifold edges, open edges). Vectorized over faces and edges (1-D sorts of 64-bit edge
keys): a million-face mesh is repaired in a few seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from hertzfix.errors import InvalidPart

__all__ = ["repair", "CRACK_TOLERANCE_REL", "MAX_CRACK_EDGES"]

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


def _edge_keys(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The directed edges (3F, 2) of faces (F, 3), in face order, and one int64 key per
    undirected edge (3F,): sorting the keys groups a mesh's edges in a 1-D sort."""
    directed = np.asarray(faces, dtype=np.int64)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    return directed, lo * (int(hi.max()) + 1) + hi


def _bodies_and_nonmanifold(mesh: trimesh.Trimesh) -> tuple[np.ndarray, int]:
    """Body label (F,) of each face (faces joined across shared edges) and the number of
    non-manifold edges (shared by more than two faces)."""
    _, key = _edge_keys(mesh.faces)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    first = np.r_[True, sk[1:] != sk[:-1]]
    start = np.flatnonzero(first)
    counts = np.diff(np.r_[start, len(sk)])
    nonmanifold = int((counts > 2).sum())
    face_of_edge = np.repeat(np.arange(len(mesh.faces)), 3)
    root = np.repeat(face_of_edge[order][start], counts)
    pairs = np.stack([root, face_of_edge[order]], axis=1)
    n = len(mesh.faces)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1], nonmanifold


def repair(mesh: trimesh.Trimesh, path: Path, fmt: str,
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
    directed, key = _edge_keys(faces[ids])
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
