"""Parts without a sharp edge (issue 26, case 1): a triaxial ellipsoid plans through `hertzfix
plan` and `hertzfix plan-batch` with strict JSON (its distances to the nearest sharp edge are
null: it has none), and a sphere — free to spin about every axis through its centre on
frictionless contacts — is refused with one line naming that rotation and the centre.

The parts are made here with trimesh (an icosphere, scaled), in mm, as a user exports them."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hertzfix.app.cli import main
from hertzfix.geometry.spin import nearly_unresisted, normal_lines_centre, unresisted_motions

#: Semi-axes of the ellipsoid, mm (issue 26): three different curvatures everywhere.
SEMI_AXES_MM = (40.0, 28.0, 18.0)
#: The sphere's centre, mm: off the origin and exact in the 4 decimals the message prints.
CENTRE_MM = np.array([12.5, -7.25, 3.125])
SPHERE_RADIUS_MM = 30.0
#: Small and quick, as tests/test_cli_plan.py: 150 candidates, two restarts, a 10 s limit.
FAST = ["--candidates", "150", "--restarts", "2", "--time-limit", "10", "--quiet"]


def strict_json(path):
    """The JSON in ``path``, refusing NaN, Infinity and -Infinity (which json.loads accepts)."""
    def refuse(token):
        raise ValueError(f"{path}: non-strict JSON constant {token}")
    return json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=refuse)


@pytest.fixture(scope="module")
def ellipsoid_stl(tmp_path_factory) -> Path:
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)       # 5120 faces
    mesh.apply_scale(SEMI_AXES_MM)
    path = tmp_path_factory.mktemp("smooth") / "ellipsoid.stl"
    mesh.export(path)
    return path


@pytest.fixture(scope="module")
def sphere_stl(tmp_path_factory) -> Path:
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=SPHERE_RADIUS_MM)
    mesh.apply_translation(CENTRE_MM)
    path = tmp_path_factory.mktemp("smooth") / "ball.stl"
    mesh.export(path)
    return path


@pytest.fixture(scope="module")
def ellipsoid_plan(ellipsoid_stl, tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "ellipsoid"
    args = [a for a in FAST if a != "--quiet"]
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["plan", str(ellipsoid_stl), "--contacts", "7", "--tip-radius", "5",
                     "--units", "mm", "--part-material", "aluminium-6061", "--tip-material",
                     "bearing-steel", "--out", str(out), *args])
    return code, out, buf.getvalue()


def test_the_ellipsoid_plans_with_strict_json(ellipsoid_plan):
    code, out, _ = ellipsoid_plan
    assert code == 0
    assert {"plan.json", "plan.png", "convergence.png", "plan.html"} <= {p.name for p in
                                                                       out.iterdir()}
    data = strict_json(out / "plan.json")
    v = data["verification"]
    assert v["passed"] is True and len(v["contacts"]) == 7
    assert data["analysis"]["stable"] is True
    f0 = data["analysis"]["quality"]["lowest_frequency_hz"]
    # a 7-contact plan on 5 mm bearing-steel tips holds this 6061 ellipsoid at hundreds of Hz
    # (620 Hz measured with these settings); anything above 0 is held, 50 Hz rules out a mode
    # held only by the facets
    assert f0 > 50.0 and data["quality"]["value"] == pytest.approx(f0)
    # no sharp edge on the part: null, not a number, and the reason the edge margin holds
    assert v["worst"]["edge_distance_m"] is None
    for c in v["contacts"]:
        assert c["edge_distance_m"] is None and c["boundary_distance_m"] is None
        assert c["passed"] and c["failed"] == []


def test_the_ellipsoid_summary_and_page_say_no_sharp_edge(ellipsoid_plan):
    code, out, text = ellipsoid_plan
    assert code == 0
    assert "no sharp edge" in text
    assert not re.search(r"\b(inf|nan)\b", text, re.IGNORECASE), text
    page = (out / "plan.html").read_text(encoding="utf-8")
    assert "no sharp edge" in page
    # the page's own data (not plotly's bundled JavaScript) is strict JSON
    blobs = re.findall(r'<script[^>]*type="application/json"[^>]*>(.*?)</script>', page, re.S)
    assert blobs
    for blob in blobs:
        json.loads(blob, parse_constant=lambda t: pytest.fail(f"{t} in plan.html data"))


def test_the_ellipsoid_plans_through_plan_batch(ellipsoid_stl, tmp_path, capsys):
    out = tmp_path / "batch"
    code = main(["plan-batch", str(ellipsoid_stl), "--out", str(out), "--workers", "1",
                 "--tip-radius", "5", "--units", "mm", *FAST])
    assert code == 0, capsys.readouterr().err
    rows = list(csv.DictReader((out / "summary.csv").open(encoding="utf-8")))
    assert len(rows) == 1 and rows[0]["status"] == "ok", rows
    assert float(rows[0]["lowest_frequency_hz"]) > 50.0
    assert not any(cell.lower() in ("inf", "-inf", "nan") for cell in rows[0].values())
    summary = strict_json(out / "summary.json")
    assert summary["counts"] == {"ok": 1, "skipped": 0, "failed": 0}
    plan = strict_json(out / "ellipsoid" / "plan.json")
    assert plan["verification"]["passed"] is True
    assert plan["verification"]["worst"]["edge_distance_m"] is None
    assert plan["analysis"]["quality"]["lowest_frequency_hz"] == pytest.approx(
        float(rows[0]["lowest_frequency_hz"]))


def test_a_sphere_is_refused_naming_the_rotation_about_its_centre(sphere_stl, tmp_path, capsys):
    out = tmp_path / "ball"
    code = main(["plan", str(sphere_stl), "--out", str(out), "--tip-radius", "5", *FAST])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hertzfix: error:")
    m = re.search(r"free rotations about every axis through the centre (\[[^]]*\]) mm", lines[0])
    assert m, lines[0]
    centre = np.array(json.loads(m.group(1)))
    # the recognized sphere's centre is exact to ~1e-12 m; the message prints 4 decimals of mm
    np.testing.assert_allclose(centre, CENTRE_MM, rtol=0, atol=1e-6)
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("radius_mm", [0.5, 30.0, 2000.0])
def test_any_sphere_has_every_axis_through_its_centre_free(radius_mm):
    """Exact normals (a recognized sphere): one unresisted motion, every rotation about the
    centre, whatever the radius (the scale enters only through ℓ)."""
    r = radius_mm * 1e-3
    c = CENTRE_MM * 1e-3
    unit = trimesh.creation.icosphere(2).vertices
    unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)
    free = unresisted_motions(c + r * unit, -unit, np.zeros(3), r)
    assert len(free) == 1 and free[0].every_axis
    np.testing.assert_allclose(free[0].point, c, rtol=0, atol=1e-9 * max(r, np.abs(c).max()))
    assert "every axis through the centre" in free[0].describe()


def test_a_faceted_sphere_is_nearly_free_about_every_axis_and_the_ellipsoid_is_held():
    """Normals tilted by up to 0.3° (what local fits of facets give): no exact null, but every
    rotation about the centre is within NEAR_ANGLE; the ellipsoid's normals (curvatures
    40/28/18 mm apart) resist every motion, exactly and nearly."""
    rng = np.random.default_rng(0)
    unit = trimesh.creation.icosphere(3).vertices
    unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)
    c, r = CENTRE_MM * 1e-3, 0.03
    n = -unit + math.tan(math.radians(0.3)) * rng.uniform(-1, 1, unit.shape)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert unresisted_motions(c + r * unit, n, np.zeros(3), r) == []
    free, angle = nearly_unresisted(c + r * unit, n, np.zeros(3), r)
    assert free.every_axis and angle < math.radians(0.3 * math.sqrt(3)) + 1e-12
    np.testing.assert_allclose(free.point, c, rtol=0, atol=0.01 * r)   # noise of 0.3°
    # the ellipsoid x²/a² + y²/b² + z²/c² = 1: outward normal ∝ (x/a², y/b², z/c²)
    axes = np.array(SEMI_AXES_MM) * 1e-3
    pts = unit * axes
    nrm = -(pts / axes**2)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    assert unresisted_motions(pts, nrm, np.zeros(3), 0.03) == []
    assert nearly_unresisted(pts, nrm, np.zeros(3), 0.03) is None


def test_a_band_has_no_centre_and_a_cylinder_is_still_named_by_its_axis():
    """Normals all ⟂ one axis (a cylinder's side, a thin rim): no centre of the normal lines,
    and the unresisted motions stay the spin about the axis and the slide along it."""
    th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    z = np.tile([-0.01, 0.0, 0.01], 20)
    pts = np.column_stack([0.01 * np.cos(th), 0.01 * np.sin(th), z])
    nrm = -np.column_stack([np.cos(th), np.sin(th), 0 * th])
    assert normal_lines_centre(pts, nrm) is None
    free = unresisted_motions(pts, nrm, np.zeros(3), 0.01)
    assert [u.every_axis for u in free] == [False, False]
    assert free[0].describe().startswith("rotation about the axis through [0.0, 0.0, 0.0] mm")
    assert free[1].describe().startswith("translation along")
