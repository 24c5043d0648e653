"""Exact surface geometry of a B-rep solid (Open CASCADE): faces, sampling, curvature, edges.

The part's surface model for STEP files (the ``part.geometry`` API: ``kind``, ``sample``,
``evaluate``, ``regions``). A point's normal and principal curvatures come from the face's own
surface — its first and second derivatives at the point's (u, v) — not from a tessellation, so
they are exact to round-off on planes, cylinders, cones, spheres, tori, extrusions, surfaces of
revolution and B-splines alike. Edges come from the B-rep topology: a face's boundary edges, each
classified sharp or tangent from the two adjacent faces' normals along it.

Conventions (docs/theory.md §1, §3, as everywhere in hertzfix): arrays are rows, points (n, 3) in m;
candidate normals point INTO the part; a curvature is POSITIVE where the part is convex. Open
CASCADE works in its model unit (mm after reading a STEP file); ``scale`` (m per model unit)
converts at this module's edges and nothing else. Regions are B-rep faces, numbered from 0 in
the order :meth:`BrepGeometry.regions` (and ``hertzfix faces``) lists them.

Requires the ``step`` extra (``pip install 'hertzfix[step]'``, package ``cadquery-ocp-novtk``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from hertzfix.errors import InvalidPart
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.part import Candidates, RegionInfo
from hertzfix.geometry.surface import tangent_basis

__all__ = [
    "BrepGeometry",
    "SURFACE_NAMES",
    "TANGENT_ANGLE",
    "principal_curvatures_from_derivatives",
    "edge_angle",
    "tessellation_deflection",
]

#: The GeomAbs surface types as hertzfix names them (``Candidates.surface``, plan.json).
SURFACE_NAMES = {
    "GeomAbs_Plane": "plane", "GeomAbs_Cylinder": "cylinder", "GeomAbs_Cone": "cone",
    "GeomAbs_Sphere": "sphere", "GeomAbs_Torus": "torus", "GeomAbs_BSplineSurface": "bspline",
    "GeomAbs_BezierSurface": "bspline", "GeomAbs_SurfaceOfRevolution": "revolution",
    "GeomAbs_SurfaceOfExtrusion": "extrusion", "GeomAbs_OffsetSurface": "freeform",
    "GeomAbs_OtherSurface": "freeform",
}
#: An edge whose adjacent faces' normals differ by more than this anywhere along it is SHARP (the
#: contact ellipse must keep clear of it); below it the faces meet tangentially (G1), like a
#: fillet and the face it blends. CAD kernels make fillets tangent to ~1e-6 rad; 1° separates
#: those from any crease a designer draws (a 1° crease already turns the normal by 17 mm/m).
TANGENT_ANGLE: float = math.radians(1.0)
#: Points along an edge where the adjacent normals are compared (ends included).
_EDGE_SAMPLES = 9
#: Coarse polyline of an edge: chord deflection as a fraction of the part's bounding diagonal.
#: It only picks which edges to measure exactly (those within 2 deflections of the nearest).
_EDGE_POLY_DEFLECTION = 2e-3
#: det of the first fundamental form below this fraction of (|r_u| |r_v|)² is a singular point
#: (a sphere's pole, a cone's apex): no normal there, the sample is dropped.
_SINGULAR_REL = 1e-12


# ----------------------------------------------------------------------------- pure formulas

def principal_curvatures_from_derivatives(du, dv, duu, duv, dvv, inward):
    """Principal curvatures and directions from a surface's derivatives (docs/theory.md §3).

    With the first fundamental form I = [[r_u·r_u, r_u·r_v], [r_u·r_v, r_v·r_v]] and the second
    II = [[r_uu·n, r_uv·n], [r_uv·n, r_vv·n]] taken with the INWARD unit normal n, the principal
    curvatures κ are the eigenvalues of II x = κ I x (the shape operator I⁻¹ II) and the
    principal directions are d = x_u r_u + x_v r_v. With the inward normal a convex point has
    κ > 0 (sphere of radius R: κ = 1/R), the sign convention of docs/theory.md §3.

    Parameters
    ----------
    du, dv : (n, 3) float, m            first derivatives r_u, r_v (per unit parameter).
    duu, duv, dvv : (n, 3) float, m     second derivatives.
    inward : (n, 3) float, 1            unit normal pointing into the part.

    Returns
    -------
    k : (n, 2) float, 1/m       k[:, 0] >= k[:, 1].
    d : (n, 2, 3) float, 1      unit principal directions, ⟂ ``inward`` and to each other
                                (right-handed: d1 × d2 = inward).
    """
    du, dv = np.asarray(du, float), np.asarray(dv, float)
    I = np.stack([np.stack([np.einsum("ij,ij->i", du, du), np.einsum("ij,ij->i", du, dv)], -1),
                  np.stack([np.einsum("ij,ij->i", du, dv), np.einsum("ij,ij->i", dv, dv)], -1)],
                 -2)
    L = np.einsum("ij,ij->i", duu, inward)
    M = np.einsum("ij,ij->i", duv, inward)
    N = np.einsum("ij,ij->i", dvv, inward)
    II = np.stack([np.stack([L, M], -1), np.stack([M, N], -1)], -2)
    # II x = κ I x  ->  with I = C Cᵀ: (C⁻¹ II C⁻ᵀ) y = κ y, x = C⁻ᵀ y (symmetric eigenproblem)
    C = np.linalg.cholesky(I)
    Ci = np.linalg.inv(C)
    S = Ci @ II @ np.swapaxes(Ci, -1, -2)
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    kappa, Y = np.linalg.eigh(S)                     # ascending
    X = np.swapaxes(Ci, -1, -2) @ Y                  # (n, 2, 2): columns are (x_u, x_v)
    dirs = X[:, 0, :, None] * du[:, None, :] + X[:, 1, :, None] * dv[:, None, :]  # (n, 2, 3)
    k = kappa[:, ::-1].copy()
    d = dirs[:, ::-1].copy()
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # exact umbilics (plane, sphere) and round-off: any orthonormal tangent pair is principal
    umb = np.abs(k[:, 0] - k[:, 1]) <= 1e-12 * np.maximum(np.abs(k).max(axis=1), 1e-300)
    if umb.any():
        d[umb] = tangent_basis(inward[umb])
    # right-handed with the inward normal, and exactly ⟂ to it and to each other
    d1 = d[:, 0] - np.einsum("ij,ij->i", d[:, 0], inward)[:, None] * inward
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = np.cross(inward, d1)
    return k, np.stack([d1, d2], axis=1)


def edge_angle(normals_a, normals_b):
    """Largest angle (rad) between two faces' outward normals at matching points along an edge
    (docs/theory.md §3: the contact needs one smooth surface under its ellipse).

    normals_a, normals_b : (k, 3) float, unit   ->  float, rad in [0, π]
    """
    c = np.clip(np.einsum("ij,ij->i", normals_a, normals_b), -1.0, 1.0)
    return float(np.arccos(c).max())


def tessellation_deflection(diagonal: float) -> tuple[float, float]:
    """Linear (same unit as ``diagonal``) and angular (rad) deflection of the tessellation.

    1/2000 of the bounding diagonal (0.05 mm on a 100 mm part) keeps the facets' chord error far
    below any tip radius the reach check resolves; 0.25 rad (14°) keeps small holes round.
    """
    return 5e-4 * float(diagonal), 0.25


def _periodic_window(face, adaptor) -> tuple:
    """((middle, period) or None for u, the same for v): the middle of a face's own parameter
    domain (``BRepTools.UVBounds_s``) along each periodic direction of its surface."""
    from OCP.BRepTools import BRepTools

    umin, umax, vmin, vmax = BRepTools.UVBounds_s(face)
    u = (0.5 * (umin + umax), adaptor.UPeriod()) if adaptor.IsUPeriodic() else None
    v = (0.5 * (vmin + vmax), adaptor.VPeriod()) if adaptor.IsVPeriodic() else None
    return u, v


def _points_to_segments(p, a, b):
    """Distances (n, s) from points p (n, 3) to segments a→b (s, 3 each)."""
    ab = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(-1) / L2[None], 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - q, axis=-1)


# ------------------------------------------------------------------------------ the B-rep model

@dataclass(frozen=True)
class _Edge:
    shape: object          # TopoDS_Edge
    faces: tuple           # indices of the adjacent faces (1 or 2; one for an open edge)
    angle: float           # rad, largest normal jump along it (π for a one-face edge)
    sharp: bool
    poly: np.ndarray       # (k, 3) model units: coarse polyline along the edge


class BrepGeometry:
    """Exact surface model of one B-rep solid (``part.geometry`` with ``kind == "brep"``).

    Parameters
    ----------
    solid : TopoDS_Shape       one solid, already tessellated to ``mesh``.
    scale : float              metres per model unit.
    mesh : trimesh.Trimesh     the tessellation, in m, outward.
    triangle_face : (T,) int   B-rep face of each triangle of ``mesh``.
    deflection : (float, float) the tessellation's linear (m) and angular (rad) deflection.
    tangent_angle : float, rad  edges with a smaller normal jump are tangent, larger sharp.
    """

    kind = "brep"

    def __init__(self, solid, scale: float, mesh: trimesh.Trimesh, triangle_face, deflection,
                 tangent_angle: float = TANGENT_ANGLE):
        from OCP.BRep import BRep_Tool
        from OCP.BRepAdaptor import BRepAdaptor_Surface
        from OCP.ShapeAnalysis import ShapeAnalysis_Surface
        from OCP.TopAbs import TopAbs_REVERSED

        self.solid = solid
        self.scale = float(scale)
        self.mesh = mesh
        self.triangle_face = np.asarray(triangle_face, dtype=np.int64)
        self.deflection = (float(deflection[0]), float(deflection[1]))
        self.tangent_angle = float(tangent_angle)
        self.faces = _faces(solid)
        self._adaptors = [BRepAdaptor_Surface(f, True) for f in self.faces]
        self._projectors = [ShapeAnalysis_Surface(BRep_Tool.Surface_s(f)) for f in self.faces]
        self._uv_wrap = [_periodic_window(f, a) for f, a in zip(self.faces, self._adaptors,
                                                                strict=True)]
        self._sign = np.array([-1.0 if f.Orientation() == TopAbs_REVERSED else 1.0
                               for f in self.faces])
        self.surface_types = [SURFACE_NAMES.get(a.GetType().name, "freeform")
                              for a in self._adaptors]
        diag_model = float(np.linalg.norm(mesh.extents)) / self.scale
        self._tol = 1e-7 * diag_model          # model units: projection / classification
        self.edges, self._face_edges = self._build_edges(diag_model)
        self._regions: list[RegionInfo] | None = None
        self._boundary = None                  # compound of the faces (signed_distance)
        # set by hertzfix.geometry.step.load_step: the unit used, the file's declared units, which
        # solid
        self.file_unit: str | None = None
        self.declared_units: tuple = ()
        self.solid_index: int = 0
        self.solid_count: int = 1

    # -- evaluation at (u, v) ------------------------------------------------------------------

    def _derivatives(self, face: int, uv):
        """Point and derivatives (model units) at parameters uv (k, 2) on one face."""
        from OCP.gp import gp_Pnt, gp_Vec

        a = self._adaptors[face]
        out = np.empty((len(uv), 6, 3))
        P, D = gp_Pnt(), [gp_Vec() for _ in range(5)]
        for j, (u, v) in enumerate(uv):
            a.D2(float(u), float(v), P, *D)
            out[j, 0] = P.Coord()
            for k_, vec in enumerate(D):
                out[j, k_ + 1] = vec.Coord()
        return out     # rows: P, D1U, D1V, D2U, D2V, D2UV

    def _geometry_at(self, face_idx, uv):
        """Exact points (m), inward normals, curvatures (1/m) and directions at uv (n, 2) on the
        faces face_idx (n,). ``ok`` (n,) is False at singular points (no normal)."""
        n = len(face_idx)
        D = np.empty((n, 6, 3))
        for f in np.unique(face_idx):
            rows = np.flatnonzero(face_idx == f)
            D[rows] = self._derivatives(int(f), uv[rows])
        P, du, dv, duu, dvv, duv = (D[:, i] for i in range(6))
        cross = np.cross(du, dv)
        norm = np.linalg.norm(cross, axis=1)
        ok = norm > _SINGULAR_REL * np.maximum(
            np.linalg.norm(du, axis=1) * np.linalg.norm(dv, axis=1), 1e-300)
        ok &= np.isfinite(norm)
        outward = cross / np.where(ok, norm, 1.0)[:, None] * self._sign[face_idx][:, None]
        inward = -outward
        k = np.zeros((n, 2))
        d = np.zeros((n, 2, 3))
        if ok.any():
            k[ok], d[ok] = principal_curvatures_from_derivatives(
                du[ok], dv[ok], duu[ok], duv[ok], dvv[ok], inward[ok])
        k[~ok] = np.nan
        inward[~ok] = np.nan
        return P * self.scale, inward, k / self.scale, d, ok

    def _project(self, face_idx, points_model):
        """(u, v) of each point's projection onto its face's surface (model units in)."""
        from OCP.gp import gp_Pnt

        uv = np.empty((len(face_idx), 2))
        for i, (f, p) in enumerate(zip(face_idx, points_model, strict=True)):
            q = self._projectors[int(f)].ValueOfUV(gp_Pnt(*map(float, p)), self._tol)
            uv[i] = q.X(), q.Y()
        # a periodic parameter comes back in the surface's own period ([0, 2π) on a cylinder);
        # a face whose domain crosses it ([-1.2, 1.3], [4.86, 7.71] from CAD tools) needs the
        # representative nearest its domain, or the face classifier puts the point outside
        for f in np.unique(face_idx):
            for axis, window in enumerate(self._uv_wrap[int(f)]):
                if window is not None:
                    mid, period = window
                    rows = np.flatnonzero(face_idx == f)
                    uv[rows, axis] += period * np.round((mid - uv[rows, axis]) / period)
        return uv

    def _inside(self, face_idx, uv):
        """True where (u, v) lies inside (or on the boundary of) the trimmed face."""
        from OCP.BRepClass import BRepClass_FaceClassifier
        from OCP.gp import gp_Pnt2d
        from OCP.TopAbs import TopAbs_OUT

        return np.array([BRepClass_FaceClassifier(self.faces[int(f)], gp_Pnt2d(*q),
                                                  self._tol).State() != TopAbs_OUT
                         for f, q in zip(face_idx, uv, strict=True)], dtype=bool)

    # -- edges ------------------------------------------------------------------------------

    def _build_edges(self, diag_model):
        """Boundary edges of every face (seams and degenerate edges left out), sharp or tangent."""
        from OCP.BRep import BRep_Tool
        from OCP.BRepAdaptor import BRepAdaptor_Curve
        from OCP.GCPnts import GCPnts_QuasiUniformDeflection
        from OCP.TopAbs import TopAbs_EDGE
        from OCP.TopExp import TopExp

        edge_map = _indexed_map()
        TopExp.MapShapes_s(self.solid, TopAbs_EDGE, edge_map)
        face_of = {}
        for i, f in enumerate(self.faces):
            for e in _explore(f, TopAbs_EDGE):
                face_of.setdefault(int(edge_map.FindIndex(e)), set()).add(i)
        # boundary edges (no degenerate edge, no seam) with points along each
        items = []
        for key in sorted(face_of):
            e = _downcast(edge_map.FindKey(key))
            if BRep_Tool.Degenerated_s(e):
                continue
            adj = tuple(sorted(face_of[key]))
            if len(adj) == 1 and BRep_Tool.IsClosed_s(e, self.faces[adj[0]]):
                continue                          # a seam: inside its face, not a boundary
            c = BRepAdaptor_Curve(e)
            ts = np.linspace(c.FirstParameter(), c.LastParameter(), _EDGE_SAMPLES)
            items.append((e, adj, c, np.array([c.Value(float(t)).Coord() for t in ts])))
        # outward normals of each adjacent face at those points, one batch per face
        normals = {}
        for f in range(len(self.faces)):
            rows = [(j, side) for j, it in enumerate(items) for side, g in enumerate(it[1])
                    if g == f]
            if rows:
                pts = np.concatenate([items[j][3] for j, _ in rows])
                nrm = self._outward_at(f, pts).reshape(len(rows), _EDGE_SAMPLES, 3)
                for (j, side), n in zip(rows, nrm, strict=True):
                    normals[j, side] = n
        edges = []
        face_edges = [[] for _ in self.faces]
        for j, (e, adj, c, pts) in enumerate(items):
            if len(adj) == 2:
                na, nb = normals[j, 0], normals[j, 1]
                good = np.isfinite(na).all(1) & np.isfinite(nb).all(1)
                angle = edge_angle(na[good], nb[good]) if good.any() else math.pi
            else:
                angle = math.pi                   # an open (one-face) edge: treat as sharp
            disc = GCPnts_QuasiUniformDeflection(c, _EDGE_POLY_DEFLECTION * diag_model)
            if disc.IsDone() and disc.NbPoints() >= 2:
                poly = np.array([disc.Value(i + 1).Coord() for i in range(disc.NbPoints())])
            else:
                poly = pts
            for f in adj:
                face_edges[f].append(len(edges))
            edges.append(_Edge(e, adj, angle, angle > self.tangent_angle, poly))
        return edges, face_edges

    def _outward_at(self, face: int, points_model):
        """Outward unit normals of one face at points (model units) near it (NaN if singular)."""
        fi = np.full(len(points_model), face)
        uv = self._project(fi, points_model)
        _, inward, _, _, _ = self._geometry_at(fi, uv)
        return -inward

    def _edge_distances(self, face_idx, points_model):
        """(sharp, any) distance (model units) from each point to its face's boundary edges."""
        from OCP.BRepAdaptor import BRepAdaptor_Curve
        from OCP.Extrema import Extrema_ExtPC
        from OCP.gp import gp_Pnt

        n = len(face_idx)
        sharp = np.full(n, np.inf)
        anyd = np.full(n, np.inf)
        slack = 2.0 * _EDGE_POLY_DEFLECTION * float(np.linalg.norm(self.mesh.extents)) / self.scale
        curves = {}

        def exact(ei, p):
            if ei not in curves:
                curves[ei] = BRepAdaptor_Curve(self.edges[ei].shape)
            c = curves[ei]
            ends = min(np.linalg.norm(p - np.array(c.Value(c.FirstParameter()).Coord())),
                       np.linalg.norm(p - np.array(c.Value(c.LastParameter()).Coord())))
            ext = Extrema_ExtPC(gp_Pnt(*map(float, p)), c, c.FirstParameter(),
                                c.LastParameter(), 1e-12)
            if ext.IsDone() and ext.NbExt() > 0:
                ends = min(ends, math.sqrt(min(ext.SquareDistance(i + 1)
                                               for i in range(ext.NbExt()))))
            return ends

        for f in np.unique(face_idx):
            rows = np.flatnonzero(face_idx == f)
            eids = self._face_edges[int(f)]
            if not eids:
                continue
            P = points_model[rows]
            coarse = np.stack([_points_to_segments(P, self.edges[e].poly[:-1],
                                                   self.edges[e].poly[1:]).min(axis=1)
                               for e in eids], axis=1)          # (r, E)
            is_sharp = np.array([self.edges[e].sharp for e in eids])
            for j, r in enumerate(rows):
                if not np.isfinite(coarse[j]).all():
                    continue                      # a singular point: no distance (caller)
                for mask, out in ((np.ones_like(is_sharp), anyd), (is_sharp, sharp)):
                    if not mask.any():
                        continue
                    cj = np.where(mask, coarse[j], np.inf)
                    near = np.flatnonzero(cj <= cj.min() + slack)
                    out[r] = min(exact(eids[e], P[j]) for e in near)
        return sharp, anyd

    # -- the part.geometry API -----------------------------------------------------------------

    def regions(self) -> list[RegionInfo]:
        """One RegionInfo per B-rep face, in face order (areas m², radii m, axes)."""
        if self._regions is None:
            self._regions = [self._region(i) for i in range(len(self.faces))]
        return list(self._regions)

    def _region(self, i: int) -> RegionInfo:
        from OCP.BRepGProp import BRepGProp
        from OCP.GProp import GProp_GProps

        props = GProp_GProps()
        BRepGProp.SurfaceProperties_s(self.faces[i], props)
        area = float(props.Mass()) * self.scale**2
        a = self._adaptors[i]
        kind = self.surface_types[i]
        s = self.scale
        normal = axis_point = axis_dir = None
        radii = (math.inf, math.inf)
        if kind == "plane":
            ax = a.Plane().Axis()
            normal = np.array(ax.Direction().Coord()) * self._sign[i]
        elif kind == "cylinder":
            cyl = a.Cylinder()
            radii = (cyl.Radius() * s, math.inf)
            axis_point = np.array(cyl.Location().Coord()) * s
            axis_dir = np.array(cyl.Axis().Direction().Coord())
        elif kind == "cone":
            cone = a.Cone()
            radii = (cone.RefRadius() * s, math.inf)
            axis_point = np.array(cone.Location().Coord()) * s
            axis_dir = np.array(cone.Axis().Direction().Coord())
        elif kind == "sphere":
            sph = a.Sphere()
            radii = (sph.Radius() * s, sph.Radius() * s)
            axis_point = np.array(sph.Location().Coord()) * s
        elif kind == "torus":
            tor = a.Torus()
            radii = (tor.MinorRadius() * s, tor.MajorRadius() * s)
            axis_point = np.array(tor.Location().Coord()) * s
            axis_dir = np.array(tor.Axis().Direction().Coord())
        elif kind == "revolution":
            ax = a.AxeOfRevolution()
            axis_point = np.array(ax.Location().Coord()) * s
            axis_dir = np.array(ax.Direction().Coord())
        return RegionInfo(index=i, surface=kind, area=area, radii=radii, normal=normal,
                          axis_point=axis_point, axis_direction=axis_dir)

    def _candidates(self, face_idx, uv, triangles, inside=None) -> tuple[Candidates, np.ndarray]:
        P, inward, k, d, ok = self._geometry_at(face_idx, uv)
        sharp, anyd = self._edge_distances(face_idx, P / self.scale)
        if inside is not None:                   # outside its face: at (over) the boundary
            sharp = np.where(inside, sharp, 0.0)
            anyd = np.where(inside, anyd, 0.0)
        kinds = np.array(self.surface_types, dtype=object)[face_idx]
        cands = Candidates(points=P, normals=inward, k1=k[:, 0], k2=k[:, 1], d1=d[:, 0],
                           d2=d[:, 1], face=np.asarray(triangles, dtype=np.int64),
                           edge_distance=sharp * self.scale, region=np.asarray(face_idx),
                           flat=kinds == "plane", surface=kinds,
                           boundary_distance=anyd * self.scale)
        return cands, ok

    def sample(self, n: int, seed: int = 0) -> Candidates:
        """About ``n`` candidate points, evenly spread in area over all faces (deterministic for a
        seed), each with its exact point, inward normal, curvatures and edge distances.

        Points are drawn on the tessellation (``trimesh.sample.sample_surface_even``: uniform in
        area with a minimum spacing, so fewer than ``n`` may come back) and projected onto the
        surface of the face their triangle belongs to; the tessellation's area differs from the
        faces' by the chord error (< 0.1 % at the chosen deflection). Singular points (a pole,
        an apex) are dropped.
        """
        pts, tri = trimesh.sample.sample_surface_even(self.mesh, int(n), seed=seed)
        tri = np.asarray(tri, dtype=np.int64)
        face_idx = self.triangle_face[tri]
        uv = self._project(face_idx, np.asarray(pts) / self.scale)
        cands, ok = self._candidates(face_idx, uv, tri)
        return cands.select(ok)

    @property
    def face_region(self) -> np.ndarray:
        """(n_triangles,) int: the B-rep face of each tessellation triangle (the name the mesh
        surface model uses for its triangle → region map)."""
        return self.triangle_face

    def evaluate(self, points, region, project: bool = True, face=None) -> Candidates:
        """Project points (n, 3) m onto the surfaces of their faces ``region`` (n,) and return the
        exact geometry there. A projection that falls outside its trimmed face (or on a
        singular point) gets edge and boundary distance 0, so the edge margin refuses it.

        ``project`` and ``face`` (the tessellation triangles) are accepted for the mesh model's
        signature; a B-rep point is always projected onto its exact face.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        face_idx = np.asarray(region, dtype=np.int64).reshape(-1)
        uv = self._project(face_idx, points / self.scale)
        inside = self._inside(face_idx, uv)
        P, *_ = self._geometry_at(face_idx, uv)
        bad = ~np.isfinite(P).all(axis=1)
        _, _, tri = closest_points(self.mesh, np.where(bad[:, None], points, P))
        cands, ok = self._candidates(face_idx, uv, tri, inside=inside & ~bad)
        if not ok.all():
            cands = Candidates(**{**cands.__dict__,
                                  "points": np.where(ok[:, None], cands.points, points),
                                  "normals": np.where(ok[:, None], cands.normals, 0.0),
                                  "k1": np.where(ok, cands.k1, 0.0),
                                  "k2": np.where(ok, cands.k2, 0.0)})
        return cands

    def revolution_axis(self, angle_tol: float = 1e-9, dist_rel: float = 1e-9):
        """(point (3,) m, direction (3,)) if the whole part is a solid of revolution — every
        face a plane perpendicular to one axis or a cylinder, cone, torus, sphere or surface of
        revolution about it — else None. Frictionless contacts on such a part all push through
        the axis, so none can stop it turning about it (a zero mode of K; docs/theory.md §2)."""
        axis: tuple[np.ndarray, np.ndarray] | None = None
        size = float(np.linalg.norm(self.mesh.extents))
        for r in self.regions():
            if r.surface == "plane":
                continue
            if r.surface not in ("cylinder", "cone", "torus", "sphere", "revolution"):
                return None
            if r.axis_direction is not None:
                if axis is None:
                    axis = (np.asarray(r.axis_point), np.asarray(r.axis_direction))
                    continue
                if abs(abs(float(r.axis_direction @ axis[1])) - 1) > angle_tol:
                    return None
            if axis is not None:
                q = np.asarray(r.axis_point) - axis[0]
                if np.linalg.norm(q - (q @ axis[1]) * axis[1]) > dist_rel * size:
                    return None
        if axis is None:
            return None
        for r in self.regions():
            if r.surface == "plane" and abs(abs(float(r.normal @ axis[1])) - 1) > angle_tol:
                return None
        return axis

    def signed_distance(self, points) -> np.ndarray:
        """Exact signed distance (m) from points (n, 3) m to the solid's boundary: positive
        outside, negative inside (``BRepExtrema_DistShapeShape`` from a vertex at each point to
        the compound of the solid's faces, the side from ``BRepClass3d_SolidClassifier``).
        Exact to the faces' own surfaces, not to the tessellation (~0.04–0.7 ms a point on
        3–51 faces). NaN where Open CASCADE finds no distance."""
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
        from OCP.BRepClass3d import BRepClass3d_SolidClassifier
        from OCP.BRepExtrema import BRepExtrema_DistShapeShape
        from OCP.gp import gp_Pnt
        from OCP.TopAbs import TopAbs_IN

        P = np.asarray(points, dtype=float).reshape(-1, 3) / self.scale
        out = np.empty(len(P))
        if len(P) == 0:
            return out
        if self._boundary is None:
            from OCP.BRep import BRep_Builder
            from OCP.TopoDS import TopoDS_Compound

            builder, comp = BRep_Builder(), TopoDS_Compound()
            builder.MakeCompound(comp)
            for f in self.faces:
                builder.Add(comp, f)
            self._boundary = comp
        dss = BRepExtrema_DistShapeShape()
        dss.LoadS2(self._boundary)
        cls = BRepClass3d_SolidClassifier(self.solid)
        for i, p in enumerate(P):
            pnt = gp_Pnt(*map(float, p))
            dss.LoadS1(BRepBuilderAPI_MakeVertex(pnt).Vertex())
            if not dss.Perform() or not dss.IsDone():
                out[i] = np.nan
                continue
            cls.Perform(pnt, self._tol)
            out[i] = -dss.Value() if cls.State() == TopAbs_IN else dss.Value()
        return out * self.scale

    def mass_properties(self, density: float) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass (kg), centre of mass (3,) m and inertia (3, 3) kg m² about it, from the B-rep's
        volume integrals (``BRepGProp.VolumeProperties_s``), for a uniform density kg/m³."""
        from OCP.BRepGProp import BRepGProp
        from OCP.GProp import GProp_GProps

        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(self.solid, props)
        s = self.scale
        vol = float(props.Mass()) * s**3
        if not vol > 0:
            raise InvalidPart(f"the B-rep solid has no positive volume ({vol:.3g} m^3); "
                              "its faces may be inside out")
        com = np.array(props.CentreOfMass().Coord()) * s
        mat = props.MatrixOfInertia()         # about the centre of mass, per unit density
        inertia = np.array([[mat.Value(i, j) for j in (1, 2, 3)] for i in (1, 2, 3)]) * s**5
        return density * vol, com, density * inertia


# ---------------------------------------------------------------------------- topology helpers

def _explore(shape, kind):
    from OCP.TopExp import TopExp_Explorer

    ex = TopExp_Explorer(shape, kind)
    while ex.More():
        yield _downcast(ex.Current())
        ex.Next()


def _downcast(shape):
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
    from OCP.TopoDS import TopoDS

    cast = {TopAbs_FACE: "Face", TopAbs_EDGE: "Edge", TopAbs_SOLID: "Solid"}.get(
        shape.ShapeType())
    if cast is None:
        return shape
    fn = getattr(TopoDS, cast + "_s", None) or getattr(TopoDS, cast)   # OCP 7.7 / 7.8+
    return fn(shape)


def _indexed_map():
    try:                                   # OCP >= 7.8
        from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as Map
    except ImportError:                    # OCP 7.7
        from OCP.TopTools import TopTools_IndexedMapOfShape as Map
    return Map()


def _faces(shape) -> list:
    """The faces of a shape in Open CASCADE's TopExp.MapShapes order (each face once)."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp

    m = _indexed_map()
    TopExp.MapShapes_s(shape, TopAbs_FACE, m)
    return [_downcast(m.FindKey(i)) for i in range(1, m.Extent() + 1)]
