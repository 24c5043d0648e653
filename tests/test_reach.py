"""hertzfix.reach: the tip's approach. With stations at most a tip radius apart the swept tip
finds every surface that crosses the approach ray, so the ray test can be skipped; checked
against trimesh's ray casts on the example parts (a bore, a slot, a flat)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hertzfix.part import load_part, sample_candidates
from hertzfix.reach import reachable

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
