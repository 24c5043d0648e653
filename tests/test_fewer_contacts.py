"""[issues 28, 30] Plans with fewer than seven contacts: held through curvature (three balls in
three spherical dimples, docs/theory.md §23) or through friction (§16–§18), each verified, and
refused naming the free motions where no layout holds the part."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from potential_fd import potential_hessian, scaled_difference

from hertzfix.errors import PlanningError
from hertzfix.geometry.part import load_part
from hertzfix.materials import get_material
from hertzfix.mechanics.grasp import analyze
from hertzfix.planners import PlanSettings
from hertzfix.planners.api import plan_part
from hertzfix.planners.finish import _contacts_at

TIP = get_material("bearing-steel")
ALU = get_material("aluminium-6061")
R_DIMPLE, DEPTH, R_DISK = 6e-3, 3e-3, 30e-3


def _dimple_disk(path):
    """A disk Ø60 x 20 mm with three spherical dimples (R 6 mm, 3 mm deep) 120° apart on its rim
    (millimetres, as CAD exports it)."""
    disk = trimesh.creation.cylinder(radius=30, height=20, sections=256)
    cuts = []
    for k in range(3):
        a = 2 * np.pi * k / 3
        s = trimesh.creation.icosphere(subdivisions=5, radius=R_DIMPLE * 1e3)
        s.apply_translation((R_DISK - DEPTH + R_DIMPLE) * 1e3 * np.array([np.cos(a), np.sin(a), 0]))
        cuts.append(s)
    trimesh.boolean.difference([disk, *cuts], engine="manifold").export(path)
    return load_part(path)


def _settings(**kw):
    base = dict(contacts=3, tip_radius=5.7e-3, tip_material=TIP, part_material=ALU,
                candidates=1500, restarts=2, time_limit=40.0, jobs=1)
    base.update(kw)
    return PlanSettings(**base)


@pytest.fixture(scope="module")
def dimple_plan(tmp_path_factory):
    part = _dimple_disk(tmp_path_factory.mktemp("dimple") / "dimple_disk.stl")
    return part, plan_part(part, _settings())


def test_three_balls_in_three_dimples_plan_held_by_curvature(dimple_plan):
    part, res = dimple_plan
    g, a = res.finished.grasp, res.finished.analysis
    assert res.verification["passed"] and a.stable
    # held only to second order: three coplanar forces through one point span 2 motions (the
    # in-plane slides); the lift along the axis and all three rotations are curvature's alone
    assert not a.stable_first_order
    S = np.r_[np.ones(3), np.full(3, 1 / a.length)]
    K1 = a.K_first_order * S[:, None] * S[None]
    w1 = np.linalg.eigvalsh(K1)
    assert np.all(np.abs(w1[:4]) <= 1e-9 * w1[-1]) and w1[4] > 1e-3 * w1[-1]
    assert np.linalg.eigvalsh(a.K * S[:, None] * S[None])[0] > 0
    # every contact in a dimple, in exact equilibrium (forces in one plane through the centre)
    centres = np.array([(R_DISK - DEPTH + R_DIMPLE) * np.array([np.cos(t), np.sin(t), 0])
                        for t in 2 * np.pi * np.arange(3) / 3])
    d = np.linalg.norm(g.points[:, None] - centres[None], axis=2).min(axis=1)
    np.testing.assert_allclose(d, R_DIMPLE, rtol=1e-3)
    wrench = np.einsum("i,ij->j", g.forces, np.concatenate(
        [g.normals, np.cross(g.points - g.origin, g.normals)], axis=1))
    assert np.abs(wrench[:3]).max() <= 1e-9 * g.forces.sum()
    assert res.finished.program == "settled"


def test_the_curvature_plan_reaches_nine_tenths_of_balls_at_the_dimple_bottoms(dimple_plan):
    """The done-when: >= 0.9 of three nearly matched balls at the dimples' bottoms, preloaded
    stiffest. By symmetry their preloads in equilibrium are one family f (1, 1, 1), and K grows
    with f, so the stiffest is every ball at the stress limit (an independent route: the
    bottoms from the part's geometry, not from the search)."""
    part, res = dimple_plan
    problem = res.problem
    bottoms = np.array([(R_DISK - DEPTH) * np.array([np.cos(t), np.sin(t), 0.0])
                        for t in 2 * np.pi * np.arange(3) / 3])
    ref = _contacts_at(problem, bottoms)
    np.testing.assert_allclose(ref.points, bottoms, atol=1e-9)
    g = res.finished.grasp
    a_ref = analyze(type(g)(points=ref.points, normals=ref.normals, part_curvatures=ref.k,
                            part_directions=ref.directions, fingers=g.fingers,
                            part_material=ALU, overlaps=np.full(3, np.nan),
                            forces=np.full(3, ref.f_max.min()),
                            origin=g.origin, mass_properties=g.mass_properties))
    assert a_ref.stable
    f_ref = a_ref.natural_frequencies[0]
    assert res.quality >= 0.9 * f_ref
    assert res.quality <= f_ref * (1 + 1e-3)      # the bottoms are the stiffest layout


def test_the_curvature_plan_stiffness_is_the_hessian_of_the_overlap_potential(dimple_plan):
    """K of the verified 3-contact plan against central differences of U(q) = Σ ∫ f(δ_i(q)) dδ
    with the exact overlaps of the tips against the displaced part (mechanics.loads.overlap:
    spheres against the dimples' spheres), to 1e-6."""
    _, res = dimple_plan
    g, a = res.finished.grasp, res.finished.analysis
    assert scaled_difference(a.K, potential_hessian(g, a), a.length) <= 1e-6


def test_a_plain_box_with_three_frictionless_contacts_is_refused_saying_what_is_free(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(40, 30, 20)).export(path)
    with pytest.raises(PlanningError) as err:
        plan_part(load_part(path), _settings(tip_radius=5e-3, candidates=300, time_limit=15.0))
    text = str(err.value)
    assert "no layout of 3 frictionless contacts found holds this part" in text
    assert "resist at most 2 of its 6 motions to first order" in text


def test_a_sphere_with_fewer_than_seven_frictionless_contacts_is_refused(tmp_path):
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=4, radius=15).export(path)
    with pytest.raises(PlanningError, match="rotations about every axis through"):
        plan_part(load_part(path), _settings(contacts=4, tip_radius=5e-3, candidates=300))


def test_three_frictional_contacts_hold_a_4mm_shaft(tmp_path):
    """[issue 28 item 6] The Ø4 mm motor shaft frictionless contacts cannot hold (its spin):
    three contacts with μ = 0.3 plan, the search, the preload and the verification all with
    the frictional K (Mindlin's springs; docs/theory.md §17, §23)."""
    path = tmp_path / "shaft.stl"
    trimesh.creation.cylinder(radius=2, height=20, sections=128).export(path)
    part = load_part(path)
    res = plan_part(part, _settings(tip_radius=2e-3, friction=0.3, candidates=400,
                                    time_limit=25.0))
    g, a = res.finished.grasp, res.finished.analysis
    assert res.verification["passed"] and a.stable and res.finished.program == "stiffest-friction"
    assert np.all(g.friction == 0.3)
    # every tangential preload inside the cone, and the whole grasp in equilibrium
    T = g.tangential_forces
    assert np.all(np.linalg.norm(T, axis=1) <= 0.3 * g.forces * (1 + 1e-6))
    wrench = (np.einsum("i,ij->j", g.forces, g.normals) + T.sum(axis=0))
    assert np.abs(wrench).max() <= 1e-6 * g.forces.sum()
    # frictionless, the same part is refused (it spins about its axis)
    with pytest.raises(PlanningError, match="frictionless"):
        plan_part(part, _settings(tip_radius=2e-3, contacts=7, candidates=400))


def test_objective_epsilon_plans_the_grasp_metric_and_reports_it(tmp_path):
    """[issue 28 item 7] --objective epsilon: the plan's quality is the Ferrari–Canny ε of its
    finished grasp, recomputed here from the grasp alone (mechanics.epsilon.epsilon with the
    contacts' points, normals, μ and the ellipse axes as first cone edges), and the search for
    ε finds at least the ε of the plan made for the frequency (the same candidates)."""
    from hertzfix.mechanics.epsilon import grasp_epsilon

    path = tmp_path / "shaft.stl"
    trimesh.creation.cylinder(radius=2, height=20, sections=128).export(path)
    part = load_part(path)
    common = dict(tip_radius=2e-3, friction=0.3, candidates=300, time_limit=20.0, restarts=2)
    by_eps = plan_part(part, _settings(objective="epsilon", **common))
    by_freq = plan_part(part, _settings(objective="frequency", **common))
    assert by_eps.verification["passed"] and by_freq.verification["passed"]
    g, a = by_eps.finished.grasp, by_eps.finished.analysis
    assert by_eps.quality == pytest.approx(grasp_epsilon(g, a).eps, rel=1e-12)
    assert by_eps.to_dict()["quality"]["unit"] == "N/N"
    assert by_eps.quality >= by_freq.epsilon.eps * (1 - 1e-9)


def test_a_curvature_plan_file_reanalyzes_to_its_own_K_and_says_how_it_is_held(dimple_plan,
                                                                               tmp_path, capsys):
    """plan.json of the 3-contact plan, analyzed again by `hertzfix analyze`, gives the same K
    (1e-12), first-order unstable and stable with curvature; plan.json's holding block agrees."""
    import json

    from hertzfix.app.cli import main
    from hertzfix.app.plan_files import write_plan

    _, res = dimple_plan
    data = write_plan(res, tmp_path / "plan", render=False)
    assert data["holding"]["held_to"] == "second order"
    assert len(data["holding"]["curvature_held_motions"]) == 4
    assert data["holding"]["mode_curvature_share"][0] == pytest.approx(1.0, abs=1e-6)
    assert data["preload"]["program"] == "settled" and data["preload"]["dual_bound"] is None
    # Cor. 5.4's ratio at each ball: A = δ r_rel1 / ℓ², r_rel1 = 1 / (1/5.7 mm + κ) with κ the
    # dimple's (concave) curvature there, ≈ −1/6 mm (the fitted sphere's; nearly matched balls
    # magnify its last digits 20-fold)
    ell = res.finished.analysis.length
    k = res.finished.grasp.part_curvatures
    for i, (c, ind) in enumerate(zip(res.finished.analysis.contacts, data["holding"]["contacts"],
                                     strict=True)):
        assert k[i].max() == pytest.approx(-1 / R_DIMPLE, rel=1e-4)
        r1 = 1.0 / (1.0 / 5.7e-3 + k[i].max())
        assert ind["A"] == pytest.approx(c.overlap * r1 / ell**2, rel=1e-9)
    out = tmp_path / "analysis.json"
    assert main(["analyze", str(tmp_path / "plan" / "plan.json"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stable to first order  no" in text and "stable (with curvature) yes" in text
    K = np.array(json.loads(out.read_text())["K"])
    K0 = np.array(data["analysis"]["K"])
    assert np.abs(K - K0).max() <= 1e-12 * np.abs(K0).max()


@pytest.mark.parametrize("r_bar", [0.1, 1.0, 15.0])
def test_paper_example_6_1_through_analyze(r_bar, tmp_path, capsys):
    """The paper's Example 6.1 (an equilateral prism held by three spherical fingers on its flat
    faces, pointing at its centre) through `hertzfix analyze`, in space: three more opposed pairs
    of the same fingers on the prism's end faces hold the slides along its axis and its tilts,
    and leave the turn about the axis to the side fingers alone. To first order that turn is
    free (the normals meet on the axis) — first order unstable; curvature holds it — stable —
    with the stiffness of the paper's planar matrix, K̄_θθ = k̄ ξ_R (Cor. 4.2), to 1e-9."""
    import json

    from hertzfix.app.cli import main
    from hertzfix.contact import point_contact
    from hertzfix.mechanics import paper

    setup = paper.PAPER_SETUP
    ell = setup.length
    ref = paper.example61(r_bar)
    E_star, p_max, _ = paper._preload(setup)
    r = r_bar * ell
    d0 = float(point_contact(r, r, E_star).overlap_limit(p_max))
    steel = {"E": setup.E, "nu": setup.nu, "density": 7850.0, "yield_strength": 1e9}
    finger = {"shape": "sphere", "radius": r, "material": steel}
    flat = {"principal": [0.0, 0.0], "directions": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]}
    contacts = []
    points, normals = paper.symmetric_contacts(0.5 * ell)          # the sides, apothem ℓ/2
    for p, n in zip(points, normals, strict=True):
        t = [-float(n[1]), float(n[0]), 0.0]
        contacts.append({"point": [*map(float, p), 0.0], "normal": [*map(float, n), 0.0],
                         "part_curvature": {"principal": [0.0, 0.0],
                                            "directions": [t, [0.0, 0.0, 1.0]]},
                         "finger": finger, "overlap": d0})
    for k in range(3):                                               # the end faces, z = ±ℓ/4
        a = 2 * np.pi * k / 3
        xy = [0.2 * ell * np.cos(a), 0.2 * ell * np.sin(a)]
        for z in (0.25 * ell, -0.25 * ell):
            contacts.append({"point": [*xy, z], "normal": [0.0, 0.0, -np.sign(z)],
                             "part_curvature": flat, "finger": finger, "overlap": d0})
    path = tmp_path / "example_6_1.json"
    path.write_text(json.dumps({"format": "hertzfix.grasp/1", "origin": [0.0, 0.0, 0.0],
                                "part": {"material": steel}, "contacts": contacts}))
    out = tmp_path / "analysis.json"
    assert main(["analyze", str(path), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stable to first order  no" in text and "stable (with curvature) yes" in text
    data = json.loads(out.read_text())
    K, K1 = np.array(data["K"]), np.array(data["K_first_order"])
    k0 = E_star * ell
    assert abs(K1[5, 5]) <= 1e-12 * np.abs(K1).max()             # the turn: free to first order
    assert K[5, 5] / (k0 * ell**2) == pytest.approx(ref["K_bar"][2, 2], rel=1e-9)
    assert np.linalg.eigvalsh(K)[0] > 0
    # the per-contact indicators of plan.json's holding block (docs/theory.md Eq. 23.4–23.5) at
    # a side finger: a sphere on a flat face at lever ρ0 = ℓ/2 along its normal has S Ψ S =
    # [[0, ℓB], [ℓBᵀ, ℓ²(r − δ0 + ρ0) P]] with B a quarter turn in the tangent plane, so
    # ξ = f (ℓ²c + sqrt(ℓ⁴c² + 4ℓ²)) / (2 f′), c = r − δ0 + ρ0; and A = δ0 r / ℓ²
    from hertzfix.mechanics.formats import grasp_from_dict
    from hertzfix.mechanics.grasp import analyze as analyze_grasp
    from hertzfix.planners.api import curvature_indicators

    a = analyze_grasp(grasp_from_dict(json.loads(path.read_text())), length=ell)
    c = a.contacts[0]
    ind = curvature_indicators(c, ell)
    cc = r - d0 + 0.5 * ell
    xi = c.force * (ell**2 * cc + np.sqrt(ell**4 * cc**2 + 4 * ell**2)) / (2 * c.stiffness)
    assert ind["xi"] == pytest.approx(xi, rel=1e-9)
    assert ind["A"] == pytest.approx(d0 * r / ell**2, rel=1e-12)


def test_two_soft_fingers_hold_a_box_by_their_torsion(tmp_path):
    """[issue 28 item 6] M = 2 with torsion: a parallel-jaw grasp of a 40 x 30 x 20 mm box. Its
    softest mode is the turn about the line through the two contacts, held by the two Lubkin
    springs (docs/theory.md Eq. 16.4): ω² = Σ k_θ (n·e)² / I_line within 2 % (the curvature terms
    and the coupling add the rest). Without --torsion the same grasp is refused, naming why."""
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(40, 30, 20)).export(path)
    part = load_part(path)
    common = dict(contacts=2, tip_radius=5e-3, friction=0.5, candidates=300, time_limit=15.0)
    res = plan_part(part, _settings(torsion=True, **common))
    g, a = res.finished.grasp, res.finished.analysis
    assert res.verification["passed"] and a.stable and np.all(g.torsion)
    axis = g.points[1] - g.points[0]
    axis /= np.linalg.norm(axis)
    # turning about that line moves neither contact point: only the torsional springs see it,
    # each through the rotation's component along its normal; the inertia about the line by
    # the parallel-axis theorem (the friction cones let the line miss the centre of mass)
    mp = g.mass_properties
    d = g.points[0] - mp.center_of_mass
    off = d - (d @ axis) * axis
    I_axis = float(axis @ mp.inertia @ axis + mp.mass * off @ off)
    k_theta = sum(c.torsional_stiffness * float(n @ axis) ** 2
                  for c, n in zip(a.contacts, g.normals, strict=True))
    omega = 2 * np.pi * a.natural_frequencies[0]
    assert omega**2 == pytest.approx(k_theta / I_axis, rel=0.02)
    with pytest.raises(PlanningError, match="give them --torsion"):
        plan_part(part, _settings(**common))


def test_three_frictional_contacts_on_a_smooth_part_are_verified(tmp_path):
    """[issue 28 done-when] A triaxial ellipsoid 40 x 28 x 18 mm (no sharp edge anywhere, one
    freeform region): three contacts with μ = 0.5 plan, pass every check of the verification,
    and their forces are inside the cones and in equilibrium with the tangential preloads."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    mesh.apply_scale((20.0, 14.0, 9.0))
    path = tmp_path / "ellipsoid.stl"
    mesh.export(path)
    res = plan_part(load_part(path), _settings(tip_radius=5e-3, friction=0.5, candidates=400,
                                               time_limit=20.0))
    g, a = res.finished.grasp, res.finished.analysis
    ver = res.verification
    assert ver["passed"] and a.stable and ver["worst"]["edge_distance_m"] is None
    T = g.tangential_forces
    assert np.all(np.linalg.norm(T, axis=1) <= 0.5 * g.forces * (1 + 1e-6))
    F = np.einsum("i,ij->j", g.forces, g.normals) + T.sum(axis=0)
    M = np.cross(g.points - g.origin, g.forces[:, None] * g.normals + T).sum(axis=0)
    assert np.abs(F).max() <= 1e-6 * g.forces.sum()
    assert np.abs(M).max() <= 1e-6 * g.forces.sum() * 0.02


def test_the_simplex_epsilon_of_seven_frictionless_contacts_equals_the_hull():
    """Eq. 23.6 (the closed form the ε search uses for 7 frictionless contacts) against qhull's
    hull of the same primitive wrenches (mechanics.epsilon.epsilon), on random sets of contacts
    on a box's faces: 30 in force closure and 30 not."""
    from hertzfix.mechanics.epsilon import epsilon
    from hertzfix.planners.base import simplex_epsilon

    rng = np.random.default_rng(7)
    B = 60000
    half = np.array([0.02, 0.015, 0.01])                # points on the faces of a box
    axis = rng.integers(3, size=(B, 7))
    side = rng.choice([-1.0, 1.0], size=(B, 7))
    pts = rng.uniform(-1, 1, size=(B, 7, 3)) * half
    nrm = np.zeros((B, 7, 3))
    for k in range(3):
        at = axis == k
        pts[..., k] = np.where(at, side * half[k], pts[..., k])
        nrm[..., k] = np.where(at, -side, 0.0)          # into the box
    fast = simplex_epsilon(pts, nrm, np.zeros(3), 0.015)
    # force closure is rare among random sets: test 30 of each kind against the hull
    pick = np.r_[np.flatnonzero(fast > 1e-6)[:30], np.flatnonzero(fast == 0)[:30]]
    assert len(pick) == 60
    fast = fast[pick]
    hull = np.array([epsilon(pts[b], nrm[b], np.zeros(7), np.zeros(3), 0.015).eps
                     for b in pick])
    assert np.all(hull[:30] > 0) and np.all(hull[30:] == 0)
    np.testing.assert_allclose(fast, hull, rtol=0, atol=1e-12 * hull.max())
