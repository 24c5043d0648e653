"""plan.html: the geometry behind the page (closed forms), the page's structure without a browser
(one ``data-contact`` row per contact, optional plan keys shown when present and absent
otherwise, no network resources, decimation, size), the CLI flags, and the page in headless
Chromium (drawn, one row per contact, no script errors, no requests off the machine)."""

from __future__ import annotations

import base64
import copy
import io
import json
import math
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hertzfix.app.browser import BrowserError, find_chromium, load_page
from hertzfix.app.cli import main
from hertzfix.app.html import (
    MAX_DISPLAY_FACES,
    RATIO_STOPS,
    arrow_segments,
    best_so_far,
    build_page,
    cone_mesh,
    motion_extent,
    nice_scale,
    page_data,
    ratio_colour,
    rigid_motion,
    sphere_mesh,
    tip_centres,
)
from hertzfix.errors import InvalidInput
from hertzfix.geometry.part import load_part

ROOT = Path(__file__).resolve().parents[1]
PARTS = ROOT / "examples" / "parts"
GRASPS = ROOT / "examples" / "grasps"
#: As tests/test_cli_plan.py: small and quick (the search ends well before the limit).
FAST = ["--candidates", "150", "--restarts", "2", "--time-limit", "10", "--quiet"]


# ----------------------------------------------------------------------------- geometry

def test_ratio_colour_follows_the_stops_and_flags_over_and_unknown():
    for x, colour in RATIO_STOPS:
        assert ratio_colour(x) == colour
    # halfway between the first two stops, channel by channel (rounded)
    a, b = RATIO_STOPS[0][1], RATIO_STOPS[1][1]
    mid = [round((int(a[k:k + 2], 16) + int(b[k:k + 2], 16)) / 2) for k in (1, 3, 5)]
    got = [int(ratio_colour(0.125)[k:k + 2], 16) for k in (1, 3, 5)]
    assert np.abs(np.subtract(got, mid)).max() <= 1
    assert ratio_colour(1.0 + 1e-9) == "#d62728"
    assert ratio_colour(None) == ratio_colour(math.nan) == "#9e9e9e"


def test_tip_centres_are_outside_at_one_radius():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(5, 3))
    n = rng.normal(size=(5, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    r = rng.uniform(1e-3, 1e-2, 5)
    c = tip_centres(p, n, r)
    assert np.allclose(np.linalg.norm(p - c, axis=1), r, rtol=1e-12)
    # the inward normal points from the tip's centre to the contact point
    assert np.allclose(np.einsum("ij,ij->i", p - c, n), r, rtol=1e-12)


def test_arrow_length_is_proportional_to_force_and_points_along_the_inward_normal():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    n = np.array([[0.0, 0, 1], [0, 0, -1], [1, 0, 0]])
    f = np.array([2.0, 5.0, 1.0])
    standoff = np.array([0.01, 0.02, 0.0])
    tails, heads = arrow_segments(p, n, f, standoff, longest=0.3)
    length = np.linalg.norm(heads - tails, axis=1)
    assert np.allclose(length, 0.3 * f / 5.0, rtol=1e-12)
    assert np.allclose((heads - tails) / length[:, None], n, atol=1e-12)
    assert np.allclose(p - heads, standoff[:, None] * n, atol=1e-15)


def test_sphere_and_cone_meshes_have_the_asked_size():
    v, f = sphere_mesh([1.0, 2.0, 3.0], 0.01)
    assert np.allclose(np.linalg.norm(v - [1.0, 2.0, 3.0], axis=1), 0.01, rtol=1e-9)
    assert trimesh.Trimesh(v, f).is_watertight
    d = np.array([0.0, 0.6, 0.8])
    v, f = cone_mesh([0.0, 0.0, 1.0], d, 0.2, 0.05)
    cone = trimesh.Trimesh(v, f)
    assert cone.is_watertight and cone.volume > 0     # closed and wound outward
    assert math.isclose(cone.volume, math.pi * 0.05 ** 2 * 0.2 / 3, rel_tol=0.03)  # 16-gon base
    assert np.allclose(v[-2], [0, 0, 1]) and np.allclose(v[-1], np.array([0, 0, 1]) - 0.2 * d)


def test_rigid_motion_is_a_rotation_about_the_origin_plus_the_translation():
    o = np.array([0.1, -0.2, 0.3])
    R, t = rigid_motion([0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2], o)
    assert np.allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert np.allclose(R @ o + t, o)                 # the origin stays put
    x = o + np.array([1.0, 0, 0])
    assert np.allclose(R @ x + t, o + [0, 1.0, 0])   # quarter turn about z through o
    tw = np.array([1e-6, -2e-6, 3e-6, 4e-5, -1e-5, 2e-5])
    R, t = rigid_motion(tw, o, scale=7.0)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-14) and math.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R @ o + t, o + 7.0 * tw[:3], atol=1e-15)
    assert np.allclose(R @ tw[3:], tw[3:], atol=1e-18)   # the axis is fixed


def test_rigid_motion_matches_the_twist_to_first_order():
    """(x'(s) − x)/s → v + ω × (x − o) as s → 0, with an O(s) error (docs/theory.md §1)."""
    rng = np.random.default_rng(3)
    tw = rng.normal(size=6)
    o = rng.normal(size=3)
    x = rng.normal(size=(4, 3))
    exact = tw[:3] + np.cross(tw[3:], x - o)
    errs = []
    for s in (1e-2, 1e-3):
        R, t = rigid_motion(tw, o, s)
        errs.append(np.abs((x @ R.T + t - x) / s - exact).max())
    assert errs[1] < 0.15 * errs[0] and errs[1] < 1e-2   # first order: error shrinks ~10x


def test_motion_extent_closed_forms():
    pts = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0]])
    assert math.isclose(motion_extent([3e-6, 4e-6, 0, 0, 0, 0], [0, 0, 0], pts), 5e-6)
    # rotation about z through the origin: |ω| times the largest distance from the axis
    assert math.isclose(motion_extent([0, 0, 0, 0, 0, 1e-4], [0, 0, 0], pts), 2e-4)


@pytest.mark.parametrize("x, want", [(1234.0, 1000.0), (0.0049, 0.002), (5.0, 5.0), (2.0, 2.0),
                                     (19.99, 10.0), (7e-9, 5e-9)])
def test_nice_scale(x, want):
    assert math.isclose(nice_scale(x), want, rel_tol=1e-12)


def test_nice_scale_refuses_non_positive():
    with pytest.raises(InvalidInput, match="positive finite"):
        nice_scale(0.0)


def test_best_so_far_is_monotone_and_has_an_overall_curve():
    trace = [{"t": 0.1, "label": "a", "quality": 3.0}, {"t": 0.2, "label": "b", "quality": 5.0},
             {"t": 0.3, "label": "a", "quality": 2.0}, {"t": 0.4, "label": "a", "quality": None},
             {"t": 0.5, "label": "b", "quality": 6.0}]
    c = best_so_far(trace)
    assert c["a"] == ([0.1, 0.3], [3.0, 3.0])
    assert c["b"] == ([0.2, 0.5], [5.0, 6.0])
    assert c["overall"] == ([0.1, 0.2, 0.5], [3.0, 5.0, 6.0])
    assert best_so_far([]) == {}


# ----------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """A real plan of the demo part written by ``hertzfix plan`` (so plan.html too)."""
    out = tmp_path_factory.mktemp("html") / "bracket"
    code = main(["plan", str(PARTS / "l_bracket.stl"), "--contacts", "7", "--tip-radius", "10",
                 "--units", "mm", "--part-material", "aluminium-6061", "--tip-material",
                 "steel", "--out", str(out), *FAST])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def plan_dict(planned):
    return json.loads((planned / "plan.json").read_text())


@pytest.fixture(scope="module")
def mesh():
    return load_part(PARTS / "l_bracket.stl", units="mm").mesh


def with_optional_keys(plan):
    """The plan with the keys other issues add (interfaces B, C, D), in the agreed shape."""
    p = copy.deepcopy(plan)
    m = len(p["grasp"]["contacts"])
    surfaces = ["plane", "cylinder", "cone", "sphere", "torus", "freeform", "plane"]
    p["verification"] = {
        "checks": ["geometry", "clearance", "edge_margin", "hertz_validity", "preload_resolve"],
        "passed": False,
        "worst": {"clearance_m": 1e-4, "normal_change_deg": 0.4, "curvature_change_rel": 0.02,
                  "edge_distance_m": 2e-3, "a_over_r": 0.008},
        "contacts": [{"region": i + 10, "face": None if i % 2 else 100 + i,
                      "surface": surfaces[i % len(surfaces)], "clearance_m": 1e-4,
                      "normal_change_deg": 0.1, "edge_distance_m": 3e-3, "a_over_r": 0.005,
                      "passed": i != 1, "failed": ["edge_margin"] if i == 1 else []}
                     for i in range(m)]}
    for i, c in enumerate(p["analysis"]["contacts"]):
        c.update(stress_ratios={"part": c["stress_ratio"], "finger": 0.25},
                 governing="finger" if i == 2 else "part", criterion="tresca",
                 safety_factor=1.5, law="point", valid=True)
    p["analysis"]["contacts"][0]["stress_ratio"] = 1.3     # over the limit
    p["analysis"]["contacts"][3]["stress_ratio"] = None    # unknown allowable
    forces = [c["force"] for c in p["analysis"]["contacts"]]
    p["analysis"]["loads"] = [
        {"name": "cut", "displacement": [2e-6, 0.0, -1e-6, 0.0, 3e-5, 0.0],
         "points": {"tool": [1e-6, 0.0, 2e-6]}, "linear_points": {"tool": [1e-6, 0.0, 2e-6]},
         "forces": [0.8 * f for f in forces], "lifted_off": [1, 4],
         "lift_off_multiplier": 1.4, "stress_multiplier": 2.5, "holds": False,
         "stress_ratios": [0.5] * m},
        {"name": "gravity", "displacement": [0.0, 0.0, -1e-7, 0.0, 0.0, 0.0], "points": {},
         "linear_points": {}, "forces": forces, "lifted_off": [], "lift_off_multiplier": None,
         "stress_multiplier": None, "holds": True, "stress_ratios": [0.5] * m}]
    return p


class _Page(HTMLParser):
    """Collects what the structure tests look at."""

    def __init__(self):
        super().__init__()
        self.rows, self.th, self.scripts, self.external, self.options = [], [], [], [], []
        self._text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "data-contact" in a:
            self.rows.append(a["data-contact"])
        for key in ("src", "href"):
            if a.get(key) is not None:
                self.external.append(f"{tag} {key}={a[key]}")
        if tag == "script":
            self.scripts.append(a)
        if tag == "option":
            self.options.append(a.get("value"))
        if tag == "th":
            self._text = []

    def handle_data(self, data):
        self._text.append(data)

    def handle_endtag(self, tag):
        if tag == "th":
            self.th.append("".join(self._text).strip())


def parse(text):
    p = _Page()
    p.feed(text)
    return p


def embedded_data(text):
    m = re.search(r'<script type="application/json" id="hertzfix-data">(.*?)</script>', text,
                  re.S)
    return json.loads(m.group(1))


# ----------------------------------------------------------------------------- structure

def test_plan_writes_plan_html_with_one_row_per_contact(planned, plan_dict):
    text = (planned / "plan.html").read_text(encoding="utf-8")
    page = parse(text)
    m = len(plan_dict["grasp"]["contacts"])
    assert page.rows == [str(i) for i in range(m)]
    assert page.external == []                             # nothing loaded from anywhere
    assert all("src" not in s for s in page.scripts)
    assert "<title>hertzfix plan: l_bracket.stl</title>" in text
    f0 = plan_dict["analysis"]["quality"]["lowest_frequency_hz"]
    assert f"{f0:.5g} Hz" in text
    # the plan records its verification and each contact's region and surface type, and the
    # analysis the per-body stress fields: the page shows them all
    assert plan_dict["verification"]["passed"] is True
    assert "verification</dt><dd>passed (geometry, clearance, edge_margin" in text
    assert "governs" in page.th and "surface" in page.th
    assert 'id="load-select"' not in text
    assert 'id="convergence"' in text


def test_page_carries_the_exact_mesh_and_contacts(plan_dict, mesh):
    data = embedded_data(build_page(plan_dict, mesh))
    part = data["scene"]["part"]
    v = np.frombuffer(base64.b64decode(part["vertices"]), "<f4").reshape(-1, 3)
    f = np.frombuffer(base64.b64decode(part["faces"]), "<u4").reshape(-1, 3)
    assert np.allclose(v, np.asarray(mesh.vertices) * 1e3, rtol=1e-6, atol=1e-4)  # float32 mm
    assert np.array_equal(f, mesh.faces)
    for c, g, a in zip(data["scene"]["contacts"], plan_dict["grasp"]["contacts"],
                       plan_dict["analysis"]["contacts"], strict=True):
        assert np.allclose(c["point"], np.array(g["point"]) * 1e3)
        assert f"force {a['force']:.4g} N" in c["hover"]
        assert ratio_colour(a["stress_ratio"]) == c["colour"]
        sphere = np.array(c["sphere"]["vertices"])       # true size, outside the part
        r = g["finger"]["radius"] * 1e3
        centre = (np.array(g["point"]) - g["finger"]["radius"] * np.array(g["normal"])) * 1e3
        assert np.allclose(np.linalg.norm(sphere - centre, axis=1), r, rtol=1e-5)


def test_optional_keys_add_columns_panels_and_hover(plan_dict, mesh):
    p = with_optional_keys(plan_dict)
    text = build_page(p, mesh)
    page = parse(text)
    m = len(p["grasp"]["contacts"])
    assert page.rows == [str(i) for i in range(m)]
    for head in ("governs", "surface", "region / face", "checks", "under load N"):
        assert head in page.th
    assert page.options == ["-1", "0", "1"]
    assert "FAILED (geometry, clearance, edge_margin, hertz_validity, preload_resolve); " \
           "contact 1: edge_margin" in text
    data = embedded_data(text)
    c = data["scene"]["contacts"]
    assert "stress ratio 1.300 (part governs)" in c[0]["hover"] and c[0]["colour"] == "#d62728"
    assert "(finger governs)" in c[2]["hover"] and "surface cone (region 12, face 102)" in \
        c[2]["hover"]
    assert "stress ratio n/a" in c[3]["hover"] and c[3]["colour"] == "#9e9e9e"
    assert "tresca, SF 1.5" in c[1]["hover"] and "FAILED edge_margin" in c[1]["hover"]
    assert "clearance 0.1 mm, edge distance 3 mm, checks passed" in c[0]["hover"]
    cut, grav = data["loads"]
    assert cut["lifted_off"] == [1, 4] and grav["lifted_off"] == []
    assert "does NOT hold" in cut["text"] and "tool: 2.236 µm" in cut["text"]
    # a case without a displacement is listed, shown at rest
    p["analysis"]["loads"][1]["displacement"] = None
    grav = page_data(p, mesh)["loads"][1]
    assert grav["scale"] is None and grav["R"] == np.eye(3).tolist() and grav["t"] == [0, 0, 0]
    assert grav["text"].startswith("no displacement reported")


def test_load_case_scale_is_stated_and_moves_the_part_by_the_stated_amount(plan_dict, mesh):
    p = with_optional_keys(plan_dict)
    data = page_data(p, mesh)
    origin = np.array(p["grasp"]["origin"])
    v = np.asarray(mesh.vertices)
    diag = np.linalg.norm(np.ptp(v, axis=0))
    for case, src in zip(data["loads"], p["analysis"]["loads"], strict=True):
        s = case["scale"]
        ext = motion_extent(src["displacement"], origin, v)
        assert f"shown × {s:g}" in case["text"] and f"{ext * 1e6:.4g} µm" in case["text"]
        # the displayed motion is at most 8 % of the diagonal, and more than 8 %/10 (1-2-5 steps)
        assert 0.08 * diag / 10 <= s * ext <= 0.08 * diag * (1 + 1e-9)
        R, t = np.array(case["R"]), np.array(case["t"]) / 1e3
        R0, t0 = rigid_motion(src["displacement"], origin, s)
        assert np.allclose(R, R0) and np.allclose(t, t0)


def test_page_without_a_mesh_shows_the_contacts_alone():
    grasp = json.loads((GRASPS / "block_321.json").read_text())
    from hertzfix.mechanics.formats import analysis_to_dict, grasp_from_dict
    from hertzfix.mechanics.grasp import analyze

    analysis = analysis_to_dict(analyze(grasp_from_dict(grasp)))
    text = build_page({"grasp": grasp, "analysis": analysis}, None)
    assert parse(text).rows == [str(i) for i in range(len(grasp["contacts"]))]
    assert "No part mesh is available" in text
    assert 'id="convergence"' not in text                 # no search trace: no curve


def test_big_meshes_are_decimated_and_say_so(plan_dict):
    big = trimesh.creation.icosphere(subdivisions=4, radius=0.05)     # 5120 faces
    data = page_data(plan_dict, big, max_faces=1000)
    assert data["scene"]["part"]["n_faces"] <= 1000
    assert any("decimated for display" in n and "5,120 faces" in n for n in data["scene"]["notes"])
    small = page_data(plan_dict, big, max_faces=10_000)
    assert small["scene"]["part"]["n_faces"] == 5120 and not small["scene"]["notes"]


def test_a_100k_face_part_stays_under_10_mb(plan_dict):
    big = trimesh.creation.uv_sphere(radius=0.05, count=[161, 161])   # 102,384 faces
    assert 100_000 <= len(big.faces) <= MAX_DISPLAY_FACES
    size = len(build_page(plan_dict, big).encode("utf-8"))
    assert size <= 10e6, size


def test_bad_plan_is_refused_in_one_line():
    with pytest.raises(InvalidInput, match="plan page: the plan has no 'analysis' object"):
        build_page({"grasp": {"contacts": [{}]}})
    with pytest.raises(InvalidInput, match="grasp.contacts must be a non-empty list"):
        build_page({"grasp": {"contacts": []}, "analysis": {}})


# ----------------------------------------------------------------------------- CLI

@pytest.mark.parametrize("command", ["plan", "plan-batch"])
def test_no_html_skips_the_page(tmp_path, command):
    out = tmp_path / "p"
    extra = ["--workers", "1"] if command == "plan-batch" else []
    assert main([command, str(PARTS / "shaft_flat.stl"), "--out", str(out), "--no-html",
                 *extra, *FAST]) == 0
    folder = out / "shaft_flat" if command == "plan-batch" else out
    assert (folder / "plan.json").exists() and not (folder / "plan.html").exists()


def test_analyze_html_of_a_plan_brings_the_part(planned, tmp_path, capsys):
    out = tmp_path / "a.html"
    assert main(["analyze", str(planned / "plan.json"), "--html", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    data = embedded_data(out.read_text(encoding="utf-8"))
    assert data["scene"]["part"]["n_faces"] == json.loads(
        (planned / "plan.json").read_text())["part"]["faces"]


def test_analyze_html_of_a_grasp_file(tmp_path, capsys):
    out = tmp_path / "g.html"
    assert main(["analyze", str(GRASPS / "shaft_vblock.json"), "--html", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    n = len(json.loads((GRASPS / "shaft_vblock.json").read_text())["contacts"])
    assert parse(text).rows == [str(i) for i in range(n)]
    assert "names no part mesh" in text


# ----------------------------------------------------------------------------- browser

def test_browser_errors_are_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("HERTZFIX_CHROMIUM", str(tmp_path / "no-such-chromium"))
    assert find_chromium() is None
    with pytest.raises(BrowserError, match="chromium not found"):
        load_page(tmp_path / "x.html")
    with pytest.raises(BrowserError, match="is not an executable file"):
        load_page(tmp_path / "x.html", chromium=str(tmp_path / "nothing"))


#: CI (.ci/run) sets HERTZFIX_REQUIRE_BROWSER=1: there a missing browser fails the tests.
needs_chromium = pytest.mark.skipif(
    find_chromium() is None and not os.environ.get("HERTZFIX_REQUIRE_BROWSER"),
    reason="chromium not found: install Debian's chromium (apt-get install chromium; .ci/run "
           "does) or set HERTZFIX_CHROMIUM to run plan.html in a headless browser")

ROWS = "Array.from(document.querySelectorAll('[data-contact]')).map(e => e.dataset.contact)"
VIEW = ("(() => { const r = document.getElementById('view').getBoundingClientRect(); "
        "return [r.left, r.top, r.width, r.height].map(Math.round); })()")


def view_pixels(report):
    """RGB pixels (h, w, 3) of the 3-D view in the screenshot."""
    from matplotlib.image import imread

    img = imread(io.BytesIO(report.screenshot), format="png")[..., :3]
    x, y, w, h = report.values["view"]
    return img[y:y + h, x:x + w]


@needs_chromium
def test_plan_page_renders_in_headless_chromium(planned, plan_dict, tmp_path):
    try:
        r = load_page(planned / "plan.html", expressions={"rows": ROWS, "view": VIEW}, timeout=180)
    except BrowserError as exc:     # e.g. HERTZFIX_REQUIRE_BROWSER set and no chromium
        pytest.fail(str(exc))
    (tmp_path / "plan_page.png").write_bytes(r.screenshot)
    assert r.status == "ready", r.errors
    assert r.errors == []
    assert r.external_requests == []
    m = len(plan_dict["grasp"]["contacts"])
    assert r.values["rows"] == [str(i) for i in range(m)]
    px = view_pixels(r)
    assert px.shape[0] > 300 and px.shape[1] > 300
    # drawn, not blank: the part (grey-blue) and the tips (stress-ratio colours) cover a good
    # part of the view; an empty WebGL canvas would be uniformly white
    not_white = (px < 0.93).any(axis=2).mean()
    saturated = (px.max(axis=2) - px.min(axis=2) > 0.2).mean()
    assert not_white > 0.05, not_white
    assert saturated > 0.005, saturated


@needs_chromium
def test_rows_highlight_and_load_cases_in_headless_chromium(plan_dict, mesh, tmp_path):
    path = tmp_path / "plan.html"
    path.write_text(build_page(with_optional_keys(plan_dict), mesh), encoding="utf-8")
    click = ("document.querySelector('[data-contact=\"2\"]').click(); "
             "await new Promise(r => setTimeout(r, 200));")
    pick = ("const s = document.getElementById('load-select'); s.value = '0'; "
            "s.dispatchEvent(new Event('change')); await new Promise(r => setTimeout(r, 300));")
    sel = ("(() => { const d = document.getElementById('view').data; "
           "const t = d[d.length - 1]; return [t.visible, t.x[0], t.y[0], t.z[0]]; })()")
    r = load_page(path, timeout=180, actions=(click, pick), expressions={
        "selected": "Array.from(document.querySelectorAll('tr.selected')).map(e => "
                    "e.dataset.contact)",
        "lifted": "Array.from(document.querySelectorAll('tr.lifted')).map(e => "
                  "e.dataset.contact)",
        "marker": sel, "info": "document.getElementById('load-info').textContent",
        "details": "document.getElementById('details').textContent", "view": VIEW})
    (tmp_path / "plan_page_loads.png").write_bytes(r.screenshot)
    assert r.status == "ready" and r.errors == [] and r.external_requests == []
    assert r.values["selected"] == ["2"]
    visible, *xyz = r.values["marker"]
    assert visible is True
    assert np.allclose(xyz, np.array(plan_dict["grasp"]["contacts"][2]["point"]) * 1e3)
    assert r.values["details"].startswith("contact 2")
    assert r.values["lifted"] == ["1", "4"]
    assert r.values["info"].startswith("cut: largest motion of the part")


def test_plan_mesh_explains_a_missing_or_changed_part(plan_dict, tmp_path):
    from hertzfix.app.html import plan_mesh

    p = copy.deepcopy(plan_dict)
    p["part"]["file"] = str(tmp_path / "gone.stl")
    (tmp_path / "missing.json").write_text(json.dumps(p))
    mesh, part, notes = plan_mesh(tmp_path / "missing.json")
    assert mesh is None and part["file"].endswith("gone.stl")
    assert notes == [f"The plan's part file {tmp_path / 'gone.stl'} was not found: the contacts "
                     "are shown alone."]
    changed = tmp_path / "changed.stl"
    changed.write_bytes((PARTS / "l_bracket.stl").read_bytes() + b"\0")
    p["part"]["file"] = str(changed)
    (tmp_path / "changed.json").write_text(json.dumps(p))
    mesh, _, notes = plan_mesh(tmp_path / "changed.json")
    assert mesh is None and "changed since the plan was made" in notes[0]


def test_the_page_says_how_the_part_is_held_and_shows_friction(plan_dict, mesh):
    """[issues 28, 30] The header names how the part is held (plan.json holding) and the ε; a
    plan with friction gets μ, |T| and |T|/(μN) columns with the analysis' numbers."""
    plan = copy.deepcopy(plan_dict)
    plan["holding"] = {"held_to": "second order", "friction": False,
                       "curvature_held_motions": [[0, 0, 1, 0, 0, 0]] * 4,
                       "mode_curvature_share": [1.0] * 6}
    page = build_page(plan, mesh)
    assert "only to second order: curvature holds 4 motions" in page
    assert "|T| / μN" not in page                   # frictionless: no friction columns
    for i, c in enumerate(plan["grasp"]["contacts"]):
        c["friction"] = 0.4
        plan["analysis"]["contacts"][i].update(friction=0.4, tangential_force=[0.0, 3.0, 4.0],
                                               friction_ratio=0.125)
    plan["holding"] = {"held_to": "first order", "friction": True,
                       "curvature_held_motions": [], "mode_curvature_share": [0.0] * 6}
    page = build_page(plan, mesh)
    assert "to first order (with friction)" in page and "|T| / μN" in page
    assert page.count("<td>5</td>") >= len(plan["grasp"]["contacts"])     # |T| = 5 N
    assert page.count("<td>0.125</td>") == len(plan["grasp"]["contacts"])
