"""Surface recognition on analytic meshes made sliver-heavy on purpose (hertzfix.geometry.recognize,
hertzfix.geometry.regions): the regions, surface types, radii, normals and curvatures must be those
of the
analytic solid, not of its facets; region boundaries are sharp by the surfaces' normal jump."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from hertzfix.errors import InvalidPart
from hertzfix.geometry import recognize as rc
from hertzfix.geometry.part import load_part, sample_candidates
from hertzfix.geometry.regions import MeshGeometry


def prism(profile, height):
    """A right prism over a CONVEX counter-clockwise profile (k, 2) m: the sides are long strips
    of two triangles (slivers when the profile is fine), the caps fans from one vertex (slivers
    near it) — the way SolidWorks writes extrusions."""
    p = np.asarray(profile, dtype=float)
    k = len(p)
    v = np.vstack([np.column_stack([p, np.zeros(k)]), np.column_stack([p, np.full(k, height)])])
    i = np.arange(k)
    j = (i + 1) % k
    side = np.vstack([np.column_stack([i, j, j + k]), np.column_stack([i, j + k, i + k])])
    fan = np.column_stack([np.zeros(k - 2, int), np.arange(2, k), np.arange(1, k - 1)])
    top = np.column_stack([np.full(k - 2, k), np.arange(k + 1, 2 * k - 1), np.arange(k + 2, 2 * k)])
    mesh = trimesh.Trimesh(v, np.vstack([side, fan, top]), process=False)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def through_stl(tmp_path, mesh, name="part.stl"):
    """The mesh as a CAD export would give it: binary STL, float32 coordinates, in mm."""
    path = tmp_path / name
    m = mesh.copy()
    m.apply_scale(1e3)
    m.export(path)
    return load_part(path, units="mm")


def circle(r, n, a0=0.0, a1=2 * math.pi, centre=(0.0, 0.0), endpoint=False):
    t = np.linspace(a0, a1, n, endpoint=endpoint)
    return np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)])


def side_of(c, geo, kind):
    return np.asarray(c.surface) == kind


@pytest.mark.parametrize("sections", [12, 128])
def test_sliver_cylinder_is_one_exact_cylinder(tmp_path, sections):
    """R2 x 30 mm: 128 sections make 0.1 mm x 30 mm strips (min angle 0.2°, every side facet a
    sliver); 12 sections meet at 30°, above the sharp angle, and must still merge."""
    r = 2e-3
    part = through_stl(tmp_path, prism(circle(r, sections), 0.03))
    geo = MeshGeometry(part.mesh)
    kinds = sorted(geo.region_surface.tolist())
    assert kinds == ["cylinder", "plane", "plane"]
    cyl = [x for x in geo.regions() if x.surface == "cylinder"][0]
    assert cyl.radii[0] == pytest.approx(r, rel=1e-6)          # float32 STL: ~1e-7
    np.testing.assert_allclose(np.abs(cyl.axis_direction), [0, 0, 1], atol=1e-6)
    c = sample_candidates(part, 600, seed=1)
    side = side_of(c, geo, "cylinder")
    assert side.sum() > 100
    radial = c.points[side, :2] / np.linalg.norm(c.points[side, :2], axis=1, keepdims=True)
    # exact normals (into the part: −radial) and curvatures (1/r, 0), whatever the facets say
    np.testing.assert_allclose(c.normals[side, :2], -radial, atol=1e-5)
    np.testing.assert_allclose(c.k1[side], 1 / r, rtol=1e-5)
    np.testing.assert_allclose(c.k2[side], 0, atol=1e-9)
    # the caps are exactly flat
    assert np.all(c.k1[~side] == 0) and np.all(c.k2[~side] == 0)
    # the rim is the only sharp edge: 90° between cap and side, the strips' seams are not edges
    assert len(geo.sharp_segments) == 2 * sections
    np.testing.assert_allclose(np.degrees(geo.boundary_angle), 90.0, atol=1e-3)


def test_narrow_flat_band_beside_a_fillet_stays_flat(tmp_path):
    """A 20 x 2.5 mm profile whose corner is an R2 round (8 strips) leaves a 0.5 mm flat band
    beside the fillet: it must be a plane with k = 0 and its exact normal, not a curved strip."""
    arc = circle(2e-3, 9, 0.0, math.pi / 2, centre=(18e-3, 0.5e-3), endpoint=True)
    profile = np.vstack([[0.0, 0.0], [20e-3, 0.0], arc, [0.0, 2.5e-3]])
    profile = np.vstack([profile[:2], profile[3:]])     # arc starts at (20, 0.5)
    part = through_stl(tmp_path, prism(np.vstack([[0.0, 0.0], [20e-3, 0.0], arc,
                                                  [0.0, 2.5e-3]]), 0.03))
    geo = MeshGeometry(part.mesh)
    info = geo.regions()
    cyl = [x for x in info if x.surface == "cylinder"]
    assert len(cyl) == 1 and cyl[0].radii[0] == pytest.approx(2e-3, rel=1e-5)
    band = [x for x in info if x.surface == "plane" and x.normal is not None
            and abs(x.normal[0] - 1) < 1e-9]
    assert len(band) == 1 and band[0].area == pytest.approx(0.5e-3 * 0.03, rel=1e-5)
    # candidates on the band: exactly flat, normal exactly −x
    pts = np.array([[20e-3, 0.25e-3, z] for z in np.linspace(0.005, 0.025, 5)])
    c = geo.evaluate(pts, np.full(5, band[0].index))
    assert np.all(c.k1 == 0) and np.all(c.k2 == 0)
    np.testing.assert_allclose(c.normals, [[-1, 0, 0]] * 5, atol=1e-12)
    # the band meets the fillet tangentially: a boundary, not a sharp edge
    assert np.all(c.boundary_distance < 0.26e-3) and np.all(c.edge_distance > 0.24e-3)


def test_crease_between_flat_and_cylinder_is_a_sharp_edge(tmp_path):
    """A flat meeting an R5 arc at a 31° crease: the boundary's normal jump is measured on the
    recognized surfaces (31°), not on the facets, and it is a sharp edge at the 20° default."""
    crease = math.radians(31.0)
    r = 5e-3
    # arc centred at the origin from angle -90°+31° up to 90°; a flat chord closes the profile
    arc = circle(r, 40, -math.pi / 2 + crease, math.pi / 2, endpoint=True)
    # the flat leaves the arc's first point along the direction turned 31° from its tangent
    p0 = arc[0]
    tangent = np.array([-math.sin(-math.pi / 2 + crease), math.cos(-math.pi / 2 + crease)])
    ang = -crease
    d = -np.array([tangent[0] * math.cos(ang) - tangent[1] * math.sin(ang),
                   tangent[0] * math.sin(ang) + tangent[1] * math.cos(ang)])
    # go back along −d until x = -r: the flat ends at the profile's left side
    s = (p0[0] + r) / max(-d[0], 1e-9)
    p_left = p0 + s * d
    profile = np.vstack([p_left, arc, [-r, r]])
    part = through_stl(tmp_path, prism(profile, 0.02))
    geo = MeshGeometry(part.mesh)
    kinds = geo.region_surface.tolist()
    assert kinds.count("cylinder") == 1
    jumps = np.degrees(geo.boundary_angle)
    assert np.any(np.abs(jumps - 31.0) < 0.05)
    assert np.sum(np.abs(jumps - 31.0) < 0.05) == np.sum(
        np.abs(np.degrees(geo.boundary_angle[jumps > 20]) - 31.0) < 0.05)
    # a point on the cylinder 0.5 mm (along the arc) from the crease is 0.5 mm from a sharp edge
    a = -math.pi / 2 + crease + 0.5e-3 / r
    cyl = int(np.flatnonzero(geo.region_surface == "cylinder")[0])
    c = geo.evaluate([[r * math.cos(a), r * math.sin(a), 0.01]], [cyl])
    assert c.edge_distance[0] == pytest.approx(2 * r * math.sin(0.25e-3 / r), rel=1e-3)


def test_sphere_cone_and_torus_are_recognized_exactly():
    sphere = trimesh.creation.icosphere(3, radius=0.02)
    geo = MeshGeometry(sphere)
    assert geo.region_surface.tolist() == ["sphere"]
    assert geo.regions()[0].radii[0] == pytest.approx(0.02, rel=1e-9)
    torus = trimesh.creation.torus(0.03, 0.01, major_sections=48, minor_sections=24)
    geo = MeshGeometry(torus)
    assert geo.region_surface.tolist() == ["torus"]
    c = geo.sample(300, seed=0)
    # outer equator: k = 1/r (tube) and 1/(R + r); inner equator: 1/r and −1/(R − r)
    rho = np.linalg.norm(c.points[:, :2], axis=1)
    outer, inner = rho > 0.0399, rho < 0.0201
    assert outer.any() and inner.any()
    np.testing.assert_allclose(c.k1[outer], 1 / 0.01, rtol=1e-3)
    np.testing.assert_allclose(c.k2[outer], 1 / 0.04, rtol=2e-2)
    np.testing.assert_allclose(c.k2[inner], -1 / 0.02, rtol=2e-2)
    cone = trimesh.creation.cone(0.02, 0.03, sections=48)
    geo = MeshGeometry(cone)
    assert sorted(geo.region_surface.tolist()) == ["cone", "plane"]
    row = geo.params[geo.region_surface == "cone"][0]
    assert abs(row[8]) == pytest.approx(0.02 / 0.03, rel=1e-6)     # slope dρ/dt


def test_freeform_local_fit_converges_on_an_ellipsoid():
    """An ellipsoid is none of the analytic kinds: a local quadric fit of vertex positions gives
    its normal ∝ (x/a², y/b², z/c²) and Gaussian curvature 1 / (a b c)² (x²/a⁴ + y²/b⁴ +
    z²/c⁴)⁻² near the end of its longest axis."""
    a, b, cc = 0.02, 0.016, 0.012
    errs = []
    for count in (25,):
        m = trimesh.creation.uv_sphere(radius=1.0, count=[count, count])
        m.vertices *= [a, b, cc]
        geo = MeshGeometry(m)
        tip = int(np.argmax(m.vertices[:, 0]))
        x = m.vertices[tip]
        face = int(np.flatnonzero((m.faces == tip).any(axis=1))[0])
        assert geo.region_surface[geo.face_region[face]] == "freeform"
        c = geo.evaluate([x], geo.face_region[[face]], face=[face])
        g = x / np.array([a, b, cc]) ** 2
        assert np.degrees(np.arccos(c.normals[0] @ (-g / np.linalg.norm(g)))) < 0.5
        gauss = 1.0 / ((a * b * cc) ** 2 * (g @ g) ** 2)
        errs.append(abs(c.k1[0] * c.k2[0] - gauss) / gauss)
    assert errs[0] < 0.1, errs


def test_fit_surface_prefers_the_cylinder_to_the_sphere_through_its_rims():
    """The two rims of a cylinder lie on a sphere too; the facets' normals decide."""
    m = trimesh.creation.cylinder(radius=0.01, height=0.004, sections=32)
    side = np.abs(m.face_normals[:, 2]) < 0.5
    x = m.vertices[np.unique(m.faces[side])]
    row, res = rc.fit_surface(x, m.face_normals[side], m.area_faces[side], 1e-9,
                              centroids=m.triangles_center[side])
    assert int(row[0]) == rc.CYLINDER and res < 1e-12


def test_several_bodies_and_non_manifold_edges_are_refused_with_counts(tmp_path):
    a = trimesh.creation.box((0.01, 0.01, 0.01))
    b = a.copy()
    b.apply_translation((0.03, 0, 0))
    c = a.copy()
    c.apply_scale(0.5)
    c.apply_translation((0.06, 0, 0))
    path = tmp_path / "three.stl"
    trimesh.util.concatenate([a, b, c]).export(path)
    with pytest.raises(InvalidPart, match=r"3 separate bodies and 0 non-manifold edges.*"
                                          r"--largest-body"):
        load_part(path, units="m")
    part = load_part(path, units="m", largest_body=True)
    assert len(part.mesh.faces) == 12 and "largest of 3 bodies" in part.repairs[-1]
    # two cubes sharing one edge: one body, non-manifold
    d = a.copy()
    d.apply_translation((0.01, 0.01, 0))
    path = tmp_path / "edge.stl"
    trimesh.util.concatenate([a, d]).export(path)
    with pytest.raises(InvalidPart, match=r"1 separate body and [1-9]\d* non-manifold edges"):
        load_part(path, units="m")


def chord_vertex_cylinder(radius=0.045, height=0.0063, sections=24):
    """A closed cylinder whose rims carry, in every other segment, an extra vertex at the chord's
    midpoint (as SolidWorks writes where another face's tessellation met the rim): those
    vertices lie radius (1 − cos(π / sections)) inside the surface."""
    th = np.arange(sections) * 2 * np.pi / sections
    ring = []
    for i, t in enumerate(th):
        ring.append([radius * np.cos(t), radius * np.sin(t)])
        if i % 2 == 0:
            a, b = np.array([np.cos(t), np.sin(t)]), np.array([np.cos(t + th[1]),
                                                                   np.sin(t + th[1])])
            ring.append(0.5 * radius * (a + b))
    ring = np.array(ring)
    k = len(ring)
    v = np.vstack([np.column_stack([ring, np.full(k, -height / 2)]),
                   np.column_stack([ring, np.full(k, height / 2)]),
                   [[0, 0, -height / 2], [0, 0, height / 2]]])
    f = []
    for i in range(k):
        j = (i + 1) % k
        f += [[i, j, k + j], [i, k + j, k + i], [2 * k, j, i], [2 * k + 1, k + i, k + j]]
    mesh = trimesh.Trimesh(v, np.array(f), process=True)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def test_a_rim_with_vertices_on_its_chords_is_still_the_cylinder():
    """Vertices on chords are 0.38 mm inside a R45 rim: no surface passes through every vertex
    (a torus through the two rims did, with normals along the axis: refused by the facets), but
    the cylinder through the others, with those on chords within their sagitta, is exact."""
    mesh = chord_vertex_cylinder()
    geo = MeshGeometry(mesh)
    assert sorted(geo.region_surface.tolist()) == ["cylinder", "plane", "plane"]
    info = [r for r in geo.regions() if r.surface == "cylinder"][0]
    assert info.radii[0] == pytest.approx(0.045, rel=1e-9)
    np.testing.assert_allclose(np.abs(info.axis_direction), [0, 0, 1], atol=1e-9)
    c = geo.sample(200, seed=1)
    side = c.surface == "cylinder"
    radial = c.points[side, :2] / np.linalg.norm(c.points[side, :2], axis=1, keepdims=True)
    np.testing.assert_allclose(c.normals[side, :2], -radial, atol=1e-9)   # inward, exact
    assert np.abs(c.normals[side, 2]).max() < 1e-9


def test_facet_sagitta_bound_is_the_arc_sagitta():
    """(ℓ/2)·tan(θ/4) is the sagitta R(1 − cos(θ/2)) of an arc of radius R turning θ over the
    chord ℓ = 2R sin(θ/2) (docs/theory.md Eq. 12.8), for any R and θ."""
    from hertzfix.geometry.regions import facet_sagitta_bound

    for R, theta in ((0.01, math.radians(40)), (0.003, math.radians(10)), (1.0, 1.0)):
        chord = 2 * R * math.sin(theta / 2)
        assert facet_sagitta_bound([chord], theta)[0] == pytest.approx(
            R * (1 - math.cos(theta / 2)), rel=1e-12)


def test_geometry_unknown_where_the_local_fit_misses_the_facet():
    """On an ellipsoid (freeform) the local fit passes through every sampled point's facet:
    the geometry is known there (a 2,496-facet UV mesh and a 1,280-facet icosphere). A point
    lifted off its facet by 3 sagitta bounds (more than FIT_MISS_FACTOR) is one the fit misses
    by that much: unknown; by 0.3 bounds: known. Planes are always known."""
    from hertzfix.geometry.regions import FIT_MISS_FACTOR, facet_sagitta_bound

    assert 0.4 < FIT_MISS_FACTOR < 2.7        # the lifts below sit on either side of it
    ico = trimesh.creation.icosphere(subdivisions=3)
    ico.vertices *= [0.02, 0.016, 0.012]
    ipts, iface = trimesh.sample.sample_surface_even(ico, 500, seed=2)
    assert not MeshGeometry(ico).geometry_unknown(ipts, iface).any()

    m = trimesh.creation.uv_sphere(radius=1.0, count=[25, 25])
    m.vertices *= [0.02, 0.016, 0.012]
    geo = MeshGeometry(m)
    pts, face = trimesh.sample.sample_surface_even(m, 300, seed=1)
    assert not geo.geometry_unknown(pts, face).any()
    f = np.asarray(face[:20])
    edge = np.linalg.norm(m.triangles[f] - np.roll(m.triangles[f], 1, axis=1), axis=2).max(1)
    lift = 3 * facet_sagitta_bound(edge)[:, None] * m.face_normals[f]
    assert geo.geometry_unknown(pts[:20] + lift, f).all()
    assert geo.geometry_unknown(pts[:20] + 0.1 * lift, f).sum() == 0
    box = MeshGeometry(trimesh.creation.box((0.01, 0.02, 0.03)))
    assert not box.geometry_unknown(box.mesh.triangles_center + 0.01, np.arange(12)).any()


def test_geometry_unknown_where_the_fit_turns_more_than_a_facet_can_span():
    """Eq. 12.9: a fit through the point itself (no miss) whose normal, κ times the offset to
    the facet's farthest vertex, turns by more than the merge angle across the facet cannot be
    the surface the facet is a chord of: unknown; turning half that: known. The fit is set by
    hand on a freeform ellipsoid's facets."""
    from hertzfix.geometry.regions import MERGE_ANGLE

    m = trimesh.creation.uv_sphere(radius=1.0, count=[25, 25])
    m.vertices *= [0.02, 0.016, 0.012]
    geo = MeshGeometry(m)
    face = np.arange(0, len(m.faces), 97)
    x = m.triangles_center[face]
    reach = np.linalg.norm(m.triangles[face] - x[:, None], axis=2).max(axis=1)
    t1 = m.triangles[face, 0] - x
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    n = m.face_normals[face]
    t2 = np.cross(n, t1)

    def fit(turn):
        def fake(points, region, normals):
            k1 = turn / reach          # the farthest vertex lies along d1 or within the plane
            return points, normals, k1, np.zeros_like(k1), t1, t2
        return fake

    geo._freeform = fit(2.0 * MERGE_ANGLE)
    assert geo.geometry_unknown(x, face).all()
    geo._freeform = fit(0.5 * MERGE_ANGLE)
    assert not geo.geometry_unknown(x, face).any()


def test_the_torus_fits_jacobian_is_the_derivative_of_its_residual():
    """The torus fit's closed-form Jacobian (the Gauss–Newton polish of fit_torus) equals
    central differences of its signed-distance residual, in every parameter (centre, axis,
    minor radius, meridian centre), at points all around a torus."""
    from hertzfix.geometry.recognize import _torus_fit_jacobian, _torus_fit_residual

    rng = np.random.default_rng(3)
    u, v = rng.uniform(0, 2 * np.pi, (2, 60))
    R, r = 12e-3, 3e-3
    pts = np.column_stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u),
                           r * np.sin(v)]) + rng.normal(scale=2e-4, size=(60, 3))
    for q in (np.array([1e-4, -2e-4, 3e-4, 0.05, -0.02, 1.0, 2.8e-3, 1e-4, 12.2e-3]),
              np.array([0.0, 0.0, 0.0, 0.3, 0.4, 0.8, -3.1e-3, -2e-4, 11.8e-3])):
        J = _torus_fit_jacobian(q, pts)
        for k in range(9):
            h = 1e-7 * max(1e-3, abs(q[k]))
            e = np.zeros(9)
            e[k] = h
            fd = (_torus_fit_residual(q + e, pts) - _torus_fit_residual(q - e, pts)) / (2 * h)
            np.testing.assert_allclose(J[:, k], fd, rtol=1e-6, atol=1e-7 * np.abs(J).max())
        # its squares are the fit's distances
        from hertzfix.geometry.recognize import TORUS, _row, _torus_distance

        row = _row(TORUS, q[:3], q[3:6] / np.linalg.norm(q[3:6]), r0=abs(q[6]), t0=q[7],
                   rho0=q[8])
        np.testing.assert_allclose(np.abs(_torus_fit_residual(q, pts)),
                                   _torus_distance(pts, row), rtol=1e-12, atol=1e-15)
