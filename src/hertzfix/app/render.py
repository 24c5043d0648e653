"""Pictures of a plan: the part with its contacts and preloads, and planner convergence (PNG).

Headless and free of global state: figures are built with the object-oriented API
(:class:`matplotlib.figure.Figure` on an Agg canvas, never ``pyplot``), matplotlib is imported
inside the functions (it takes ~1 s: a plan without pictures does not pay for it), and every
file is written atomically (rendered to memory first, then
:func:`hertzfix.files.write_bytes_atomic`), so a failed render never leaves a partial PNG behind.

Array convention as everywhere in hertzfix: rows, SI units. ``points`` and ``normals`` are (n, 3)
in metres and unit vectors; normals point INTO the part, so a preload arrow (the force the fixture
tip applies to the part) points along the normal and ends at the contact point.
"""

from __future__ import annotations

import contextlib
import io as _io
import math
import os
import pickle
import threading
import uuid
from typing import Any

import numpy as np

from hertzfix.errors import InvalidInput
from hertzfix.files import folder_at, open_folder, write_bytes_atomic, write_bytes_into
from hertzfix.processes import forget_child, let_streams_go

__all__ = [
    "DISPLAY_UNITS", "PLAN_HALVES", "compose_plan", "display_mesh", "draw_plan_half",
    "part_scene", "plan_scene", "plan_png", "render_convergence", "convergence_png", "render_plan",
    "warm_up", "Painter"]

#: Display unit name -> factor from metres.
DISPLAY_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0, "um": 1e6, "µm": 1e6, "in": 1 / 0.0254}

# Display constants (pictures only; no numerical tolerance lives here).
_ARROW_FRACTION = 0.2  # largest preload arrow as a fraction of the part's bounding-box diagonal
_NORMAL_FRACTION = 0.06  # inward normal line, same reference length
_SHARP_EDGE_DEG = 35.0  # dihedral angle above which an edge is drawn as a feature line
_PART_RGB = np.array([0.72, 0.76, 0.82])  # light steel blue-grey
_PART_ALPHA = 0.32
_AMBIENT = 0.45  # Lambert shading: intensity = ambient + (1 - ambient) |n . light|
_LIGHT = np.array([0.35, -0.55, 0.76])  # world direction towards the light (from front-right-top)
_PLAIN_ARROW = "#1f4e9c"  # arrow colour when no stress ratio is given
#: [issue 29] arrow colours of a fixture's roles (plan_scene's ``roles``): locators blue,
#: clamps orange (the table's rows and the labels carry the role as well)
ROLE_COLORS = {"locator": "#1f4e9c", "clamp": "#e66101"}
_DPI = 110
#: Faces of the display mesh plan.png draws (a larger part is decimated for the picture only):
#: 10k draw the same picture at plan.png's size as 20k did, in ~0.2 s less of each half at
#: 95k faces (measured: the isometric half 0.53 -> 0.32 s, the three views 0.61 -> 0.45 s).
PLAN_FACES = 10_000
#: zlib level 1 instead of PIL's 6: encoding a 1760 x 1056 plan.png took 0.12 s instead of
#: 0.32 s, for a file 8 % larger (measured on a 96k-face part's picture)
_PNG = {"compress_level": 1}


# --------------------------------------------------------------------------- input checks


def _as_rows(value, n, name):
    a = np.asarray(value, dtype=float)
    if n is None:
        ok = a.ndim == 2 and a.shape[1] == 3
    else:
        ok = a.shape == (n, 3)
    if not ok:
        want = "(n, 3)" if n is None else f"({n}, 3)"
        raise InvalidInput(f"render: {name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"render: {name} must be finite")
    return a


def _as_vector(value, n, name):
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise InvalidInput(f"render: {name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InvalidInput(f"render: {name} must be finite and non-negative, got {a.tolist()}")
    return a


def _unit_scale(units):
    if units not in DISPLAY_UNITS:
        raise InvalidInput(f"render: units must be one of {sorted(DISPLAY_UNITS)}, got {units!r}")
    return DISPLAY_UNITS[units]


# --------------------------------------------------------------------------- display mesh


def _cluster(vertices, faces, cell):
    """Vertex-clustering decimation: merge vertices in cubic cells of size ``cell``."""
    keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, inverse, vertices)
    merged /= counts[:, None]
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return merged, f[np.sort(first)]


def _display_mesh(mesh, max_faces):
    """Vertices (v, 3) m and faces (f, 3) int of a mesh with at most ``max_faces`` faces.

    For display only: quadric decimation when trimesh's backend (fast_simplification) is
    installed, otherwise vertex clustering on a grid sized for the target count, and as a last
    resort a random subset of faces.
    """
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) <= max_faces:
        return vertices, faces
    try:
        simple = mesh.simplify_quadric_decimation(face_count=max_faces)
        if 0 < len(simple.faces) <= max_faces:
            return np.asarray(simple.vertices, float), np.asarray(simple.faces, np.int64)
    except Exception:  # noqa: BLE001 - optional backend missing or failing: fall back below
        pass
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # A surface of area A meshed with cells of size h has about A / h^2 vertices, 2 A / h^2 faces.
    cell = math.sqrt(2.0 * area.sum() / max_faces) if area.sum() > 0 else 1.0
    for _ in range(8):
        v, f = _cluster(vertices, faces, cell)
        if 0 < len(f) <= max_faces:
            return v, f
        cell *= 1.25
    rng = np.random.default_rng(0)
    return vertices, faces[np.sort(rng.choice(len(faces), max_faces, replace=False))]


def display_mesh(mesh, max_faces):
    """Vertices (v, 3) m and faces (f, 3) int of ``mesh`` with at most ``max_faces`` faces, for
    display (plan.png and plan.html); the mesh itself when it is small enough."""
    return _display_mesh(mesh, max_faces)


def _shade(tri):
    """Per-face RGB (f, 3) with two-sided Lambert shading from the face normals of (f, 3, 3)."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    light = _LIGHT / np.linalg.norm(_LIGHT)
    intensity = _AMBIENT + (1.0 - _AMBIENT) * np.abs(n @ light)
    return np.clip(_PART_RGB[None, :] * intensity[:, None], 0.0, 1.0)


def _feature_edges(mesh):
    """Segments (e, 2, 3), m, along the sharp edges (dihedral angle above _SHARP_EDGE_DEG
    between the two faces sharing an edge) and open boundaries (edges of one face) of the
    (original) mesh; edges shared by more than two faces are neither (as trimesh's
    face_adjacency). Taken from the full mesh rather than the display mesh, whose decimation
    creates spurious folds.

    numpy alone, on purpose: the painter of ``hertzfix plan`` would otherwise import trimesh
    (~0.6 s of a core) for trimesh's face_adjacency, which this equals.
    """
    try:
        vertices = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        if len(faces) == 0:
            return np.zeros((0, 2, 3))
        tri = vertices[faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)   # degenerate: 0
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        face_of = np.repeat(np.arange(len(faces)), 3)
        # one integer per edge (its two vertices), sorted: the rows of each edge together
        key = edges[:, 0] * (int(edges.max()) + 1) + edges[:, 1]
        order = np.argsort(key, kind="stable")
        key = key[order]
        first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        per = np.diff(np.r_[first, len(key)])             # faces on each edge
        pair = first[per == 2]                            # edges of exactly two faces
        f0, f1 = face_of[order[pair]], face_of[order[pair + 1]]
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", n[f0], n[f1]), -1.0, 1.0))
        sharp = edges[order[pair[angle > math.radians(_SHARP_EDGE_DEG)]]]
        boundary = edges[order[first[per == 1]]]
        edges = np.vstack([sharp.reshape(-1, 2), boundary.reshape(-1, 2)])
    except Exception:  # noqa: BLE001 - degenerate mesh: draw no feature lines
        return np.zeros((0, 2, 3))
    return vertices[edges]


# --------------------------------------------------------------------------- plan picture

# Orthographic views: (title, horizontal axis, vertical axis, viewing direction into the screen).
_VIEWS = (
    ("top (looking down −z)", 0, 1, np.array([0.0, 0.0, -1.0])),
    ("front (looking along +y)", 0, 2, np.array([0.0, 1.0, 0.0])),
    ("side (looking along −x)", 1, 2, np.array([-1.0, 0.0, 0.0])),
)
_AXIS = "xyz"


def _outline(lw):
    """A dark halo under a coloured line, so light colours stay visible on white."""
    from matplotlib import patheffects

    return [patheffects.Stroke(linewidth=lw + 1.0, foreground="0.2"), patheffects.Normal()]


def _badge_style(color, faint=False):
    style = dict(boxstyle="circle,pad=0.25", fc="white", ec=color, lw=1.4,
                 alpha=0.55 if faint else 1.0)
    return dict(ha="center", va="center", fontsize=8, fontweight="bold", bbox=style, zorder=20,
                color="0.45" if faint else "black")


def _draw_iso(ax, tri, rgb, edges, lo, hi, units):
    """The isometric view's part and frame (drawn once per part: :class:`_Background`)."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    rgba = np.column_stack([rgb, np.full(len(rgb), _PART_ALPHA)])
    ax.add_collection3d(Poly3DCollection(tri, facecolors=rgba, edgecolors="none", zorder=1))
    if len(edges):
        ax.add_collection3d(Line3DCollection(edges, colors="0.3", linewidths=0.7, alpha=0.8,
                                             zorder=2))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))
    ax.view_init(elev=28, azim=-55)
    for k, setter in enumerate((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
        setter(f"{_AXIS[k]} ({units})", labelpad=-3 if k == 2 else 2, fontsize=9)
    ax.tick_params(labelsize=7, pad=0)
    ax.set_title("isometric", fontsize=10)


def _iso_contacts(ax, p, tails, normals_end, colors) -> list:
    """The contacts' artists in the isometric view (normals, arrows, badges, points), added to
    ``ax``; returns them."""
    artists: list = []
    for i in range(len(p)):
        artists += ax.plot(*np.stack([p[i], normals_end[i]]).T, color="0.15", lw=1.0,
                           ls=(0, (2, 1.5)), zorder=3)
        d = p[i] - tails[i]
        if np.linalg.norm(d) > 0:
            artists.append(ax.quiver(*tails[i], *d, color=colors[i], lw=2.4,
                                     arrow_length_ratio=0.3, zorder=4))
        artists.append(ax.text(*tails[i], str(i + 1), **_badge_style(colors[i])))
    if len(p):
        artists.append(ax.scatter(*p.T, s=22, c=colors, edgecolors="black", linewidths=0.6,
                                  depthshade=False, zorder=5))
    return artists


def _ortho_scale(fig, axes, views, lo, hi):
    """Common drawing scale (inch per display unit) that fits every orthographic view."""
    w, h = fig.get_size_inches()
    scales = []
    for ax, (_, i, j, _) in zip(axes, views, strict=True):
        box = ax.get_position()
        scales.append(min(box.width * w / (hi[i] - lo[i]), box.height * h / (hi[j] - lo[j])))
    return min(scales)


def _fit_limits(ax, lo, hi, scale):
    """Limits centred on [lo, hi] (2,) that fill the axes box at ``scale`` inch per unit."""
    w, h = ax.figure.get_size_inches()
    box = ax.get_position()
    mid = 0.5 * (lo + hi)
    half = 0.5 * np.array([box.width * w, box.height * h]) / scale
    ax.set_xlim(mid[0] - half[0], mid[0] + half[0])
    ax.set_ylim(mid[1] - half[1], mid[1] + half[1])
    ax.set_aspect("equal", adjustable="box")


def _draw_ortho(ax, view, tri, rgb, edges, lo, hi, units, scale):
    """An orthographic view's part and frame (drawn once per part: :class:`_Background`)."""
    from matplotlib.collections import LineCollection, PolyCollection

    name, h, v, d = view
    depth = tri.mean(axis=1) @ d
    order = np.argsort(-depth)  # painter's algorithm: far faces first
    rgba = np.column_stack([rgb[order], np.full(len(order), _PART_ALPHA)])
    ax.add_collection(PolyCollection(tri[order][:, :, [h, v]], facecolors=rgba, edgecolors="none"))
    if len(edges):
        ax.add_collection(LineCollection(edges[:, :, [h, v]], colors="0.3", linewidths=0.6))
    _fit_limits(ax, lo[[h, v]], hi[[h, v]], scale)
    ax.set_xlabel(f"{_AXIS[h]} ({units})", fontsize=8, labelpad=1)
    ax.set_ylabel(f"{_AXIS[v]} ({units})", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(name, fontsize=10)


def _ortho_contacts(ax, view, p, normals, tails, normals_end, colors) -> list:
    """The contacts' artists in an orthographic view (normals, points, arrows, badges), added
    to ``ax``; returns them."""
    from matplotlib.collections import LineCollection

    _, h, v, d = view
    artists: list = []
    # A contact faces the viewer when its outward normal (-n) points back along -d; contacts on
    # the far side are drawn faint (exact for convex parts, a hint otherwise). Normals and
    # points: one collection per kind (faint or not), not one artist per contact.
    hidden = np.asarray(normals, dtype=float).reshape(-1, 3) @ d < -0.05
    for faint in (False, True):
        sel = np.flatnonzero(hidden == faint)
        if len(sel) == 0:
            continue
        alpha = 0.35 if faint else 1.0
        artists.append(ax.add_collection(LineCollection(
            list(np.stack([p[sel], normals_end[sel]], axis=1)[:, :, [h, v]]), colors="0.15",
            linewidths=0.9, linestyles=[(0, (2, 1.5))], alpha=alpha), autolim=False))
        artists.append(ax.scatter(p[sel, h], p[sel, v], s=18, c=[colors[i] for i in sel],
                                  edgecolors="black", linewidths=0.6, zorder=16 - faint,
                                  alpha=alpha))
    for i in range(len(p)):
        alpha = 0.35 if hidden[i] else 1.0
        a, b = tails[i][[h, v]], p[i][[h, v]]
        full = np.linalg.norm(p[i] - tails[i])
        seen = np.linalg.norm(b - a)
        if full > 0 and seen > 0.05 * full:
            ann = ax.annotate("", xy=b, xytext=a, zorder=15 - hidden[i],
                              arrowprops=dict(arrowstyle="-|>,head_length=0.6,head_width=0.3",
                                              color=colors[i], lw=2.0, shrinkA=0, shrinkB=0,
                                              alpha=alpha))
            if not hidden[i]:
                ann.arrow_patch.set_path_effects(_outline(2.0))
            artists.append(ann)
        if full > 0 and seen > 0.5 * full:
            artists.append(ax.text(*a, str(i + 1), **_badge_style(colors[i], hidden[i])))
        else:
            # The arrow points (nearly) at the viewer: put the number beside the point.
            artists.append(ax.annotate(str(i + 1), xy=b, xytext=(9, 9),
                                       textcoords="offset points",
                                       **_badge_style(colors[i], hidden[i])))
    return artists


def _draw_table(ax, forces, stress_ratio, colors, faces=None):
    """The contact table in ``ax`` (its frame: :func:`_table_frame`): each contact's number in
    its arrow's colour, force, stress ratio (flagged above 1) and face label, and the forces'
    sum; returns the artist drawn (the table, or a "no contacts" text)."""
    from matplotlib.colors import to_rgb

    n = len(forces)
    if n == 0:
        return ax.text(0.5, 0.9, "no contacts", ha="center", transform=ax.transAxes)
    header = ["#", "force (N)"] + ([] if stress_ratio is None else ["stress ratio"])
    header += [] if faces is None else ["face"]             # [issue 13] B-rep face labels
    rows = []
    for i in range(n):
        row = [str(i + 1), f"{forces[i]:.4g}"]
        if stress_ratio is not None:
            flag = "  ▲" if stress_ratio[i] > 1 else ""
            row.append(f"{stress_ratio[i]:.2f}{flag}")
        if faces is not None:
            row.append(str(faces[i]))
        rows.append(row)
    rows.append(["Σ", f"{forces.sum():.4g}"] + ([] if stress_ratio is None else [""])
                + ([] if faces is None else [""]))
    row_h = min(0.05, 0.92 / (n + 2))
    table = ax.table(cellText=rows, colLabels=header, loc="upper center", cellLoc="center",
                     bbox=[0.0, 1.0 - row_h * (n + 2), 1.0, row_h * (n + 2)])
    table.auto_set_font_size(False)
    table.set_fontsize(8 if n <= 20 else 6)
    for (r, c), cell in table.get_celld().items():
        cell.set_linewidth(0.4)
        if r == 0:
            cell.set_text_props(fontweight="bold")
            cell.set_facecolor("0.9")
        elif r <= n and c == 0:
            rgb = np.asarray(to_rgb(colors[r - 1]))
            light = float(rgb @ [0.299, 0.587, 0.114]) > 0.55  # perceived luminance
            cell.set_facecolor(rgb)
            cell.set_text_props(color="black" if light else "white", fontweight="bold")
        if stress_ratio is not None and 1 <= r <= n and c > 0 and stress_ratio[r - 1] > 1:
            cell.set_facecolor("#fde0dc")
    return table


def _table_frame(ax) -> None:
    """The contact table's axes, without the table (drawn once per part: :class:`_Background`)."""
    ax.axis("off")
    ax.set_title("contacts", fontsize=10)


def warm_up() -> None:
    """Import what drawing needs (matplotlib's figure, Agg canvas, collections, colormaps: ~1.4
    s): ``hertzfix plan`` does it while a core is free near the end of a parallel search."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.collections  # noqa: F401
    import matplotlib.figure  # noqa: F401
    from matplotlib import colormaps, patheffects  # noqa: F401


def render_plan(path, mesh, points, normals, forces, *, title="", subtitle="", stress_ratio=None,
                units="mm", max_faces=PLAN_FACES, face_labels=None):
    """Write a PNG of the part with its contacts, inward normals and preload arrows.

    One figure with an isometric 3-D view and the three orthographic views (top, front, side),
    a table listing each contact's number, force and stress ratio, and, when ``stress_ratio`` is
    given, a colour bar for it. The part is a light, translucent, Lambert-shaded surface (feature
    edges drawn as thin lines). Each contact is a dot at the contact point, a dashed line along
    its inward normal, and a preload arrow ending at the point and pointing into the part, whose
    length is proportional to the force (the largest is 20 % of the part's bounding-box diagonal)
    and whose colour is the stress ratio (0..1 on the colour bar, red above 1). The contact's
    number sits in a circle at the arrow's tail.

    Parameters
    ----------
    path : str or path-like
        PNG file to write (atomically: an existing file is replaced only by a complete picture).
    mesh : trimesh.Trimesh
        The part, vertices in m.
    points : (n, 3) float, m
        Contact points on the part's surface.
    normals : (n, 3) float, unit
        Contact normals, pointing into the part.
    forces : (n,) float, N
        Preload of each contact (non-negative).
    title, subtitle : str
        Figure title and a smaller line under it (e.g. ``"lowest natural frequency 1234 Hz"``).
    stress_ratio : (n,) float, dimensionless, optional
        Peak pressure over first yield of the weaker body / SF, per contact (1: at the limit).
    units : str
        Display length unit of the axes, a key of :data:`DISPLAY_UNITS` (default ``"mm"``).
    max_faces : int
        Meshes with more faces are decimated for display (the part itself is not changed).
    face_labels : (n,) str, optional
        A label per contact for the table's "face" column (e.g. ``"12 cylinder"``: the B-rep
        face a STEP part's contact lies on, as ``hertzfix faces`` numbers it).

    Raises
    ------
    InvalidInput
        If an array has the wrong shape or non-finite entries, or ``units`` is unknown.
    OSError
        If the file cannot be written; no partial file is left behind.
    """
    scene = plan_scene(mesh, points, normals, forces, title=title, subtitle=subtitle,
                       stress_ratio=stress_ratio, units=units, max_faces=max_faces,
                       face_labels=face_labels)
    write_bytes_atomic(path, compose_plan([draw_plan_half(scene, h) for h in PLAN_HALVES]))


#: The two halves of plan.png, drawn as two figures (in two processes by ``hertzfix plan
#: --jobs 2``) whose inks do not overlap: "iso" is the isometric view, the colour bar, the
#: titles, the contact table and the caption; "views" the three orthographic views (the halves
#: took ~0.4 and ~0.8 s with the table and caption among the views; composed, the bytes are the
#: same).
PLAN_HALVES = ("iso", "views")
_PLAN_SIZE = (16, 9.6)  # inches


def part_scene(mesh, units="mm", max_faces=PLAN_FACES) -> dict:
    """What plan.png draws of the part alone, in display units: the display mesh's triangles
    "tri" (f, 3, 3), their shading "rgb" (f, 3), the feature edges "edges" (e, 2, 3), with the
    ``units`` and ``max_faces`` they were made for. :func:`plan_scene` computes it, or takes it
    ready (``part=``: ``hertzfix plan`` has it made while the search runs: ~0.2 s at 96k
    faces). Raises InvalidInput for unknown ``units``, ``max_faces`` < 4 or a mesh without
    faces."""
    scale = _unit_scale(units)
    if int(max_faces) < 4:
        raise InvalidInput(f"render: max_faces must be at least 4, got {max_faces}")
    if len(getattr(mesh, "faces", ())) == 0:
        raise InvalidInput("render: mesh has no faces")
    vertices, faces = _display_mesh(mesh, int(max_faces))
    tri = vertices[faces] * scale
    lo, hi, size = _frame(tri)
    return dict(tri=tri, rgb=_shade(tri), edges=_feature_edges(mesh) * scale, units=units,
                max_faces=int(max_faces), lo=lo, hi=hi, size=size, key=uuid.uuid4().hex)


def _frame(tri):
    """The box plan.png frames, (lo (3,), hi (3,)) in display units, and the part's size (its
    bounding-box diagonal, which sets the arrows' lengths): the part's bounding box grown on
    every side by the longest preload arrow (_ARROW_FRACTION of the size: every arrow's tail
    lies within it of the part), then by 4 % of the span each side for the badges. It depends
    on the part alone, so that every plan of a part is framed alike and the part is drawn once
    (:class:`_Background`)."""
    pts = tri.reshape(-1, 3)
    part_lo, part_hi = pts.min(axis=0), pts.max(axis=0)
    size = float(np.linalg.norm(part_hi - part_lo)) or 1.0
    reach = _ARROW_FRACTION * size
    lo, hi = part_lo - reach, part_hi + reach
    span = np.maximum(hi - lo, 0.02 * size)  # a flat part still gets a visible thickness
    mid = 0.5 * (lo + hi)
    return mid - 0.54 * span, mid + 0.54 * span, size


def plan_scene(mesh, points, normals, forces, *, title="", subtitle="", stress_ratio=None,
               units="mm", max_faces=PLAN_FACES, face_labels=None, part=None,
               roles=None) -> dict:
    """Check :func:`render_plan`'s inputs (same parameters and errors) and compute what both
    halves of the picture draw: the display mesh and its shading, the feature edges (these three
    from ``part``, :func:`part_scene` of this ``mesh``, ``units`` and ``max_faces``, when it is
    given; ``mesh`` may then be None), the arrows and the common limits, in display units.
    ``roles`` (n,) "locator" | "clamp", optional: the arrows in :data:`ROLE_COLORS` (a
    fixture's locators and clamps apart) instead of the stress colours.
    Returns a dict for :func:`draw_plan_half`."""
    from matplotlib.colors import Colormap, Normalize

    scale = _unit_scale(units)
    points = _as_rows(points, None, "points")
    n = len(points)
    normals = _as_rows(normals, n, "normals")
    nn = np.linalg.norm(normals, axis=1)
    if np.any(nn == 0):
        rows = np.flatnonzero(nn == 0).tolist()
        raise InvalidInput(f"render: normals must be non-zero, got zero rows {rows}")
    normals = normals / nn[:, None]
    forces = _as_vector(forces, n, "forces")
    if stress_ratio is not None:
        stress_ratio = _as_vector(stress_ratio, n, "stress_ratio")
    if part is None:
        part = part_scene(mesh, units, max_faces)
    elif (part["units"], part["max_faces"]) != (units, int(max_faces)):
        raise InvalidInput(f"render: part was made for units {part['units']!r} and max_faces "
                           f"{part['max_faces']}, not {units!r} and {max_faces}")
    p = points * scale
    size, lo, hi = part["size"], part["lo"], part["hi"]
    fmax = forces.max() if n and forces.max() > 0 else 1.0
    lengths = _ARROW_FRACTION * size * forces / fmax
    tails = p - lengths[:, None] * normals
    normals_end = p + _NORMAL_FRACTION * size * normals

    cmap: Colormap | None = None
    norm: Normalize | None = None
    colors: list = [_PLAIN_ARROW] * n
    if stress_ratio is not None:
        cmap, norm = _stress_colours()
        colors = [cmap(norm(s)) for s in stress_ratio]
    if roles is not None:      # [issue 29] a fixture: locators and clamps in their own colours
        if len(roles) != n:
            raise InvalidInput(f"render: roles must have {n} entries, got {len(roles)}")
        colors = [ROLE_COLORS.get(str(r), _PLAIN_ARROW) for r in roles]
        cmap = norm = None       # no stress colour bar: the table keeps the stress ratios
    return dict(part=part, p=p, normals=normals, tails=tails,
                normals_end=normals_end, colors=colors, lo=lo, hi=hi, units=units,
                forces=forces, stress_ratio=stress_ratio, cmap=cmap, norm=norm,
                face_labels=face_labels, title=title, subtitle=subtitle)


def draw_plan_half(scene, half) -> np.ndarray:
    """Draw one of :data:`PLAN_HALVES` of the plan picture of ``scene`` (:func:`plan_scene`) on
    a white figure; returns its pixels, (H, W, 4) uint8 RGBA (the same H, W for both halves).

    The half's part, frame, axes and colour bar are drawn once per part and half
    (:class:`_Background`, kept for the last few parts); each plan draws its contacts, table
    and titles on a copy of those pixels. The pixels are the same whether the background was
    drawn now or for an earlier plan."""
    if half not in PLAN_HALVES:
        raise InvalidInput(f"render: half must be one of {PLAN_HALVES}, got {half!r}")
    bar = None
    if half == "iso" and scene["cmap"] is not None:
        bar = "max" if np.any(scene["stress_ratio"] > 1) else "neither"
    with _BACKGROUNDS_LOCK:
        return background(scene["part"], half, bar).draw(scene)


def background(part, half, bar=None) -> _Background:
    """The :class:`_Background` of ``part`` (:func:`part_scene`) for ``half``, drawn now or
    kept from an earlier call (the last _BACKGROUNDS_KEPT are kept). ``bar``: the isometric
    half's colour bar of stress ratios, None (no bar), "neither" or "max" (an arrow for
    ratios above 1). The painter of ``hertzfix plan`` draws them as soon as it has the part,
    while the search runs."""
    key = (part["key"], half, bar)
    with _BACKGROUNDS_LOCK:
        drawn = _BACKGROUNDS.pop(key, None)
        if drawn is None:
            drawn = _Background(part, half, bar)
        _BACKGROUNDS[key] = drawn                      # the most recent last
        while len(_BACKGROUNDS) > _BACKGROUNDS_KEPT:
            _BACKGROUNDS.pop(next(iter(_BACKGROUNDS)))
        return drawn


#: Backgrounds kept (two halves of two parts, with or without a colour bar).
_BACKGROUNDS_KEPT = 6
_BACKGROUNDS: dict = {}
_BACKGROUNDS_LOCK = threading.RLock()


def _stress_colours():
    """The stress ratios' colour map and its norm (0..1): viridis without its palest yellow
    (unreadable on white), red above 1 — the arrows' colours and the colour bar's."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap, Normalize

    cmap = ListedColormap(colormaps["viridis"](np.linspace(0.0, 0.9, 256)))
    return cmap.with_extremes(over="#e31a1c"), Normalize(0.0, 1.0)


class _Background:
    """One half of plan.png for a part without its contacts: the figure (Agg canvas) with the
    part, the axes, their ticks, labels and titles and (isometric half) the colour bar, drawn
    once, and its pixels. :meth:`draw` draws a plan's contacts (and, isometric half, its table,
    titles and caption) on those pixels and removes them again, so that the figure serves the
    next plan of the same part."""

    def __init__(self, part, half, bar=None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.half = half
        fig = self.fig = Figure(figsize=_PLAN_SIZE, dpi=_DPI)
        self.canvas = FigureCanvasAgg(fig)
        # Left: the isometric view. Right, in third-angle projection: top over front, side to
        # the right of front; the contact table in the free corner.
        self.grid = fig.add_gridspec(2, 3, width_ratios=[1.55, 1.0, 1.0], left=0.02, right=0.98,
                                     bottom=0.1, top=0.87, wspace=0.22, hspace=0.25)
        tri, rgb, edges, lo, hi = part["tri"], part["rgb"], part["edges"], part["lo"], part["hi"]
        if half == "iso":
            # Fixed draw order: the translucent part first, contacts always on top of it.
            ax3 = fig.add_subplot(self.grid[:, 0], projection="3d", computed_zorder=False)
            _draw_iso(ax3, tri, rgb, edges, lo, hi, part["units"])
            self.table = fig.add_subplot(self.grid[0, 2])
            _table_frame(self.table)
            self.axes = [ax3, self.table]
            if bar is not None:
                from matplotlib.cm import ScalarMappable

                cmap, norm = _stress_colours()
                mappable = ScalarMappable(norm=norm, cmap=cmap)
                cax = fig.add_axes((0.06, 0.05, 0.3, 0.016))
                colorbar = fig.colorbar(mappable, cax=cax, orientation="horizontal", extend=bar)
                colorbar.set_label("stress ratio p_max / (first yield / SF) (red: above the "
                                   "limit)", fontsize=8)
                colorbar.ax.tick_params(labelsize=7)
        else:
            # One scale for the three orthographic views, so that they line up like a drawing.
            self.axes = [fig.add_subplot(slot) for slot in
                         (self.grid[0, 1], self.grid[1, 1], self.grid[1, 2])]
            ortho = _ortho_scale(fig, self.axes, _VIEWS, lo, hi)
            for ax, view in zip(self.axes, _VIEWS, strict=True):
                _draw_ortho(ax, view, tri, rgb, edges, lo, hi, part["units"], ortho)
        self.canvas.draw()
        self.saved = self.canvas.copy_from_bbox(fig.bbox)

    def draw(self, scene) -> np.ndarray:
        """The half's pixels (H, W, 4) uint8 with ``scene``'s contacts (:func:`plan_scene`)."""
        s, fig = scene, self.fig
        added: list = []               # (artist, the axes it is drawn in or None: the figure)
        if self.half == "iso":
            ax3 = self.axes[0]
            added += [(a, ax3) for a in _iso_contacts(ax3, s["p"], s["tails"],
                                                      s["normals_end"], s["colors"])]
            if s["title"]:
                added.append((fig.text(0.5, 0.975, s["title"], ha="center", va="top",
                                       fontsize=15, fontweight="bold"), None))
            if s["subtitle"]:
                added.append((fig.text(0.5, 0.925, s["subtitle"], ha="center", va="center",
                                       fontsize=11, color="0.25"), None))
            # the contact table and the caption go with this half: the three views take longer
            forces = s["forces"]
            added.append((_draw_table(self.table, forces, s["stress_ratio"], s["colors"],
                                      s["face_labels"]), self.table))
            caption = (f"arrows: preload on the part, length ∝ force (longest = "
                       f"{forces.max():.4g} N)" if len(forces) else "no contacts")
            caption += "   ·   dashed: inward normal   ·   numbers at the arrow tails"
            added.append((fig.text(0.98, 0.02, caption, ha="right", va="bottom", fontsize=8,
                                   color="0.3"), None))
        else:
            for ax, view in zip(self.axes, _VIEWS, strict=True):
                added += [(a, ax) for a in _ortho_contacts(ax, view, s["p"], s["normals"],
                                                           s["tails"], s["normals_end"],
                                                           s["colors"])]
        try:
            self.canvas.restore_region(self.saved)
            renderer = self.canvas.get_renderer()
            # each axes' artists in their z-order (stable: as added, as a full draw has them)
            for ax in [*self.axes, None]:
                mine = sorted((a for a, where in added if where is ax), key=lambda a: a.zorder)
                for a in mine:
                    if hasattr(a, "do_3d_projection"):
                        a.do_3d_projection()
                    a.draw(renderer)
            return np.array(self.canvas.buffer_rgba(), dtype=np.uint8)
        finally:
            for a, _ in added:
                a.remove()


def compose_plan(halves) -> bytes:
    """The plan picture's PNG bytes from its halves' pixels ((H, W, 4) uint8 each, on white):
    the darker of the halves at each pixel, which is each half's own ink where the other is
    blank (their inks do not overlap), RGB, zlib level 1."""
    from PIL import Image

    rgb = np.array(halves[0][..., :3])
    for h in halves[1:]:
        np.minimum(rgb, h[..., :3], out=rgb)
    buf = _io.BytesIO()
    Image.fromarray(rgb).save(buf, format="png", **_PNG)
    return buf.getvalue()


# --------------------------------------------------------------------------- convergence


def render_convergence(path, traces, *, title="", ylabel="lowest natural frequency (Hz)"):
    """Write a PNG step plot of the best quality so far against wall time, one line per trace:
    :func:`convergence_png`'s bytes, written atomically to ``path`` (str or path-like)."""
    write_bytes_atomic(path, convergence_png(traces, title=title, ylabel=ylabel))


def convergence_png(traces, *, title="", ylabel="lowest natural frequency (Hz)") -> bytes:
    """The PNG bytes of a step plot of the best quality so far against wall time, one line per
    trace.

    Parameters
    ----------
    traces : dict of str -> ((k,) float, (k,) float)
        Planner or restart name -> (wall times in s since its start, best quality so far, in the
        unit named by ``ylabel``). ``k`` may differ between traces; times must be non-decreasing.
    title : str
        Figure title.
    ylabel : str
        Label of the quality axis.

    Notes
    -----
    The time axis is logarithmic when the positive times span more than two decades. Each trace
    ends with a marker at its final best value.

    Raises
    ------
    InvalidInput
        If a trace's arrays have different lengths, are not 1-D or hold non-finite values.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not isinstance(traces, dict):
        raise InvalidInput("render: traces must be a dict name -> (times, values), got "
                           f"{type(traces).__name__}")
    clean = {}
    for name, trace in traces.items():
        try:
            t, q = trace
        except (TypeError, ValueError):
            raise InvalidInput(f"render: trace {name!r} must be a pair (times, values)") from None
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        if t.ndim != 1 or t.shape != q.shape:
            raise InvalidInput(f"render: trace {name!r}: times and values must be 1-D of equal "
                               f"length, got {t.shape} and {q.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise InvalidInput(f"render: trace {name!r} holds non-finite values")
        clean[str(name)] = (t, q)

    fig = Figure(figsize=(9, 5.5), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    positive = np.concatenate([t[t > 0] for t, _ in clean.values()] or [np.zeros(0)])
    log_x = positive.size > 0 and positive.max() / positive.min() > 100.0
    for i, (name, (t, q)) in enumerate(clean.items()):
        if t.size == 0:
            continue
        if log_x:
            keep = t > 0
            t, q = t[keep], q[keep]
            if t.size == 0:
                continue
        color = f"C{i % 10}"
        ax.step(t, q, where="post", color=color, lw=1.8, label=f"{name}  (best {q[-1]:.4g})")
        ax.plot(t[-1], q[-1], "o", color=color, ms=5)
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel("wall time (s)" + (", log scale" if log_x else ""))
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", lw=0.4, alpha=0.5)
    if clean:
        ax.legend(fontsize=9, loc="lower right", frameon=True)
    ax.set_title(title or "best so far", fontsize=12)
    # fixed margins (room for 6-digit tick labels and the axis labels): tight_layout drew the
    # figure once more only to measure them, ~half of this picture's time
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.1, top=0.93)

    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, pil_kwargs=_PNG)
    return buf.getvalue()


# --------------------------------------------------------------------------- the painter


def plan_png(inputs, part=None, forked=True) -> bytes:
    """plan.png's bytes from :func:`plan_scene`'s arguments ``inputs`` (a dict; its "mesh" may
    be left out when ``part``, :func:`part_scene` of that mesh, is given): the orthographic half
    in a forked child process when ``forked`` and forking is available (the same bytes), the
    isometric half here."""
    from hertzfix.processes import ForkedCall, fork_available

    scene = plan_scene(**{"mesh": None, **inputs}, part=part)
    iso, views = PLAN_HALVES
    child = ForkedCall(lambda: draw_plan_half(scene, views), name="hertzfix-plan.png") \
        if forked and fork_available() else None
    try:
        pixels = {iso: draw_plan_half(scene, iso)}
        got = None if child is None else child.result()
        pixels[views] = got if got is not None else draw_plan_half(scene, views)
    finally:
        if child is not None:
            child.close()
    return compose_plan([pixels[h] for h in PLAN_HALVES])


class Painter:
    """A process that draws a plan's pictures, forked by ``hertzfix plan`` (with two cores or
    more) at the command's start, before the planners are imported: it imports matplotlib
    (~0.5–0.7 s; trimesh only for a part it must decimate, :func:`_plain_mesh`) while this
    process imports the planners, on the core that is idle then, so that neither the
    preparation nor the search waits for them.

    :meth:`early_part` gives the process that loads the part a way to hand it the mesh (the
    painter makes :func:`part_scene`, ~0.2 s at 96k faces, and draws the part's backgrounds,
    :class:`_Background`, at BACKGROUND_NICE, while the problem is built and searched);
    :meth:`part` hands it the mesh from here (the same mesh again is not drawn twice);
    :meth:`ahead` a plan.png (or :meth:`ahead_curves` a
    convergence.png) to draw for the best set so far, kept by its key; :meth:`draw` the plan's
    pictures into a folder, reusing what was drawn ahead under the same key, with the
    orthographic half of plan.png and convergence.png in two forked children of its own (the
    bytes a serial run draws); :meth:`wait` the names it wrote. What it fails to write (an error,
    or the process gone) the caller draws itself, raising as a serial run would. Requests are
    served in order: one drawn ahead delays the plan's own."""

    def __init__(self, large: bool = False) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=True)
        # a second way in, for the part's mesh from the process that loads it (early_part)
        early, writer = ctx.Pipe(duplex=False)
        self._early: Any = writer
        self._process = ctx.Process(target=_paint_loop,
                                    args=(child, self._conn, large, early, writer),
                                    name="hertzfix-painter")
        self._process.start()
        child.close()
        early.close()
        self.alive = True
        self._detached = False
        self._mesh = None               # the mesh last handed to the painter (by identity)
        self._asked: set = set()        # keys drawn ahead (asked for)
        self._waiting = False

    @classmethod
    def start(cls, large: bool = False) -> Painter | None:
        """A new painter, or None where no child process can be forked. ``large``: the part
        will likely need decimating for display (a mesh file over LARGE_PART_BYTES): the
        painter imports trimesh at its start too, in the time its core is free, rather than
        once the part arrives (~0.6 s then, while the search runs) — when trimesh's quadric
        decimation can run (:func:`_quadric_available`; else the vertex clustering needs
        numpy only)."""
        from hertzfix.processes import fork_available

        return cls(large) if fork_available() else None

    def early_part(self) -> _PartSender | None:
        """A callable that hands the painter a loaded :class:`hertzfix.geometry.part.Part`'s
        mesh from another process (the child that prepares the part, forked after this
        call: it loads the mesh in its first ~0.05–0.5 s, and the painter draws the part's
        pictures while the problem is built, instead of once the search has begun). Close it in
        this process once that child is forked. None if asked before (once only)."""
        early, self._early = self._early, None
        return None if early is None else _PartSender(early)

    def _send(self, message) -> bool:
        if not self.alive:
            return False
        try:
            self._conn.send(message)
            return True
        except (OSError, ValueError):
            self.alive = False
            return False

    def part(self, mesh, units="mm", max_faces=PLAN_FACES) -> None:
        """Hand it the part's mesh (vertices (v, 3) m, faces (f, 3)): it makes
        :func:`part_scene` for the pictures to come."""
        if self._send(_part_message(mesh, units, max_faces)):
            self._mesh = mesh

    def _strip(self, inputs) -> dict:
        """``inputs`` without the mesh, which goes first if the painter does not have it."""
        mesh = inputs.get("mesh")
        if mesh is not None and mesh is not self._mesh:
            self.part(mesh, inputs.get("units", "mm"), inputs.get("max_faces", PLAN_FACES))
        return {k: v for k, v in inputs.items() if k != "mesh"}

    def ahead(self, key: str, inputs: dict) -> bool:
        """Draw plan.png of :func:`plan_scene`'s ``inputs`` under ``key`` (picture_key) for a
        later :meth:`draw`; False if it was asked already (or the painter is gone)."""
        if key in self._asked:
            return False
        self._asked.add(key)
        return self._send(("ahead", key, self._strip(inputs)))

    def ahead_curves(self, key: str, inputs: dict) -> bool:
        """Draw convergence.png of :func:`convergence_png`'s ``inputs`` (traces, title, ylabel)
        under ``key`` for a later :meth:`draw`; False if asked already."""
        if key in self._asked:
            return False
        self._asked.add(key)
        return self._send(("ahead_curves", key, inputs))

    def draw(self, folder, plan=None, curves=None, moved_to=None) -> bool:
        """Write plan.png (``plan``: (key, plan_scene's inputs)) and convergence.png
        (``curves``: (key, convergence_png's inputs)) into ``folder``; :meth:`wait` tells which
        it wrote. ``moved_to``: where the caller may move ``folder`` before the painter writes
        (the plan's folder once it is in place; the painter writes into the folder itself,
        wherever it is then, and into no other folder found there). False if the painter is
        gone (nothing was asked)."""
        if plan is not None:
            plan = (plan[0], self._strip(plan[1]))
        self._waiting = self._send(("draw", folder_at(folder, moved_to), plan, curves))
        return self._waiting

    def wait(self, timeout: float | None = None) -> set | None:
        """The names :meth:`draw` wrote ({"plan.png", "convergence.png"} or fewer: those it
        could not draw, or all if the painter is gone); None if they have not come within
        ``timeout`` s (the painter is still drawing: wait again, or :meth:`detach`)."""
        if not self._waiting:
            return set()
        try:
            if timeout is not None and not self._conn.poll(max(0.0, timeout)):
                return None
            self._waiting = False
            return set(self._conn.recv())
        except (OSError, EOFError, ValueError):
            self._waiting = False
            self.alive = False
            return set()

    def detach(self) -> int:
        """Leave the painter to finish the pictures it is drawing (:meth:`draw`, not waited
        for) after this process has ended: this process's ends of its pipes are closed (it then
        ends by itself, once they are written) and the exit does not wait for it
        (hertzfix.processes.forget_child). Its output streams were let go at its start
        (hertzfix.processes.let_streams_go), so a caller reading this process's output to its
        end does not wait for it either. Returns its process id."""
        self._waiting = False
        self._let_go()
        forget_child(self._process)
        self._detached = True
        return int(self._process.pid or 0)

    def _let_go(self) -> None:
        """This process's ends of the painter's pipes, closed (it ends by itself then)."""
        self.alive = False
        self._conn.close()
        if self._early is not None:
            self._early.close()
            self._early = None

    def close(self, now: bool = False) -> None:
        """End the painter: asked to, and terminated if it has not ended within 5 s, or at once
        when ``now`` (the command failed or was interrupted: a picture drawn ahead may still be
        in progress)."""
        if self._detached:
            return
        self._send(("quit",))
        self._let_go()
        self._process.join(timeout=0.0 if now else 5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()


def _part_message(mesh, units="mm", max_faces=PLAN_FACES) -> tuple:
    """The painter's "part" message of a mesh: ("part", vertices (v, 3) m, faces (f, 3), units,
    max_faces), as :meth:`Painter.part` and :meth:`Painter.early_part`'s sender send it."""
    return ("part", np.asarray(mesh.vertices, float), np.asarray(mesh.faces), units,
            int(max_faces))


class _PartSender:
    """:meth:`Painter.early_part`'s callable: ``sender(part)`` sends the part's mesh to the
    painter from a thread (the caller goes on at once, whether or not the painter is reading
    yet), once; :meth:`close` closes this process's end."""

    def __init__(self, conn) -> None:
        self._conn: Any = conn
        self.thread: threading.Thread | None = None      # the one sending, once called

    def __call__(self, part) -> None:
        conn, self._conn = self._conn, None
        if conn is None:
            return
        message = _part_message(part.mesh)

        def send():
            try:
                conn.send(message)
            except (OSError, ValueError):       # the painter is gone: nothing to hand it
                pass
            finally:
                conn.close()

        self.thread = threading.Thread(target=send, name="hertzfix-part-to-painter",
                                       daemon=True)
        self.thread.start()

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


#: A mesh file larger than this (bytes) likely has more faces than plan.png draws (binary STL:
#: 50 bytes a face, PLAN_FACES), so its picture needs trimesh's decimation (Painter.start).
LARGE_PART_BYTES = 500_000


def _paint_loop(conn, parent_end, large=False, early=None, early_writer=None) -> None:
    """The painter's process (:class:`Painter`): import what drawing needs, then serve the
    requests until "quit" or the end of the pipe. An error in a request is its answer (the
    caller draws that picture itself), never the painter's end. Ctrl-C is the command's to
    handle (it ends the painter): ignored here, so that no traceback is printed. ``early``: the
    read end of :meth:`Painter.early_part`'s pipe (one "part" message, read first when both
    have one; an error there only closes it); ``early_writer`` its other end, closed here."""
    import signal
    from multiprocessing.connection import wait

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent_end.close()
    if early_writer is not None:
        early_writer.close()
    try:
        warm_up()
        import PIL.Image  # noqa: F401
        if large and _quadric_available():
            import trimesh  # noqa: F401
    except Exception:       # noqa: BLE001 - the caller draws everything itself
        return
    let_streams_go()
    part = None
    made_from = None                  # the "part" message part was made from
    drawn: dict[str, bytes] = {}      # key -> PNG bytes drawn ahead
    while True:
        if early is not None and early in wait([conn, early]):
            try:
                message = early.recv()
            except (EOFError, OSError, ValueError, pickle.UnpicklingError):
                message = None
            if message is None or message[0] != "part":
                early.close()
                early = None
                continue
        else:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                return
        kind = message[0]
        if kind == "quit":
            return
        try:
            if kind == "part" and not _same_part(message, made_from):
                _, vertices, faces, units, max_faces = message
                part = made_from = None
                part = part_scene(_plain_mesh(vertices, faces, max_faces), units, max_faces)
                made_from = message
                # the part's own ink, once, while the part is prepared and searched: a plan's
                # picture then draws only its contacts (a plan of the command has stress
                # ratios, <= 1); in the cores' spare time (BACKGROUND_NICE)
                with _niced(BACKGROUND_NICE):
                    background(part, "iso", "neither")
                    background(part, "views")
            elif kind == "ahead":           # for the best set so far: maybe not the plan's
                _, key, inputs = message
                with _niced(BACKGROUND_NICE):
                    drawn[key] = plan_png(inputs, part)
            elif kind == "ahead_curves":
                _, key, inputs = message
                with _niced(BACKGROUND_NICE):
                    drawn[key] = convergence_png(**inputs)
        except Exception:   # noqa: BLE001 - drawn again when the plan's picture is asked
            pass
        if kind == "draw":
            wrote = _paint_files(message[1], message[2], message[3], part, drawn)
            try:
                conn.send(wrote)
            except (OSError, ValueError):   # the caller has gone (Painter.detach): done
                return


#: The niceness the painter adds while it draws ahead — a part's backgrounds
#: (render._Background), a picture of the best set so far: that work is for later (or for
#: nothing, if a better set comes), and the part's preparation and the search run beside it on
#: the same cores. Measured (8 alternating pairs, l_bracket, --time-limit 3, cold): the preparation
#: 0.54 -> 0.40 s and the search 0.94 -> 1.10 s (medians), at 95k faces no change.
BACKGROUND_NICE = 19


@contextlib.contextmanager
def _niced(increment: int):
    """A block run with this process's niceness raised by ``increment``, restored after it
    where the system lets a process lower its niceness again (root, or RLIMIT_NICE; else it
    stays raised: the pictures are then drawn at the lower priority)."""
    try:
        before = os.getpriority(os.PRIO_PROCESS, 0)
        os.setpriority(os.PRIO_PROCESS, 0, min(before + increment, 19))
    except (OSError, AttributeError):      # no priorities here: run as it is
        yield
        return
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, before)


def _same_part(message, made_from) -> bool:
    """Whether the painter's "part" ``message`` is the one its part was ``made_from`` (the
    command hands it the mesh again that the preparing child sent: not drawn twice)."""
    if made_from is None:
        return False
    return (message[3:] == made_from[3:] and np.array_equal(message[1], made_from[1])
            and np.array_equal(message[2], made_from[2]))


def _quadric_available() -> bool:
    """Whether trimesh's quadric decimation can run here (its backend, fast_simplification, is
    an optional package): else :func:`_display_mesh` clusters vertices, with numpy alone."""
    import importlib.util

    return importlib.util.find_spec("fast_simplification") is not None


def _plain_mesh(vertices, faces, max_faces):
    """A mesh for :func:`part_scene` from its arrays: trimesh's (imported here, ~0.6 s of a
    core) only when it has more than ``max_faces`` faces and trimesh's quadric decimation can
    run (:func:`_quadric_available`); else the arrays alone (the vertex clustering and the
    feature edges need numpy only)."""
    if len(faces) > max_faces and _quadric_available():
        import trimesh

        return trimesh.Trimesh(vertices, faces, process=False, validate=False)
    from types import SimpleNamespace

    return SimpleNamespace(vertices=vertices, faces=faces)


def _paint_files(folder, plan, curves, part, drawn) -> list[str]:
    """The painter's answer to "draw": plan.png and convergence.png written into the folder
    ``folder`` names (:meth:`Painter.draw`'s (path, moved_to, identity): :func:`open_folder`;
    those drawn ahead under their key taken as they are; convergence.png in a forked child
    while plan.png is drawn here); the names it wrote."""
    from hertzfix.processes import ForkedCall, fork_available

    wrote: list[str] = []
    child = None
    fd = open_folder(*folder)
    if fd is None:
        return wrote

    def convergence():
        png = drawn.get(curves[0])
        if png is None:
            png = convergence_png(**curves[1])
        write_bytes_into(fd, "convergence.png", png)
        return True

    try:
        if curves is not None and curves[0] not in drawn and fork_available():
            child = ForkedCall(convergence, name="hertzfix-convergence.png")
        if plan is not None:
            try:
                png = drawn.get(plan[0])
                write_bytes_into(fd, "plan.png", png if png is not None
                                 else plan_png(plan[1], part))
                wrote.append("plan.png")
            except Exception:   # noqa: BLE001 - the caller draws it, raising as serially
                pass
        if curves is not None:
            try:
                if (child.result() if child is not None else None) or convergence():
                    wrote.append("convergence.png")
            except Exception:   # noqa: BLE001
                pass
    finally:
        if child is not None:
            child.close()
        os.close(fd)
    return wrote
