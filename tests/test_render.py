"""Smoke tests of the PNG renderers: a valid, non-blank picture, large meshes, atomic writes."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest
import trimesh

from hertzfix.app.render import render_convergence, render_plan
from hertzfix.errors import InvalidInput

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _box_contacts():
    points = np.array([[0.04, 0.0, 0.005], [-0.04, 0.01, 0.0], [0.0, 0.025, -0.005],
                       [0.01, -0.025, 0.0], [0.0, 0.0, 0.015], [-0.02, 0.01, -0.015]])
    normals = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1.0]])
    forces = np.array([120.0, 80.0, 60.0, 100.0, 40.0, 150.0])
    return points, normals, forces


def _sphere_contacts(radius):
    d = np.array([[1.0, 0, 0.3], [-1, 0, 0.3], [0, 1, 0.3], [0, -1, 0.3]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return radius * d, -d, np.array([10.0, 20.0, 30.0, 40.0])


def _check_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    assert img.shape[0] > 400 and img.shape[1] > 400
    rgb = img[..., :3].reshape(-1, 3)
    assert np.ptp(rgb, axis=0).max() > 0.5  # something dark was drawn on the white page
    # A part, arrows, text: far more than a handful of distinct colours.
    codes = np.round(rgb * 255).astype(np.int64) @ np.array([65536, 256, 1])
    assert len(np.unique(codes)) > 50
    return img


def _no_leftovers(folder, keep=()):
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_box_plan_with_stress_ratio(tmp_path):
    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    points, normals, forces = _box_contacts()
    out = tmp_path / "plan.png"
    render_plan(out, box, points, normals, forces, title="box", subtitle="lowest natural "
                "frequency 1234 Hz", stress_ratio=[0.3, 0.55, 0.9, 1.2, 0.1, 0.75])
    _check_png(out)
    assert _no_leftovers(tmp_path) == ["plan.png"]  # no temporary file left behind


def test_icosphere_plan_in_metres_without_stress_ratio(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    points, normals, forces = _sphere_contacts(0.02)
    out = tmp_path / "sub" / "sphere.png"  # missing folders are created
    render_plan(out, sphere, points, normals, forces, units="m")
    _check_png(out)


def test_no_contacts_draws_the_part(tmp_path):
    out = tmp_path / "part.png"
    render_plan(out, trimesh.creation.box(extents=[0.1, 0.02, 0.02]), np.zeros((0, 3)),
                np.zeros((0, 3)), np.zeros(0))
    _check_png(out)


def test_mesh_above_max_faces_is_decimated_for_display(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=0.02)  # 327,680 faces
    assert len(sphere.faces) > 200_000
    points, normals, forces = _sphere_contacts(0.02)
    out = tmp_path / "big.png"
    render_plan(out, sphere, points, normals, forces, stress_ratio=[0.2, 0.5, 0.8, 1.1],
                max_faces=5000)
    _check_png(out)
    assert len(sphere.faces) == 327_680  # the part itself is untouched


def test_failed_render_leaves_no_partial_file(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    points, normals, forces = _box_contacts()
    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    with pytest.raises(OSError):
        render_plan(blocker / "plan.png", box, points, normals, forces)
    assert blocker.read_text() == "not a folder"
    assert _no_leftovers(tmp_path) == ["file"]


def test_the_two_halves_of_the_plan_picture_do_not_overlap():
    """plan.png is composed of two figures drawn apart (the darker pixel of the two): exact only
    if no pixel carries ink from both, which holds here for a part with contacts on every side,
    a stress-ratio colour bar, long titles and the table."""
    from hertzfix.app.render import PLAN_HALVES, draw_plan_half, plan_scene

    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    points, normals, forces = _box_contacts()
    scene = plan_scene(box, points, normals, forces, title="a long title " * 6,
                       subtitle="a subtitle " * 10, stress_ratio=[0.3, 0.55, 0.9, 1.2, 0.1, 0.75],
                       face_labels=[f"{i} plane" for i in range(6)])
    iso, views = (draw_plan_half(scene, h) for h in PLAN_HALVES)
    assert iso.shape == views.shape and iso.dtype == np.uint8
    ink = [h[..., :3].min(axis=2) < 250 for h in (iso, views)]
    assert ink[0].sum() > 10_000 and ink[1].sum() > 10_000       # both drew something
    assert not np.any(ink[0] & ink[1])


def test_failure_while_drawing_keeps_the_old_picture(tmp_path, monkeypatch):
    from PIL import Image

    out = tmp_path / "plan.png"
    out.write_bytes(b"old picture")

    def broken(self, *args, **kwargs):
        raise RuntimeError("disk full while encoding")

    monkeypatch.setattr(Image.Image, "save", broken)
    points, normals, forces = _box_contacts()
    with pytest.raises(RuntimeError, match="disk full"):
        render_plan(out, trimesh.creation.box(extents=[0.08, 0.05, 0.03]), points, normals,
                    forces)
    assert out.read_bytes() == b"old picture"
    assert _no_leftovers(tmp_path) == ["plan.png"]


def test_bad_inputs_raise_before_writing(tmp_path):
    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    points, normals, forces = _box_contacts()
    out = tmp_path / "plan.png"
    with pytest.raises(InvalidInput, match=r"normals must have shape \(6, 3\)"):
        render_plan(out, box, points, normals[:5], forces)
    with pytest.raises(InvalidInput, match="units must be one of"):
        render_plan(out, box, points, normals, forces, units="furlong")
    with pytest.raises(InvalidInput, match="forces must be finite and non-negative"):
        render_plan(out, box, points, normals, -forces)
    assert not out.exists()


def test_convergence_two_traces(tmp_path):
    out = tmp_path / "conv.png"
    traces = {
        "greedy + swap": (np.array([0.01, 0.1, 1.0, 10.0]), np.array([800, 1100, 1200, 1234.0])),
        "random restart": (np.array([0.05, 2.0, 30.0]), np.array([600.0, 900.0, 1180.0])),
    }
    render_convergence(out, traces, title="planner convergence")
    _check_png(out)
    linear = tmp_path / "linear.png"  # times within two decades: linear axis
    render_convergence(linear, {"a": ([1.0, 2.0, 3.0], [1.0, 2.0, 2.5]),
                                "b": ([1.5, 2.5], [0.5, 3.0])})
    _check_png(linear)
    with pytest.raises(InvalidInput, match="equal length"):
        render_convergence(tmp_path / "bad.png", {"a": ([1.0, 2.0], [1.0])})


def _edge_set(segments):
    return {tuple(sorted(map(tuple, np.round(s, 9)))) for s in segments}


@pytest.mark.parametrize("make", [
    lambda: trimesh.load("examples/parts/l_bracket.stl"),
    lambda: trimesh.creation.icosphere(2),
    lambda: trimesh.creation.cylinder(5.0, 20.0, sections=24),
    # an open box: its missing side's four edges are boundaries, its other 8 edges sharp
    lambda: trimesh.Trimesh(trimesh.creation.box().vertices, trimesh.creation.box().faces[:-2],
                            process=False),
])
def test_feature_edges_equal_trimesh_face_adjacency(make):
    """The pictures' feature lines (numpy alone: the painter does not import trimesh) are
    trimesh's: the edges whose faces' normals differ by more than 35°, and the open ones."""
    import math

    from hertzfix.app.render import _SHARP_EDGE_DEG, _feature_edges

    mesh = make()
    sharp = mesh.face_adjacency_edges[mesh.face_adjacency_angles > math.radians(_SHARP_EDGE_DEG)]
    edges = mesh.edges_sorted
    boundary = edges[trimesh.grouping.group_rows(edges, require_count=1)]
    want = np.asarray(mesh.vertices)[np.vstack([sharp.reshape(-1, 2), boundary.reshape(-1, 2)])]
    got = _feature_edges(mesh)
    assert got.shape == want.shape
    assert _edge_set(got) == _edge_set(want)


def test_a_plan_drawn_on_a_kept_background_is_drawn_as_on_a_new_one():
    """plan.png's halves draw the part once per part (render._Background) and each plan's
    contacts on a copy of those pixels: a plan drawn after another plan of the same part (its
    contacts, table and titles removed again) has the pixels it has on a background drawn for
    it alone, and differs from the other plan's."""
    from hertzfix.app import render

    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    points, normals, forces = _box_contacts()
    part = render.part_scene(box)
    first = render.plan_scene(None, points[::-1], normals[::-1], forces, part=part, title="one",
                              stress_ratio=[0.3, 0.5, 0.9, 0.2, 0.1, 0.7])
    second = render.plan_scene(None, points, normals, 2 * forces, part=part, title="two",
                               stress_ratio=[0.6, 0.55, 0.9, 0.8, 0.1, 0.75],
                               face_labels=[f"{i} plane" for i in range(6)])
    for half in render.PLAN_HALVES:
        a = render.draw_plan_half(first, half)
        kept = render.draw_plan_half(second, half)            # on the background of `first`
        again = render.draw_plan_half(first, half)
        render._BACKGROUNDS.clear()
        fresh = render.draw_plan_half(second, half)           # on a background of its own
        assert np.array_equal(kept, fresh)
        assert np.array_equal(again, a)
        assert not np.array_equal(kept, a)
    # and a background with the colour bar's arrow (a ratio above 1) is another one
    over = render.plan_scene(None, points, normals, forces, part=part,
                             stress_ratio=[0.6, 0.55, 1.4, 0.8, 0.1, 0.75])
    assert not np.array_equal(render.draw_plan_half(over, "iso"),
                              render.draw_plan_half(second, "iso"))


def test_the_frame_depends_on_the_part_alone_and_holds_every_arrow():
    """Every plan of a part is framed alike (the part's box grown by the longest arrow on each
    side, and 4 % for the badges): the arrows' tails and the contact points of any plan lie
    inside it, whatever their forces."""
    from hertzfix.app import render

    box = trimesh.creation.box(extents=[0.08, 0.05, 0.03])
    points, normals, forces = _box_contacts()
    part = render.part_scene(box)
    size = np.linalg.norm([80.0, 50.0, 30.0])                  # mm: the box's diagonal
    assert part["size"] == pytest.approx(size)
    grown = np.array([80.0, 50.0, 30.0]) + 2 * render._ARROW_FRACTION * size
    np.testing.assert_allclose(part["hi"] - part["lo"], 1.08 * grown)
    for f in (forces, forces[::-1], np.array([1.0, 0, 0, 0, 0, 1e-9])):
        scene = render.plan_scene(None, points, normals, f, part=part)
        assert np.array_equal(scene["lo"], part["lo"]) and np.array_equal(scene["hi"], part["hi"])
        for ends in (scene["tails"], scene["p"]):
            assert np.all(ends >= part["lo"]) and np.all(ends <= part["hi"])


def test_backgrounds_ahead_are_drawn_niced_and_the_priority_comes_back():
    """The painter draws a part's backgrounds ahead at a lower priority (render._niced), and
    then at its own again where the system allows it (root, or RLIMIT_NICE); run in a child
    process, whose niceness may stay raised."""
    import os

    from hertzfix.app import render
    from hertzfix.processes import ForkedCall

    def child():
        before = os.getpriority(os.PRIO_PROCESS, 0)
        with render._niced(5):
            inside = os.getpriority(os.PRIO_PROCESS, 0)
        return before, inside, os.getpriority(os.PRIO_PROCESS, 0)

    call = ForkedCall(child, name="test-niced")
    try:
        before, inside, after = call.result()
    finally:
        call.close()
    assert inside == min(before + 5, 19)
    assert after == before or (os.geteuid() != 0 and after == inside)


def test_the_painters_display_mesh_is_the_serial_one_without_importing_trimesh():
    """The painter makes a large part's display mesh from its arrays (render._plain_mesh):
    without trimesh's quadric backend (fast_simplification, optional) that is the vertex
    clustering of numpy alone, with no trimesh object, and the same triangles, shading and
    feature edges as the serial picture's from the trimesh mesh."""
    from hertzfix.app import render

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.02)      # 20,480 faces
    plain = render._plain_mesh(np.asarray(sphere.vertices), np.asarray(sphere.faces), 5000)
    if render._quadric_available():
        assert isinstance(plain, trimesh.Trimesh)
    else:
        assert not isinstance(plain, trimesh.Trimesh)
    ours = render.part_scene(plain, max_faces=5000)
    serial = render.part_scene(sphere, max_faces=5000)
    assert 0 < len(ours["tri"]) <= 5000
    for name in ("tri", "rgb", "edges", "lo", "hi"):
        assert np.array_equal(ours[name], serial[name])
    small = render._plain_mesh(np.asarray(sphere.vertices), np.asarray(sphere.faces), 50_000)
    assert not isinstance(small, trimesh.Trimesh)          # nothing to decimate: arrays alone
