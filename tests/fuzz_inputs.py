"""Inputs the way users make them, for the property-based suite (tests/test_fuzz_inputs.py).

Parts: analytic solids with and without sharp edges (box, prism, cylinder, cone, sphere,
ellipsoid, capsule, torus), random convex hulls, and boxes with through holes and pockets, each
in a random orientation and written in mm, inch or m. Grasps: 1 to 12 point contacts on analytic
solids whose normals and curvatures are known in closed form. Loads: random forces of 1e-3 to
1e4 N with optional torques.

Everything is built from one ``numpy.random.Generator``, so a hypothesis-drawn seed reproduces it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import trimesh

#: Millimetres per file unit, for the units a user writes parts in.
MM_PER_UNIT = {"mm": 1.0, "in": 25.4, "m": 1000.0}

#: Solids of revolution (and the sphere): frictionless contacts cannot stop them turning, so a
#: plan must be refused, naming the axis or the rotation.
REVOLUTION = ("cylinder", "cone", "sphere", "capsule", "torus")
WITH_EDGES = ("box", "prism", "cylinder", "cone", "holed_box", "hull")
SMOOTH = ("sphere", "ellipsoid", "capsule", "torus")
KINDS = WITH_EDGES + SMOOTH


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation as a 4x4 transform (trimesh's uniform quaternion)."""
    return trimesh.transformations.random_rotation_matrix(rng.random(3))


def make_part(kind: str, rng: np.random.Generator) -> trimesh.Trimesh:
    """A watertight part of ``kind`` in millimetres, 8 to 150 mm across, centred near 0."""
    s = float(10 ** rng.uniform(math.log10(8.0), math.log10(150.0)))   # its largest size, mm
    if kind == "box":
        m = trimesh.creation.box(extents=s * rng.uniform(0.3, 1.0, 3))
    elif kind == "prism":
        n = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n)) if rng.random() < 0.5 else \
            np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = 0.5 * s * rng.uniform(0.6, 1.0, n)
        h = s * rng.uniform(0.2, 1.0)
        ring = np.c_[r * np.cos(ang), r * np.sin(ang)]
        m = trimesh.convex.convex_hull(np.r_[np.c_[ring, np.full(n, -h / 2)],
                                             np.c_[ring, np.full(n, h / 2)]])
    elif kind == "cylinder":
        m = trimesh.creation.cylinder(radius=0.5 * s * rng.uniform(0.3, 1.0),
                                      height=s * rng.uniform(0.3, 1.0), sections=96)
    elif kind == "cone":
        m = trimesh.creation.cone(radius=0.5 * s, height=s * rng.uniform(0.4, 1.0), sections=96)
    elif kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=4, radius=0.5 * s)
    elif kind == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
        axes = 0.5 * s * np.sort(rng.uniform(0.35, 1.0, 3))[::-1]
        axes[0] = 0.5 * s
        # three distinct semi-axes (at least 8 % apart): a part of revolution is another case
        axes[1] = min(axes[1], 0.92 * axes[0])
        axes[2] = min(axes[2], 0.92 * axes[1])
        m.apply_scale(axes)
    elif kind == "capsule":
        m = trimesh.creation.capsule(height=s * rng.uniform(0.2, 0.6),
                                     radius=0.25 * s, count=[48, 48])
    elif kind == "torus":
        m = trimesh.creation.torus(major_radius=0.35 * s, minor_radius=0.12 * s,
                                   major_sections=96, minor_sections=48)
    elif kind == "hull":
        pts = rng.normal(size=(int(rng.integers(8, 40)), 3)) * 0.5 * s * rng.uniform(0.3, 1, 3)
        m = trimesh.convex.convex_hull(pts)
    elif kind == "holed_box":
        ext = s * rng.uniform(0.4, 1.0, 3)
        m = trimesh.creation.box(extents=ext)
        cutters = []
        for _ in range(int(rng.integers(1, 4))):          # through holes along a random axis
            ax = int(rng.integers(0, 3))
            others = [i for i in range(3) if i != ax]
            r = 0.5 * min(ext[others]) * rng.uniform(0.1, 0.35)
            c = np.zeros(3)
            for i in others:
                c[i] = rng.uniform(-0.5 * ext[i] + 1.3 * r, 0.5 * ext[i] - 1.3 * r)
            cyl = trimesh.creation.cylinder(radius=r, height=ext[ax] * 1.5, sections=48)
            if ax != 2:
                axis = np.eye(3)[ax]
                cyl.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
            cyl.apply_translation(c)
            cutters.append(cyl)
        for _ in range(int(rng.integers(0, 3))):          # pockets from the top face
            pe = ext * np.r_[rng.uniform(0.15, 0.4, 2), rng.uniform(0.2, 0.5)]
            pc = np.r_[rng.uniform(-0.5, 0.5, 2) * (ext[:2] - pe[:2] * 1.2),
                       0.5 * ext[2] - 0.5 * pe[2] + 0.01 * ext[2]]
            box = trimesh.creation.box(extents=pe)
            box.apply_translation(pc)
            cutters.append(box)
        m = trimesh.boolean.difference([m] + cutters, engine="manifold")
    else:
        raise ValueError(kind)
    m.apply_transform(random_rotation(rng))
    m.apply_translation(rng.uniform(-0.2, 0.2, 3) * s)
    return m


def write_part(mesh_mm: trimesh.Trimesh, unit: str, path) -> None:
    """Write the part (in mm) to ``path`` (STL, OBJ or PLY by suffix) in ``unit``."""
    m = mesh_mm.copy()
    m.apply_scale(1.0 / MM_PER_UNIT[unit])
    m.export(str(path))


# --- grasps on analytic solids with closed-form geometry -------------------------------------

def _box_contact(ext, rng):
    """A point on a random face of a box centred at 0 with extents ``ext`` (m): point, inward
    normal, principal curvatures (flat) and directions."""
    ax = int(rng.integers(0, 3))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    p = rng.uniform(-0.45, 0.45, 3) * ext
    p[ax] = sign * 0.5 * ext[ax]
    n = np.zeros(3)
    n[ax] = -sign
    d1 = np.eye(3)[(ax + 1) % 3]
    d2 = np.cross(n, d1)
    return p, n, (0.0, 0.0), d1, d2


def _cylinder_contact(radius, height, rng):
    """A point on the side of a z-axis cylinder (m): convex circumferentially (1/R)."""
    t = rng.uniform(0, 2 * np.pi)
    radial = np.array([math.cos(t), math.sin(t), 0.0])
    p = radius * radial + np.array([0, 0, rng.uniform(-0.45, 0.45) * height])
    d1 = np.array([-math.sin(t), math.cos(t), 0.0])
    return p, -radial, (1.0 / radius, 0.0), d1, np.array([0.0, 0.0, 1.0])


def _sphere_contact(radius, rng):
    """A point on a sphere of ``radius`` (m) centred at 0: curvature 1/R both ways."""
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    d1 = np.cross(v, [1.0, 0, 0] if abs(v[0]) < 0.9 else [0, 1.0, 0])
    d1 /= np.linalg.norm(d1)
    return radius * v, -v, (1.0 / radius, 1.0 / radius), d1, np.cross(-v, d1)


MATERIALS = ("aluminium-6061", "steel-1045", "stainless-steel", "titanium-ti6al4v", "brass",
             "pom", "cast-iron")
TIPS = ("bearing-steel", "tool-steel", "carbide", "steel-1045")


def make_grasp(rng: np.random.Generator, m: int) -> dict:
    """A hertzfix.grasp/1 object with ``m`` spherical tips on a box, cylinder or sphere (SI),
    mass properties of that solid in aluminium density, and random preload forces
    10^U(-3, 3) N or overlaps 10^U(-8, -5) m per contact."""
    solid = ("box", "cylinder", "sphere")[int(rng.integers(0, 3))]
    s = float(10 ** rng.uniform(-2.2, -0.8))        # 6 mm to 160 mm
    rho = 2700.0
    if solid == "box":
        ext = s * rng.uniform(0.3, 1.0, 3)
        mass = rho * float(np.prod(ext))
        inertia = mass / 12 * np.diag([ext[1] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[2] ** 2,
                                       ext[0] ** 2 + ext[1] ** 2])
        draw = lambda: _box_contact(ext, rng)           # noqa: E731
    elif solid == "cylinder":
        r, h = 0.5 * s, s * rng.uniform(0.3, 1.5)
        mass = rho * math.pi * r * r * h
        ixx = mass * (3 * r * r + h * h) / 12
        inertia = np.diag([ixx, ixx, 0.5 * mass * r * r])
        draw = lambda: _cylinder_contact(r, h, rng)     # noqa: E731
    else:
        r = 0.5 * s
        mass = rho * 4 / 3 * math.pi * r ** 3
        inertia = np.eye(3) * 0.4 * mass * r * r
        draw = lambda: _sphere_contact(r, rng)          # noqa: E731
    contacts = []
    for _ in range(m):
        p, n, k, d1, d2 = draw()
        tip_r = float(10 ** rng.uniform(-3.3, -1.7))    # 0.5 mm to 20 mm
        c = {"point": p.tolist(), "normal": n.tolist(),
             "part_curvature": {"principal": list(k), "directions": [d1.tolist(), d2.tolist()]},
             "finger": {"shape": "sphere", "radius": tip_r,
                        "material": TIPS[int(rng.integers(0, len(TIPS)))]}}
        if rng.random() < 0.7:
            c["force"] = float(10 ** rng.uniform(-3, 3))
        else:
            c["overlap"] = float(10 ** rng.uniform(-8, -5))
        contacts.append(c)
    return {"format": "hertzfix.grasp/1", "origin": [0.0, 0.0, 0.0],
            "part": {"material": MATERIALS[int(rng.integers(0, len(MATERIALS)))]},
            "mass_properties": {"mass": mass, "center_of_mass": [0.0, 0.0, 0.0],
                                "inertia": inertia.tolist()},
            "contacts": contacts}


def make_loads(rng: np.random.Generator, size_m: float, n_cases: int) -> dict:
    """A hertzfix.loads/1 object: ``n_cases`` forces of 10^U(-3, 4) N in random directions at
    random points within ``size_m`` of the origin, half of them with a torque (N·m), and
    sometimes the weight."""
    cases = []
    for i in range(n_cases):
        d = rng.normal(size=3)
        f = d / np.linalg.norm(d) * 10 ** rng.uniform(-3, 4)
        case = {"name": f"case{i}", "force": f.tolist(),
                "point": (rng.uniform(-0.5, 0.5, 3) * size_m).tolist()}
        if rng.random() < 0.5:
            t = rng.normal(size=3)
            case["torque"] = (t / np.linalg.norm(t) * 10 ** rng.uniform(-4, 1)).tolist()
        cases.append(case)
    if rng.random() < 0.3:
        cases.append({"name": "weight", "gravity": [0.0, 0.0, -9.81]})
    return {"format": "hertzfix.loads/1", "points": {"probe": [0.0, 0.0, 0.0]}, "cases": cases}


def strict_loads(text: str):
    """Parse JSON, refusing NaN and infinities (which Python's json accepts by default)."""
    def bad(token):
        raise ValueError(f"non-strict JSON constant {token}")
    return json.loads(text, parse_constant=bad)
