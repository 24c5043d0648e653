"""Tests of hertzfix.geometry.part and hertzfix.geometry.curvature: curvature against closed forms
on analytic
meshes, sign conventions, loading errors and repairs, units, mass properties and the filters."""

from __future__ import annotations

import math
from pathlib import Path

import manifold3d as m3
import numpy as np
import pytest
import trimesh

from hertzfix.errors import InvalidPart
from hertzfix.geometry.curvature import igl_vertex_curvatures, principal_curvatures, segment_surface
from hertzfix.geometry.part import (
    Candidates,
    keep_out_box,
    keep_out_normal,
    load_part,
    near_edge,
    sample_candidates,
)
from hertzfix.geometry.reach import reachable
from hertzfix.materials import get_material

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


def _curv(mesh, n=2000, seed=1):
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    normals, k1, k2, d1, d2, flat = principal_curvatures(mesh, pts, face)
    return pts, normals, k1, k2, d1, d2, flat


def _write(tmp_path, mesh, name="part.stl"):
    path = tmp_path / name
    mesh.export(path)
    return path


# ------------------------------------------------------------------------------- curvature

@pytest.mark.parametrize("subdivisions", [2, 4])
def test_sphere_both_curvatures_are_plus_one_over_r(subdivisions):
    r = 0.02
    pts, n_out, k1, k2, d1, d2, flat = _curv(trimesh.creation.icosphere(subdivisions, radius=r))
    assert not flat.any()
    # Max's vertex normals are exact on a sphere, so the fit is exact to rounding (1e-9 relative)
    np.testing.assert_allclose(k1, 1 / r, rtol=1e-9)
    np.testing.assert_allclose(k2, 1 / r, rtol=1e-9)
    assert np.all(np.einsum("ij,ij->i", n_out, pts) > 0)  # outward here, inward in Candidates
    np.testing.assert_allclose(np.einsum("ij,ij->i", d1, n_out), 0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", d1, d2), 0, atol=1e-12)


@pytest.mark.parametrize("sections", [32, 128])
def test_coarse_cylinder_gives_its_true_radius_and_flat_caps_exactly_zero(sections):
    r = 0.01
    mesh = trimesh.creation.cylinder(radius=r, height=0.03, sections=sections)
    pts, n_out, k1, k2, d1, d2, flat = _curv(mesh)
    cap = np.abs(np.abs(pts[:, 2]) - 0.015) < 1e-12
    assert np.array_equal(flat, cap)
    assert np.all(k1[cap] == 0.0) and np.all(k2[cap] == 0.0)  # exactly, not approximately
    side = ~cap
    # the brief asks for "a few percent" on 32 sections; the fit is exact (1e-9 relative)
    np.testing.assert_allclose(k1[side], 1 / r, rtol=1e-9)
    np.testing.assert_allclose(k2[side], 0, atol=1e-9 / r)
    np.testing.assert_allclose(np.abs(d2[side, 2]), 1, atol=1e-9)  # k2 = 0 along the axis


def test_igl_is_not_enough_on_a_coarse_cylinder():
    """The numbers quoted in hertzfix.geometry.curvature's docstring."""
    mesh = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=32)
    kmax, kmin = igl_vertex_curvatures(mesh)
    rim = np.abs(np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1]) - 1) < 1e-9
    assert np.median(np.abs(kmax[rim] - 1)) > 0.2  # 28 % high
    assert np.median(np.abs(kmin[rim])) > 0.5      # 0.66 where the truth is 0
    _, _, k1, k2, _, _, flat = _curv(mesh)
    assert np.abs(k1[~flat] - 1).max() < 1e-9 and np.abs(k2[~flat]).max() < 1e-9


def _torus_exact(p, big, small):
    cos_v = np.clip((np.hypot(p[:, 0], p[:, 1]) - big) / small, -1, 1)
    a, b = np.full(len(p), 1 / small), cos_v / (big + small * cos_v)
    return np.maximum(a, b), np.minimum(a, b), cos_v


def test_torus_error_falls_at_first_order_and_inner_points_are_saddles():
    big, small = 3.0, 1.0
    errors = []
    for sections in (32, 64, 128):
        mesh = trimesh.creation.torus(big, small, major_sections=sections,
                                      minor_sections=sections // 2)
        pts, _, k1, k2, _, _, flat = _curv(mesh, n=3000)
        e1, e2, cos_v = _torus_exact(pts, big, small)
        assert not flat.any()
        errors.append(np.mean(np.abs(k1 - e1)) + np.mean(np.abs(k2 - e2)))
        inner, outer = cos_v < -0.9, cos_v > 0.9
        assert np.all(k2[inner] < 0) and np.all(k1[inner] > 0)       # saddle
        assert np.all(k2[outer] > 0)                                 # convex both ways
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # measured: mean |error| * small = 0.030, 0.0096, 0.0040; rates 1.6, 1.3. The normal-field
    # fit is first order (vertex normals err by O(h^2), divided by h); ask for at least 1.
    assert np.all(rates > 1.0), (errors, rates)
    assert errors[-1] < 0.01 / small


def test_flat_faces_are_exactly_zero_and_edge_distance_is_exact(tmp_path):
    part = load_part(_write(tmp_path, trimesh.creation.box((40, 20, 10))), units="mm")
    c = sample_candidates(part, 800, seed=3)
    assert c.flat.all() and np.all(c.k1 == 0) and np.all(c.k2 == 0)
    half = np.array([0.02, 0.01, 0.005])
    p = np.abs(c.points)
    on = np.abs(p - half) < 1e-12                      # which face each point is on
    slack = np.where(on, np.inf, half - p)             # distances to that face's edges
    np.testing.assert_allclose(c.edge_distance, slack.min(axis=1), atol=1e-12)
    assert np.array_equal(near_edge(c, 0.002), c.edge_distance < 0.002)


def test_candidate_normals_point_into_the_part_and_bore_is_concave():
    part = load_part(PARTS / "housing.stl", units="mm")
    c = sample_candidates(part, 3000, seed=0)
    inside = part.mesh.contains(c.points + 1e-5 * c.normals)
    assert inside.mean() > 0.99  # a step along the normal goes into the part
    rad = np.hypot(c.points[:, 0] - 0.03, c.points[:, 1] - 0.025)
    bore = (np.abs(rad - 0.012) < 1e-5) & ~c.flat & (c.edge_distance > 1e-3)
    assert bore.sum() > 50
    np.testing.assert_allclose(c.k2[bore], -1 / 0.012, rtol=1e-4)
    np.testing.assert_allclose(c.k1[bore], 0, atol=1e-3)
    assert np.all(c.k1 >= c.k2)


def test_bracket_fillets_give_their_radii():
    part = load_part(PARTS / "l_bracket.stl", units="mm")
    assert part.repairs == ()
    c = sample_candidates(part, 3000, seed=0)
    for radius, yc, zc, sign in ((0.006, 0.016, 0.016, -1), (0.005, 0.055, 0.005, 1),
                                 (0.004, 0.004, 0.036, 1)):
        r = np.hypot(c.points[:, 1] - yc, c.points[:, 2] - zc)
        sel = ((np.abs(r - radius) < 1e-5) & ~c.flat
               & (np.abs(c.points[:, 1] - yc) <= radius) & (np.abs(c.points[:, 2] - zc) <= radius))
        assert sel.sum() > 30
        k = c.k1[sel] if sign > 0 else c.k2[sel]
        # measured worst 1.5 % (R5, next to its flat faces), median 1e-6
        np.testing.assert_allclose(k, sign / radius, rtol=0.03)


# ------------------------------------------------------------------------------- loading

def test_missing_empty_garbage_and_truncated_files(tmp_path):
    with pytest.raises(InvalidPart, match="nope.stl"):
        load_part(tmp_path / "nope.stl")
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(InvalidPart, match="empty.stl.*empty"):
        load_part(tmp_path / "empty.stl")
    rng = np.random.default_rng(0)
    (tmp_path / "garbage.stl").write_bytes(rng.bytes(1000))
    with pytest.raises(InvalidPart, match="garbage.stl"):
        load_part(tmp_path / "garbage.stl")
    (tmp_path / "garbage.obj").write_bytes(b"this is not\x00 an obj \xff\xfe file\n")
    with pytest.raises(InvalidPart, match="garbage.obj"):
        load_part(tmp_path / "garbage.obj")
    good = _write(tmp_path, trimesh.creation.box((1, 1, 1)), "box.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(good[:-30])
    with pytest.raises(InvalidPart, match="cut.stl: truncated or corrupt binary STL"):
        load_part(tmp_path / "cut.stl")
    (tmp_path / "box.step").write_bytes(good)
    with pytest.raises(InvalidPart, match="box.step: unsupported"):
        load_part(tmp_path / "box.step")


def test_face_count_limit_is_checked_from_the_header(tmp_path):
    path = _write(tmp_path, trimesh.creation.box((1, 1, 1)), "big.stl")
    with pytest.raises(InvalidPart, match="big.stl: 12 faces is more than max_faces=10"):
        load_part(path, max_faces=10)
    # a header claiming 10^9 faces is refused before the file is read or the size is trusted
    data = bytearray(path.read_bytes())
    data[80:84] = (10**9).to_bytes(4, "little")
    (tmp_path / "liar.stl").write_bytes(bytes(data))
    with pytest.raises(InvalidPart, match="liar.stl"):
        load_part(tmp_path / "liar.stl")


def test_open_mesh_that_cannot_be_repaired_is_refused(tmp_path):
    tube = trimesh.creation.cylinder(radius=1, height=2, sections=32)
    keep = np.abs(tube.face_normals[:, 2]) < 0.5  # drop both caps: two 32-edge holes
    tube.update_faces(keep)
    path = _write(tmp_path, tube, "tube.ply")
    with pytest.raises(InvalidPart, match="tube.ply: the mesh is not watertight"):
        load_part(path)


def test_repairs_are_made_and_recorded(tmp_path):
    box = trimesh.creation.box((2, 2, 2))
    inverted = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    part = load_part(_write(tmp_path, inverted, "inv.ply"), units="m")
    assert any("inverted" in r for r in part.repairs)
    assert part.mesh.volume == pytest.approx(8.0)
    faces = box.faces.copy()
    faces[3] = faces[3, ::-1]                                 # one face wound the wrong way
    faces = np.vstack([faces, [[0, 0, 1]]])                   # and a degenerate face
    part = load_part(_write(tmp_path, trimesh.Trimesh(box.vertices, faces, process=False),
                            "messy.ply"), units="m")
    assert any("degenerate" in r for r in part.repairs)
    assert any("winding" in r for r in part.repairs)
    assert part.mesh.is_volume and part.mesh.volume == pytest.approx(8.0)
    holed = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)  # one triangle missing
    part = load_part(_write(tmp_path, holed, "holed.ply"), units="m")
    assert "filled holes" in part.repairs and part.mesh.volume == pytest.approx(8.0)


def test_cracks_between_cad_faces_are_closed_within_the_float_rounding(tmp_path):
    """SolidWorks writes a face's rim vertices once per face, a few float32 roundings apart, and
    leaves T-junctions (a vertex of one face's tessellation on its neighbour's edge): both are
    closed, moving nothing by more than 2e-6 of the diagonal; a real hole is still refused."""
    tube = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=32)
    side = np.abs(tube.face_normals[:, 2]) < 0.5
    v = tube.vertices.copy()
    rng = np.random.default_rng(3)
    copies = v + rng.normal(size=v.shape) * 1e-7            # the side's own copies of its rims
    faces = tube.faces.copy()
    faces[side] += len(v)
    cracked = trimesh.Trimesh(np.vstack([v, copies]), faces, process=False)
    assert not cracked.is_watertight
    part = load_part(_write(tmp_path, cracked, "cracked.ply"), units="m")
    assert part.mesh.is_watertight and any("welded" in r for r in part.repairs)
    assert part.mesh.volume == pytest.approx(tube.volume, rel=1e-6)
    # a T-junction: the top of a cube fanned through the midpoint of one of its edges
    box = trimesh.creation.box((2.0, 2.0, 2.0))
    x, f = box.vertices, box.faces
    top = np.flatnonzero(box.face_normals[:, 2] > 0.9)
    for fi in top:
        tri = f[fi].tolist()
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            if x[a][1] == -1 and x[b][1] == -1:
                c = tri[(k + 2) % 3]
                m = len(x)
                faces = np.vstack([np.delete(f, fi, axis=0), [[a, m, c], [m, b, c]]])
                verts = np.vstack([x, 0.5 * (x[a] + x[b]) + [0, 1e-9, 0]])
    tjunction = trimesh.Trimesh(verts, faces, process=False)
    assert not tjunction.is_watertight
    part = load_part(_write(tmp_path, tjunction, "tjunction.ply"), units="m")
    assert part.mesh.is_watertight and any("split 1 edges" in r for r in part.repairs)
    assert part.mesh.volume == pytest.approx(8.0, rel=1e-8)


def test_nan_vertices_are_refused(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    with pytest.raises(InvalidPart, match="nan.obj"):
        load_part(path)


def test_units_give_the_same_si_geometry(tmp_path):
    mesh = trimesh.creation.annulus(r_min=5, r_max=12, height=8)
    mm = load_part(_write(tmp_path, mesh, "mm.stl"), units="mm")
    metres = mesh.copy()
    metres.apply_scale(1e-3)
    m = load_part(_write(tmp_path, metres, "m.stl"), units="m")
    inch = mesh.copy()
    inch.apply_scale(1 / 25.4)
    i = load_part(_write(tmp_path, inch, "in.stl"), units="in")
    np.testing.assert_allclose(mm.mesh.vertices, m.mesh.vertices, atol=1e-9)   # float32 STL
    np.testing.assert_allclose(mm.mesh.vertices, i.mesh.vertices, atol=1e-9)
    assert mm.sha256 != m.sha256 and len(mm.sha256) == 64


def test_mass_properties_of_a_box_against_the_closed_form(tmp_path):
    a, b, c = 0.04, 0.02, 0.01
    box = trimesh.creation.box((a * 1e3, b * 1e3, c * 1e3))
    box.apply_translation((10, 20, 30))
    part = load_part(_write(tmp_path, box), units="mm")
    rho = 2700.0
    mass, com, inertia = part.mass_properties(rho)
    m = rho * a * b * c
    assert mass == pytest.approx(m, rel=1e-9)
    np.testing.assert_allclose(com, [0.010, 0.020, 0.030], atol=1e-12)
    expect = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(inertia, expect, rtol=1e-9, atol=1e-18)
    assert part.radius_of_gyration(rho) == pytest.approx(np.sqrt((a * a + b * b + c * c) / 12))


# ------------------------------------------------------------------------------- filters

def _slotted_block(tmp_path):
    """40 mm cube with a 4 mm wide, 30 mm deep slot from the top, x in [18, 22] mm."""
    block = m3.Manifold.cube((40.0, 40.0, 40.0)) - m3.Manifold.cube((4.0, 50.0, 31.0)).translate(
        (18.0, -5.0, 10.0))
    mesh = block.to_mesh()
    tm = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))
    return load_part(_write(tmp_path, tm, "slot.stl"), units="mm")


def test_deep_narrow_slot_is_reachable_by_a_small_tip_only(tmp_path):
    part = _slotted_block(tmp_path)
    c = sample_candidates(part, 3000, seed=0)
    bottom = ((np.abs(c.points[:, 2] - 0.010) < 1e-9) & (np.abs(c.points[:, 0] - 0.020) < 0.0009)
              & (np.abs(c.points[:, 1] - 0.020) < 0.015))
    top = (np.abs(c.points[:, 2] - 0.040) < 1e-9) & (c.edge_distance > 0.006)
    assert bottom.sum() >= 3 and top.sum() > 20
    sub = c.select(bottom | top)
    big = reachable(part, sub, tip_radius=0.005, approach_length=0.05)
    small = reachable(part, sub, tip_radius=0.001, approach_length=0.05)
    is_bottom = bottom[bottom | top]
    assert not big[is_bottom].any() and small[is_bottom].all()
    assert big[~is_bottom].all() and small[~is_bottom].all()
    # a long straight probe cannot see the slot floor from a wall either: approach is along n
    wall = c.select((np.abs(c.points[:, 0] - 0.018) < 1e-9) & (c.points[:, 2] > 0.015))
    assert len(wall) > 0 and not reachable(part, wall, 0.001, 0.05).any()


def test_keep_out_filters_and_select(tmp_path):
    part = load_part(_write(tmp_path, trimesh.creation.box((40, 20, 10))), units="mm")
    c = sample_candidates(part, 800, seed=3)
    bottom = keep_out_normal(c, (0, 0, -5), np.radians(10.0))
    assert np.array_equal(bottom, np.abs(c.points[:, 2] + 0.005) < 1e-12)
    box = keep_out_box(c, (0.0, -1, -1), (1, 1, 1))
    assert np.array_equal(box, c.points[:, 0] >= 0)
    kept = c.select(~bottom & ~box)
    assert isinstance(kept, Candidates) and len(kept) == int((~bottom & ~box).sum())
    assert np.all(kept.points[:, 0] < 0) and np.all(kept.normals[:, 2] < 0.5)


def test_sampling_is_deterministic_for_a_seed():
    part = load_part(PARTS / "shaft_flat.stl", units="mm")
    a, b = sample_candidates(part, 500, seed=7), sample_candidates(part, 500, seed=7)
    for name in ("points", "normals", "k1", "k2", "d1", "d2", "face", "edge_distance"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.points, sample_candidates(part, 500, seed=8).points)


def test_example_parts_are_clean_closed_cad_meshes():
    for name in ("l_bracket", "shaft_flat", "housing"):
        part = load_part(PARTS / f"{name}.stl", units="mm")
        assert part.repairs == () and part.mesh.is_volume
        assert 300 <= len(part.mesh.faces) <= 5000
        seg = segment_surface(part.mesh)
        assert seg.face_flat.any() and (~seg.face_flat).any()


def test_reachable_on_a_tessellated_curved_part():
    """A facet's own hit and its sagitta must not make a curved part look unreachable."""
    from hertzfix.geometry.part import Part

    mesh = trimesh.creation.torus(3.0, 1.0, major_sections=100, minor_sections=32)
    part = Part(mesh, "torus", "m", "", ())
    c = sample_candidates(part, 300, seed=0)
    rho = np.hypot(c.points[:, 0], c.points[:, 1])
    assert reachable(part, c, 0.1, 1.0).all()
    ok = reachable(part, c, 0.1, 5.0)  # the hole is 4 wide: inner equator points are blocked
    inner = (rho < 2.05) & (np.abs(c.points[:, 2]) < 0.1)
    assert inner.sum() >= 3 and ok[rho > 3.5].all() and not ok[inner].any()


STEEL = get_material("steel")


@pytest.mark.parametrize("size_m", [0.002, 2.0])
def test_unit_scales_consistent(size_m, tmp_path):
    """A 2 mm and a 2 m cube written in mm, m and in load to the same SI part."""
    results = []
    for unit, factor in [("mm", 1e3), ("m", 1.0), ("in", 1 / 0.0254)]:
        box = trimesh.creation.box(extents=[size_m * factor] * 3)
        f = tmp_path / f"cube_{unit}.stl"
        box.export(f)
        p = load_part(f, units=unit)
        mass, com, inertia = p.mass_properties(STEEL)
        cands = sample_candidates(p, n=200, seed=1)
        results.append((p.mesh.extents, mass, inertia, cands))
    ref = results[0]
    for ext, mass, inertia, cands in results[1:]:
        # STL stores float32: ~1e-7 relative
        np.testing.assert_allclose(ext, ref[0], rtol=1e-6)
        assert mass == pytest.approx(ref[1], rel=1e-6)
        assert mass == pytest.approx(7850 * size_m**3, rel=1e-6)
        np.testing.assert_allclose(inertia, ref[2], rtol=1e-5, atol=1e-9 * np.abs(ref[2]).max())
        assert np.all(cands.k1 == 0) and np.all(cands.k2 == 0)   # flat faces: exactly zero


def test_keep_out_normal_takes_radians():
    # outward normals at 0°, 29°, 31° and 90° from +z (candidate normals point INTO the part)
    angles = np.radians([0.0, 29.0, 31.0, 90.0])
    out = np.stack([np.sin(angles), np.zeros(4), np.cos(angles)], axis=1)
    n = len(out)
    c = Candidates(points=np.zeros((n, 3)), normals=-out, k1=np.zeros(n), k2=np.zeros(n),
                   d1=np.tile([0.0, 1, 0], (n, 1)), d2=np.tile([0.0, 1, 0], (n, 1)),
                   face=np.zeros(n, int), edge_distance=np.full(n, np.inf),
                   region=np.zeros(n, int), flat=np.ones(n, bool))
    assert keep_out_normal(c, (0, 0, 2), math.radians(30)).tolist() == [True, True, False, False]
