"""Tip clearance on exact B-rep input and on fine features (issue 26 items 4 and 5).

- A STEP elliptic cylinder (30 x 18 mm, 25 mm tall, made here with Open CASCADE) plans through
  the CLI with 5 mm tips, and every tip is checked against the exact solid independently of
  hertzfix: by the closed-form distance to an elliptic cylinder and by Open CASCADE's
  BRepExtrema_DistShapeShape between the tip (its centre, its sphere) and the solid. No tip may
  enter the part by more than 1 µm, and each must touch it (centre a tip radius from the solid).
- A toothed pulley mesh (30 round teeth of 1 mm radius on Ø29, 16 mm wide, with flanges and a
  bore, 14k facets, made here with manifold3d) plans with 5 mm tips, and no vertex of the mesh
  (scipy cKDTree) and no facet (trimesh's exact distance) lies inside a tip sphere: figures
  computed without hertzfix's own distance code. The teeth are long slivers with vertices at
  their ends only, as in CAD exports, so the facet figure is the one that sees a tooth's side.
- A tip placed 0.5 mm inside the neighbouring tooth (the contact itself on a tooth's surface,
  with its normal and curvature right) fails ``clearance`` in hertzfix.geometry.reach and in the
  verifier (planners.verify.verify_plan).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from scipy.optimize import brentq, minimize_scalar
from scipy.spatial import cKDTree

from hertzfix.app.cli import main

#: Open CASCADE builds the STEP part; manifold3d the pulley (both in the project's dependencies
#: or its step extra).
OCP = pytest.importorskip("OCP", reason="the STEP case needs the step extra (cadquery-ocp-novtk)")
m3 = pytest.importorskip("manifold3d")

TIP = 5.0                     # mm
UM = 1e-3                     # 1 µm in mm
A_SEMI, B_SEMI, HEIGHT = 15.0, 9.0, 25.0          # the elliptic cylinder, mm

# pulley: 30 teeth, each a disk of radius RHO centred RC from the axis, on a root disk ROOT
TEETH, RC, RHO, ROOT, WIDTH = 30, 13.5, 1.0, 13.2, 16.0
FLANGE_R, FLANGE_T, BORE = 15.5, 1.5, 4.0


def _cli_plan(path, out, *extra):
    args = ["plan", str(path), "--contacts", "7", "--tip-radius", str(TIP), "--units", "mm",
            "--out", str(out), "--time-limit", "10", "--quiet", *extra]
    args.append("--no-cache")
    return main(args)


def _no_cache(monkeypatch):
    # the prepared-part cache must not serve an earlier tessellation (either spelling works)
    monkeypatch.setenv("HERTZFIX_NO_CACHE", "1")


# ------------------------------------------------------------------ the STEP elliptic cylinder

def _elliptic_cylinder():
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Ax2, gp_Dir, gp_Elips, gp_Pnt, gp_Vec

    ellipse = gp_Elips(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1), gp_Dir(1, 0, 0)), A_SEMI, B_SEMI)
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(ellipse).Edge()).Wire()
    face = BRepBuilderAPI_MakeFace(wire).Face()
    return BRepPrimAPI_MakePrism(face, gp_Vec(0, 0, HEIGHT)).Shape()


def _write_step(shape, path):
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from hertzfix.geometry.step import _quiet_occ

    _quiet_occ()
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    writer = STEPControl_Writer()
    writer.Transfer(shape, STEPControl_AsIs)
    assert int(writer.Write(str(path))) == 1          # IFSelect_RetDone
    return path


def _ellipse_distance(x, y, a=A_SEMI, b=B_SEMI):
    """Distance from (x, y) to the ellipse x²/a² + y²/b² = 1 (the curve), mm: a dense scan of
    the parameter, then a bounded 1-D minimisation around the best sample."""
    t = np.linspace(0.0, 2 * math.pi, 4001)
    d2 = (a * np.cos(t) - x) ** 2 + (b * np.sin(t) - y) ** 2
    i = int(np.argmin(d2))
    step = t[1] - t[0]
    res = minimize_scalar(lambda s: (a * math.cos(s) - x) ** 2 + (b * math.sin(s) - y) ** 2,
                          bounds=(t[i] - step, t[i] + step), method="bounded",
                          options={"xatol": 1e-12})
    return math.sqrt(min(res.fun, d2[i]))


def _signed_distance_to_elliptic_cylinder(p):
    """Exact signed distance (mm) from p to the solid elliptic cylinder: positive outside. The
    solid is the product of the filled ellipse and [0, HEIGHT], so outside it the squared
    distance is the sum of the squared distances to the two factors."""
    x, y, z = map(float, p)
    inside_xy = (x / A_SEMI) ** 2 + (y / B_SEMI) ** 2 <= 1.0
    d_curve = _ellipse_distance(x, y)
    if inside_xy and 0.0 <= z <= HEIGHT:
        return -min(d_curve, z, HEIGHT - z)
    dxy = 0.0 if inside_xy else d_curve
    dz = max(0.0, -z, z - HEIGHT)
    return math.hypot(dxy, dz)


def test_a_step_elliptic_cylinder_plans_with_every_tip_touching_and_outside(tmp_path,
                                                                           monkeypatch):
    """Issue 26 item 4: every round of verification used to fail ``clearance`` on the convex
    side, though a 5 mm tip touches a convex side at one point."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Pnt

    _no_cache(monkeypatch)
    shape = _elliptic_cylinder()
    path = _write_step(shape, tmp_path / "elliptic_cylinder.step")
    out = tmp_path / "plan"
    assert _cli_plan(path, out) == 0
    plan = json.loads((out / "plan.json").read_text())
    ver = plan["verification"]
    assert ver["passed"], ver
    assert plan["quality"]["value"] > 0
    contacts = plan["grasp"]["contacts"]
    assert len(contacts) == 7
    surfaces = {c["surface"] for c in contacts}
    assert "extrusion" in surfaces                # the elliptic side is used, not only the caps
    on_side = 0
    for c in contacts:
        p = np.asarray(c["point"]) * 1e3          # mm
        n = np.asarray(c["normal"])                # unit, into the part
        r = c["finger"]["radius"] * 1e3
        assert r == pytest.approx(TIP)
        centre = p - r * n
        # 1. closed form: the centre is a tip radius from the solid (touches, does not enter)
        d = _signed_distance_to_elliptic_cylinder(centre)
        assert d - r >= -UM, (c, d - r)
        assert abs(d - r) <= 3 * UM, (c, d - r)
        # the contact point is on the part's surface
        assert abs(_signed_distance_to_elliptic_cylinder(p)) <= UM
        on_side += int(c["surface"] == "extrusion")
        # 2. Open CASCADE, independently of hertzfix.geometry.brep: the tip centre's distance to
        # the solid (0 inside it) and a sphere 2 µm smaller than the tip, which must miss the solid
        dss = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*centre)).Vertex(),
                                         shape)
        assert dss.IsDone()
        assert abs(dss.Value() - r) <= 3 * UM, (c, dss.Value() - r)
        inner = BRepPrimAPI_MakeSphere(gp_Pnt(*centre), r - 2 * UM).Shape()
        dss = BRepExtrema_DistShapeShape(inner, shape)
        assert dss.IsDone() and dss.Value() > 0.5 * UM, (c, dss.Value())
    assert on_side >= 1
    # the verifier's own figures agree: touching (standoff ~0), not inside (clearance ~0)
    assert ver["worst"]["clearance_m"] >= -1e-6
    assert ver["worst"]["standoff_m"] <= 1e-6


# --------------------------------------------------------------------------- the toothed pulley

def _pulley_mesh():
    section = m3.CrossSection.circle(ROOT, 720)
    for k in range(TEETH):
        a = 2 * math.pi * k / TEETH
        section = section + m3.CrossSection.circle(RHO, 96).translate(
            (RC * math.cos(a), RC * math.sin(a)))
    solid = m3.Manifold.extrude(section, WIDTH)
    for z0 in (-FLANGE_T, WIDTH):
        solid = solid + m3.Manifold.cylinder(FLANGE_T, FLANGE_R, FLANGE_R, 720).translate(
            (0, 0, z0))
    solid = solid - m3.Manifold.cylinder(WIDTH + 10, BORE, BORE, 96).translate((0, 0, -5))
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    assert mesh.is_watertight
    return mesh


@pytest.fixture(scope="module")
def pulley(tmp_path_factory):
    mesh = _pulley_mesh()
    path = tmp_path_factory.mktemp("pulley") / "pulley.stl"
    mesh.export(path)
    return path, mesh


def _vertex_intrusion(vertices_mm, centres_mm, r_mm):
    """Deepest intrusion (mm, > 0: inside) of any mesh vertex into each tip sphere."""
    dist, _ = cKDTree(vertices_mm).query(centres_mm)
    return r_mm - dist


def test_a_toothed_pulley_plans_with_no_vertex_inside_a_tip(pulley, tmp_path, monkeypatch):
    """Issue 26 item 5: a tip planned on a timing pulley held mesh vertices 0.65 mm deep."""
    _no_cache(monkeypatch)
    path, mesh = pulley
    out = tmp_path / "plan"
    assert _cli_plan(path, out) == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["verification"]["passed"], plan["verification"]
    contacts = plan["grasp"]["contacts"]
    p = np.array([c["point"] for c in contacts]) * 1e3
    n = np.array([c["normal"] for c in contacts])
    centres = p - TIP * n
    intrusion = _vertex_intrusion(mesh.vertices, centres, TIP)
    assert intrusion.max() <= UM, intrusion
    # every facet too (a facet can cross a sphere between its vertices): trimesh's exact
    # distance to the triangles (trimesh)
    _, facet, _ = trimesh.proximity.closest_point(mesh, centres)
    assert (facet - TIP).min() >= -UM, facet - TIP
    # the teeth hold the part radially: some contacts are on them, beside the other teeth
    radial = np.hypot(p[:, 0], p[:, 1])
    assert np.any(radial > ROOT + 0.5)


def _tooth_contact(penetration):
    """A contact on tooth 0's round top, turned towards tooth 1 until a 5 mm tip touching it there
    enters tooth 1 by ``penetration`` mm -> (point, inward normal, tip centre) in mm, at
    mid-width."""
    c0 = np.array([RC, 0.0])
    a1 = 2 * math.pi / TEETH
    c1 = RC * np.array([math.cos(a1), math.sin(a1)])

    def depth(phi):                  # phi: direction of the contact seen from tooth 0's centre
        centre = c0 + (RHO + TIP) * np.array([math.cos(phi), math.sin(phi)])
        return RHO + TIP - float(np.linalg.norm(centre - c1)) - penetration

    phi = brentq(depth, 0.0, 0.5 * math.pi, xtol=1e-12)
    u = np.array([math.cos(phi), math.sin(phi), 0.0])
    point = np.array([*(c0 + RHO * u[:2]), 0.5 * WIDTH])
    return point, -u, point + TIP * u


def test_a_tip_half_a_millimetre_inside_a_tooth_fails_clearance(pulley):
    """reach: tip_clearance sees the neighbouring tooth (not the chord error of the contact's
    surface), and reachable refuses the contact; its figure matches the vertices'."""
    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.geometry.part import load_part, part_geometry
    from hertzfix.geometry.reach import reachable, tip_clearance

    path, mesh = pulley
    part = load_part(path, units="mm")
    geo = part_geometry(part)
    point, normal, centre = _tooth_contact(0.5)
    # the same tooth, turned less: a tip there clears tooth 1 (the check is not just strict)
    ok_point, ok_normal, ok_centre = _tooth_contact(-0.2)
    pts = np.array([point, ok_point]) * 1e-3
    nrm = np.array([normal, ok_normal])
    face = closest_points(part.mesh, pts)[2]
    clearance = tip_clearance(part, np.array([centre, ok_centre]) * 1e-3, TIP * 1e-3, face)
    # independent figure: the exact distance to the facets (trimesh); the teeth's facets lie
    # within their 0.5 µm chord error inside the true round teeth
    facet = trimesh.proximity.closest_point(mesh, np.array([centre, ok_centre]))[1] - TIP
    assert facet[0] == pytest.approx(-0.5, abs=0.01)
    assert -UM <= facet[1] <= 5 * UM                 # touches tooth 0 only, 0.2 mm off tooth 1
    assert clearance[0] * 1e3 == pytest.approx(-0.5, abs=0.01)
    assert -UM <= clearance[1] * 1e3 <= 5 * UM
    # reachable, from the geometry hertzfix recognizes at those points
    fresh = geo.evaluate(pts, geo.face_region[face], project=True, face=face)
    assert np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", fresh.normals, nrm), -1, 1))
                      ).max() < 1.0               # the recognized surface is the tooth's round
    from hertzfix.geometry.part import Candidates
    cands = Candidates(points=pts, normals=fresh.normals, k1=fresh.k1, k2=fresh.k2,
                       d1=fresh.d1, d2=fresh.d2, face=face, edge_distance=fresh.edge_distance,
                       region=geo.face_region[face], flat=fresh.flat, surface=fresh.surface,
                       boundary_distance=fresh.boundary_distance)
    assert reachable(part, cands, TIP * 1e-3, 5e-3).tolist() == [False, True]


def test_the_verifier_fails_clearance_for_a_tip_inside_a_tooth(pulley):
    """planners.verify.verify_plan on a planned pulley with one contact moved onto tooth 0 where
    its tip enters tooth 1 by 0.5 mm: that contact fails 'clearance' (and the plan fails)."""
    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.materials import parse_material
    from hertzfix.planners import PlanSettings
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.finish import finish
    from hertzfix.planners.verify import verify_plan

    path, _ = pulley
    s = PlanSettings(contacts=7, tip_radius=TIP * 1e-3, time_limit=8,
                     tip_material=parse_material("bearing-steel"),
                     part_material=parse_material("aluminium-6061"))
    result = plan_part(str(path), s, units="mm")
    problem, fin = result.problem, result.finished
    assert result.verification["passed"]
    point, _, _ = _tooth_contact(0.5)
    p = point * 1e-3
    face = closest_points(problem.part.mesh, p[None])[2]
    geo = problem.geometry
    fresh = geo.evaluate(p[None], geo.face_region[face], project=True, face=face)
    g = fin.grasp
    i = 0
    points, normals = g.points.copy(), g.normals.copy()
    curv, dirs = g.part_curvatures.copy(), g.part_directions.copy()
    points[i], normals[i] = fresh.points[0], fresh.normals[0]
    curv[i] = [fresh.k1[0], fresh.k2[0]]
    dirs[i] = [fresh.d1[0], fresh.d2[0]]
    moved = replace(fin, grasp=replace(g, points=points, normals=normals, part_curvatures=curv,
                                       part_directions=dirs))
    ver = verify_plan(problem, None, moved, finish)
    assert not ver["passed"]
    assert "clearance" in ver["contacts"][i]["failed"], ver["contacts"][i]
    assert ver["contacts"][i]["clearance_m"] * 1e3 == pytest.approx(-0.5, abs=0.01)
    # the untouched contacts still pass their clearance
    assert all("clearance" not in c["failed"] for c in ver["contacts"][1:])


# ------------------------------------------------ a face whose parameter domain crosses the seam

def _d_prism(path, radius=10.0, u0=5.0, u1=7.5, height=4.0):
    """A prism on a D-shaped section: the arc of a circle from angle u0 to u1 (rad, across 2π)
    closed by its chord. Its cylindrical face's parameter domain crosses the cylinder's period
    (after a STEP round trip it reads [-1.217, 1.283]), as Inventor's and others' faces do."""
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Ax2, gp_Circ, gp_Dir, gp_Pnt, gp_Vec

    circle = gp_Circ(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1), gp_Dir(1, 0, 0)), radius)
    ends = [gp_Pnt(radius * math.cos(u), radius * math.sin(u), 0) for u in (u0, u1)]
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(circle, u0, u1).Edge(),
                                   BRepBuilderAPI_MakeEdge(ends[1], ends[0]).Edge()).Wire()
    solid = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(wire).Face(),
                                  gp_Vec(0, 0, height)).Shape()
    return _write_step(solid, path), ends


def test_points_on_a_face_across_the_seam_are_inside_it(tmp_path):
    """brep: a periodic parameter is taken in the face's own domain. The projection returned
    u in [0, 2π), so on a face spanning [-1.217, 1.283] every point with u < 0 was 'outside'
    its face and got edge distance 0: the Inventor gear of ../shared/realparts was refused
    because its hub cylinder ([4.86, 7.71]) failed edge_margin at verification."""
    from OCP.BRepTools import BRepTools

    from hertzfix.geometry.step import load_step

    path, ends = _d_prism(tmp_path / "d_prism.step")
    geo = load_step(path).geometry
    cyl = geo.surface_types.index("cylinder")
    umin, umax, _, _ = BRepTools.UVBounds_s(geo.faces[cyl])
    assert umin < 0 < umax or umin < 2 * math.pi < umax        # the domain crosses the seam
    tri = np.flatnonzero(geo.triangle_face == cyl)
    pts = geo.mesh.triangles_center[tri]
    got = geo.evaluate(pts, np.full(len(pts), cyl))
    # closed form: the face's edges are the arcs at z = 0 and z = 4 mm (sharp, 90°) and the
    # lines at the chord's ends (sharp); the distance to the nearest one
    p = got.points * 1e3
    lines = np.array([[e.X(), e.Y()] for e in ends])
    to_line = np.linalg.norm(p[:, None, :2] - lines[None], axis=2).min(axis=1)
    expect = np.minimum(np.minimum(p[:, 2], 4.0 - p[:, 2]), to_line)
    assert np.all(got.boundary_distance > 0)
    assert np.allclose(got.edge_distance * 1e3, expect, atol=1e-6)
    assert np.allclose(got.boundary_distance * 1e3, expect, atol=1e-6)


# ------------------------------------------- a coarse concave wall beside the contact (item 5)

def test_a_coarse_concave_wall_beside_the_contact_gets_no_chord_allowance():
    """The mechanism of issue 26 item 5: the old clearance added the chord error of the facet
    nearest the tip. A hole's facets lie in front of its true wall by up to their chord error,
    so a tip on the pocket floor that enters the true wall by 0.05 mm passed (+0.009 mm by that
    formula; the AT3 pulley's tip was 0.65 mm deep). The wall is another surface than the
    contact's: it is judged by its own facets now, never more leniently than the true wall."""
    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.geometry.part import part_from_trimesh, part_geometry
    from hertzfix.geometry.reach import tip_clearance

    radius, depth = 8.0, 10.0                      # a pocket of 16 facets in a 40 mm block, mm
    block = m3.Manifold.cube((40, 40, 20), center=True).translate((0, 0, -10))
    hole = m3.Manifold.cylinder(20, radius, radius, 16).translate((0, 0, -depth))
    out = (block - hole).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    part = part_from_trimesh(mesh, units="mm")
    geo = part_geometry(part)
    # tips on the floor (z = -10) towards a vertex of the wall (+x); true clearance to the wall
    # circle: radius - (centre's distance from the axis) - TIP
    true_clear = np.array([-0.05, 0.2])
    x = radius - TIP - true_clear
    centres = np.stack([x, np.zeros(2), np.full(2, -depth + TIP)], axis=1)
    floor = centres - [0, 0, TIP]
    own = closest_points(part.mesh, floor * 1e-3)[2]
    _, dist, near = closest_points(part.mesh, centres * 1e-3)
    chord = np.asarray(geo.chord_error)[near]
    wall = geo.face_region[near]
    assert geo.region_surface[wall[0]] == "cylinder" and chord[0] > 0.1e-3   # the wall
    old = (dist - TIP * 1e-3 + chord) * 1e3          # the formula before commit 167b6e0
    assert old[0] > 0                                  # it passed a tip 0.05 mm in the wall
    new = tip_clearance(part, centres * 1e-3, TIP * 1e-3, own) * 1e3
    assert new[0] <= true_clear[0] + UM                # never more lenient than the true wall
    assert new[0] < -1e-3                              # refused
    assert -UM <= new[1] <= UM                         # 0.2 mm clear of the wall: touches
                                                       # the floor only, and passes


# ------------------------------------------- a fine gear whose cap wanders off its plane (H3)

#: The gear of the realparts export gear_servo_solidworks_open, made here: 20 teeth of a raised
#: cosine profile (root radius 12 mm, 1.5 mm high, 8 vertices a tooth: a tooth is ~2 mm wide,
#: far narrower than the 5 mm tip, which reaches only the crests) on the upper half, a
#: rectangular arm below (sides x = ±13.5 mm, bottom y = −20 mm: it holds the spin), 8 mm thick.
#: Along the teeth the top cap's outline dips GEAR_DIP at each crest, as the export's cap wanders
#: 21 µm off its plane: the cap fits no plane and is one freeform region, fanned from its centre
#: into 12–20 mm slivers whose only vertices are the centre and the outline.
GEAR_TEETH, GEAR_ROOT, GEAR_TOOTH, GEAR_PER, GEAR_THICK = 20, 12.0, 1.5, 8, 8.0
GEAR_ARM, GEAR_DIP = 20.0, 0.02                                   # mm


def _fine_gear_mesh():
    th = np.linspace(0.0, 2 * math.pi, GEAR_TEETH * GEAR_PER, endpoint=False)
    radius = GEAR_ROOT + GEAR_TOOTH * (0.5 + 0.5 * np.cos(GEAR_TEETH * th))
    top = GEAR_THICK - GEAR_DIP * np.cos(GEAR_TEETH * th)
    low = th > math.pi                                 # the arm: where a ray meets the rectangle
    c, s = np.abs(np.cos(th[low])), np.abs(np.sin(th[low]))
    radius[low] = np.minimum((GEAR_ROOT + GEAR_TOOTH) / np.maximum(c, 1e-12),
                             GEAR_ARM / np.maximum(s, 1e-12))
    top[low] = GEAR_THICK
    n = len(th)
    ring = np.column_stack([radius * np.cos(th), radius * np.sin(th)])
    vertices = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, top]),
                          [[0.0, 0.0, 0.0], [0.0, 0.0, GEAR_THICK]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, n + j], [i, n + j, n + i], [2 * n, j, i], [2 * n + 1, n + i, n + j]]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=True)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def _old_search_test(tip):
    """The search's tip test before the search and the verification shared reach.tip_check: the
    clearance of the touching and the swept tip, without the standoff (commit 18c81ee)."""
    from hertzfix.geometry.reach import CLEARANCE_TOLERANCE

    return tip.approach_clear & (tip.clearance >= -CLEARANCE_TOLERANCE)


def _gear_settings():
    """The benchmark's settings (bench_realparts: 7 contacts, 5 mm steel tips on aluminium),
    two restarts."""
    from hertzfix.materials import parse_material
    from hertzfix.planners import PlanSettings

    return PlanSettings(contacts=7, tip_radius=TIP * 1e-3, tip_material=parse_material("steel"),
                        part_material=parse_material("aluminium-6061"), restarts=2)


@pytest.fixture(scope="module")
def fine_gear_searched(fine_gear):
    """(part, problem, the indices of a seeded search run to its end) on the fine gear with 600
    candidates (at the default 2000 the seeded search finds no set in equilibrium)."""
    from dataclasses import replace

    from hertzfix.planners import build_problem
    from hertzfix.planners.base import Evaluator, Trace
    from hertzfix.planners.parallel import plan_search

    part = fine_gear[0]
    problem = build_problem(part, replace(_gear_settings(), candidates=600))
    # the first seed (from 3) whose search ends at a set that holds the gear and has a freeform
    # contact near which the old search test passed positions the verification refuses (the
    # case the test below needs; few sets of these candidates hold the gear: seed 3 gave one
    # with the restarts' earlier start sampling, 3 positions)
    for seed in range(3, 23):
        plan = plan_search(problem, Evaluator(problem, Trace()), np.random.default_rng(seed))
        idx = np.asarray(plan.indices)
        if plan.quality > 0 and len(_refused_spots(part, problem, idx)[0]) >= 3:
            break
    assert plan.quality > 0
    return part, problem, np.asarray(plan.indices)


def _refused_spots(part, problem, idx):
    """(positions (k, 3) m the refinement may move a freeform contact of ``idx`` to that the
    old search test passes and the verification refuses (standoff > 1 µm), and per freeform
    slot the scored positions, their tip_check and their old-test failures)."""
    from hertzfix.geometry.reach import STANDOFF_TOLERANCE, tip_check
    from hertzfix.planners.refine import SurfaceMoves

    s = problem.settings
    r, length = s.tip_radius, problem.approach_length
    slots = np.flatnonzero(problem.candidates.surface[idx] == "freeform")
    moves = SurfaceMoves(problem, idx)
    u = np.linspace(-1.0, 1.0, 21)
    grid = np.stack(np.meshgrid(u, u, indexing="ij"), axis=-1).reshape(-1, 2)
    spots, per_slot = [], []
    for k in slots:
        X = np.zeros((len(grid), 2 * len(idx)))
        X[:, 2 * k:2 * k + 2] = grid
        scores, made = moves(X)
        scored = [SurfaceMoves.contacts(made[b])[1].select(np.array([k]))
                  for b in np.flatnonzero(np.isfinite(scores))]
        if not scored:
            per_slot.append((scored, None, None))
            continue
        pts = np.vstack([c.points for c in scored])
        nrm = np.vstack([c.normals for c in scored])
        tip = tip_check(part, pts, nrm, r, length)
        bad = _old_search_test(tip) & (tip.standoff > STANDOFF_TOLERANCE)
        per_slot.append((scored, tip, bad))
        if bad.any():
            spots.append(pts[bad])
    return (np.vstack(spots) if spots else np.zeros((0, 3))), per_slot


@pytest.fixture(scope="module")
def fine_gear():
    """(part, problem) on the fine gear with the benchmark's settings."""
    from hertzfix.geometry.part import part_from_trimesh
    from hertzfix.planners import build_problem

    part = part_from_trimesh(_fine_gear_mesh(), units="mm")
    return part, build_problem(part, _gear_settings())


def _independent_standoff(part, centres_m, faces):
    """Eq. 12.10 with trimesh's exact distance to the facets (not hertzfix's distance code), m."""
    from hertzfix.geometry.part import part_geometry
    from hertzfix.geometry.reach import STANDOFF_CHORD_FACTOR

    dist = trimesh.proximity.closest_point(part.mesh, centres_m)[1]
    chord = np.asarray(part_geometry(part).chord_error)[faces]
    return dist - TIP * 1e-3 - STANDOFF_CHORD_FACTOR * chord


def test_a_fine_gear_offers_no_candidate_its_verification_refuses(fine_gear):
    """The sampled candidates include tips the old search test passed (they clear the part) and
    the verification refuses (they stand 2–15 µm off the cap: its local quadric, fitted to the
    outline, extrapolated along a sliver); the search offers none of them now, and every
    candidate it offers clears, touches and reaches the part by the verification's numbers."""
    from hertzfix.geometry.mesh.distance import closest_points
    from hertzfix.geometry.part import sample_candidates
    from hertzfix.geometry.reach import (
        CLEARANCE_TOLERANCE,
        STANDOFF_TOLERANCE,
        reachable,
        surface_points,
        tip_check,
    )
    from hertzfix.planners.problem import hertzian

    part, problem = fine_gear
    s = problem.settings
    r = s.tip_radius
    sampled = sample_candidates(part, n=s.candidates, seed=s.seed, sharp_angle=s.sharp_angle)
    tip = tip_check(part, sampled.points, sampled.normals, r, problem.approach_length)
    passed_before = _old_search_test(tip) & hertzian(sampled, r)
    refused = passed_before & (tip.standoff > STANDOFF_TOLERANCE)
    assert refused.sum() >= 5 and tip.standoff[refused].max() > 5e-6       # the case bites
    assert set(sampled.surface[refused]) == {"freeform"}
    # their standoff by trimesh's distance to the facets agrees (to 1 nm)
    q = surface_points(part, sampled.points[refused])
    centres = q - r * sampled.normals[refused]
    face_q = closest_points(part.mesh, q)[2]
    np.testing.assert_allclose(_independent_standoff(part, centres, face_q),
                               tip.standoff[refused], rtol=0, atol=1e-9)
    assert not reachable(part, sampled.select(refused), r, problem.approach_length).any()
    # none of them is offered
    offered = problem.candidates
    gap = np.linalg.norm(offered.points[:, None] - sampled.points[refused][None], axis=2)
    assert gap.min() > 1e-9
    # every offered candidate passes the verification's clearance, by its numbers
    now = tip_check(part, offered.points, offered.normals, r, problem.approach_length)
    assert now.clearance.min() >= -CLEARANCE_TOLERANCE
    assert now.standoff.max() <= STANDOFF_TOLERANCE
    assert now.approach_clear.all()
    q = surface_points(part, offered.points)
    indep = _independent_standoff(part, q - r * offered.normals, closest_points(part.mesh, q)[2])
    assert indep.max() <= STANDOFF_TOLERANCE
    # the offered freeform cap is still there: the test is not passed by emptying it
    assert (offered.surface == "freeform").sum() >= 50


def test_the_verifier_refuses_a_gear_contact_the_old_search_test_passed(fine_gear):
    """verify_plan on a verified plan of the gear with one contact moved onto such a candidate:
    that contact fails 'clearance' on its standoff (the figure tip_check gives), the rest pass."""
    from hertzfix.geometry.part import sample_candidates
    from hertzfix.geometry.reach import STANDOFF_TOLERANCE, tip_check
    from hertzfix.planners.api import plan_part
    from hertzfix.planners.finish import finish
    from hertzfix.planners.problem import hertzian
    from hertzfix.planners.verify import verify_plan

    part, _ = fine_gear
    result = plan_part(part, replace(_gear_settings(), time_limit=8.0))
    problem, fin = result.problem, result.finished
    s = problem.settings
    assert result.verification["passed"] and not result.verification["replaced"]
    contacts = problem.terms.take(result.contact_rows)
    ver = verify_plan(problem, contacts, fin, finish)
    assert ver["passed"], ver
    sampled = sample_candidates(part, n=s.candidates, seed=s.seed, sharp_angle=s.sharp_angle)
    tip = tip_check(part, sampled.points, sampled.normals, s.tip_radius, problem.approach_length)
    bad = np.flatnonzero(_old_search_test(tip) & hertzian(sampled, s.tip_radius)
                         & (tip.standoff > STANDOFF_TOLERANCE))
    b = bad[np.argmax(tip.standoff[bad])]
    g = fin.grasp
    i = next(k for k, c in enumerate(ver["contacts"]) if c["surface"] == "plane")
    points, normals = g.points.copy(), g.normals.copy()
    curv, dirs = g.part_curvatures.copy(), g.part_directions.copy()
    points[i], normals[i] = sampled.points[b], sampled.normals[b]
    curv[i] = [sampled.k1[b], sampled.k2[b]]
    dirs[i] = [sampled.d1[b], sampled.d2[b]]
    moved = replace(fin, grasp=replace(g, points=points, normals=normals, part_curvatures=curv,
                                       part_directions=dirs))
    ver = verify_plan(problem, None, moved, finish)
    c = ver["contacts"][i]
    assert "clearance" in c["failed"] and c["clearance_m"] >= 0.0, c
    assert c["standoff_m"] == pytest.approx(tip.standoff[b], abs=1e-12)
    assert c["standoff_m"] > 5e-6
    assert all("clearance" not in o["failed"] for k, o in enumerate(ver["contacts"]) if k != i)


def test_refinement_on_a_fine_gear_moves_no_tip_off_the_part(fine_gear_searched):
    """Refined positions: the refinement's moves of a freeform contact of a searched set (a
    grid over its box of ±1 candidate spacing, scored by SurfaceMoves as the compass search
    scores them) include positions the old search test passed and the verification refuses
    (standoff > 1 µm); reach.reachable, the refinement's gate, refuses each of them (it is
    tip_check.ok). Refined from the searched set and from sets with that contact swapped for the
    candidates nearest those positions, every contact passes the verification's clearance."""
    from hertzfix.geometry.reach import (
        CLEARANCE_TOLERANCE,
        STANDOFF_TOLERANCE,
        reachable,
        tip_check,
    )
    from hertzfix.planners.base import Evaluator, Trace
    from hertzfix.planners.refine import refine_contacts

    part, problem, idx = fine_gear_searched
    s = problem.settings
    r, length = s.tip_radius, problem.approach_length
    slots = np.flatnonzero(problem.candidates.surface[idx] == "freeform")
    assert len(slots)
    spots, per_slot = _refused_spots(part, problem, idx)
    for scored, tip, bad in per_slot:
        assert len(scored) > 100                       # the refinement may go there
        if bad.any():
            gate = np.concatenate([reachable(part, c, r, length) for c in scored])
            np.testing.assert_array_equal(gate, tip.ok)
            assert not gate[bad].any()
    assert len(spots) >= 3                                            # the case bites
    # refined sets: from the searched set, and with a freeform contact swapped for each of the
    # 4 candidates nearest the refused positions
    cands = problem.candidates
    free = np.setdiff1d(np.flatnonzero(cands.surface == "freeform"), idx)
    gap = np.linalg.norm(cands.points[free][:, None] - spots[None], axis=2).min(axis=1)
    starts = [idx]
    for i in free[np.argsort(gap)[:4]]:
        start = idx.copy()
        start[slots[0]] = i
        starts.append(start)
    refined = 0
    for start in starts:
        terms, _ = refine_contacts(problem, start, Evaluator(problem, Trace()),
                                   max_evaluations=600)
        if terms is None:
            continue
        refined += 1
        tip = tip_check(part, terms.points, terms.normals, r, length)
        assert tip.clearance.min() >= -CLEARANCE_TOLERANCE
        assert tip.standoff.max() <= STANDOFF_TOLERANCE
        assert tip.approach_clear.all()
    assert refined >= 2
