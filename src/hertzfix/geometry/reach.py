"""Can a spherical tip reach a candidate, and how far is a tip sphere from the part?

The tip comes in along the contact's inward normal; it must touch the part at the contact only
and collide with nothing on its way in (docs/theory.md §12). Distances are exact to the
tessellation (:mod:`hertzfix.geometry.mesh.distance`), corrected by the chord error of the facet
faced (how far the facet lies inside the recognized surface it tessellates): no slack that grows
with facet size.

:func:`tip_check` is the one definition of a tip that clears, touches and reaches the part: the
search's candidates and refined moves (:func:`reachable`) and the verification's ``clearance``
check (hertzfix.planners.verify) all use it (docs/theory.md §24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from hertzfix.errors import InvalidInput
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.part import part_geometry
from hertzfix.tol import tol

if TYPE_CHECKING:
    from hertzfix.geometry.part import Candidates, Part

__all__ = ["reachable", "tip_check", "TipCheck", "surface_points", "tip_clearance", "tip_standoff",
           "CLEARANCE_TOLERANCE", "STANDOFF_TOLERANCE", "STANDOFF_CHORD_FACTOR"]


def reachable(part: Part, cands: Candidates, tip_radius, approach_length: float,
              stations: int | None = None) -> np.ndarray:
    """True where a spherical tip can come in along the inward normal, touch the part there and
    only there: :func:`tip_check` of the candidates' points and normals, ``.ok`` — the same
    test, on the same numbers, as the verification's ``clearance`` check
    (hertzfix.planners.verify), so that the search offers no contact the verification refuses
    (docs/theory.md §24).

    Parameters
    ----------
    part : Part
    cands : Candidates           its points (n, 3) m on the part and inward normals (n, 3).
    tip_radius : float or (n,) float, m   one radius, or each candidate's own.
    approach_length : float, m   free travel needed along the approach.
    stations : int, optional     sphere positions along the approach (default: spacing ≤ r/2,
                                 at most 64).

    Returns
    -------
    (n,) bool
    """
    return tip_check(part, cands.points, cands.normals, tip_radius, approach_length,
                     stations).ok


@dataclass(frozen=True)
class TipCheck:
    """A spherical tip touching the part at n contacts and swept back along their approach
    (:func:`tip_check`; docs/theory.md §12 Eq. 12.10 and §24).

    Attributes
    ----------
    clearance : (n,) float, m       the touching tip's clearance (:func:`tip_clearance`).
    standoff : (n,) float, m        how far the touching tip stands off the part beyond the chord
                                    error under its contact (:func:`tip_standoff`).
    approach_clear : (n,) bool      the ray test and every station of the swept tip (the touching
                                    one included) keep −CLEARANCE_TOLERANCE.
    face : (n,) int                 the mesh facet under each contact (its closest point).
    """

    clearance: np.ndarray
    standoff: np.ndarray
    approach_clear: np.ndarray
    face: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: the tip clears the part (clearance ≥ −CLEARANCE_TOLERANCE), touches it
        (standoff ≤ STANDOFF_TOLERANCE) and comes in free (approach_clear): Eq. 24.4."""
        return ((self.clearance >= -CLEARANCE_TOLERANCE) & (self.standoff <= STANDOFF_TOLERANCE)
                & self.approach_clear)


def tip_check(part: Part, points, normals, tip_radius, approach_length: float,
              stations: int | None = None, surface=None) -> TipCheck:
    """The one test of a spherical tip at contacts (docs/theory.md §24, Eq. 24.1–24.4): the
    search's candidates and refined moves (:func:`reachable`) and the verification's
    ``clearance`` use it alike.

    1. A ray from each point outward (along −normal) hits nothing within ``approach_length``
       — needed only when the stations of check 2 are more than a tip radius apart: closer,
       any surface crossing the ray lies within half a spacing, less than r, of a station's
       centre, and check 2 finds it (the ray test's bounding-volume tree cost more than all
       the rest on a 100k-face mesh).
    2. The tip sphere, centred at ``q − tip_radius · normal`` (q the point on the recognized
       surface, :func:`surface_points`: it touches there) and at stations up to
       ``approach_length`` further out along the approach, has a clearance of at least
       −:data:`CLEARANCE_TOLERANCE` (1 µm) to the part (:func:`tip_clearance`: the exact distance
       to the tessellation corrected by the chord error of the facet it faces): it touches the
       part at the contact only and the swept tip collides with nothing on the way in.
    3. The touching tip's standoff (:func:`tip_standoff`, Eq. 12.10) is at most
       :data:`STANDOFF_TOLERANCE` (1 µm): the surface the contact is placed on is where the
       facets are (a local freeform fit extrapolated along a long sliver may pass far off it).

    The facet under each contact is its closest facet (what the verification finds from a
    plan's points), not the facet a candidate was sampled on.

    Parameters
    ----------
    part : Part
    points : (n, 3) float, m         contact points on the part.
    normals : (n, 3) float           unit inward normals at them.
    tip_radius : float or (n,) float, m
                                     one radius, or each contact's own (contacts of each
                                     radius are checked together, as with that radius alone).
    approach_length : float, m       free travel needed along the approach.
    stations : int, optional         sphere positions along the approach (default: spacing
                                     ≤ r/2, at most 64).
    surface : (n, 3) float, m, optional
                                     the points on the recognized surface (default
                                     :func:`surface_points` of ``points``).

    Returns
    -------
    TipCheck
    """
    if np.ndim(tip_radius) > 0:
        return _tip_check_each(part, points, normals, tip_radius, approach_length, stations,
                               surface)
    r, length = float(tip_radius), float(approach_length)
    if not (r > 0 and math.isfinite(r)) or not (length >= 0 and math.isfinite(length)):
        raise InvalidInput(f"tip_radius must be > 0 and approach_length >= 0 (m), got {r!r}, "
                           f"{length!r}")
    mesh = part.mesh
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = -np.asarray(normals, dtype=float).reshape(-1, 3)
    n = len(p)
    if len(out) != n:
        raise InvalidInput(f"normals: {len(out)} rows for {n} contact points")
    if n == 0:
        empty = np.zeros(0)
        return TipCheck(empty, empty.copy(), np.zeros(0, dtype=bool), np.zeros(0, np.int64))
    ok = np.ones(n, dtype=bool)
    scale = float(mesh.scale)
    if stations is None:
        stations = int(min(64, max(1, math.ceil(length / (0.5 * r))) + 1)) if length > 0 else 1
    spacing = length / (stations - 1) if stations > 1 else length
    if length > 0 and spacing > r:
        eps = 1e-9 * scale  # step off the surface so the ray does not hit its own facet
        loc, ray_idx, _ = mesh.ray.intersects_location(p + eps * out, out, multiple_hits=True)
        if len(ray_idx):
            dist = np.einsum("ij,ij->i", loc - p[ray_idx], out[ray_idx])
            # hits within 1e-7 of the part's scale are the point's own facet (seen at ~1e-16)
            blocked = (dist > 1e-7 * scale) & (dist < length)
            ok[np.unique(ray_idx[blocked])] = False
    s = np.linspace(0.0, length, stations) if stations > 1 else np.zeros(1)
    face = closest_points(mesh, p)[2]
    # the tip touches the recognized surface: start from the point's projection onto it (a
    # point on a facet lies up to the facet's chord error off the surface)
    q = (_surface_points(part, p, face) if surface is None
         else np.asarray(surface, dtype=float).reshape(-1, 3))
    if len(q) != n:
        raise InvalidInput(f"surface: {len(q)} rows for {n} contact points")
    centres = (q[:, None, :] + (r + s)[None, :, None] * out[:, None, :]).reshape(-1, 3)
    # the tip touches the part at its contact only: the first station (s = 0) is the touching
    # tip, which may come within the chord error of its own surface's facets
    own = np.full((n, len(s)), -1, dtype=np.int64)
    own[:, 0] = face
    margin = tip_clearance(part, centres, r, own.reshape(-1)).reshape(n, len(s))
    ok &= (margin >= -CLEARANCE_TOLERANCE).all(axis=1)
    standoff = tip_standoff(part, q, centres.reshape(n, len(s), 3)[:, 0], r)
    return TipCheck(margin[:, 0].copy(), np.asarray(standoff, dtype=float), ok,
                    np.asarray(face, dtype=np.int64))


def _tip_check_each(part, points, normals, tip_radius, approach_length, stations, surface):
    """:func:`tip_check` of contacts with their own radii ``tip_radius`` (n,) m: the contacts
    of each distinct radius checked together with it, the results put back in their rows."""
    radii = np.asarray(tip_radius, dtype=float).reshape(-1)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    nrm = np.asarray(normals, dtype=float).reshape(-1, 3)
    if len(radii) != len(p):
        raise InvalidInput(f"tip_radius: {len(radii)} radii for {len(p)} contact points")
    q = None if surface is None else np.asarray(surface, dtype=float).reshape(-1, 3)
    if q is not None and len(q) != len(p):
        raise InvalidInput(f"surface: {len(q)} rows for {len(p)} contact points")
    if len(nrm) != len(p):
        raise InvalidInput(f"normals: {len(nrm)} rows for {len(p)} contact points")
    values = np.unique(radii)
    if len(values) <= 1:
        return tip_check(part, p, nrm, float(values[0]) if len(values) else 1.0,
                         approach_length, stations, q)
    clearance, standoff = np.zeros(len(p)), np.zeros(len(p))
    clear, face = np.zeros(len(p), dtype=bool), np.zeros(len(p), dtype=np.int64)
    for r in values:
        rows = np.flatnonzero(radii == r)
        one = tip_check(part, p[rows], nrm[rows], float(r), approach_length, stations,
                        None if q is None else q[rows])
        clearance[rows], standoff[rows] = one.clearance, one.standoff
        clear[rows], face[rows] = one.approach_clear, one.face
    return TipCheck(clearance, standoff, clear, face)


#: Tip clearance tolerance, m: the tip sphere may come this close beyond the part's surface
#: (after the facets' own chord error is allowed for): 1 µm, far below any locator's tolerance
#: and above the float32 rounding of CAD coordinates (~0.01 µm on a 100 mm part).
CLEARANCE_TOLERANCE: float = 1e-6
#: Largest standoff, m, of a tip from the tessellation beyond the chord error of the facet under
#: its contact (:func:`tip_standoff`) for the tip to count as touching the part: 1 µm, as
#: CLEARANCE_TOLERANCE; see that function for why a touching tip stays within it.
STANDOFF_TOLERANCE: float = 1e-6
#: Factor on a facet's chord error in :func:`tip_standoff`: the chord error is probed at the
#: facet's centroid and edge midpoints, which under-estimate its largest deviation from a
#: curved surface: a quadratic deviation vanishing at the vertices peaks at the circumcentre
#: (or on the longest edge), and over 200,000 random triangles the probes saw at least 93.8 % of
#: the peak (a factor 1.066; tests/test_reach.py). 4.9 % was seen on a faceted cylinder of a
#: real part (a SolidWorks flange).
STANDOFF_CHORD_FACTOR: float = 1.15


def surface_points(part: Part, points) -> np.ndarray:
    """Points (n, 3) m projected onto the recognized surface of the region of the facet
    nearest to each (freeform regions: onto their local fit)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return p.copy()
    return _surface_points(part, p, closest_points(part.mesh, p)[2])


def _surface_points(part: Part, p: np.ndarray, face: np.ndarray) -> np.ndarray:
    """surface_points of p (n, 3) m whose closest facets are ``face`` (n,)."""
    geo = part_geometry(part)
    if getattr(geo, "kind", None) != "mesh":
        return p.copy()                      # other surface models place points on it already
    return geo.evaluate(p, geo.face_region[face], project=True, face=face).points


def tip_clearance(part: Part, centres, tip_radius: float, contact_faces=None) -> np.ndarray:
    """Clearance (m) of tip spheres of radius ``tip_radius`` centred at ``centres`` (n, 3): the
    exact distance from each centre to the part minus the tip radius (docs/theory.md §12).
    Negative: the tip enters the part by that much.

    - B-rep parts (``part.geometry.kind == "brep"``): the exact distance to the solid's faces
      (:meth:`hertzfix.geometry.brep.BrepGeometry.signed_distance`, negative inside), wherever the
      tessellation leaves the sign in doubt (within ``tol.brep_deflection_band`` deflections of
      the tip radius); elsewhere the tessellation distance moved that band towards zero (a
      bound with the same sign). No chord error enters: the faces are known exactly.
    - Meshes: the exact distance to the whole tessellation (every facet, libigl AABB tree).
      ``contact_faces`` (n,) int (mesh face under each tip's contact, −1 for none) lets a tip
      that touches the recognized surface there come within the chord error of the facets of
      that surface (concave faces: the facets lie in front of it by up to that much): facets of
      the contact's own region — all of it on a recognized analytic surface, the facets around
      the contact (sharing a vertex with its facet) on a freeform one. Nothing else gets any
      allowance, and no vertex of the mesh (vertices lie on the part's true surface) may lie
      inside the sphere: the teeth, flanges and bores beside a contact are judged by their own
      facets, not by the chord error of the facet nearest the tip.

    Returns
    -------
    (n,) float, m
    """
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    r = float(tip_radius)
    if len(c) == 0:
        return np.zeros(0)
    _, dist, face = closest_points(part.mesh, c)
    clear = dist - r
    geo = part_geometry(part)
    if getattr(geo, "kind", None) == "brep":
        return _brep_clearance(geo, c, r, clear)
    if contact_faces is None:
        return clear                          # the polyhedral distance: nothing is allowed
    own = np.asarray(contact_faces, dtype=np.int64).reshape(-1)
    region = np.asarray(geo.face_region)
    # only where the nearest facet is the contact's own surface can an allowance matter
    rows = np.flatnonzero((clear < -CLEARANCE_TOLERANCE) & (own >= 0))
    rows = rows[region[face[rows]] == region[own[rows]]]
    if len(rows):
        clear[rows] = _allowed_clearance(part, geo, c[rows], r, own[rows])
    return clear


def _allowed_clearance(part: Part, geo, centres, r: float, own) -> np.ndarray:
    """tip_clearance on a mesh for tips touching the facets ``own`` (k,): the smallest, over
    every facet within r of a centre, of its distance − r (+ its chord error on the contact's
    own surface), and over their vertices of the distance − r."""
    mesh = part.mesh
    ids, counts = mesh.triangles_tree.intersection_v(centres - r, centres + r)
    ids = np.asarray(ids, dtype=np.int64)
    row = np.repeat(np.arange(len(centres)), np.asarray(counts, dtype=np.int64))
    tri = mesh.triangles[ids]
    x = trimesh.triangles.closest_point(tri, centres[row])
    d = np.linalg.norm(x - centres[row], axis=1) - r
    region = np.asarray(geo.face_region)
    same = region[ids] == region[own[row]]
    kinds = np.asarray(geo.region_surface, dtype=object)[region[own[row]]]
    ring_ok = np.zeros(len(ids), dtype=bool)
    free = same & (kinds == "freeform")
    if free.any():                      # freeform: the facets sharing a vertex with the contact's
        vf = np.asarray(mesh.vertex_faces)[np.asarray(mesh.faces)[own]].reshape(len(own), -1)
        ring_ok[free] = (vf[row[free]] == ids[free, None]).any(axis=1)
    allowed = same & ((kinds != "freeform") | ring_ok)
    value = d + np.where(allowed, np.asarray(geo.chord_error)[ids], 0.0)
    vert = np.linalg.norm(tri - centres[row][:, None, :], axis=2).min(axis=1) - r
    out = np.full(len(centres), np.inf)
    np.minimum.at(out, row, np.minimum(value, vert))
    return out


def _brep_clearance(geo, centres, r: float, mesh_clear) -> np.ndarray:
    """tip_clearance on a B-rep: exact where the tessellation (``mesh_clear``, its distance − r)
    cannot tell the sign, else that distance moved by the band towards zero (a bound)."""
    band = tol.brep_deflection_band * float(geo.deflection[0]) + CLEARANCE_TOLERANCE
    out = np.where(mesh_clear > 0, mesh_clear - band, mesh_clear + band)
    doubt = np.flatnonzero(np.abs(mesh_clear) < band)
    if len(doubt):
        exact = geo.signed_distance(centres[doubt]) - r
        # no distance from Open CASCADE (NaN): the tessellation's lower bound
        out[doubt] = np.where(np.isfinite(exact), exact, mesh_clear[doubt] - band)
    return out


def tip_standoff(part: Part, contact_points, centres, tip_radius: float) -> np.ndarray:
    """How far tip spheres of radius ``tip_radius`` centred at ``centres`` (n, 3) stand off the
    part when they touch it at ``contact_points`` (n, 3) on its surface (docs/theory.md
    Eq. 12.10), m; at most STANDOFF_TOLERANCE for a tip that touches the part.

    - B-rep: the exact distance from the centre to the solid's faces minus r (the tip touches
      the exact face at the contact, so this is ~0; more means the point is not on the part).
    - Mesh: ``dist(centre, mesh) − r − STANDOFF_CHORD_FACTOR × chord(facet under the
      contact)``, the bound from above that :func:`tip_clearance` does not give: a tip that
      touches the recognized surface at x has its centre r from x, and x lies within the chord
      error of its facet, so the centre is at most r + chord from the mesh. A larger standoff
      means the surface the plan used is not where the part's facets are.

    Returns
    -------
    (n,) float, m
    """
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    geo = part_geometry(part)
    if getattr(geo, "kind", None) == "brep":
        if len(c) == 0:
            return np.zeros(0)
        exact = geo.signed_distance(c)
        dist = closest_points(part.mesh, c)[1]
        # no distance from Open CASCADE (NaN): the tessellation's, which a touching tip
        # exceeds by at most the band
        band = tol.brep_deflection_band * float(geo.deflection[0])
        return np.where(np.isfinite(exact), exact, dist - band) - float(tip_radius)
    _, dist, _ = closest_points(part.mesh, c)
    _, _, face = closest_points(part.mesh, contact_points)
    return dist - float(tip_radius) - STANDOFF_CHORD_FACTOR * _chord_error(part, face)


def _chord_error(part: Part, face) -> np.ndarray | float:
    """The chord error (m) of the part's facets ``face`` (see :mod:`hertzfix.geometry.regions`); 0
    for surface models that have none."""
    chord = getattr(part_geometry(part), "chord_error", None)
    return np.asarray(chord)[face] if chord is not None else 0.0
