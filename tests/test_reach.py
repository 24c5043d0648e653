"""hertzfix.geometry.reach: the tip's approach. With stations at most a tip radius apart the swept
tip finds every surface that crosses the approach ray, so the ray test can be skipped; checked
against trimesh's ray casts on the example parts (a bore, a slot, a flat). tip_check, the one
test of the search and the verification (docs/theory.md §24), against closed forms on a box and
a step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hertzfix.errors import InvalidInput
from hertzfix.geometry.part import load_part, sample_candidates
from hertzfix.geometry.reach import reachable

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


@pytest.mark.parametrize("name", ["housing.stl", "l_bracket.stl", "shaft_flat.stl"])
@pytest.mark.parametrize("tip_radius", [1e-3, 5e-3])
def test_the_swept_tip_finds_every_ray_hit(name, tip_radius):
    part = load_part(PARTS / name)
    c = sample_candidates(part, n=600, seed=3)
    length = 0.6 * float(np.linalg.norm(part.mesh.extents))   # long: rays cross bores
    ok = reachable(part, c, tip_radius, length)          # stations r/2 apart: no ray test
    p, out = c.points, -c.normals
    eps = 1e-9 * float(part.mesh.scale)
    loc, idx, _ = part.mesh.ray.intersects_location(p + eps * out, out, multiple_hits=True)
    dist = np.einsum("ij,ij->i", loc - p[idx], out[idx])
    hit = np.zeros(len(p), dtype=bool)
    hit[np.unique(idx[(dist > 1e-7 * part.mesh.scale) & (dist < length)])] = True
    assert hit.any() or name == "shaft_flat.stl"          # the test has something to find
    assert not np.any(ok & hit)                           # nothing the rays see is passed
    # and a coarse approach (stations 2 radii apart) still runs the ray test
    coarse = reachable(part, c, tip_radius, length, stations=max(2, int(length / (2 * tip_radius))))
    assert not np.any(coarse & hit)


def test_the_chord_probes_see_most_of_a_facets_largest_deviation():
    """tip_standoff's STANDOFF_CHORD_FACTOR (docs/theory.md Eq. 12.10): a curved surface's
    deviation from a facet whose vertices lie on it is, to second order, a quadratic vanishing
    at the vertices, R² − |p − O|² (O the circumcentre); its peak over the triangle is at O or on
    an edge. The chord error probes it at the centroid and the edge midpoints; over 20,000
    random triangles they see at least 1 / 1.07 of the peak, within the factor 1.15."""
    from hertzfix.geometry.reach import STANDOFF_CHORD_FACTOR

    rng = np.random.default_rng(0)
    worst = 1.0
    for a, b, c in rng.random((20_000, 3, 2)):
        d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if abs(d) < 1e-6:
            continue
        sq = [v @ v for v in (a, b, c)]
        o = np.array([sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1]),
                      sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0])]) / d
        r2 = (a - o) @ (a - o)

        def dev(p, o=o, r2=r2):
            return r2 - ((np.asarray(p) - o) ** 2).sum(axis=-1)

        s = np.linalg.solve(np.column_stack([b - a, c - a]), o - a)
        if s.min() >= 0 and s.sum() <= 1:
            peak = r2
        else:
            peak = max(dev(u + np.clip((o - u) @ (v - u) / ((v - u) @ (v - u)), 0, 1) * (v - u))
                       for u, v in ((a, b), (b, c), (c, a)))
        probes = np.array([(a + b + c) / 3, (a + b) / 2, (b + c) / 2, (c + a) / 2])
        worst = min(worst, dev(probes).max() / peak)
    assert 1 / 1.07 <= worst < 1.0
    assert STANDOFF_CHORD_FACTOR * worst > 1.0


def _tip_part(kind):
    """A 40 x 30 x 20 mm box centred at the origin, or a step: that box with its +x half raised
    by 10 mm (the floor z = 10 mm for x < 0, a wall at x = 0 facing −x from z = 10 to 20 mm), as
    a Part (mm)."""
    import trimesh

    from hertzfix.geometry.part import part_from_trimesh

    box = trimesh.creation.box((40.0, 30.0, 20.0))
    if kind == "step":
        m3 = pytest.importorskip("manifold3d")
        out = (m3.Manifold.cube((40, 30, 20), center=True)
               + m3.Manifold.cube((20, 30, 10)).translate((0, -15, 10))).to_mesh()
        box = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    return part_from_trimesh(box, units="mm")


def test_tip_check_on_a_box_against_closed_forms():
    """A 5 mm tip on the top face (z = 10 mm): touching along the face normal it has clearance 0
    and standoff 0; tilted by 10° its centre is r cos 10° from the face, so both are
    −r (1 − cos 10°) = −75.96 µm (inside: refused); lifted 50 µm off the face (``surface``)
    both are +50 µm (not touching: refused). reachable is tip_check's ok."""
    from hertzfix.geometry.part import part_geometry
    from hertzfix.geometry.reach import CLEARANCE_TOLERANCE, STANDOFF_TOLERANCE, tip_check

    part = _tip_part("box")
    r, a = 5e-3, np.radians(10.0)
    p = np.array([[0.0, 0.0, 0.01], [0.005, 0.004, 0.01]])
    n = np.array([[0.0, 0.0, -1.0], [0.0, np.sin(a), -np.cos(a)]])
    tip = tip_check(part, p, n, r, 0.02)
    np.testing.assert_allclose(tip.clearance, [0.0, -r * (1 - np.cos(a))], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tip.standoff, tip.clearance, rtol=0, atol=1e-12)
    assert tip.approach_clear.tolist() == [True, False]
    assert tip.ok.tolist() == [True, False]
    assert -r * (1 - np.cos(a)) < -CLEARANCE_TOLERANCE            # the tilt is refused
    lift = tip_check(part, p[:1], n[:1], r, 0.02, surface=p[:1] + [0.0, 0.0, 50e-6])
    assert lift.clearance[0] == pytest.approx(50e-6, abs=1e-12)
    assert lift.standoff[0] == pytest.approx(50e-6, abs=1e-12)
    assert lift.standoff[0] > STANDOFF_TOLERANCE and not lift.ok[0]
    # reachable reads the same test off a Candidates
    c = sample_candidates(part, n=200, seed=1)
    np.testing.assert_array_equal(reachable(part, c, r, 0.02),
                                  tip_check(part, c.points, c.normals, r, 0.02).ok)
    assert part_geometry(part).kind == "mesh"


def test_tip_check_sees_a_wall_beside_the_contact_and_its_approach():
    """On the step's floor (z = 10 mm) x mm from the wall at x = 0: the touching tip's centre is
    x from the wall, so its clearance is x − r (−2 mm at x = 3 mm, refused) and, beyond r, it
    clears the wall and touches the floor (standoff 0). On the wall 3 mm above the floor the
    tip's centre is 3 mm from the floor: −2 mm again."""
    from hertzfix.geometry.reach import tip_check

    part = _tip_part("step")
    r = 5e-3
    x = np.array([3e-3, 7e-3])
    p = np.column_stack([-x, np.zeros(2), np.full(2, 0.01)])
    n = np.tile([0.0, 0.0, -1.0], (2, 1))
    tip = tip_check(part, p, n, r, 0.03)
    np.testing.assert_allclose(tip.clearance, [x[0] - r, 0.0], rtol=0, atol=1e-12)
    assert tip.standoff[1] == pytest.approx(0.0, abs=1e-12)
    assert tip.ok.tolist() == [False, True]
    w = tip_check(part, [[0.0, 0.0, 0.013]], [[1.0, 0.0, 0.0]], r, 0.03)
    assert w.clearance[0] == pytest.approx(3e-3 - r, abs=1e-12) and not w.ok[0]


def test_tip_check_refuses_bad_input_naming_the_field():
    from hertzfix.geometry.reach import tip_check

    part = _tip_part("box")
    p = np.array([[0.0, 0.0, 0.01]])
    with pytest.raises(InvalidInput, match="normals"):
        tip_check(part, p, np.zeros((2, 3)), 5e-3, 0.02)
    with pytest.raises(InvalidInput, match="tip_radius"):
        tip_check(part, p, [[0.0, 0.0, -1.0]], 0.0, 0.02)
    with pytest.raises(InvalidInput, match="surface"):
        tip_check(part, p, [[0.0, 0.0, -1.0]], 5e-3, 0.02, surface=np.zeros((3, 3)))
    with pytest.raises(InvalidInput, match="approach_length"):
        tip_check(part, p, [[0.0, 0.0, -1.0]], 5e-3, float("nan"))
    empty = tip_check(part, np.zeros((0, 3)), np.zeros((0, 3)), 5e-3, 0.02)
    assert empty.ok.shape == (0,) and empty.face.shape == (0,)
