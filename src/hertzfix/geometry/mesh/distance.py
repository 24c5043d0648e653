"""Closest points and distances to a triangle mesh (libigl AABB trees, cached per mesh).

Reach checks, the tip clearance and the refinement query the same mesh thousands of times;
building its tree is the expensive part (~0.3 s at 100,000 faces), so a tree is built once per
mesh and rebuilt when the mesh changes (trimesh's content hash).
"""

from __future__ import annotations

import weakref

import numpy as np
import trimesh

__all__ = ["closest_points", "surface_distance"]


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


def surface_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) from points (n, 3) to the mesh surface (cached libigl AABB tree;
    no sign: the winding-number sign of ``igl.signed_distance`` cost 4x the distance itself)."""
    return closest_points(mesh, points)[1]
