"""Write the example grasp files (hertzfix.grasp/1, SI units) next to this script.

- block_321.json: an aluminium block 100 x 60 x 40 mm on a 3-2-1 locator scheme with opposing
  clamps: 12 spherical hardened-steel pads (AISI 52100) of radius 20 mm, 50 N each — more than
  first yield of the aluminium / 1.5 allows (the analysis flags it; `--preload stiffest` fixes
  it). Stable, with mass properties.
- shaft_vblock.json: an AISI 1045 steel shaft of diameter 20 mm in a V-block with top clamps and
  end stops.
  Every normal passes through the axis, so the shaft may turn about it: the analysis says
  "stable: no", which is the truth (that is why shafts get a flat).
- three_finger.json: an aluminium cylinder of diameter 24 mm held by three spherical tips at 120°
  around its middle (radius 15 mm), 3 N each, Coulomb μ = 0.5 (docs/theory.md §17). Three
  frictionless contacts cannot hold a part; with friction each tip adds Mindlin's two tangential
  springs and the grasp is stable. The normal forces balance (they meet on the axis), so no
  tangential preload is needed: tangential_force is zero.
- parallel_jaw.json: an aluminium block 40 x 30 x 20 mm between the two pads of a parallel-jaw
  gripper (spherical pads of radius 50 mm, 20 N each, μ = 0.8, torsion: true — soft fingers).
  Antipodal: tangential_force zero. The torsional springs hold the rotation about the jaw axis,
  which the tangential springs cannot (without torsion that rotation is free).

Run: python examples/grasps/make_grasps.py
"""

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def tangent_dirs(n):
    n = np.asarray(n, float)
    e = np.eye(3)[np.argmin(np.abs(n))]
    t1 = np.cross(n, e)
    t1 /= np.linalg.norm(t1)
    return [t1.tolist(), np.cross(n, t1).tolist()]


def contact(point, normal, force, tip_radius=0.020, principal=(0.0, 0.0), directions=None):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    return {
        "point": [float(x) for x in point],
        "normal": normal.tolist(),
        "part_curvature": {"principal": list(principal),
                           "directions": directions or tangent_dirs(normal)},
        "finger": {"shape": "sphere", "radius": tip_radius, "material": "bearing-steel"},
        "force": force,
    }


def block_321():
    lx, ly, lz = 0.100, 0.060, 0.040
    rho = 2700.0
    mass = rho * lx * ly * lz
    inertia = mass / 12 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])
    contacts = []
    for x, y in [(-0.035, -0.018), (0.035, -0.018), (0.0, 0.020)]:   # 3 bottom + 3 clamps
        contacts.append(contact([x, y, -lz / 2], [0, 0, 1], 50.0))
        contacts.append(contact([x, y, lz / 2], [0, 0, -1], 50.0))
    for x in (-0.030, 0.030):                                         # 2 side + 2 opposite
        contacts.append(contact([x, -ly / 2, 0.004], [0, 1, 0], 50.0))
        contacts.append(contact([x, ly / 2, 0.004], [0, -1, 0], 50.0))
    contacts.append(contact([-lx / 2, 0.0, 0.0], [1, 0, 0], 50.0))   # 1 end + 1 opposite
    contacts.append(contact([lx / 2, 0.0, 0.0], [-1, 0, 0], 50.0))
    return {"format": "hertzfix.grasp/1", "origin": [0, 0, 0],
            "part": {"material": "aluminium-6061"},
            "mass_properties": {"mass": mass, "center_of_mass": [0, 0, 0],
                                "inertia": inertia.tolist()},
            "contacts": contacts}


def shaft_vblock():
    r, length = 0.010, 0.060
    rho = 7850.0
    mass = rho * np.pi * r**2 * length
    ixx = 0.5 * mass * r**2
    iyy = mass * (3 * r**2 + length**2) / 12
    s = np.sqrt(0.5)
    f_v = 3.0
    contacts = []
    for x in (-0.020, 0.020):
        for sy in (-1, 1):                      # V faces at ±45° below the axis
            n = np.array([0.0, -sy * s, s])     # into the shaft: up and toward the axis
            p = -r * n + [x, 0, 0]
            contacts.append(contact(p, n, f_v, principal=(1 / r, 0.0),
                                    directions=[np.cross([1, 0, 0], n).tolist(), [1, 0, 0]]))
        n = np.array([0.0, 0.0, -1.0])          # top clamp
        contacts.append(contact(-r * n + [x, 0, 0], n, 2 * s * f_v, principal=(1 / r, 0.0),
                                directions=[[0, 1, 0], [1, 0, 0]]))
    contacts.append(contact([-length / 2, 0, 0], [1, 0, 0], 3.0))   # end stops
    contacts.append(contact([length / 2, 0, 0], [-1, 0, 0], 3.0))
    return {"format": "hertzfix.grasp/1", "origin": [0, 0, 0], "part": {"material": "steel-1045"},
            "mass_properties": {"mass": mass, "center_of_mass": [0, 0, 0],
                                "inertia": np.diag([ixx, iyy, iyy]).tolist()},
            "contacts": contacts}


def three_finger():
    r, length, rho = 0.012, 0.040, 2700.0
    mass = rho * np.pi * r**2 * length
    izz = 0.5 * mass * r**2
    ixx = mass * (3 * r**2 + length**2) / 12
    contacts = []
    for t in np.radians([90.0, 210.0, 330.0]):
        n = np.array([-np.cos(t), -np.sin(t), 0.0])               # into the cylinder
        c = contact(-r * n, n, 3.0, tip_radius=0.015, principal=(0.0, 1 / r),
                    directions=[[0.0, 0.0, 1.0], np.cross(n, [0.0, 0.0, 1.0]).tolist()])
        c["friction"] = 0.5
        c["tangential_force"] = [0.0, 0.0, 0.0]
        contacts.append(c)
    return {"format": "hertzfix.grasp/1", "origin": [0, 0, 0],
            "part": {"material": "aluminium-6061"},
            "mass_properties": {"mass": mass, "center_of_mass": [0, 0, 0],
                                "inertia": np.diag([ixx, ixx, izz]).tolist()},
            "contacts": contacts}


def parallel_jaw():
    lx, ly, lz, rho = 0.040, 0.030, 0.020, 2700.0
    mass = rho * lx * ly * lz
    inertia = mass / 12 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])
    contacts = []
    for sx in (-1, 1):
        c = contact([sx * lx / 2, 0.0, 0.0], [-sx, 0.0, 0.0], 20.0, tip_radius=0.050)
        c["friction"] = 0.8
        c["torsion"] = True
        contacts.append(c)
    return {"format": "hertzfix.grasp/1", "origin": [0, 0, 0],
            "part": {"material": "aluminium-6061"},
            "mass_properties": {"mass": mass, "center_of_mass": [0, 0, 0],
                                "inertia": inertia.tolist()},
            "contacts": contacts}


def main():
    for name, data in [("block_321.json", block_321()), ("shaft_vblock.json", shaft_vblock()),
                       ("three_finger.json", three_finger()),
                       ("parallel_jaw.json", parallel_jaw())]:
        (HERE / name).write_text(json.dumps(data, indent=2) + "\n")
        print("wrote", HERE / name)


if __name__ == "__main__":
    main()
