"""Regions of a CAD mesh and the analytic surface of each: ``part.geometry`` for meshes.

A CAD tessellation is cut into REGIONS, each one surface of the CAD model (a plane, cylinder,
cone, sphere, torus, or a freeform patch), by fitting vertex positions (the vertices of a CAD
export lie on the true surface; the facets, and above all sliver facets, do not represent its
normal). Steps, all vectorized over faces, with Python loops over regions only:

1. Smooth pieces: faces joined across edges whose dihedral angle is below the sharp angle.
   Each piece is fitted whole (:func:`hertzfix.geometry.recognize.fit_surface`, simplest surface
   first) with a residual test: every vertex within ``fit_tolerance`` (:data:`FIT_TOLERANCE_REL` of
   the part's size: float32 and ASCII rounding, far below any chord error of a curved face).
2. ATOMS: the pieces that fitted a plane, and the planar patches (faces joined where the four
   vertices of two neighbours are coplanar within the tolerance — a test of positions, immune
   to sliver normals) of the pieces that fitted nothing.
3. Region growing over atoms joined across edges below :data:`MERGE_ANGLE` (40°, so the strips
   of a coarse cylinder, 10+ segments per turn, meet even when the sharp angle splits them):
   from the smallest atom up, a seed with its neighbours (at least 3 atoms: two strips always
   fit some cylinder) that fits a curved surface grows while the union still fits. A narrow
   flat band beside a fillet does not fit the fillet's cylinder (its far vertices are off it by
   w²/2R) and stays a plane.
4. What is left: connected leftover faces fitted once more (a plane of noisy slivers), else
   FREEFORM: there normals and curvatures come from a local quadric fit of vertex positions.
5. Region boundaries: mesh edges between regions; SHARP where the regions' surface normals
   (evaluated at the edge) differ by more than the sharp angle — a 31° crease between a flat and
   a cylinder is an edge even if the facets there meet at 15°.

Per face, the CHORD ERROR (largest distance of the facet from its region's surface, at its
centroid and edge midpoints) bounds how far the tessellation deviates from the part: the
clearance check of the tip allows exactly that, not a slack growing with facet size.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from hertzfix.geometry import recognize as rc
from hertzfix.geometry.curvature import SegmentIndex
from hertzfix.geometry.types import SHARP_ANGLE, RegionInfo

__all__ = [
    "SHARP_ANGLE",
    "MERGE_ANGLE",
    "FIT_TOLERANCE_REL",
    "RegionInfo",
    "MeshGeometry",
    "local_quadric",
    "facet_sagitta_bound",
]

#: Largest facet angle (rad) across which strips are tried as one curved surface: 40° admits
#: cylinders tessellated with 9 or more segments per turn (CAD exporters write 12+), and keeps
#: 45° chamfers and 90° corners out.
MERGE_ANGLE: float = math.radians(40.0)
#: A freeform point's geometry is unknown where its local fit misses the facet by more than this
#: many facet sagitta bounds (facet_sagitta_bound, docs/theory.md Eq. 12.8): 1, the bound itself.
#: Fits that drew on another sheet miss by many times it (median 31x on a real screw export); a
#: quadric's own error passes it only on coarse tessellations (5 % of the points of a 320-facet
#: ellipsoid, up to 1.5x; none at 1280 facets), where its normals and curvatures err as well.
FIT_MISS_FACTOR: float = 1.0
#: Residual tolerance of a fit, relative to the part's bounding diagonal: 2e-6 is 0.2 µm on a
#: 100 mm part, 30x the float32 rounding of its coordinates (6e-8 relative) and 2x the rounding
#: of a 6-digit ASCII STL, and 10–1000x below the chord error of any curved CAD face.
FIT_TOLERANCE_REL: float = 2e-6
#: A planar patch inside a smooth surface is a CAD plane when at least this many times larger
#: than every patch it bends smoothly into (strips of a fillet are about equal, ratio ~1).
FLAT_AREA_RATIO: float = 4.0
#: A facet's normal counts in the checks of a fit when its altitude is at least this many fit
#: tolerances (its normal then errs by under ~1/50 rad, about 1°).
RELIABLE_ALTITUDE: float = 50.0
#: Nearest region vertices in a freeform local fit: 6 unknowns, 20 points (about two rings).
FREEFORM_NEIGHBOURS: int = 20
#: Fewest vertices of a seed of region growing: a cylinder has 5 parameters; 8 vertices (three
#: strips of a short cylinder: four lines of two) leave 3 residuals to test it.
_MIN_SEED_VERTICES: int = 8
#: Points evaluated at once on a part's surfaces (bounds the temporaries of a 1M-face part).
_CHUNK: int = 200_000
#: Seeds of region growing that may fail to fit before growing stops: bounds the time spent on
#: freeform tessellations (a planar quad mesh of a B-spline face offers thousands of seeds).
_MAX_FAILED_SEEDS: int = 300
#: Atoms fitted in one region-growing step are at most this many (bounds the cost per region).
_MAX_GROW_STEPS: int = 400


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _groups(labels: np.ndarray):
    """(order, bounds): indices sorted by label and the start of each label's run."""
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(labels.max() + 2)) if len(labels) else \
        np.zeros(1, dtype=np.int64)
    return order, bounds


def _coplanar_distance(mesh: trimesh.Trimesh, adj: np.ndarray) -> np.ndarray:
    """For each adjacent face pair (e, 2): distance (m) of its 4 vertices from coplanarity,
    3 |volume| / (largest of the tetrahedron's face areas) — a test of positions only."""
    f = np.asarray(mesh.faces, dtype=np.int64)
    a, b = f[adj[:, 0]], f[adj[:, 1]]
    # the vertex of b not in a
    not_in = ~((b[:, :, None] == a[:, None, :]).any(axis=2))
    d = b[np.arange(len(b)), np.argmax(not_in, axis=1)]
    v = mesh.vertices
    p0, p1, p2, p3 = v[a[:, 0]], v[a[:, 1]], v[a[:, 2]], v[d]
    vol6 = np.abs(np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p3 - p0))
    areas = np.stack([np.linalg.norm(np.cross(q - p, r - p), axis=1)
                      for p, q, r in ((p0, p1, p2), (p0, p1, p3), (p0, p2, p3), (p1, p2, p3))])
    return vol6 / np.maximum(areas.max(axis=0), 1e-300)


def facet_sagitta_bound(longest_edge, angle: float = MERGE_ANGLE):
    """Largest distance (m) between a facet and the smooth surface it tessellates when the
    surface's normal turns by at most ``angle`` (rad) across it (docs/theory.md Eq. 12.8): the
    sagitta of a circular arc of chord ℓ turning that angle, (ℓ/2)·tan(angle/4).

    longest_edge : (n,) float, m, the facets' longest edges ℓ. Returns (n,) float, m."""
    return 0.5 * np.asarray(longest_edge, dtype=float) * math.tan(0.25 * float(angle))


class MeshGeometry:
    """Regions and recognized surfaces of a watertight, outward mesh (in m); see the module
    docstring. Duck-typed ``part.geometry`` API: ``kind``, ``sample``, ``evaluate``,
    ``regions``; plus ``face_region``, ``params``, ``chord_error``, ``geometry_unknown``
    (freeform points whose local fit misses their facet, Eq. 12.8), ``sharp_segments``,
    ``boundary_segments`` and the distances to them.
    """

    kind = "mesh"

    def __init__(self, mesh: trimesh.Trimesh, sharp_angle: float = SHARP_ANGLE):
        self.mesh = mesh
        self.sharp_angle = float(sharp_angle)
        self.scale = float(np.linalg.norm(mesh.extents))
        self.fit_tolerance = FIT_TOLERANCE_REL * self.scale
        # plain arrays: each access of a trimesh property hashes the mesh to check its cache
        self._faces = np.asarray(mesh.faces, dtype=np.int64)
        self._vertices = np.asarray(mesh.vertices, dtype=float)
        self._face_normals = np.asarray(mesh.face_normals, dtype=float)
        self._area = np.asarray(mesh.area_faces, dtype=float)
        self._centroids = np.asarray(mesh.triangles_center, dtype=float)
        self._trees: dict = {}
        self._segment_index: tuple | None = None
        self._longest: np.ndarray | None = None
        self._build()

    # ------------------------------------------------------------------------- segmentation
    def _fit(self, faces: np.ndarray, kinds=None, polish: bool = True, chord_angle: float = 0.0,
             chords: bool = False):
        """Fit faces' vertices; with ``chord_angle`` α > 0 (rad) the tolerance grows by the
        sagitta r (1 − cos α/2) of a facet spanning α on the fitted radius r (meshes whose
        vertices are not all on the surface, e.g. convex hulls or subdivided facets). With
        ``chords``, a piece that fits nothing is tried once more allowing vertices on chords
        (:meth:`_fit_chord_vertices`). A curved fit the facets deny is refused
        (:meth:`_facets_agree`)."""
        verts = self._vertices_of(self._faces[faces])
        x = self._vertices[verts]
        fn, fa = self._face_normals[faces], self._area[faces]
        kw = {} if kinds is None else {"kinds": kinds}
        sag = 1.0 - math.cos(0.5 * chord_angle)
        tol = self.fit_tolerance + sag * self.scale
        row, res = rc.fit_surface(x, fn, fa, tol, centroids=self._centroids[faces],
                                  polish=polish, **kw)
        if row is not None and row[0] != rc.PLANE and not self._facets_agree(row, faces):
            row = None                 # a surface through the vertices that the facets deny
        if row is None and chords:
            row = self._fit_chord_vertices(faces, verts, kinds)
        if row is not None and chord_angle > 0 and row[0] != rc.PLANE:
            # the loose fit must be a curved surface the facets are chords of: radius within
            # the part's size, residual within its sagitta, and every facet (slivers aside:
            # their normals are noise) within the facet angle of the surface normal
            if row[7] > self.scale or res > self.fit_tolerance + sag * row[7]:
                return None
            n = rc.evaluate_surfaces(row[None], self._centroids[faces],
                                     np.zeros(len(faces), dtype=np.int64),
                                     projection_only=True)[1]
            dev = np.arccos(np.clip(np.einsum("ij,ij->i", n, fn), -1.0, 1.0))
            big = fa >= 0.01 * fa.mean()
            if np.any(dev[big] > chord_angle):
                return None
        return row

    def _vertices_of(self, tri: np.ndarray) -> np.ndarray:
        """Sorted unique vertex indices of an index array (np.unique by a mask: O(n), where
        sorting the 3 million indices of a million-face region is not)."""
        tri = np.asarray(tri).reshape(-1)
        if len(tri) < 0.05 * len(self._vertices):
            return np.unique(tri)
        mask = np.zeros(len(self._vertices), dtype=bool)
        mask[tri] = True
        return np.flatnonzero(mask)

    def _plane_fits(self, faces: np.ndarray, labels: np.ndarray):
        """Least-squares planes of many groups of faces at once -> (rows (P, N_PARAMS), ok (P,)).

        ``labels`` (k,) in 0..P-1 gives each of ``faces`` (k,) its group; ok where every vertex
        of the group is within the fit tolerance. The same fit as :func:`recognize.fit_plane`
        (the least eigenvector of the vertices' covariance), vectorized over groups: a freeform
        tessellation has thousands of small planar patches. Oriented like the facets."""
        mesh = self.mesh
        n_groups = int(labels.max()) + 1 if len(labels) else 0
        tri = self._faces[faces]
        nv = len(mesh.vertices)
        code = np.unique((np.repeat(labels, 3) * nv + tri.reshape(-1)).astype(np.int64))
        g, v = code // nv, code % nv
        count = np.bincount(g, minlength=n_groups).astype(float)
        x = self._vertices[v]
        c = np.stack([np.bincount(g, x[:, i], n_groups) for i in range(3)], axis=1)
        c = c / np.maximum(count, 1.0)[:, None]
        d = x - c[g]
        cov = np.empty((n_groups, 3, 3))
        for i in range(3):
            for j in range(i, 3):
                cov[:, i, j] = cov[:, j, i] = np.bincount(g, d[:, i] * d[:, j], n_groups)
        normal = np.linalg.eigh(cov)[1][:, :, 0]
        res = np.zeros(n_groups)
        np.maximum.at(res, g, np.abs(np.einsum("ij,ij->i", d, normal[g])))
        agree = np.bincount(labels, self._area[faces] * np.einsum(
            "ij,ij->i", self._face_normals[faces], normal[labels]), n_groups)
        normal[agree < 0] *= -1.0
        rows = np.zeros((n_groups, rc.N_PARAMS))
        rows[:, 0] = rc.PLANE
        rows[:, 1:4], rows[:, 4:7], rows[:, 11] = c, normal, 1.0
        return rows, res <= self.fit_tolerance

    def _reliable(self, faces: np.ndarray) -> np.ndarray:
        """(len(faces),) bool: facets whose normal is known to better than ~5°: altitude (2 ×
        area / longest edge) at least :data:`RELIABLE_ALTITUDE` fit tolerances (a normal's error
        is the vertices' rounding over the altitude; a µm-wide sliver of a 100 mm part still
        qualifies, a degenerate needle does not)."""
        tri = self.mesh.triangles[faces]
        longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
        altitude = 2.0 * self._area[faces] / np.maximum(longest, 1e-300)
        return altitude >= RELIABLE_ALTITUDE * self.fit_tolerance

    def _longest_edge(self) -> np.ndarray:
        """(V,) float, m: the longest mesh edge at each vertex (built once per mesh)."""
        if self._longest is None:
            edges = np.asarray(self.mesh.edges_unique)
            length = self.mesh.edges_unique_length
            self._longest = np.zeros(len(self._vertices))
            np.maximum.at(self._longest, edges[:, 0], length)
            np.maximum.at(self._longest, edges[:, 1], length)
        return self._longest

    def _facets_agree(self, row: np.ndarray, faces: np.ndarray) -> bool:
        """The fitted surface's normals at each reliable facet's vertices are within
        :data:`MERGE_ANGLE` of the facet's normal: a CAD facet is a chord spanning less than that.
        Vertices on two circles also lie on a torus whose tube turns 180° across each strip (its
        normals along the axis where the strips' are radial): such a fit is refused."""
        ok = self._reliable(faces)
        if not ok.any():
            return True
        f = faces[ok]
        tri = self._faces[f]
        verts, inv = np.unique(tri, return_inverse=True)
        n = rc.evaluate_surfaces(row[None], self._vertices[verts],
                                 np.zeros(len(verts), dtype=np.int64),
                                 projection_only=True)[1][inv.reshape(-1, 3)]
        cos = np.einsum("ikj,ij->ik", n, self._face_normals[f])
        if row[0] != rc.SPHERE:        # a cone's apex (on the axis) has no normal
            rho = rc._meridian(row[None], self._vertices[verts])[4]
            cos = np.where((rho > self.fit_tolerance)[inv.reshape(-1, 3)], cos, 1.0)
        return bool(np.all(cos >= math.cos(MERGE_ANGLE)))

    def _fit_chord_vertices(self, faces: np.ndarray, verts: np.ndarray, kinds) -> np.ndarray | None:
        """A sphere, cylinder or cone through most vertices, the others on CHORDS of it.

        Exporters put some vertices on the chord between two surface vertices (where another
        face's tessellation met a coarse rim: a T-vertex made conforming). Such a vertex lies on
        the concave side of the surface by at most the sagitta κ L² / 8 of its longest edge L.
        The fit is repeated on the vertices within a trimmed residual until those within the
        tolerance determine it; it is accepted when at least half of the vertices are on it and
        every other one is a chord vertex by that test (docs/theory.md §12).
        """
        curved = tuple(k for k in (rc.SPHERE, rc.CYLINDER, rc.CONE)
                       if kinds is None or k in kinds)
        if not curved or len(verts) < 2 * _MIN_SEED_VERTICES:
            return None
        x = self._vertices[verts]
        sub = faces[np.linspace(0, len(faces) - 1, min(len(faces), 2000)).astype(np.int64)]
        fn, fa = self._face_normals[sub], self._area[sub]
        cen = self._centroids[sub]
        zero = np.zeros(len(x), dtype=np.int64)
        keep = np.ones(len(x), dtype=bool)
        row = None
        longest = self._longest_edge()
        for it in range(4):
            row, _ = rc.fit_surface(x[keep], fn, fa, self.scale, kinds=curved, centroids=cen,
                                    polish=True)
            if row is None:
                return None
            d = rc.surface_distance(row[None], x, zero)
            if it == 0 and np.median(d) > longest[verts].max() ** 2 / (8.0 * row[7]):
                return None                # off by more than any chord: another surface
            on = d <= self.fit_tolerance
            if on.sum() >= max(0.5 * len(x), _MIN_SEED_VERTICES) and on[keep].all():
                break
            keep = d <= max(2.0 * float(np.median(d[keep])), self.fit_tolerance)
            if keep.sum() < _MIN_SEED_VERTICES:
                return None
        else:
            return None
        off = ~on
        if off.any():
            # signed: a chord vertex is nearer the axis (centre) than the surface
            proj, normal = rc.evaluate_surfaces(row[None], x[off], zero[off],
                                                 projection_only=True)[:2]
            radial = np.einsum("ij,ij->i", x[off] - proj, normal) * row[11]
            sag = longest[verts[off]] ** 2 / (8.0 * row[7]) + self.fit_tolerance
            if np.any(radial > self.fit_tolerance) or np.any(d[off] > sag):
                return None
        if not self._facets_agree(row, faces):
            return None
        return row

    def _build(self) -> None:
        mesh = self.mesh
        n_faces = len(mesh.faces)
        adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
        ang = np.asarray(mesh.face_adjacency_angles, dtype=float)
        area = mesh.area_faces

        region = np.full(n_faces, -1, dtype=np.int64)
        rows: list[np.ndarray] = []
        # 0. what the sharp angle splits but MERGE_ANGLE joins (a coarse cylinder, sphere or
        #    torus whose facets meet above the sharp angle) is first fitted whole
        piece = _components(n_faces, adj[ang < self.sharp_angle])
        coarse = _components(n_faces, adj[ang < MERGE_ANGLE])
        n_coarse = int(coarse.max()) + 1
        code = np.unique(coarse.astype(np.int64) * (int(piece.max()) + 1) + piece)
        n_pieces = np.bincount(code // (int(piece.max()) + 1), minlength=n_coarse)
        corder, cbounds = _groups(coarse)
        for cpt in np.flatnonzero(n_pieces > 1):
            faces = corder[cbounds[cpt]:cbounds[cpt + 1]]
            row = self._fit(faces, chords=True)
            if row is not None and row[0] != rc.PLANE:
                region[faces] = len(rows)
                rows.append(row)
        # 1. smooth pieces, each fitted whole
        piece = np.where(region < 0, piece, -1)
        keep_faces = np.flatnonzero(piece >= 0)
        piece_ids = np.full(n_faces, -1, dtype=np.int64)
        if len(keep_faces):
            piece_ids[keep_faces] = np.unique(piece[keep_faces], return_inverse=True)[1]
        order, bounds = _groups(piece_ids[keep_faces]) if len(keep_faces) else \
            (np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64))
        order = keep_faces[order]
        is_atom = np.zeros(n_faces, dtype=bool)
        atom = np.full(n_faces, -1, dtype=np.int64)
        n_atoms = 0
        unresolved = []
        self._atom_rows: dict = {}
        for p in range(len(bounds) - 1):
            faces = order[bounds[p]:bounds[p + 1]]
            row = self._fit(faces, chords=True)
            if row is None:
                unresolved.append(faces)
                continue
            if row[0] == rc.PLANE:
                atom[faces] = n_atoms            # a plane may be a strip of a coarse cylinder
                self._atom_rows[n_atoms] = row
                n_atoms += 1
            else:
                region[faces] = len(rows)
                rows.append(row)
        # 2. planar patches of the unresolved pieces
        if unresolved:
            faces_u = np.concatenate(unresolved)
            in_u = np.zeros(n_faces, dtype=bool)
            in_u[faces_u] = True
            same = piece_ids[adj[:, 0]] == piece_ids[adj[:, 1]]
            both = in_u[adj[:, 0]] & in_u[adj[:, 1]] & same
            cop = np.zeros(len(adj), dtype=bool)
            cop[both] = _coplanar_distance(mesh, adj[both]) <= self.fit_tolerance
            patch = _components(n_faces, adj[cop])
            plabel = np.unique(patch[faces_u], return_inverse=True)[1]
            prow, pok = self._plane_fits(faces_u, plabel)
            porder, pbounds = _groups(plabel)
            for q in range(len(pbounds) - 1):
                faces = faces_u[porder[pbounds[q]:pbounds[q + 1]]]
                if len(faces) > 1 and not pok[q]:   # a chain of tiny bends: single faces
                    for f in faces:
                        atom[f] = n_atoms
                        n_atoms += 1
                    continue
                atom[faces] = n_atoms
                if pok[q]:
                    self._atom_rows[n_atoms] = prow[q]
                n_atoms += 1
            is_atom[faces_u] = True
        is_atom |= atom >= 0
        # 3. region growing over atoms across edges below MERGE_ANGLE
        self._grow(adj, ang, atom, n_atoms, area, region, rows)
        # 4. leftovers. A planar atom stays a plane when it is a CAD face: bounded in part by a
        #    sharp edge (the narrow flat band beside a fillet) or FLAT_AREA_RATIO times larger
        #    than every atom it bends smoothly into; a small planar patch in the middle of a
        #    smooth surface (a planar quad of a freeform tessellation) is not. Leftover faces
        #    are joined and tried as a plane once more (a plane of noisy slivers), else FREEFORM.
        left = region < 0
        if left.any():
            idx = np.flatnonzero(left)
            counts = np.bincount(atom[idx], minlength=n_atoms)
            cad_face = self._cad_faces(adj, ang, atom, n_atoms, area, counts)
            multi = (counts[atom[idx]] > 1) & cad_face[atom[idx]]
            mf = idx[multi]
            if len(mf):
                mlabel = np.unique(atom[mf], return_inverse=True)[1]
                mrow, mok = self._plane_fits(mf, mlabel)
                mo, mb = _groups(mlabel)
                for q in range(len(mb) - 1):
                    faces = mf[mo[mb[q]:mb[q + 1]]]
                    row = self._atom_rows.get(int(atom[faces[0]]))
                    if row is None and mok[q]:
                        row = mrow[q]
                    region[faces] = len(rows)
                    rows.append(row if row is not None else rc._row(rc.FREEFORM))
            single = np.zeros(n_faces, dtype=bool)
            single[idx[~multi]] = True
            if single.any():
                both = single[adj[:, 0]] & single[adj[:, 1]] & (ang < self.sharp_angle)
                lab = _components(n_faces, adj[both])
                sidx = np.flatnonzero(single)
                slabel = np.unique(lab[sidx], return_inverse=True)[1]
                srow, sok = self._plane_fits(sidx, slabel)
                lorder, lbounds = _groups(slabel)
                for q in range(len(lbounds) - 1):
                    faces = sidx[lorder[lbounds[q]:lbounds[q + 1]]]
                    row = self._atom_rows.get(int(atom[faces[0]])) if len(faces) == 1 else None
                    if row is None and sok[q]:
                        row = srow[q]
                    region[faces] = len(rows)
                    rows.append(row if row is not None else rc._row(rc.FREEFORM))
        self._finish(region, rows, adj)

    def _cad_faces(self, adj, ang, atom, n_atoms, area, counts) -> np.ndarray:
        """(n_atoms,) bool: the atom is a CAD face (step 4 of ``_build``)."""
        ea, eb = atom[adj[:, 0]], atom[adj[:, 1]]
        cross = (ea != eb) & (ea >= 0) & (eb >= 0)
        sharp = np.zeros(n_atoms, dtype=bool)
        hard = cross & (ang >= self.sharp_angle)
        sharp[ea[hard]] = True
        sharp[eb[hard]] = True
        atom_area = np.bincount(atom[atom >= 0], weights=area[atom >= 0], minlength=n_atoms)
        soft = cross & (ang < self.sharp_angle)
        biggest = np.zeros(n_atoms)
        np.maximum.at(biggest, ea[soft], atom_area[eb[soft]])
        np.maximum.at(biggest, eb[soft], atom_area[ea[soft]])
        return sharp | (atom_area >= FLAT_AREA_RATIO * biggest)

    def _grow(self, adj, ang, atom, n_atoms, area, region, rows, loose: bool = False) -> None:
        """Step 3 of the module docstring (mutates ``region`` and ``rows``). ``loose``: the
        tolerance includes the chord error of facets spanning the largest facet angle between
        the atoms (see :meth:`_fit`)."""
        if n_atoms < 3:
            return
        ea, eb = atom[adj[:, 0]], atom[adj[:, 1]]
        link = (ea >= 0) & (eb >= 0) & (ea != eb) & (ang < MERGE_ANGLE)
        link &= (region[adj[:, 0]] < 0) & (region[adj[:, 1]] < 0)
        if not link.any():
            return
        pairs = np.unique(np.sort(np.stack([ea[link], eb[link]], axis=1), axis=1), axis=0)
        nbrs: list[list[int]] = [[] for _ in range(n_atoms)]
        for i, j in pairs.tolist():
            nbrs[i].append(j)
            nbrs[j].append(i)
        alpha = 0.0
        if loose:
            alpha = float(ang[link].max())
        has = np.flatnonzero(atom >= 0)
        a_order, a_bounds = _groups(atom[has])
        atom_faces = [has[a_order[a_bounds[k]:a_bounds[k + 1]]] for k in range(n_atoms)]
        atom_area = np.array([area[f].sum() for f in atom_faces])
        assigned = np.zeros(n_atoms, dtype=bool)
        curved = (rc.SPHERE, rc.CYLINDER, rc.CONE)   # tori only as whole smooth pieces
        verts_of = [self._vertices_of(self._faces[f]) for f in atom_faces]
        tried: set = set()
        failures = 0
        for seed in np.argsort(atom_area, kind="stable"):
            if failures > _MAX_FAILED_SEEDS:
                break                      # a freeform tessellation: stop trying seeds
            if assigned[seed] or not nbrs[seed]:
                continue
            free = sorted((j for j in nbrs[seed] if not assigned[j]), key=lambda j: -atom_area[j])
            # the seed with all its free neighbours, else with its two largest (a strip's two
            # neighbouring strips, without the small triangles that close a fillet's end)
            row = None
            for trial_set in (free, free[:2]):
                members = {int(seed), *trial_set}
                key = frozenset(members)
                if len(members) < 3 or key in tried:
                    continue
                tried.add(key)
                faces = np.concatenate([atom_faces[k] for k in members])
                if len(self._vertices_of(self._faces[faces])) < _MIN_SEED_VERTICES:
                    continue
                row = self._fit(faces, kinds=curved, polish=False, chord_angle=alpha)
                if row is not None:
                    break
                failures += 1
            if row is None:
                continue
            for _ in range(_MAX_GROW_STEPS):
                frontier = sorted({j for k in members for j in nbrs[k]
                                   if not assigned[j] and j not in members})
                if not frontier:
                    break
                # atoms already on the current surface join without a new fit
                on = [j for j in frontier
                      if self._on_surface(row, verts_of[j], alpha)]
                if on:
                    members |= set(on)
                    continue
                trial = self._fit(np.concatenate([atom_faces[k] for k in members | set(frontier)]),
                                  kinds=(int(row[0]),), chord_angle=alpha)
                if trial is None:
                    break
                members |= set(frontier)
                row = trial
            faces = np.concatenate([atom_faces[k] for k in members])
            region[faces] = len(rows)
            rows.append(row)
            assigned[list(members)] = True

    def _on_surface(self, row, verts, chord_angle: float = 0.0) -> bool:
        x = self._vertices[verts]
        d = rc.surface_distance(row[None], x, np.zeros(len(x), dtype=np.int64))
        sag = (1.0 - math.cos(0.5 * chord_angle)) * row[7]
        return bool(d.max() <= self.fit_tolerance + sag)

    def _finish(self, region: np.ndarray, rows: list, adj: np.ndarray) -> None:
        mesh = self.mesh
        self.face_region = region
        self.params = np.array(rows, dtype=float).reshape(-1, rc.N_PARAMS)
        kinds = self.params[:, 0].astype(np.int64)
        self.region_surface = np.array([rc.SURFACES[k] for k in kinds], dtype=object)
        self.region_area = np.bincount(region, weights=mesh.area_faces,
                                       minlength=len(self.params))
        # chord error per face: its centroid and edge midpoints against its region's surface
        tri = mesh.triangles

        def probes(f):                # (len(f), 4, 3): centroid and edge midpoints
            t = tri[f]
            return np.stack([t.mean(axis=1), 0.5 * (t[:, 0] + t[:, 1]),
                             0.5 * (t[:, 1] + t[:, 2]), 0.5 * (t[:, 2] + t[:, 0])], axis=1)

        chord = np.zeros(len(tri))
        face_kind = kinds[region]
        # a facet of a plane deviates from it most at a vertex (distance is affine on it)
        flat = np.flatnonzero(face_kind == rc.PLANE)
        if len(flat):
            P = self.params[region[flat]]
            d = np.abs(np.einsum("fkj,fj->fk", tri[flat] - P[:, None, 1:4], P[:, 4:7]))
            chord[flat] = d.max(axis=1)
        curved = np.flatnonzero((face_kind != rc.FREEFORM) & (face_kind != rc.PLANE))
        if len(curved):              # per region, by its closed-form distance, in chunks
            corder, cbounds = _groups(np.unique(region[curved], return_inverse=True)[1])
            for q in range(len(cbounds) - 1):
                fq = curved[corder[cbounds[q]:cbounds[q + 1]]]
                row = self.params[region[fq[0]]][None]
                for lo in range(0, len(fq), _CHUNK):
                    f = fq[lo:lo + _CHUNK]
                    d = rc.surface_distance(row, probes(f).reshape(-1, 3),
                                            np.zeros(4 * len(f), dtype=np.int64))
                    chord[f] = d.reshape(-1, 4).max(axis=1)
        free = np.flatnonzero(face_kind == rc.FREEFORM)
        if len(free):
            centroid = tri[free].mean(axis=1)
            fit = self._freeform(centroid, region[free], mesh.face_normals[free])
            # at most the sagitta bound: a fit that misses its facet by more is not a chord
            # error (it drew on another sheet, Eq. 12.8; see geometry_unknown)
            chord[free] = np.minimum(np.linalg.norm(fit[0] - centroid, axis=1),
                                     facet_sagitta_bound(self._facet_longest_edge(free)))
        self.chord_error = chord
        # boundaries: edges between regions; sharp where the surfaces' normals jump
        ra, rb = region[adj[:, 0]], region[adj[:, 1]]
        between = ra != rb
        edges = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)[between]
        seg = mesh.vertices[edges]
        mid = seg.mean(axis=1)
        na = self._normals_at(mid, ra[between], adj[between, 0])
        nb = self._normals_at(mid, rb[between], adj[between, 1])
        jump = np.arccos(np.clip(np.einsum("ij,ij->i", na, nb), -1.0, 1.0))
        sharp = jump > self.sharp_angle
        self.boundary_segments = seg.reshape(-1, 2, 3)
        self.sharp_segments = seg[sharp].reshape(-1, 2, 3)
        self.boundary_angle = jump

    def _facet_longest_edge(self, face) -> np.ndarray:
        """(len(face),) m: each facet's longest edge."""
        t = self.mesh.triangles[np.asarray(face, dtype=np.int64)]
        return np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2).max(axis=1)

    def geometry_unknown(self, points, face) -> np.ndarray:
        """(n,) bool: where the surface at points (n, 3) m on facets ``face`` (n,) is unknown: a
        freeform facet whose local fit at the point passes farther from it than FIT_MISS_FACTOR
        times the farthest smooth surface the facet could tessellate (facet_sagitta_bound,
        docs/theory.md Eq. 12.8), or whose normal turns by more than MERGE_ANGLE between the
        point and the facet's vertices (κ1 u, κ2 v along its principal directions; Eq. 12.9);
        such a fit drew its neighbours from another sheet (the far side of a thin wall, a face
        across an edge). No candidate is placed there, no
        refinement moves there, and a contact there fails verification."""
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        region = self.face_region[face]
        out = np.zeros(len(x), dtype=bool)
        free = np.flatnonzero(self.params[region, 0] == rc.FREEFORM)
        if len(free):
            f = face[free]
            out[free] = self._misses(x[free], f, self._freeform(x[free], region[free],
                                                                 self.mesh.face_normals[f]))
        return out

    def _misses(self, x, face, fit) -> np.ndarray:
        """geometry_unknown at freeform points x (n, 3) on facets ``face`` (n,), from their local
        fit ``fit`` (local_quadric's proj, normal, k1, k2, d1, d2)."""
        proj, _, k1, k2, d1, d2 = fit
        miss = (np.linalg.norm(proj - x, axis=1)
                > FIT_MISS_FACTOR * facet_sagitta_bound(self._facet_longest_edge(face)))
        # the fitted surface's normal turn from the point to the facet's vertices (its
        # curvatures times the offsets along their directions): a facet is a chord spanning
        # less than MERGE_ANGLE, so a fit turning more across it is not its surface
        w = self.mesh.triangles[face] - proj[:, None]
        turn = np.hypot(k1[:, None] * np.einsum("nkj,nj->nk", w, d1),
                        k2[:, None] * np.einsum("nkj,nj->nk", w, d2)).max(axis=1)
        return miss | (turn > MERGE_ANGLE)

    def _normals_at(self, x, region, face):
        """Outward unit normals of the regions' surfaces at points x (facet normals where
        freeform)."""
        n = np.array(self.mesh.face_normals[face], dtype=float)
        ok = self.params[region, 0] != rc.FREEFORM
        if ok.any():
            n[ok] = rc.evaluate_surfaces(self.params, x[ok], region[ok], projection_only=True)[1]
        return n

    # ------------------------------------------------------------------------ freeform fits
    def _region_tree(self, r: int):
        hit = self._trees.get(r)
        if hit is None:
            faces = np.flatnonzero(self.face_region == r)
            verts = np.unique(np.asarray(self.mesh.faces)[faces])
            hit = (verts, cKDTree(self.mesh.vertices[verts]))
            self._trees[r] = hit
        return hit

    def _freeform(self, x, region, face_normal):
        """Local quadric fits at points x (n, 3) of freeform regions; see :func:`local_quadric`."""
        n = len(x)
        k = FREEFORM_NEIGHBOURS
        nb = np.zeros((n, k, 3))
        valid = np.zeros((n, k), dtype=bool)
        order, bounds = _groups(region)
        for r in np.unique(region):
            rows = order[bounds[r]:bounds[r + 1]]
            verts, tree = self._region_tree(int(r))
            kk = min(k, len(verts))
            _, idx = tree.query(x[rows], k=kk)
            idx = np.asarray(idx).reshape(len(rows), kk)
            nb[rows, :kk] = self.mesh.vertices[verts[idx]]
            nb[rows, kk:] = nb[rows, :1]
            valid[rows, :kk] = True
        return local_quadric(x, nb, valid, face_normal)

    # ----------------------------------------------------------------------------- the API
    def evaluate(self, points, region, project: bool = True, face=None):
        """Geometry at points (n, 3) m of regions (n,): the interfaces' ``geometry.evaluate``.

        Each point is projected onto its region's recognized surface (``project=False`` keeps
        the given points, e.g. points on the tessellation, and evaluates at their projection).

        Returns
        -------
        Candidates   normals INTO the part (docs/theory.md §1), curvatures + where convex (§3).
        """
        return self.evaluate_known(points, region, project, face)[0]

    def evaluate_known(self, points, region, project: bool = True, face=None):
        """:meth:`evaluate` and :meth:`geometry_unknown` of the same points, from one local fit
        of the freeform ones: (Candidates, (n,) bool unknown)."""
        from hertzfix.geometry.types import Candidates

        x = np.asarray(points, dtype=float).reshape(-1, 3)
        region = np.asarray(region, dtype=np.int64).reshape(-1)
        if face is None:
            from hertzfix.geometry.mesh.distance import closest_points
            face = closest_points(self.mesh, x)[2]
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        proj, n_out, k1, k2, d1, d2 = rc.evaluate_surfaces(self.params, x, region)
        free = self.params[region, 0] == rc.FREEFORM
        unknown = np.zeros(len(x), dtype=bool)
        if free.any():
            fit = self._freeform(x[free], region[free], self.mesh.face_normals[face[free]])
            proj[free], n_out[free], k1[free], k2[free], d1[free], d2[free] = fit
            unknown[free] = self._misses(x[free], face[free], fit)
        kinds = self.params[region, 0].astype(np.int64)
        if self._segment_index is None:
            self._segment_index = (SegmentIndex(self.sharp_segments),
                                   SegmentIndex(self.boundary_segments))
        edist = self._segment_index[0].distance(proj)
        bdist = self._segment_index[1].distance(proj)
        return Candidates(points=proj if project else x, normals=-n_out, k1=k1, k2=k2, d1=d1,
                          d2=d2, face=face, edge_distance=edist, region=region,
                          flat=kinds == rc.PLANE,
                          surface=np.array([rc.SURFACES[k] for k in kinds], dtype=object),
                          boundary_distance=bdist), unknown

    def sample(self, n: int, seed: int = 0, radius: float | None = None):
        """Evenly spaced points on the tessellation (``trimesh.sample.sample_surface_even``,
        uniform in area, deterministic for a seed), evaluated on their regions' surfaces; the
        points stay on the facets (the tessellation the user sees), within the chord error of
        the surface. Points where :meth:`geometry_unknown` are dropped (fewer than ``n`` return)."""
        points, face = trimesh.sample.sample_surface_even(self.mesh, int(n), radius=radius,
                                                          seed=seed)
        face = np.asarray(face, dtype=np.int64)
        cands, unknown = self.evaluate_known(np.asarray(points, dtype=float),
                                             self.face_region[face], project=False, face=face)
        return cands.select(~unknown)                   # no candidate where it is unknown

    def regions(self) -> list[RegionInfo]:
        """One :class:`RegionInfo` per region, in region order."""
        out = []
        for i, row in enumerate(self.params):
            kind = int(row[0])
            c, a = row[1:4].copy(), row[4:7].copy()
            sg = row[11]
            normal = axis_point = axis_dir = None
            if kind == rc.PLANE:
                radii, normal = (math.inf, math.inf), a
            elif kind == rc.CYLINDER:
                radii, axis_point, axis_dir = (sg * row[7], math.inf), c, a
            elif kind == rc.CONE:
                radii, axis_point, axis_dir = (sg * row[7], math.inf), c, a
            elif kind == rc.SPHERE:
                radii, axis_point = (sg * row[7], sg * row[7]), c
            elif kind == rc.TORUS:
                radii, axis_point, axis_dir = (sg * row[7], sg * (row[10] + row[7])), c, a
            else:
                radii = (math.nan, math.nan)
            out.append(RegionInfo(i, rc.SURFACES[kind], float(self.region_area[i]),
                                  tuple(float(r) for r in radii), normal, axis_point, axis_dir))
        return out


def _solve_normal_equations(ata: np.ndarray, atb: np.ndarray) -> np.ndarray:
    """Least-squares coefficients (n, k) from normal equations ata (n, k, k), atb (n, k), by a
    batched Cholesky solve with a ridge of 1e-10 of the mean eigenvalue (5x cheaper than a
    pseudo-inverse; like one with rcond 1e-10 it damps the directions too few or collinear
    neighbours leave undetermined)."""
    k = ata.shape[-1]
    ridge = 1e-10 * np.trace(ata, axis1=1, axis2=2) / k + 1e-300
    c = np.linalg.cholesky(ata + ridge[:, None, None] * np.eye(k))
    y = np.linalg.solve(c, atb[..., None])
    return np.linalg.solve(np.swapaxes(c, -1, -2), y)[..., 0]


def local_quadric(x, nb, valid, face_normal, iterations: int = 2):
    """Surface geometry at points from a local quadric fit of neighbouring vertex POSITIONS
    (docs/theory.md §3), robust to slivers: no facet or vertex normal enters but for the sign.

    In the frame (t1, t2, n) at each point, h(u, v) = f + d u + e v + a u² + b u v + c v² is
    fitted to the neighbours by least squares; the point moves to the surface (+f n), the frame
    turns to the fitted normal, and the fit is repeated (``iterations``). Curvatures are the
    eigenvalues of −[[2a, b], [b, 2c]] (positive where convex for an outward n).

    Parameters
    ----------
    x : (n, 3) float, m          points near the surface.
    nb : (n, k, 3) float, m      their neighbouring vertices (on the surface).
    valid : (n, k) bool          which neighbours count.
    face_normal : (n, 3) float   any outward-ish normal per point (orientation only).

    Returns
    -------
    proj (n, 3) m, normal (n, 3) outward unit, k1, k2 (n,) 1/m (k1 >= k2), d1, d2 (n, 3).
    """
    x = np.asarray(x, dtype=float).copy()
    w = valid.astype(float)
    # initial normal: least principal axis of the neighbours (PCA), oriented by the facet
    cen = (nb * w[..., None]).sum(1) / np.maximum(w.sum(1, keepdims=True), 1)
    dz = (nb - cen[:, None]) * w[..., None]
    cov = np.einsum("nki,nkj->nij", dz, dz)
    n = np.linalg.eigh(cov)[1][:, :, 0]
    n *= np.sign(np.einsum("ij,ij->i", n, face_normal) + 1e-300)[:, None]
    k1 = k2 = None
    for _ in range(max(1, iterations)):
        helper = np.where((np.abs(n[:, :1]) < 0.9), [[1.0, 0, 0]], [[0, 1.0, 0]])
        t1 = np.cross(n, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(n, t1)
        d = nb - x[:, None]
        u = np.einsum("nkj,nj->nk", d, t1)
        v = np.einsum("nkj,nj->nk", d, t2)
        h = np.einsum("nkj,nj->nk", d, n)
        # in units of the neighbourhood's size, so that the normal equations are well scaled
        sc = np.maximum(np.sqrt((w * (u * u + v * v)).sum(1) / np.maximum(w.sum(1), 1)), 1e-300)
        us, vs = u / sc[:, None], v / sc[:, None]
        A = np.stack([np.ones_like(us), us, vs, us * us, us * vs, vs * vs], axis=-1) * w[..., None]
        ata = np.einsum("nki,nkj->nij", A, A)
        atb = np.einsum("nki,nk->ni", A, h * w)
        coef = _solve_normal_equations(ata, atb)
        coef = coef / np.stack([np.ones_like(sc), sc, sc, sc**2, sc**2, sc**2], axis=1)
        f, gd, ge = coef[:, 0], coef[:, 1], coef[:, 2]
        x = x + f[:, None] * n
        newn = n - gd[:, None] * t1 - ge[:, None] * t2
        newn /= np.linalg.norm(newn, axis=1, keepdims=True)
        H = np.stack([np.stack([2 * coef[:, 3], coef[:, 4]], -1),
                      np.stack([coef[:, 4], 2 * coef[:, 5]], -1)], axis=1)
        evals, evecs = np.linalg.eigh(-H)      # ascending
        k1, k2 = evals[:, 1], evals[:, 0]
        e1 = evecs[:, 0, 1, None] * t1 + evecs[:, 1, 1, None] * t2
        n = newn
    # principal directions orthogonal to the final normal
    e1 = e1 - np.einsum("ij,ij->i", e1, n)[:, None] * n
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n, e1)
    return x, n, k1, k2, e1, e2
