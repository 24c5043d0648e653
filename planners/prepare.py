"""Preparing a part for planning: load it and build its problem (``prepare_part``), in this
process or in a child process that sends it back with its warnings and Hertz table
(``prepare_recorded``, ``prepare_early``), and the prepared-part cache's key of a mesh file.

[issue 31] Light on purpose (the planners' problem and the geometry, not the finish, the
verification, the file formats or cvxpy): ``hertzfix plan`` imports it, forks the child that
prepares the part, and imports the rest of the planners while that child works.
"""

from __future__ import annotations

import hashlib
import time
import warnings
from pathlib import Path

import numpy as np

from hertzfix.contact.table import table_state
from hertzfix.geometry.part import Part, load_part

from .cache import part_key
from .parallel import searches_in_parallel
from .problem import PlanSettings, build_problem

__all__ = ["prepare_part", "prepare_recorded", "prepared_key", "prepare_early", "store_early"]


def prepare_part(part, settings: PlanSettings, units: str = "mm", max_faces: int = 5_000_000,
                 largest_body: bool = False, progress=None, loaded=None):
    """Load the part (a path to STL/OBJ/PLY/STEP, or a loaded :class:`Part`) and build its
    planning problem, as plan_part does first: (part, problem, load s, candidates s). Raises
    InvalidPart for a part that cannot be loaded or planned on (a solid of revolution).
    ``loaded``: called with the :class:`Part` once it is loaded, before its problem is built
    (``hertzfix plan``'s child hands the mesh to the pictures' painter then)."""
    def say(stage, frac):
        if progress:
            progress(stage, frac)

    t = time.perf_counter()
    say("loading part", 0.0)
    if not isinstance(part, Part):
        from hertzfix.geometry.step import is_step, load_step

        if is_step(part):             # [issue 13] STEP: exact B-rep geometry, the file's unit
            part = load_step(part)
        else:
            part = load_part(part, units=units, max_faces=max_faces, largest_body=largest_body)
    t_load = time.perf_counter() - t
    if loaded is not None:
        loaded(part)
    _refuse_solid_of_revolution(part)
    say("candidates", 0.05)
    t = time.perf_counter()
    problem = build_problem(part, settings, progress=lambda msg: say(msg, 0.1))
    return part, problem, t_load, time.perf_counter() - t


def prepare_recorded(part, settings: PlanSettings, units="mm", max_faces=5_000_000,
                     largest_body=False, progress=None, loaded=None):
    """:func:`prepare_part`'s (part, problem, load s, candidates s), the warnings it raised
    ((message, category, filename, lineno) each: a child process's are issued again by its
    parent) and the Hertz table it built (hertz.table.table_state): what a child process
    preparing the part sends back, and what the cache stores."""
    with warnings.catch_warnings(record=True) as caught:
        out = prepare_part(part, settings, units=units, max_faces=max_faces,
                           largest_body=largest_body, progress=progress, loaded=loaded)
    _lighten(out[0])
    return (out, [(str(w.message), w.category, w.filename, w.lineno) for w in caught],
            table_state())


#: trimesh cache entries a prepared part keeps when it is sent or stored (the rest are
#: recomputed on first use, in ~0.01–0.04 s each at 95k faces)
KEPT_MESH_CACHE = ("face_normals",)


def _lighten(part) -> None:
    """Drop the mesh's derived arrays that trimesh cached while the part was prepared
    (triangles, edges, face adjacency, ...: 40 of the 59 MB a 95k-face part pickled to, and
    ~0.1 s of pickling, sending and unpickling it), keeping KEPT_MESH_CACHE."""
    cache = getattr(getattr(part, "mesh", None), "_cache", None)
    store = getattr(cache, "cache", None)
    if not isinstance(store, dict):
        return
    keep = {k: v for k, v in store.items() if k in KEPT_MESH_CACHE}
    cache.clear()
    store.update(keep)


def prepared_key(path, settings: PlanSettings, units="mm", max_faces=5_000_000,
                 largest_body=False) -> str:
    """The prepared-part cache's key of the mesh file ``path`` with these settings
    (planners.cache.part_key of the file's sha256)."""
    return part_key(hashlib.sha256(Path(path).read_bytes()).hexdigest(), settings, units,
                    max_faces, largest_body)


def prepare_early(make, state=None, loaded=None):
    """[issue 31] The preparation of a mesh file in a child process the caller forked as soon
    as it had imported this module (``hertzfix plan``: the child prepares the part while the
    caller imports the rest of the planners and warms cvxpy up, instead of after). ``make()``
    gives (path, PlanSettings, units, max_faces, largest_body, cache or None). Returns (the
    cache key, :func:`prepare_recorded`'s tuple, or None when the cache holds the entry
    already: the caller reads it), or ("", None) for a part the caller prepares itself;
    :func:`plan_part` takes it (``early=``) when the key is its own. ``state`` (a dict, if
    given) receives the "cache" to store the result in: :func:`store_early` does it in the
    child, with the bytes it sent (the caller does not pickle the entry again). ``loaded``:
    :func:`prepare_part`'s, when the part is prepared here."""
    path, settings, units, max_faces, largest_body, cache = make()
    if not (_mesh_file(path) and searches_in_parallel(settings)):
        return ("", None)
    key = prepared_key(path, settings, units, max_faces, largest_body)
    if cache is not None and cache.has(key):
        return (key, None)
    if state is not None:
        state["cache"] = cache
        state["key"] = key
    return (key, prepare_recorded(path, settings, units, max_faces, largest_body,
                                  loaded=loaded))


def store_early(state, data: bytes) -> None:
    """In :func:`prepare_early`'s child, once its result is sent: store those bytes (pickle of
    (key, prepared): a cache entry as PartCache.put writes it) in the cache ``state`` names."""
    cache = state.get("cache")
    if cache is not None:
        cache.put_pickled(state["key"], data)


def _mesh_file(path) -> bool:
    """Whether ``path`` names an existing mesh file (not a STEP file, whose loaded B-rep does not
    pickle): one that a child process may load and prepare."""
    from hertzfix.geometry.step import is_step

    try:
        return Path(path).is_file() and not is_step(path)
    except (TypeError, OSError):
        return False


def _refuse_solid_of_revolution(part) -> None:
    """[issue 13] An exact B-rep that is a solid of revolution cannot be held by frictionless
    contacts (each pushes through the axis: turning about it is a zero mode); refuse up front."""
    axis = getattr(getattr(part, "geometry", None), "revolution_axis", lambda: None)()
    if axis is not None:
        from hertzfix.errors import PlanningError

        raise PlanningError(
            f"{Path(part.path).name}: the part is a solid of revolution about the axis "
            f"{np.round(axis[1], 4).tolist()} through "
            f"{np.round(np.asarray(axis[0]) * 1e3, 3).tolist()} mm: frictionless contacts on "
            "it all push through that axis, so none can stop it turning about it; hold it on a "
            "non-round feature, or with friction")
