"""hertzfix.geometry.reach: the tip's approach. With stations at most a tip radius apart the swept
tip finds every surface that crosses the approach ray, so the ray test can be skipped; checked
against trimesh's ray casts on the example parts (a bore, a slot, a flat)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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
