"""[issue 30] `--tip-radius 4,5.7,10`: each contact takes any listed radius that fits its surface
(docs/theory.md §25) — one candidate row per sampled point (its site) and radius that passes
the checks with that radius, the plan's finger radius per contact, and no set that uses one
site twice."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from potential_fd import potential_hessian, scaled_difference

from hertzfix.app.cli import main
from hertzfix.app.commands.options import plan_settings
from hertzfix.app.python_api import make_settings
from hertzfix.contact.limits import YieldLimit
from hertzfix.errors import PlanningError
from hertzfix.geometry.part import load_part
from hertzfix.materials import effective_modulus, get_material
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part, settings_hash
from hertzfix.planners.base import Evaluator
from hertzfix.planners.evaluate import screen, screen_swaps
from hertzfix.planners.greedy import greedy_logdet
from hertzfix.planners.problem import build_problem, candidate_terms, hertzian, repeated_sites
from hertzfix.planners.swap import swap_search

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"
TIP = get_material("bearing-steel")
ALU = get_material("aluminium-6061")
R_DIMPLE = 6e-3
#: The disk's dimple bottoms (examples/parts/make_parts.py: Ø60 mm, R6 dimples 3 mm deep).
BOTTOMS = np.array([27e-3 * np.array([np.cos(t), np.sin(t), 0.0])
                    for t in 2 * np.pi * np.arange(3) / 3])


def _settings(radii, **kw):
    base = dict(contacts=3, tip_radius=max(radii), tip_radii=tuple(radii), tip_material=TIP,
                part_material=ALU, candidates=400, restarts=1, time_limit=8.0, jobs=1)
    base.update(kw)
    return PlanSettings(**base)


@pytest.fixture(scope="module")
def disk():
    return load_part(PARTS / "dimple_disk.stl")


@pytest.fixture(scope="module")
def plans(disk):
    """Plans of the dimple disk with 3 contacts, made as they are first asked for."""
    made = {}

    def get(radii):
        if radii not in made:
            made[radii] = plan_part(disk, _settings(radii), cache=None)
        return made[radii]
    return get


def _in_dimples(points):
    """Distance (m) of each point to the nearest dimple bottom."""
    return np.linalg.norm(points[:, None] - BOTTOMS[None], axis=2).min(axis=1)


def _on_dimples(points):
    """True where a point lies on a dimple's sphere (within 0.1 mm of R6 from its centre)."""
    centres = BOTTOMS * (1 + R_DIMPLE / 27e-3)
    d = np.linalg.norm(points[:, None] - centres[None], axis=2).min(axis=1)
    return np.abs(d - R_DIMPLE) < 1e-4


def test_two_radii_plan_takes_the_matched_ball_in_every_dimple(plans):
    """With 4 and 5.7 mm offered, the plan puts 5.7 mm balls (the nearly matched ones, r − Δr of
    the R6 dimple) in all three dimples, at the 5.7-only plan's frequency (1e-6) and above
    the 4-only plan's; each contact's radius is in the grasp and the verification."""
    both, only57 = plans((4e-3, 5.7e-3)), plans((5.7e-3,))
    g = both.finished.grasp
    assert [f.radius for f in g.fingers] == [5.7e-3] * 3
    assert _in_dimples(g.points).max() <= 2e-5     # settled at the (tessellated) dimple bottoms
    assert both.verification["passed"] and both.finished.analysis.stable
    assert [c["tip_radius_m"] for c in both.verification["contacts"]] == [5.7e-3] * 3
    assert "tip_radius_m" not in only57.verification["contacts"][0]      # one radius: as before
    assert both.quality >= only57.quality * (1 - 1e-6)
    assert both.quality == pytest.approx(only57.quality, rel=1e-6)
    # the rows the search chose: three sites, each once, all of radius 5.7 mm
    rows = np.asarray(both.contact_rows)
    terms = both.problem.terms
    assert len(set(terms.site[rows].tolist())) == 3
    np.testing.assert_array_equal(terms.tip[rows], 5.7e-3)


def test_the_smaller_ball_alone_holds_the_disk_less_stiffly(plans):
    """A 4 mm ball in an R6 dimple conforms less (relative curvature 1/4 − 1/6 against
    1/5.7 − 1/6 per mm): the 4-only plan is held, but the two-radius plan is stiffer."""
    only4, both = plans((4e-3,)), plans((4e-3, 5.7e-3))
    assert only4.finished.analysis.stable
    assert [f.radius for f in only4.finished.grasp.fingers] == [4e-3] * 3
    assert both.quality > 1.5 * only4.quality


def test_each_dimple_takes_the_ball_that_fits_it_and_k_is_the_overlap_hessian(tmp_path):
    """A disk with two R6 dimples and one R4.5 (3 mm deep), offered 4.2 and 5.7 mm balls: 5.7
    does not fit R4.5 (1/5.7 − 1/4.5 < 0), so the plan puts 4.2 there and 5.7 in the R6 ones,
    each at its own stress limit (f_max of its radius where it settled, 1e-9), in equilibrium,
    verified; K against central differences of the overlap potential of the three tips, each of
    its own radius against the part's surfaces (1e-6)."""
    disk = trimesh.creation.cylinder(radius=30, height=20, sections=256)
    centres = []
    for k, R in enumerate((6.0, 6.0, 4.5)):
        a = 2 * np.pi * k / 3
        centres.append((27.0 + R) * np.array([np.cos(a), np.sin(a), 0.0]) * 1e-3)
        ball = trimesh.creation.icosphere(subdivisions=5, radius=R)
        ball.apply_translation(centres[-1] * 1e3)
        disk = trimesh.boolean.difference([disk, ball], engine="manifold")
    disk.export(tmp_path / "mixed.stl")
    res = plan_part(load_part(tmp_path / "mixed.stl"),
                    _settings((4.2e-3, 5.7e-3), time_limit=30.0), cache=None)
    g, a = res.finished.grasp, res.finished.analysis
    assert res.verification["passed"] and a.stable and res.finished.program == "settled"
    radii = np.array([f.radius for f in g.fingers])
    dimple = np.argmin(np.abs(np.linalg.norm(g.points[:, None] - np.array(centres)[None],
                                             axis=2) - np.array([6e-3, 6e-3, 4.5e-3])), axis=1)
    np.testing.assert_array_equal(np.sort(dimple), [0, 1, 2])
    np.testing.assert_array_equal(radii, np.where(dimple == 2, 4.2e-3, 5.7e-3))
    settled = res.finished.contacts
    np.testing.assert_array_equal(settled.tip, radii)
    np.testing.assert_allclose(g.forces, settled.f_max, rtol=1e-9)
    wrench = np.einsum("i,ij->j", g.forces, np.concatenate(
        [g.normals, np.cross(g.points - g.origin, g.normals)], axis=1))
    assert np.abs(wrench).max() <= 1e-9 * g.forces.sum()
    assert scaled_difference(a.K, potential_hessian(g, a), a.length) <= 1e-6


def test_candidate_rows_per_radius_are_the_single_radius_rows(disk):
    """The {4, 5.7} problem's 5.7 mm rows are the 5.7-only problem's rows, bit for bit, on the
    same sites (radius-major rows, site = the sampled point); a 10 mm ball fits no point of an
    R6 dimple (1/r + κ_min <= 0, the Hertz conformity check) and every convex point it reaches."""
    one = build_problem(disk, _settings((5.7e-3,)))
    three = build_problem(disk, _settings((4e-3, 5.7e-3, 10e-3)))
    assert one.terms.site is None and one.settings.tip_radii == ()
    t = three.terms
    rows = np.flatnonzero(t.tip == 5.7e-3)
    np.testing.assert_array_equal(t.points[rows], one.terms.points)
    for name in ("G", "Psi", "c", "f_max", "a_max", "Gw", "Psiw"):
        np.testing.assert_array_equal(getattr(t, name)[rows], getattr(one.terms, name))
    assert len(np.unique(t.site[rows])) == len(rows)
    # each site once per radius, rows of one site at one point
    for r in (4e-3, 5.7e-3, 10e-3):
        s = t.site[t.tip == r]
        assert len(np.unique(s)) == len(s)
    first = {}
    for i, s in enumerate(t.site.tolist()):
        first.setdefault(s, i)
    np.testing.assert_array_equal(t.points, t.points[[first[s] for s in t.site.tolist()]])
    # the 10 mm rows: none on a dimple (κ = −1/6 mm⁻¹ there: 1/10 − 1/6 < 0), where the 4 and
    # 5.7 mm rows are (1/4 − 1/6, 1/5.7 − 1/6 > 0); the 5.7 mm ellipse, larger, reaches the
    # dimple's rim (edge margin) from more points
    cands = three.candidates
    dimple = _on_dimples(cands.points)
    k = np.stack([cands.k1, cands.k2], axis=1)
    np.testing.assert_allclose(k[dimple], -1 / R_DIMPLE, rtol=0.05)
    assert not np.any(dimple & (t.tip == 10e-3))
    on4, on57 = set(t.site[dimple & (t.tip == 4e-3)]), set(t.site[dimple & (t.tip == 5.7e-3)])
    assert len(on57) > 10 and on57 < on4
    assert not hertzian(cands.select(dimple), 10e-3).any()


def test_one_radius_is_todays_settings_and_hash():
    """A single radius, however given, is the settings without tip_radii: the same dict and
    hash (to_dict has no tip_radii); its problem has no sites (every row its own), so its
    search and plan are today's (test_candidate_rows_per_radius_are_the_single_radius_rows)."""
    r = 5.7e-3
    plain = PlanSettings(contacts=3, tip_radius=r, tip_material=TIP, part_material=ALU)
    listed = PlanSettings(contacts=3, tip_radius=r, tip_radii=(r, r), tip_material=TIP,
                          part_material=ALU)
    assert listed.tip_radii == () and "tip_radii" not in plain.to_dict()
    assert settings_hash(listed) == settings_hash(plain)
    api_one = make_settings(contacts=3, tip_radius=5.7, tip_material="bearing-steel",
                            part_material="aluminium-6061")
    api_list = make_settings(contacts=3, tip_radius=[5.7], tip_material="bearing-steel",
                             part_material="aluminium-6061")
    assert settings_hash(api_one) == settings_hash(api_list)
    two = make_settings(contacts=3, tip_radius=[5.7, 4], tip_material="bearing-steel")
    assert two.tip_radii == (4e-3, 5.7e-3) and two.tip_radius == 5.7e-3
    assert two.to_dict()["tip_radii"] == [4e-3, 5.7e-3]
    assert settings_hash(two) != settings_hash(replace(two, tip_radii=()))


def _cli_settings(argv):
    from hertzfix.app.cli import build_parser

    return plan_settings(build_parser().parse_args(["plan", "part.stl", "--out", "o", *argv]))


def test_the_command_line_takes_a_list_in_its_units():
    s = _cli_settings(["--tip-radius", "10,4,5.7", "--units", "mm", "--contacts", "3"])
    assert s.tip_radii == (4e-3, 5.7e-3, 10e-3) and s.tip_radius == 10e-3
    inch = _cli_settings(["--tip-radius", "0.25,0.125", "--units", "in"])
    assert inch.tip_radii == (0.125 * 0.0254, 0.25 * 0.0254)
    from hertzfix.app.cli import build_parser

    batch = plan_settings(build_parser().parse_args(
        ["plan-batch", "a.stl", "b.stl", "--out", "o", "--tip-radius", "4,5.7"]))
    assert batch.tip_radii == (4e-3, 5.7e-3)
    one = _cli_settings(["--tip-radius", "5.7", "--contacts", "3"])
    same = _cli_settings(["--tip-radius", "5.7,5.7", "--contacts", "3"])
    assert one.tip_radii == () and settings_hash(one) == settings_hash(same)


@pytest.mark.parametrize("value, bad", [("5,-1", "-1"), ("5,abc", "abc"), ("5,", "''"),
                                        ("5,nan", "nan")])
def test_a_bad_list_is_refused_naming_the_option(tmp_path, capsys, value, bad):
    out = tmp_path / "out"
    code = main(["plan", str(PARTS / "dimple_disk.stl"), "--tip-radius", value, "--out",
                 str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and not out.exists()
    line = err.strip().splitlines()[-1]
    assert "--tip-radius" in line and bad in line


def test_bad_tip_radii_settings_are_refused_naming_the_field():
    with pytest.raises(PlanningError, match="tip_radii must be positive lengths"):
        PlanSettings(contacts=3, tip_radius=5e-3, tip_radii=(5e-3, -1e-3), tip_material=TIP,
                     part_material=ALU)
    with pytest.raises(PlanningError, match="tip_radius must be the largest of tip_radii"):
        PlanSettings(contacts=3, tip_radius=4e-3, tip_radii=(4e-3, 5e-3), tip_material=TIP,
                     part_material=ALU)


# -- sites: no set uses one surface point twice (with two radii) --------------------------------

def _box_terms(radii, n_per_face=6, seed=3):
    """Candidate terms of points on the six faces of a 40 x 30 x 20 mm box, one row per point and
    radius (radius-major, as build_problem makes them), with their sites."""
    rng = np.random.default_rng(seed)
    half = np.array([20e-3, 15e-3, 10e-3])
    pts, nrm, dirs = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-0.8, 0.8, (n_per_face, 3)) * half
            p[:, axis] = sign * half[axis]
            n = np.zeros(3)
            n[axis] = -sign                                      # into the part
            d1 = np.eye(3)[(axis + 1) % 3]
            pts.append(p)
            nrm.append(np.tile(n, (n_per_face, 1)))
            dirs.append(np.tile(np.stack([d1, np.cross(n, d1)]), (n_per_face, 1, 1)))
    pts, nrm, dirs = np.concatenate(pts), np.concatenate(nrm), np.concatenate(dirs)
    n = len(pts)
    site = np.tile(np.arange(n), len(radii))
    tip = np.repeat(np.asarray(radii, float), n)
    L_inv = np.eye(6)
    p_allow = YieldLimit.of(ALU, [TIP], "tresca", 1.5)
    t = candidate_terms(pts[site], nrm[site], np.zeros((len(site), 2)), dirs[site], tip,
                        effective_modulus(ALU, TIP), p_allow, np.zeros(3), L_inv)
    return replace(t, site=site) if len(radii) > 1 else t


def _evaluator(terms):
    settings = SimpleNamespace(min_force_fraction=0.05, total_force=None, objective="scaled")
    problem = SimpleNamespace(terms=terms, settings=settings, quality=lambda lam: lam,
                              lambda_of_quality=lambda q: q)
    return Evaluator(problem)


def _held_set(terms):
    """A 7-set of the box's rows that holds it: the best of 2000 random sets of seven sites,
    improved by the swap search."""
    n = len(terms) // 2
    rng = np.random.default_rng(0)
    sets = np.sort(np.stack([rng.choice(n, 7, replace=False) for _ in range(2000)]), axis=1)
    start = sets[int(np.argmax(screen(terms, sets).score))]
    idx, q = swap_search(_evaluator(terms), start)
    assert q > 0 and len(set(terms.site[idx].tolist())) == 7
    return np.sort(idx)


def test_a_set_with_one_site_twice_scores_minus_inf_and_others_as_without_sites():
    t = _box_terms((3e-3, 8e-3))
    n = len(t) // 2
    rng = np.random.default_rng(0)
    sets = np.sort(np.stack([rng.choice(len(t), 7, replace=False) for _ in range(400)]), axis=1)
    twice = repeated_sites(t, sets)
    assert 0 < twice.sum() < len(sets)
    expected = np.array([len(set((row % n).tolist())) < 7 for row in sets])
    np.testing.assert_array_equal(twice, expected)
    with_sites = screen(t, sets).score
    without = screen(replace(t, site=None), sets).score
    assert np.all(with_sites[twice] == -np.inf)
    np.testing.assert_array_equal(with_sites[~twice], without[~twice])
    assert np.all(without[twice] > -np.inf)   # without the sites they are screened as sets


def test_swaps_onto_a_kept_contacts_site_score_minus_inf():
    """screen_swaps' closed form: the swaps that put a row on a kept contact's site are −inf
    (6 kept contacts × one other radius each, for each of the 7 positions) and every other swap
    scores as screen() scores the swapped set; a swap to the other radius at the replaced
    contact's own site stays."""
    t = _box_terms((3e-3, 8e-3))
    n = len(t) // 2
    cur = _held_set(t)
    sets, score = screen_swaps(t, cur)
    blocked = repeated_sites(t, sets)
    assert blocked.sum() == 7 * 6 * 1
    assert np.all(score[blocked] == -np.inf)
    ok = ~blocked
    np.testing.assert_allclose(score[ok], screen(t, sets[ok]).score, rtol=1e-7, atol=1e-6)
    own = [np.setdiff1d(row, cur) for row in sets]
    other_radius = np.array([len(d) == 1 and (d[0] % n) in (cur % n) for d in own])
    assert np.all(np.isfinite(score[other_radius & ~blocked]))
    assert np.sum(other_radius & ~blocked) == 7


def test_greedy_never_repeats_a_site():
    t = _box_terms((3e-3, 8e-3))
    rng = np.random.default_rng(1)
    for _ in range(60):
        idx = greedy_logdet(t, 7, rng=rng, top=8)
        assert len(set(t.site[idx].tolist())) == 7
    # without the sites the same rows do repeat points: the two radii there are near-equal
    # gradients with gains among the top 8
    plain = replace(t, site=None)
    n = len(t) // 2
    repeats = sum(len(set((greedy_logdet(plain, 7, rng=rng, top=8) % n).tolist())) < 7
                  for _ in range(60))
    assert repeats > 0
