"""plan.html: a plan (or an analysed grasp) as one self-contained, offline, interactive page.

The page shows the part in 3-D (orbit, zoom, reset view) with every contact as its tip sphere at
true size, the preload arrow (length proportional to the force) and the inward normal, coloured by
stress ratio with a legend; hover text per contact; a contacts table whose rows carry
``data-contact="i"`` (i from 0, the numbering used everywhere) and highlight their contact when
clicked; a header (part, material, tips, lowest natural frequency, stability, verification
checks); the planner's convergence curve; and, when the analysis has load cases, a selector that
moves the part by each case's displacement (exaggerated, scale stated) and marks the contacts that
lift off.

Self-contained: plotly's offline JavaScript bundle, the page script, the style sheet and all data
are inlined; nothing is fetched at view time. Display meshes above :data:`MAX_DISPLAY_FACES`
faces are decimated (the page says so). Mesh arrays travel as base64 float32/uint32.

Array convention as everywhere in hertzfix: rows, SI units inside (points (n, 3) m, normals
(n, 3) unit INTO the part); the page shows millimetres, newtons and micrometres.

Optional plan keys are read defensively (interfaces B, C, D): ``verification`` (checks, per
contact ``surface``/``region``/``face``), per-contact ``governing``/``stress_ratios`` in the
analysis, and ``analysis.loads``. Absent keys drop their column or panel.
"""

from __future__ import annotations

import base64
import hashlib
import html as _html
import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from hertzfix.app.render import display_mesh
from hertzfix.errors import HertzfixError, InvalidInput
from hertzfix.files import dumps_strict, write_bytes_atomic
from hertzfix.geometry.surface import tangent_basis

__all__ = [
    "MAX_DISPLAY_FACES",
    "RATIO_STOPS",
    "ratio_colour",
    "tip_centres",
    "arrow_segments",
    "sphere_mesh",
    "cone_mesh",
    "rigid_motion",
    "motion_extent",
    "nice_scale",
    "best_so_far",
    "page_data",
    "build_page",
    "write_page",
    "plan_mesh",
]

#: Display meshes with more faces are decimated (for the browser; the plan used the full mesh).
MAX_DISPLAY_FACES = 200_000
#: Display constants (pictures only; no numerical tolerance lives here).
ARROW_FRACTION = 0.2     # longest preload arrow, as a fraction of the part's bounding-box diagonal
NORMAL_FRACTION = 0.08   # inward-normal line, same reference length
MOTION_FRACTION = 0.08   # a load case's largest displayed motion, same reference length
_MM = 1e3                # page lengths are in mm
#: Stress-ratio colour scale on [0, 1] (viridis stops); above 1 is :data:`OVER_LIMIT`.
RATIO_STOPS = ((0.0, "#440154"), (0.25, "#3b528b"), (0.5, "#21918c"), (0.75, "#5ec962"),
               (1.0, "#fde725"))
OVER_LIMIT = "#d62728"
UNKNOWN = "#9e9e9e"      # no allowable stress known (custom material)
_PART_COLOUR = "#b9c3cf"


# --------------------------------------------------------------------------- pure geometry


def ratio_colour(ratio) -> str:
    """Hex colour of a stress ratio: :data:`RATIO_STOPS` interpolated on [0, 1], red above 1,
    grey when unknown (None or non-finite)."""
    if ratio is None or not math.isfinite(ratio):
        return UNKNOWN
    if ratio > 1.0:
        return OVER_LIMIT
    r = max(float(ratio), 0.0)
    for (x0, c0), (x1, c1) in zip(RATIO_STOPS[:-1], RATIO_STOPS[1:], strict=True):
        if r <= x1:
            w = (r - x0) / (x1 - x0)
            a = np.array([int(c0[k:k + 2], 16) for k in (1, 3, 5)], float)
            b = np.array([int(c1[k:k + 2], 16) for k in (1, 3, 5)], float)
            rgb = np.rint(a + w * (b - a)).astype(int)
            return "#" + "".join(f"{v:02x}" for v in rgb)
    return RATIO_STOPS[-1][1]


def tip_centres(points, normals, radii):
    """Centres of spherical tips touching the part at ``points``.

    The tip lies outside the part, on the side the inward normal comes from: c = x − r n
    (docs/theory.md §1: n points into the part, the finger pushes along +n).

    Parameters
    ----------
    points : (n, 3) float, m
    normals : (n, 3) float, unit, into the part
    radii : (n,) float, m

    Returns
    -------
    (n, 3) float, m
    """
    p = np.asarray(points, float)
    return p - np.asarray(radii, float)[:, None] * np.asarray(normals, float)


def arrow_segments(points, normals, forces, standoff, longest):
    """Tails and heads of preload arrows whose length is proportional to the force.

    Each arrow points along the inward normal (the direction the tip pushes the part,
    docs/theory.md §1) and ends ``standoff`` before the contact point (at the back of the tip
    sphere, so the arrow pushes the tip into the part); the largest force gets ``longest``.

    Parameters
    ----------
    points : (n, 3) float, m
    normals : (n, 3) float, unit, into the part
    forces : (n,) float, N, >= 0
    standoff : (n,) float, m       distance from the contact point to the arrow head
    longest : float, m             length of the arrow of the largest force

    Returns
    -------
    tails, heads : (n, 3) float, m
    """
    p = np.asarray(points, float)
    n = np.asarray(normals, float)
    f = np.asarray(forces, float)
    top = f.max() if f.size and f.max() > 0 else 1.0
    heads = p - np.asarray(standoff, float)[:, None] * n
    return heads - (longest * f / top)[:, None] * n, heads


def sphere_mesh(centre, radius, subdivisions=2):
    """Vertices (v, 3) and faces (f, 3) of an icosphere of ``radius`` m about ``centre`` (3,) m."""
    import trimesh  # ~1 s: a page without a part mesh does not need it

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=float(radius))
    return np.asarray(s.vertices) + np.asarray(centre, float), np.asarray(s.faces, np.int64)


def cone_mesh(apex, direction, length, radius, segments=16):
    """Vertices (segments + 2, 3) and faces (2 segments, 3) of a closed cone (an arrow head).

    apex : (3,) m; direction : (3,) unit vector from the base towards the apex; length, radius m.
    """
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    u, v = tangent_basis(d)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    base = np.asarray(apex, float) - length * d
    ring = base + radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    verts = np.vstack([ring, apex, base])
    k = np.arange(segments)
    nxt = (k + 1) % segments
    side = np.stack([k, nxt, np.full(segments, segments)], axis=1)
    cap = np.stack([nxt, k, np.full(segments, segments + 1)], axis=1)
    return verts, np.vstack([side, cap])


def rigid_motion(twist, origin, scale=1.0):
    """The finite rigid motion x' = R x + t of a displacement twist, exaggerated by ``scale``.

    The twist (v, ω) is translation first, about ``origin`` (docs/theory.md §1): the origin
    moves by s v and the part turns by the rotation vector s ω about it, R = exp((s ω)^)
    (Rodrigues), so t = o + s v − R o. A rigid motion keeps the shape undistorted at any scale,
    unlike the linearized x + s (v + ω × (x − o)), which it matches to first order.

    Parameters
    ----------
    twist : (6,) float, (m, rad)
    origin : (3,) float, m
    scale : float             exaggeration factor

    Returns
    -------
    R : (3, 3) float          rotation
    t : (3,) float, m
    """
    tw = np.asarray(twist, float) * float(scale)
    v, w = tw[:3], tw[3:]
    o = np.asarray(origin, float)
    theta = float(np.linalg.norm(w))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:   # series of sin θ/θ and (1 − cos θ)/θ², exact to double precision here
        a, b = 1.0 - theta ** 2 / 6.0, 0.5 - theta ** 2 / 24.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta ** 2
    R = np.eye(3) + a * W + b * (W @ W)
    return R, o + v - R @ o


def motion_extent(twist, origin, points) -> float:
    """Largest small-displacement motion |v + ω × (x − o)| over ``points`` (k, 3) m, in m
    (docs/theory.md §1: the velocity of a body point under the twist (v, ω) about o)."""
    tw = np.asarray(twist, float)
    r = np.asarray(points, float) - np.asarray(origin, float)
    u = tw[:3] + np.cross(tw[3:], r)
    return float(np.linalg.norm(u, axis=1).max()) if len(r) else 0.0


def nice_scale(x: float) -> float:
    """The largest number of the form {1, 2, 5} × 10^k not above ``x`` > 0 (a readable factor)."""
    if not (x > 0 and math.isfinite(x)):
        raise InvalidInput(f"nice_scale: expected a positive finite number, got {x!r}")
    k = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0 ** k <= x * (1 + 1e-12):   # relative slack for the float log10
            return m * 10.0 ** k
    return 10.0 ** k


def best_so_far(trace) -> dict:
    """Convergence curves from a plan's ``search.trace`` (list of {"t", "label", "quality"}).

    Returns label -> (times list s, best-so-far list), plus "overall" across labels when there
    is more than one label (the same curves as convergence.png). Entries without a finite
    quality are skipped.
    """
    out: dict[str, tuple[list[float], list[float]]] = {}
    best: dict[str, float] = {}
    overall: tuple[list[float], list[float]] = ([], [])
    top = -math.inf
    for ev in trace or []:
        q, t, label = ev.get("quality"), ev.get("t"), str(ev.get("label", ""))
        if q is None or t is None or not math.isfinite(q) or not math.isfinite(t):
            continue
        b = max(best.get(label, -math.inf), q)
        best[label] = b
        ts, qs = out.setdefault(label, ([], []))
        ts.append(float(t))
        qs.append(float(b))
        if q > top:
            top = q
            overall[0].append(float(t))
            overall[1].append(float(q))
    if len(out) > 1:
        out["overall"] = overall
    return out


# --------------------------------------------------------------------------- page data


def _b64(array, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _mesh_json(vertices, faces) -> dict:
    """A mesh for the page: vertices in mm as base64 little-endian float32 (x, y, z interleaved),
    faces as base64 uint32."""
    v = np.asarray(vertices, float) * _MM
    return {"n_vertices": int(len(v)), "n_faces": int(len(faces)),
            "vertices": _b64(v.astype("<f4"), "<f4"), "faces": _b64(faces, "<u4")}


def _get(obj, *keys, default=None):
    for k in keys:
        if isinstance(obj, dict) and k in obj:
            obj = obj[k]
        elif isinstance(obj, list) and isinstance(k, int) and -len(obj) <= k < len(obj):
            obj = obj[k]
        else:
            return default
    return obj


def _num(x):
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) \
        and math.isfinite(x) else None


def _fmt(x, spec=".4g", none="n/a"):
    x = _num(x)
    return none if x is None else format(x, spec)


def _material_name(m) -> str:
    if isinstance(m, str):
        return m
    if isinstance(m, dict):
        if "material" in m:
            return _material_name(m["material"])
        if "E" in m:
            return f"custom (E = {_fmt(m['E'] / 1e9 if _num(m['E']) else None)} GPa, " \
                   f"ν = {_fmt(m.get('nu'))})"
    return "?"


def _contacts(plan) -> list[dict]:
    """Per-contact facts the page shows (rows over contacts, SI), from the plan's grasp and
    analysis and the optional verification."""
    grasp, analysis = plan["grasp"], plan["analysis"]
    rows = []
    for i, c in enumerate(grasp["contacts"]):
        a = _get(analysis, "contacts", i, default={}) or {}
        v = _get(plan, "verification", "contacts", i, default={}) or {}
        finger = c.get("finger", {})
        radius = _num(finger.get("radius")) if finger.get("shape") == "sphere" else None
        sr = a.get("stress_ratios")
        ratios = sr if isinstance(sr, dict) else {}
        rows.append({
            "point": np.asarray(c["point"], float), "normal": np.asarray(c["normal"], float),
            "radius": radius, "finger_shape": finger.get("shape", "?"),
            "finger_material": _material_name(finger.get("material")),
            "force": _num(a.get("force", c.get("force"))),
            "stress_ratio": _num(a.get("stress_ratio")),
            "governing": a.get("governing") if isinstance(a.get("governing"), str) else None,
            "ratio_part": _num(ratios.get("part")), "ratio_finger": _num(ratios.get("finger")),
            "k": [_num(k) for k in _get(c, "part_curvature", "principal", default=[None, None])],
            "semi_axes": [_num(s) for s in a.get("semi_axes", [None, None])],
            "eccentricity": _num(a.get("eccentricity")),
            "a_over_r": _num(a.get("a_over_r", a.get("a_over_r_rel2"))),
            "p_max": _num(a.get("p_max")),
            "surface": v.get("surface", c.get("surface")),
            "region": v.get("region", c.get("region")),
            "face": v.get("face", c.get("face")),
            "criterion": a.get("criterion") if isinstance(a.get("criterion"), str) else None,
            "safety_factor": _num(a.get("safety_factor")),
            "force_limit": _num(a.get("force_limit")),
            "limit": a.get("limit") if isinstance(a.get("limit"), str) else None,
            "law": a.get("law") if isinstance(a.get("law"), str) else None,
            "clearance": _num(v.get("clearance_m")),
            "edge_distance": _num(v.get("edge_distance_m")),
            # null in plan.json: no sharp edge to measure to (docs/formats.md)
            "no_sharp_edge": "edge_distance_m" in v and v["edge_distance_m"] is None,
            "verified": v.get("passed") if isinstance(v.get("passed"), bool) else None,
            "failed": [str(x) for x in v.get("failed", []) or []],
            # [issues 28, 29] friction and the contact's role
            "friction": _num(a.get("friction", c.get("friction"))) or 0.0,
            "tangential": (float(np.linalg.norm(np.asarray(a["tangential_force"], float)))
                           if isinstance(a.get("tangential_force"), list) else None),
            "friction_ratio": _num(a.get("friction_ratio")),
            "role": a.get("role", c.get("role")) if isinstance(a.get("role", c.get("role")),
                                                               str) else None,
        })
    return rows


def _curvature_text(k) -> str:
    k = _num(k)
    if k is None:
        return "n/a"
    if abs(k) < 1e-9:
        return "0 (flat)"
    return f"{k:.4g} 1/m (r = {1e3 / k:.4g} mm)"


def _hover(i, c) -> str:
    ratio = _fmt(c["stress_ratio"], ".3f")
    if c["governing"]:
        ratio += f" ({c['governing']} governs)"
    lines = [f"contact {i}", f"force {_fmt(c['force'])} N", f"stress ratio {ratio}"]
    if c["ratio_part"] is not None or c["ratio_finger"] is not None:
        lines.append(f"  part {_fmt(c['ratio_part'], '.3f')}, tip "
                     f"{_fmt(c['ratio_finger'], '.3f')}")
    surf = c["surface"] or "n/a"
    where = [f"{k} {c[k]}" for k in ("region", "face") if c[k] is not None]
    lines.append(f"surface {surf}" + (f" ({', '.join(where)})" if where else ""))
    lines.append(f"k1 {_curvature_text(c['k'][0])}")
    lines.append(f"k2 {_curvature_text(c['k'][1])}")
    a, b = c["semi_axes"]
    if a is not None and b is not None:
        lines.append(f"ellipse a × b = {a * 1e3:.3g} × {b * 1e3:.3g} mm, "
                     f"e = {_fmt(c['eccentricity'], '.3f')}"
                     + (f" ({c['law']} contact)" if c["law"] else ""))
    limit = [x for x in (c["criterion"], f"SF {c['safety_factor']:.3g}"
                         if c["safety_factor"] is not None else None) if x]
    if c["force_limit"] is not None:
        limit.append(f"force limit {c['force_limit']:.4g} N"
                     + (f" ({c['limit']})" if c["limit"] else ""))
    if limit:
        lines.append(", ".join(limit))
    checks = [f"{label} {x * 1e3:.3g} mm" for label, x in
              (("clearance", c["clearance"]), ("edge distance", c["edge_distance"]))
              if x is not None]
    if c.get("no_sharp_edge"):
        checks.append("no sharp edge")
    if c["verified"] is not None:
        checks.append("checks passed" if c["verified"] else
                      "FAILED " + (", ".join(c["failed"]) or "checks"))
    if checks:
        lines.append(", ".join(checks))
    return f"<b>{_e(lines[0])}</b><br>" + "<br>".join(_e(s) for s in lines[1:])


def _scene(plan, mesh, max_faces):
    """Geometry of the 3-D view in mm (part, tips, arrows, normals, display notes), the display
    vertices (k, 3) in m, and the per-contact facts."""
    rows = _contacts(plan)
    pts = np.array([c["point"] for c in rows])
    nrm = np.array([c["normal"] for c in rows])
    notes = [str(n) for n in plan.get("notes", []) or []]
    scene = {}
    if mesh is not None:
        faces_total = int(len(mesh.faces))
        v, f = display_mesh(mesh, max_faces)
        if len(f) < faces_total:
            notes.append(f"The part is shown decimated for display: {len(f):,} of "
                         f"{faces_total:,} faces (the plan used the full mesh).")
        scene["part"] = _mesh_json(v, f)
        scene["part_faces_total"] = faces_total
        lo, hi = np.asarray(mesh.bounds[0], float), np.asarray(mesh.bounds[1], float)
    else:
        notes.append("No part mesh is available: the contacts are shown alone.")
    radii = np.array([c["radius"] if c["radius"] is not None else 0.0 for c in rows])
    if mesh is None:
        v = pts
        lo, hi = (pts - radii[:, None]).min(axis=0), (pts + radii[:, None]).max(axis=0)
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    forces = np.array([c["force"] if c["force"] is not None else 0.0 for c in rows])
    longest = ARROW_FRACTION * diag
    tails, heads = arrow_segments(pts, nrm, forces, 2.0 * radii, longest)
    centres = tip_centres(pts, nrm, radii)
    head_len = 0.25 * longest * np.maximum(forces / (forces.max() or 1.0), 0.2)
    head_len = np.minimum(head_len, 0.04 * diag)
    tips = []
    for i, c in enumerate(rows):
        item = {"point": (pts[i] * _MM).tolist(), "label": (tails[i] * _MM).tolist(),
                "colour": ratio_colour(c["stress_ratio"]),
                "ratio": c["stress_ratio"], "hover": _hover(i, c),
                "normal_end": ((pts[i] + NORMAL_FRACTION * diag * nrm[i]) * _MM).tolist(),
                "arrow_tail": (tails[i] * _MM).tolist(), "arrow_head": (heads[i] * _MM).tolist()}
        if c["radius"]:
            sv, sf = sphere_mesh(centres[i], radii[i])
            item["sphere"] = {"vertices": (sv * _MM).round(6).tolist(), "faces": sf.tolist()}
        if forces[i] > 0:
            cv, cf = cone_mesh(heads[i], nrm[i], head_len[i], 0.35 * head_len[i])
            item["cone"] = {"vertices": (cv * _MM).round(6).tolist(), "faces": cf.tolist()}
        tips.append(item)
    scene["contacts"] = tips
    scene["diag_mm"] = diag * _MM
    scene["ratio_stops"] = [list(s) for s in RATIO_STOPS]
    fmax = float(forces.max()) if forces.size else 0.0
    scene["arrow_note"] = (f"Arrow length ∝ preload: the largest, {fmax:.4g} N, is "
                           f"{longest * _MM:.3g} mm ({ARROW_FRACTION:.0%} of the part's "
                           "diagonal). Tips are drawn at true size; dashed lines are the inward "
                           "normals.")
    scene["notes"] = notes
    return scene, v, rows


def _load_cases(plan, display_vertices, diag) -> list[dict]:
    """Each load case's exaggerated rigid motion (R, t in mm), lifted-off contacts and text."""
    loads = _get(plan, "analysis", "loads")
    if not isinstance(loads, list) or not loads:
        return []
    origin = np.asarray(_get(plan, "grasp", "origin", default=[0.0, 0.0, 0.0]), float)
    m = len(plan["grasp"]["contacts"])
    out = []
    for k, case in enumerate(loads):
        if not isinstance(case, dict):
            continue
        tw = case.get("displacement")
        if isinstance(tw, list) and len(tw) == 6 and all(_num(x) is not None for x in tw):
            ext = motion_extent(tw, origin, display_vertices)
            scale = nice_scale(MOTION_FRACTION * diag / ext) if ext > 0 else 1.0
            R, t = rigid_motion(tw, origin, scale)
            moved = f"largest motion of the part {ext * 1e6:.4g} µm, shown × {scale:g}"
        else:     # e.g. a case the fixture does not hold: shown without motion
            scale, R, t = None, np.eye(3), np.zeros(3)
            moved = "no displacement reported (the part is shown at rest)"
        lifted = sorted({int(j) for j in case.get("lifted_off", []) or []
                         if isinstance(j, int) and 0 <= j < m})
        forces = case.get("forces") if isinstance(case.get("forces"), list) else None
        text = [moved]
        holds = case.get("holds")
        if isinstance(holds, bool):
            text.append("holds" if holds else "does NOT hold")
        text.append("lifted off: " + (", ".join(map(str, lifted)) if lifted else "none"))
        for key, label in (("lift_off_multiplier", "lift-off at × "),
                           ("stress_multiplier", "stress limit at × ")):
            if _num(case.get(key)) is not None:
                text.append(f"{label}{case[key]:.3g} of the load")
        cp = case.get("points")
        pts = cp if isinstance(cp, dict) else {}
        for name, d in pts.items():
            if isinstance(d, list) and len(d) == 3 and all(_num(x) is not None for x in d):
                text.append(f"{name}: {np.linalg.norm(d) * 1e6:.4g} µm")
        out.append({"index": k, "name": str(case.get("name", f"case {k}")), "scale": scale,
                    "R": R.tolist(), "t": (t * _MM).tolist(), "lifted_off": lifted,
                    "forces": [_num(f) for f in forces] if forces and len(forces) == m else None,
                    "text": "; ".join(text)})
    return out


def page_data(plan: dict, mesh=None, max_faces: int = MAX_DISPLAY_FACES) -> dict:
    """Everything the page script needs, JSON-ready: scene (mm), load cases, convergence."""
    _check_plan(plan)
    scene, verts, _ = _scene(plan, mesh, max_faces)
    diag = scene["diag_mm"] / _MM
    curves = best_so_far(_get(plan, "search", "trace", default=[]))
    unit = _get(plan, "quality", "unit", default="")
    objective = _get(plan, "quality", "objective", default="")
    return {"scene": scene, "loads": _load_cases(plan, verts, diag),
            "convergence": {"curves": {k: [list(t), list(q)] for k, (t, q) in curves.items()},
                            "ylabel": "lowest natural frequency (Hz)" if objective == "frequency"
                            else f"quality ({objective or '?'}{', ' + unit if unit else ''})"}}


def _check_plan(plan):
    if not isinstance(plan, dict):
        raise InvalidInput(f"plan page: the plan must be a dict, got {type(plan).__name__}")
    for key in ("grasp", "analysis"):
        if not isinstance(plan.get(key), dict):
            raise InvalidInput(f"plan page: the plan has no '{key}' object")
    contacts = plan["grasp"].get("contacts")
    if not isinstance(contacts, list) or not contacts:
        raise InvalidInput("plan page: grasp.contacts must be a non-empty list")


# --------------------------------------------------------------------------- HTML


def _e(x) -> str:
    return _html.escape(str(x), quote=True)


def _header(plan, rows) -> str:
    part = plan.get("part") if isinstance(plan.get("part"), dict) else {}
    analysis = plan["analysis"]
    grasp = plan["grasp"]
    name = Path(str(part.get("file", ""))).name or plan.get("title") or "grasp"
    items = []
    faces = part.get("faces")
    items.append(("part", f"{name}" + (f" ({faces:,} faces, file in {part['units']})"
                                        if isinstance(faces, int) and part.get("units") else "")))
    items.append(("material", _material_name(grasp.get("part"))))
    shapes = {(c["finger_shape"], c["radius"], c["finger_material"]) for c in rows}
    tips = "; ".join(f"{shape}" + (f" r = {r * 1e3:.4g} mm" if r else "") + f", {mat}"
                     for shape, r, mat in sorted(shapes, key=str))
    items.append(("tips", f"{len(rows)} × {tips}"))
    f0 = _get(analysis, "quality", "lowest_frequency_hz")
    items.append(("lowest natural frequency", f"{f0:.5g} Hz" if _num(f0) is not None
                  else "n/a (no mass properties)"))
    stable = analysis.get("stable")
    items.append(("stable", "yes" if stable is True else "NO" if stable is False else "n/a"))
    holding = plan.get("holding") if isinstance(plan.get("holding"), dict) else None
    if holding is not None:                               # [issue 30] how the part is held
        held = str(holding.get("held_to", "?"))
        free = holding.get("curvature_held_motions") or []
        items.append(("held", ("only to second order: curvature holds "
                               f"{len(free)} motions the contacts' springs leave free")
                      if held == "second order" else f"to {held}"
                      + (" (with friction)" if holding.get("friction") else "")))
    eps = _get(analysis, "epsilon", "value")
    if _num(eps) is not None:
        items.append(("Ferrari–Canny ε", f"{eps:.3g} N per N of normal force"))
    q = plan.get("quality")
    if isinstance(q, dict) and _num(q.get("value")) is not None:
        items.append(("objective", f"{q.get('objective', '?')} = {q['value']:.5g} "
                      f"{q.get('unit', '')}".strip()))
    ver = plan.get("verification")
    if isinstance(ver, dict):
        checks = ", ".join(str(c) for c in ver.get("checks", []) or []) or "none listed"
        passed = ver.get("passed")
        verdict = "passed" if passed is True else "FAILED" if passed is False else "?"
        bad = [f"contact {i}: {', '.join(c['failed'])}" for i, c in enumerate(rows)
               if c["failed"]]
        flags = [str(k) for k, x in ver.items() if x is True and k != "passed"]
        items.append(("verification", f"{verdict} ({checks})"
                      + (f"; {'; '.join(bad)}" if bad else "")
                      + (f"; flags: {', '.join(flags)}" if flags else "")))
    else:
        items.append(("verification", "not recorded in this plan"))
    cls = {"stable": "ok" if stable is True else "bad" if stable is False else "",
           "verification": "ok" if isinstance(ver, dict) and ver.get("passed") is True else
           "bad" if isinstance(ver, dict) and ver.get("passed") is False else ""}
    dl = "".join(f'<div class="item {cls.get(k, "")}"><dt>{_e(k)}</dt><dd>{_e(v)}</dd></div>'
                 for k, v in items)
    return f"<h1>{_e(name)}: {len(rows)} contacts</h1><dl class=\"facts\">{dl}</dl>"


def _table(rows, loads) -> str:
    show = {"governing": any(c["governing"] for c in rows),
            "surface": any(c["surface"] is not None for c in rows),
            "region": any(c["region"] is not None or c["face"] is not None for c in rows),
            "verified": any(c["verified"] is not None for c in rows),
            "friction": any(c["friction"] > 0 for c in rows),
            "role": any(c["role"] not in (None, "locator") for c in rows)}
    head = ["#"] + (["role"] if show["role"] else []) + ["force N", "stress ratio"]
    if show["governing"]:
        head.append("governs")
    if show["surface"]:
        head.append("surface")
    if show["region"]:
        head.append("region / face")
    head += ["k1, k2 1/m", "a × b mm", "a/r"]
    if show["friction"]:
        head += ["μ", "|T| N", "|T| / μN"]
    if show["verified"]:
        head.append("checks")
    if loads:
        head.append('<span id="load-force-head">under load N</span>')
    ths = "".join(f"<th>{h if h.startswith('<') else _e(h)}</th>" for h in head)
    body = []
    for i, c in enumerate(rows):
        a, b = c["semi_axes"]
        cells = [str(i)] + ([_e(c["role"] or "locator")] if show["role"] else []) + [
                 _fmt(c["force"]),
                 f'<span class="swatch" style="background:{ratio_colour(c["stress_ratio"])}">'
                 f'</span>{_fmt(c["stress_ratio"], ".3f")}']
        if show["governing"]:
            cells.append(_e(c["governing"] or "n/a"))
        if show["surface"]:
            cells.append(_e(c["surface"] or "n/a"))
        if show["region"]:
            cells.append(_e(" / ".join("–" if x is None else str(x)
                                       for x in (c["region"], c["face"]))))
        cells.append(f"{_fmt(c['k'][0])}, {_fmt(c['k'][1])}")
        cells.append(f"{a * 1e3:.3g} × {b * 1e3:.3g}" if a is not None and b is not None
                     else "n/a")
        cells.append(_fmt(c["a_over_r"], ".3g"))
        if show["friction"]:
            cells += [_fmt(c["friction"], ".3g"), _fmt(c["tangential"], ".3g"),
                      _fmt(c["friction_ratio"], ".3f") if c["friction"] > 0 else "frictionless"]
        if show["verified"]:
            cells.append("ok" if c["verified"] else _e(", ".join(c["failed"]) or "failed")
                         if c["verified"] is False else "n/a")
        if loads:
            cells.append('<span class="load-force">–</span>')
        over = " over" if c["stress_ratio"] is not None and c["stress_ratio"] > 1 else ""
        body.append(f'<tr class="contact-row{over}" data-contact="{i}" tabindex="0" '
                    f'title="click to highlight contact {i}">'
                    + "".join(f"<td>{x}</td>" for x in cells) + "</tr>")
    return f'<table id="contacts"><thead><tr>{ths}</tr></thead><tbody>{"".join(body)}</tbody>' \
           "</table>"


def _loads_panel(loads) -> str:
    if not loads:
        return ""
    opts = "".join(f'<option value="{c["index"]}">{_e(c["name"])}</option>' for c in loads)
    return ('<section id="loads"><h2>load cases</h2><label for="load-select">show case </label>'
            f'<select id="load-select"><option value="-1">none (as preloaded)</option>{opts}'
            '</select><p id="load-info">Choose a case to see the part\'s displacement '
            "(exaggerated; the scale is stated) and the contacts that lift off.</p></section>")


def _asset(name) -> str:
    return resources.files("hertzfix.app").joinpath(name).read_text(encoding="utf-8")


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:  # pragma: no cover - plotly is a dependency
        raise InvalidInput("plan page: plotly is not installed (pip install plotly)") from None
    return get_plotlyjs()


def _script_json(obj) -> str:
    """JSON safe inside a <script> element (no '</' sequence can close it)."""
    return dumps_strict(obj, what="plan page", indent=None,
                        separators=(",", ":")).replace("</", "<\\/")


def build_page(plan: dict, mesh=None, *, max_faces: int = MAX_DISPLAY_FACES,
               title: str | None = None) -> str:
    """The self-contained HTML page of a plan.

    Parameters
    ----------
    plan : dict
        A ``hertzfix.plan/1`` object, or any dict with ``grasp`` (hertzfix.grasp/1) and
        ``analysis`` (hertzfix.analysis/1); optional keys (part, quality, search, verification,
        analysis.loads) add their panels.
    mesh : trimesh.Trimesh or None
        The part in metres (outward faces); None shows the contacts alone.
    max_faces : int
        Display meshes with more faces are decimated to this many.
    title : str, optional
        Page title (default: the part's file name).

    Returns
    -------
    str : the page, UTF-8 text; it loads nothing from the network.
    """
    data = page_data(plan, mesh, max_faces)
    rows = _contacts(plan)
    name = title or Path(str(_get(plan, "part", "file", default="") or "")).name \
        or str(plan.get("title") or "grasp")
    notes = data["scene"]["notes"] + [data["scene"]["arrow_note"]]
    conv = ('<section id="convergence-section"><h2>convergence</h2>'
            '<div id="convergence" class="plot"></div></section>'
            if data["convergence"]["curves"] else "")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="hertzfix">
<title>hertzfix plan: {_e(name)}</title>
<style>{_asset("html_page.css")}</style>
<script>{_asset("html_errors.js")}</script>
</head>
<body data-status="loading">
<header>{_header(plan, rows)}</header>
<main>
<section id="view-section">
<div id="view" class="plot"></div>
<div class="toolbar"><button id="reset-view" type="button">reset view</button>
<span class="hint">drag to turn, scroll to zoom, click a row or a contact to highlight it</span>
</div>
<ul class="notes">{"".join(f"<li>{_e(n)}</li>" for n in notes)}</ul>
</section>
<aside id="side">
<h2>contacts</h2>
{_table(rows, data["loads"])}
<div id="details"></div>
{_loads_panel(data["loads"])}
</aside>
</main>
{conv}
<script type="application/json" id="hertzfix-data">{_script_json(data)}</script>
<script>{_plotly_js()}</script>
<script>{_asset("html_page.js")}</script>
</body>
</html>
"""


def write_page(path, plan: dict, mesh=None, **kwargs) -> None:
    """Write :func:`build_page` to ``path`` atomically (UTF-8)."""
    write_bytes_atomic(path, build_page(plan, mesh, **kwargs).encode("utf-8"))


def plan_mesh(grasp_file):
    """The part mesh of a plan file, for ``analyze --html``.

    Returns (mesh or None, the plan's ``part`` dict or None, notes list): the mesh when
    ``grasp_file`` is a ``hertzfix.plan/1`` file whose part file is found (as recorded, or next
    to the plan) with the recorded sha256; otherwise None and a note saying why.
    """
    from hertzfix.geometry.part import (
        load_part,  # trimesh (~1 s): only analyze --html of a plan needs it
    )

    try:
        plan = json.loads(Path(grasp_file).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, None, []
    if not isinstance(plan, dict) or plan.get("format") != "hertzfix.plan/1":
        return None, None, ["The grasp file names no part mesh: the contacts are shown alone."]
    part = plan.get("part") if isinstance(plan.get("part"), dict) else {}
    name = str(part.get("file", ""))
    here = Path(grasp_file).resolve().parent
    for cand in dict.fromkeys([Path(name), here / name, here / Path(name).name]):
        try:
            data = cand.read_bytes()
        except OSError:
            continue
        if part.get("sha256") and hashlib.sha256(data).hexdigest() != part["sha256"]:
            return None, part, [f"The part file {cand} changed since the plan was made: the "
                                "contacts are shown alone."]
        try:
            return load_part(cand, units=part.get("units", "mm")).mesh, part, []
        except HertzfixError as exc:
            return None, part, [f"The part could not be loaded ({exc}): the contacts are shown "
                                "alone."]
    return None, part, [f"The plan's part file {name} was not found: the contacts are shown "
                        "alone."]
