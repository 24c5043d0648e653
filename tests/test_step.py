"""STEP input with exact B-rep geometry (issue 13): reading, units, solids, exact normals and
curvatures, exact edge distances, mass properties, the ``faces`` command and planning.

The STEP files are made here with Open CASCADE (a filleted box, a cone, a sphere, a torus, a
B-spline face) so that every expected number is a closed form; one real export
(tests/data/wristmount_fusion.step, Fusion 360, Apache-2.0) checks a CAD tool's file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP", reason="the STEP tests need the step extra (cadquery-ocp-novtk)")

from OCP.BRep import BRep_Builder  # noqa: E402
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert  # noqa: E402
from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet  # noqa: E402
from OCP.BRepPrimAPI import (  # noqa: E402
    BRepPrimAPI_MakeBox,
    BRepPrimAPI_MakeCone,
    BRepPrimAPI_MakeCylinder,
    BRepPrimAPI_MakeSphere,
    BRepPrimAPI_MakeTorus,
)
from OCP.gp import gp_Pnt  # noqa: E402
from OCP.Interface import Interface_Static  # noqa: E402
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer  # noqa: E402
from OCP.TopAbs import TopAbs_EDGE  # noqa: E402
from OCP.TopoDS import TopoDS_Compound  # noqa: E402

from hertzfix.app.cli import main  # noqa: E402
from hertzfix.errors import InvalidInput, InvalidPart  # noqa: E402
from hertzfix.geometry.brep import _explore, principal_curvatures_from_derivatives  # noqa: E402
from hertzfix.geometry.step import _quiet_occ, load_step, require_ocp  # noqa: E402

DATA = Path(__file__).parent / "data"
#: Exact geometry: derivatives are analytic in Open CASCADE, so normals and curvatures are exact
#: to round-off; 1e-9 relative leaves ~6 digits of margin above double precision.
EXACT = 1e-9


def write_step(shape, path, unit="MM"):
    """Write a shape (modelled in mm) to a STEP file declaring ``unit`` (MM, INCH, M)."""
    _quiet_occ()
    Interface_Static.SetCVal_s("write.step.unit", unit)
    try:
        w = STEPControl_Writer()
        w.Transfer(shape, STEPControl_AsIs)
        assert int(w.Write(str(path))) == 1       # IFSelect_RetDone
    finally:
        Interface_Static.SetCVal_s("write.step.unit", "MM")
    return path


def filleted_box(a=10.0, b=20.0, c=30.0, r=2.0):
    box = BRepPrimAPI_MakeBox(a, b, c).Shape()
    mf = BRepFilletAPI_MakeFillet(box)
    for e in _explore(box, TopAbs_EDGE):
        mf.Add(r, e)
    return mf.Shape()


@pytest.fixture(scope="module")
def fbox(tmp_path_factory):
    path = write_step(filleted_box(), tmp_path_factory.mktemp("step") / "fbox.step")
    return load_step(path)


def _close(a, b, rel=EXACT):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.all(np.abs(a - b) <= rel * np.maximum(np.abs(b), 1.0 / (1 + np.abs(b).max())))


# --------------------------------------------------------------------------- exact geometry

def test_filleted_box_exact_normals_curvatures(fbox):
    """Planes: k = 0 and axis normals; fillets (cylinders r = 2 mm): k = (1/r, 0) with the
    normal towards the fillet's axis; corners (spheres r = 2 mm): k = (1/r, 1/r), normal towards
    the centre — all within 1e-9 relative at every sampled point."""
    g = fbox.geometry
    c = g.sample(1200, seed=1)
    r = 2e-3
    assert set(c.surface) == {"plane", "cylinder", "sphere"}
    regions = g.regions()
    for i in range(len(c)):
        reg = regions[c.region[i]]
        p, n = c.points[i], c.normals[i]
        if reg.surface == "plane":
            assert c.k1[i] == 0.0 and c.k2[i] == 0.0 and c.flat[i]
            assert np.allclose(n, -reg.normal, atol=EXACT, rtol=0)
        elif reg.surface == "cylinder":
            a = reg.axis_direction
            q = p - reg.axis_point
            radial = q - (q @ a) * a
            assert abs(np.linalg.norm(radial) - r) < EXACT * r
            assert np.allclose(n, -radial / r, atol=EXACT, rtol=0)
            assert abs(c.k1[i] * r - 1) < EXACT and abs(c.k2[i]) < EXACT / r
            assert abs(abs(c.d2[i] @ a) - 1) < EXACT      # zero curvature along the axis
        else:
            q = p - reg.axis_point
            assert np.allclose(n, -q / r, atol=EXACT, rtol=0)
            assert abs(c.k1[i] * r - 1) < EXACT and abs(c.k2[i] * r - 1) < EXACT
    # principal directions are orthonormal and tangent
    assert np.allclose(np.einsum("ij,ij->i", c.d1, c.normals), 0, atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", c.d1, c.d2), 0, atol=1e-12)


def test_filleted_box_edges_are_tangent_plain_box_edges_sharp_and_exact(fbox, tmp_path):
    """Every edge of a fully filleted box is tangent: no sharp edge anywhere (edge_distance inf)
    but a finite boundary distance. On a plain box every edge is sharp and the distance of a
    point on the face z = c to the nearest edge is min(x, a − x, y, b − y) exactly."""
    g = fbox.geometry
    assert g.edges and not any(e.sharp for e in g.edges)
    assert max(e.angle for e in g.edges) < 1e-6
    c = g.sample(300, seed=0)
    assert np.isinf(c.edge_distance).all() and np.isfinite(c.boundary_distance).all()

    part = load_step(write_step(BRepPrimAPI_MakeBox(10.0, 20.0, 30.0).Shape(),
                                tmp_path / "box.step"))
    assert all(e.sharp and abs(e.angle - math.pi / 2) < 1e-12 for e in part.geometry.edges)
    c = part.geometry.sample(800, seed=2)
    top = np.abs(c.points[:, 2] - 0.03) < 1e-12
    x, y = c.points[top, 0], c.points[top, 1]
    expect = np.minimum.reduce([x, 0.01 - x, y, 0.02 - y])
    assert top.sum() > 20
    assert np.allclose(c.edge_distance[top], expect, atol=1e-12, rtol=0)
    assert np.allclose(c.boundary_distance[top], expect, atol=1e-12, rtol=0)


def test_cone_sphere_torus_exact(tmp_path):
    """Cone (R1 = 10, R2 = 4, H = 12 mm): on the side, k1 = cos α / ρ (ρ the radius at the point,
    tan α = (R1 − R2)/H) and k2 = 0. Sphere R = 7 mm: k = 1/R. Torus (R = 20, r = 5 mm): at the
    angle v around the tube, curvatures 1/r and cos v / (R + r cos v)."""
    R1, R2, H = 10.0, 4.0, 12.0
    cone = load_step(write_step(BRepPrimAPI_MakeCone(R1, R2, H).Shape(), tmp_path / "c.step"))
    c = cone.geometry.sample(600, seed=0)
    side = c.surface == "cone"
    assert side.sum() > 50
    alpha = math.atan((R1 - R2) / H)
    rho = np.linalg.norm(c.points[side, :2], axis=1)
    kc = math.cos(alpha) / rho
    assert np.all(np.abs(c.k1[side] / kc - 1) < EXACT)
    assert np.all(np.abs(c.k2[side]) < EXACT * kc)
    out = np.column_stack([math.cos(alpha) * c.points[side, :2] / rho[:, None],
                           np.full(side.sum(), math.sin(alpha))])
    assert np.allclose(c.normals[side], -out, atol=EXACT, rtol=0)

    sph = load_step(write_step(BRepPrimAPI_MakeSphere(7.0).Shape(), tmp_path / "s.step"))
    c = sph.geometry.sample(300, seed=0)
    assert set(c.surface) == {"sphere"}
    assert np.all(np.abs(c.k1 * 7e-3 - 1) < EXACT) and np.all(np.abs(c.k2 * 7e-3 - 1) < EXACT)
    assert np.allclose(c.normals, -c.points / 7e-3, atol=EXACT, rtol=0)
    assert np.isinf(c.edge_distance).all()          # the seam and poles are no boundary

    Rt, rt = 20.0, 5.0
    tor = load_step(write_step(BRepPrimAPI_MakeTorus(Rt, rt).Shape(), tmp_path / "t.step"))
    c = tor.geometry.sample(500, seed=0)
    rho = np.linalg.norm(c.points[:, :2], axis=1) * 1e3     # mm from the axis
    cosv = (rho - Rt) / rt
    k_tube, k_ring = 1 / (rt * 1e-3), cosv / ((Rt + rt * cosv) * 1e-3)
    hi, lo = np.maximum(k_tube, k_ring), np.minimum(k_tube, k_ring)
    assert np.all(np.abs(c.k1 - hi) < EXACT * k_tube)
    assert np.all(np.abs(c.k2 - lo) < EXACT * k_tube)
    assert (c.k2 < 0).any()                          # the saddle side is negative (concave)


def test_bspline_face_exact(tmp_path):
    """A cylinder converted to NURBS (rational B-spline faces, exact circles): the B-spline side
    gives k = (1/R, 0) to round-off, the surface type is "bspline"."""
    R = 6.0
    shape = BRepBuilderAPI_NurbsConvert(BRepPrimAPI_MakeCylinder(R, 15.0).Shape(), True).Shape()
    part = load_step(write_step(shape, tmp_path / "nurbs.step"))
    kinds = {r.surface for r in part.geometry.regions()}
    assert kinds == {"bspline"}
    c = part.geometry.sample(500, seed=0)
    side = np.abs(np.linalg.norm(c.points[:, :2], axis=1) - R * 1e-3) < 1e-9
    assert side.sum() > 100
    assert np.all(np.abs(c.k1[side] * R * 1e-3 - 1) < EXACT)
    assert np.all(np.abs(c.k2[side]) < EXACT / (R * 1e-3))
    assert np.all(c.k1[~side] == pytest.approx(0, abs=EXACT / (R * 1e-3)))   # the flat caps


def test_curvature_formula_on_a_parametrized_sphere():
    """principal_curvatures_from_derivatives on r(u, v) = R (cos u cos v, sin u cos v, sin v)
    (derivatives by hand): κ = 1/R both, with the inward normal; reversing the normal flips it."""
    R = 0.3
    u, v = np.array([0.3, 2.0]), np.array([0.1, -1.1])
    cu, su, cv, sv = np.cos(u), np.sin(u), np.cos(v), np.sin(v)
    r = R * np.column_stack([cu * cv, su * cv, sv])
    du = R * np.column_stack([-su * cv, cu * cv, 0 * u])
    dv = R * np.column_stack([-cu * sv, -su * sv, cv])
    duu = R * np.column_stack([-cu * cv, -su * cv, 0 * u])
    duv = R * np.column_stack([su * sv, -cu * sv, 0 * u])
    dvv = -r
    k, d = principal_curvatures_from_derivatives(du, dv, duu, duv, dvv, -r / R)
    assert np.allclose(k, 1 / R, rtol=1e-13)
    k2, _ = principal_curvatures_from_derivatives(du, dv, duu, duv, dvv, r / R)
    assert np.allclose(k2, -1 / R, rtol=1e-13)


def test_evaluate_projects_and_flags_outside(fbox):
    """evaluate() projects moved points back onto their face exactly and gives points pushed
    off their (trimmed) face zero edge distance, so the edge margin refuses them."""
    g = fbox.geometry
    c = g.sample(200, seed=3)
    i = np.flatnonzero(c.surface == "cylinder")[:5]
    moved = c.points[i] + 1e-4 * c.d1[i] - 2e-5 * c.normals[i]
    e = g.evaluate(moved, c.region[i])
    reg = g.regions()
    for j, row in enumerate(i):
        r = reg[c.region[row]]
        q = e.points[j] - r.axis_point
        assert abs(np.linalg.norm(q - (q @ r.axis_direction) * r.axis_direction) - 2e-3) < 1e-12
    plane = np.flatnonzero(c.surface == "plane")[0]
    far = g.evaluate(c.points[plane] - 0.05 * c.d1[plane], [c.region[plane]])
    assert far.edge_distance[0] == 0.0 and far.boundary_distance[0] == 0.0


def test_mass_properties_of_a_box_are_exact(tmp_path):
    """BRepGProp: a 10 x 20 x 30 mm box at 2700 kg/m³ has m = 2700 · 6e-6 kg and
    I_xx = m (b² + c²)/12 about its centre."""
    part = load_step(write_step(BRepPrimAPI_MakeBox(10.0, 20.0, 30.0).Shape(),
                                tmp_path / "box.step"))
    m, com, inertia = part.mass_properties(2700.0)
    a, b, c = 0.01, 0.02, 0.03
    assert m == pytest.approx(2700 * a * b * c, rel=1e-12)
    assert np.allclose(com, [a / 2, b / 2, c / 2], rtol=1e-12)
    assert np.allclose(np.diag(inertia), [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12,
                                          m * (a * a + b * b) / 12], rtol=1e-9)
    assert part.mesh.is_watertight and part.mesh.volume == pytest.approx(a * b * c, rel=1e-9)


# ------------------------------------------------------------------------ files and units

def test_inch_and_metre_files(tmp_path):
    """A 1 x 2 x 3 in box written in INCH loads as 0.0254 x 0.0508 x 0.0762 m with unit 'in';
    the same part in a METRE file loads to the same size; --units that disagrees warns."""
    shape = BRepPrimAPI_MakeBox(25.4, 50.8, 76.2).Shape()
    inch = write_step(shape, tmp_path / "inch.step", "INCH")
    assert "CONVERSION_BASED_UNIT('INCH'" in inch.read_text()
    part = load_step(inch)
    assert part.units == "in"
    assert np.allclose(part.mesh.extents, [0.0254, 0.0508, 0.0762], rtol=1e-9)
    with pytest.warns(UserWarning, match="declares its lengths in in; --units mm is ignored"):
        load_step(inch, units="mm")
    metre = load_step(write_step(shape, tmp_path / "m.step", "M"))
    assert metre.units == "m"
    assert np.allclose(metre.mesh.extents, [0.0254, 0.0508, 0.0762], rtol=1e-9)


def test_implausible_declared_unit_warns_and_file_units_fixes_it(tmp_path):
    """A millimetre drawing declared in metres (the camerabase case) is a 60 m part: warned with
    its size and the way out (--file-units mm), which gives the 60 mm part."""
    shape = BRepPrimAPI_MakeBox(60e3, 17e3, 10e3).Shape()      # 60 x 17 x 10 "m" in the file
    path = write_step(shape, tmp_path / "big.step", "M")
    with pytest.warns(UserWarning, match=r"makes the part 60 x 17 x 10 m.*--file-units mm"):
        part = load_step(path)
    assert part.mesh.extents.max() == pytest.approx(60.0, rel=1e-9)
    fixed = load_step(path, file_units="mm")
    assert fixed.mesh.extents.max() == pytest.approx(0.060, rel=1e-9)
    assert fixed.mass_properties(1000.0)[0] == pytest.approx(1000 * 0.06 * 0.017 * 0.01,
                                                             rel=1e-9)


def test_not_a_step_truncated_and_assembly(tmp_path):
    bad = tmp_path / "bad.step"
    bad.write_text("solid x\nendsolid x\n")
    with pytest.raises(InvalidPart, match="bad.step: not a STEP file"):
        load_step(bad)
    good = write_step(BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape(), tmp_path / "good.step")
    data = good.read_bytes()
    cut = tmp_path / "cut.step"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InvalidPart, match="cut.step: truncated STEP file"):
        load_step(cut)
    empty = tmp_path / "empty.step"
    empty.write_bytes(b"")
    with pytest.raises(InvalidPart, match="empty"):
        load_step(empty)

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    builder.Add(comp, BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape())
    builder.Add(comp, BRepPrimAPI_MakeBox(gp_Pnt(5.0, 0.0, 0.0), 4.0, 4.0, 4.0).Shape())
    asm = write_step(comp, tmp_path / "asm.step")
    with pytest.raises(InvalidPart, match=r"holds 2 solids \(an assembly\).*--solid N \(0..1\)"):
        load_step(asm)
    second = load_step(asm, solid=1)
    assert np.allclose(second.mesh.extents, [0.004] * 3, rtol=1e-9)
    with pytest.raises(InvalidPart, match="--solid 2 is out of range: the file holds 2 solids"):
        load_step(asm, solid=2)


def test_missing_ocp_gives_the_install_hint(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "OCP.STEPControl", None)
    with pytest.raises(InvalidInput, match=r"pip install 'hertzfix\[step\]'"):
        require_ocp()
    part = tmp_path / "p.STP"
    part.write_text("ISO-10303-21;\nEND-ISO-10303-21;\n")
    assert main(["plan", str(part), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pip install 'hertzfix[step]'" in err


# ------------------------------------------------------------------------- a real export

def test_real_fusion_export(tmp_path):
    """The Fusion 360 wrist mount (tests/data, Apache-2.0): one solid, 52 faces, mm; the
    tessellation is closed and its volume matches the B-rep's within its chord error; every
    plane sample has exactly zero curvature and every cylinder sample its face's radius."""
    part = load_step(DATA / "wristmount_fusion.step")
    g = part.geometry
    assert len(g.faces) == 52 and part.units == "mm" and part.mesh.is_watertight
    vol = part.mass_properties(1.0)[0]
    assert part.mesh.volume == pytest.approx(vol, rel=2e-3)
    c = g.sample(800, seed=0)
    reg = g.regions()
    plane = c.surface == "plane"
    assert plane.any() and np.all(c.k1[plane] == 0) and np.all(c.k2[plane] == 0)
    for i in np.flatnonzero(c.surface == "cylinder"):
        r = reg[c.region[i]].radii[0]
        assert abs(abs(c.k1[i] if abs(c.k1[i]) > abs(c.k2[i]) else c.k2[i]) * r - 1) < EXACT
    assert np.isfinite(c.edge_distance).any()


def test_cli_faces_and_plan_on_step(tmp_path, capsys):
    """``hertzfix faces`` lists every face; ``hertzfix plan`` on a .STEP (upper case) plans,
    records face and surface per contact, and --faces restricts the contacts to those faces."""
    path = DATA / "wristmount_fusion.step"
    assert main(["faces", str(path), "--json", str(tmp_path / "f.json")]) == 0
    out = capsys.readouterr().out
    assert "52 faces" in out and "cylinder" in out and "plane" in out
    faces = json.loads((tmp_path / "f.json").read_text())["faces"]
    assert len(faces) == 52 and faces[1]["surface"] == "plane"
    upper = tmp_path / "WRIST.STEP"
    upper.write_bytes(path.read_bytes())
    planes = [f["index"] for f in faces if f["surface"] == "plane"]
    args = ["plan", str(upper), "--out", str(tmp_path / "plan"), "--candidates", "300",
            "--restarts", "1", "--time-limit", "20", "--quiet", "--tip-radius", "3",
            "--faces", ",".join(map(str, planes)), "--keep-out-face", "4"]
    assert main(args) == 0
    plan = json.loads((tmp_path / "plan" / "plan.json").read_text())
    contacts = plan["grasp"]["contacts"]
    assert len(contacts) == 7
    assert all(c["face"] in planes and c["face"] != 4 and c["surface"] == "plane"
               for c in contacts)
    assert plan["geometry"]["kind"] == "brep" and plan["settings"]["faces"] == planes
    assert plan["settings"]["keep_out_faces"] == [4]
    assert plan["candidates"]["not_in_faces"] > 0 and plan["candidates"]["keep_out_face"] > 0
    # planes: the contact curvature written is exactly zero
    assert all(c["part_curvature"]["principal"] == [0.0, 0.0] for c in contacts)
    assert main(["plan", str(upper), "--out", str(tmp_path / "p2"), "--quiet",
                 "--faces", "99"]) == 2
    assert "--faces 99: the part has 52 faces" in capsys.readouterr().err


def test_solid_of_revolution_is_refused_up_front(tmp_path):
    """A cylinder (all faces coaxial): refused before any search, naming the axis."""
    from hertzfix.errors import PlanningError
    from hertzfix.materials import parse_material
    from hertzfix.planners import PlanSettings
    from hertzfix.planners.api import plan_part

    part = load_step(write_step(BRepPrimAPI_MakeCylinder(8.0, 20.0).Shape(),
                                tmp_path / "cyl.step"))
    axis = part.geometry.revolution_axis()
    assert axis is not None and abs(abs(axis[1][2]) - 1) < 1e-12
    s = PlanSettings(contacts=7, tip_radius=2e-3, tip_material=parse_material("bearing-steel"),
                     part_material=parse_material("aluminium-6061"), candidates=100)
    with pytest.raises(PlanningError, match=r"solid of revolution about the axis \[0\.0, 0\.0, "
                       r"-?1\.0\].*none can stop it turning"):
        plan_part(part, s)
    box = load_step(write_step(BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape(), tmp_path / "b.step"))
    assert box.geometry.revolution_axis() is None


def test_free_mode_text_names_the_screw_axis():
    """K stiff in every direction but rotation about z through (0, 0.01, 0) m: the free mode's
    axis is z through that point (the twist about the origin is ω = ẑ, v = −ω × p)."""
    from types import SimpleNamespace

    from hertzfix.planners.api import _free_mode_text

    p = np.array([0.0, 0.01, 0.0])
    w = np.array([0.0, 0.0, 1.0])
    twist = np.concatenate([-np.cross(w, p), w])
    twist /= np.linalg.norm(twist)
    K = 1e6 * (np.eye(6) - np.outer(twist, twist))
    problem = SimpleNamespace(W=np.eye(6), length=0.02, origin=np.zeros(3))
    text = _free_mode_text(K, problem)
    assert "turns the part about the axis [0.0, 0.0, 1.0] through [0.0, 10.0, 0.0] mm" in \
        text.replace("-0.0", "0.0")
    assert "screw" not in text


def test_extrusion_of_an_ellipse_exact(tmp_path):
    """An elliptic prism (a = 12, b = 5 mm, height 8 mm; lateral face a surface of linear
    extrusion): at (x, y) = (a cos t, b sin t), k1 = ab / (a² sin² t + b² cos² t)^{3/2}, k2 = 0."""
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Ax2, gp_Dir, gp_Elips, gp_Vec

    a, b = 12.0, 5.0
    ellipse = gp_Elips(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1), gp_Dir(1, 0, 0)), a, b)
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(ellipse).Edge()).Wire()
    prism = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(wire).Face(), gp_Vec(0, 0, 8.0))
    part = load_step(write_step(prism.Shape(), tmp_path / "ell.step"))
    assert "extrusion" in {r.surface for r in part.geometry.regions()}
    c = part.geometry.sample(600, seed=0)
    side = c.surface == "extrusion"
    assert side.sum() > 100
    x, y = c.points[side, 0] * 1e3, c.points[side, 1] * 1e3
    cos_t, sin_t = x / a, y / b
    k = a * b / (a * a * sin_t**2 + b * b * cos_t**2) ** 1.5 * 1e3       # 1/m
    assert np.all(np.abs(c.k1[side] / k - 1) < EXACT)
    assert np.all(np.abs(c.k2[side]) < EXACT * k)
    assert np.all(np.abs(c.normals[side, 2]) < EXACT)                      # horizontal normals
