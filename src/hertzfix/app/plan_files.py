"""Plan files: a plan's folder — plan.json, plan.png, convergence.png and plan.html.

The application layer's writer of what ``hertzfix plan``, ``hertzfix plan-batch`` (each part's
folder) and ``hf.Plan.save`` leave on disk. A plan's folder is complete or untouched: every file
is written into a hidden temporary folder beside it (``.DIR.tmp-`` and a random suffix), moved
into place only once all of them are written (exchanged with an existing folder in one step where
the system allows it, and the old one then removed); on any failure the temporary folder is
removed and DIR is as it was. A folder that holds files hertzfix did not write is refused
before anything is planned (:func:`check_plan_folder`): replacing it whole would lose them.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import os
import shutil
import tempfile
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np

from hertzfix.app.html import build_page, write_page
from hertzfix.app.render import (
    PLAN_HALVES,
    Painter,
    compose_plan,
    convergence_png,
    draw_plan_half,
    plan_scene,
    render_convergence,
)
from hertzfix.errors import InvalidInput
from hertzfix.files import (
    check_output_folder,
    folder_at,
    open_folder,
    write_bytes_atomic,
    write_bytes_into,
    write_json_atomic,
)
from hertzfix.planners.api import PlanResult, contact_geometry
from hertzfix.processes import ForkedCall, fork_available, start_detached

__all__ = ["write_plan", "PicturesAhead", "picture_inputs", "picture_key", "convergence_inputs",
           "convergence_key", "check_plan_folder", "PLAN_FILES"]

#: The files of a plan's folder: the only names hertzfix replaces (with its own temporary files:
#: hidden names ending in ".tmp", left by an interrupted write).
PLAN_FILES = ("plan.json", "plan.png", "convergence.png", "plan.html")


def _foreign(folder: Path) -> list[str]:
    """Names in ``folder`` that are not a plan's files (PLAN_FILES or a hidden "*.tmp")."""
    return sorted(p.name for p in folder.iterdir()
                  if p.name not in PLAN_FILES and not (p.name.startswith(".")
                                                       and p.name.endswith(".tmp")))


def check_plan_folder(path, what: str = "--out") -> Path:
    """Refuse a plan folder that exists as something else than a folder, or that holds files
    hertzfix did not write (its folder is replaced whole: they would be lost). An empty or new
    folder, or one holding only a plan's files (PLAN_FILES), is accepted. Returns the Path.

    Raises InvalidInput: ``"--out plan: holds files hertzfix did not write (notes.txt); ..."``.
    """
    out = check_output_folder(path, what)
    if out.is_dir():
        foreign = _foreign(out)
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                              if len(foreign) > 3 else "")
            raise InvalidInput(f"{what} {out}: holds files hertzfix did not write ({shown}); "
                               "a plan replaces its folder whole: choose an empty or new folder")
    return out


_RENAME_EXCHANGE = 2            # linux/fs.h: renameat2's flag that swaps two paths atomically
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` in one step (Linux renameat2 RENAME_EXCHANGE); False
    where the system or the file system does not offer it."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0


def _move_into_place(tmp: Path, out: Path, what: str) -> None:
    """Put the finished folder ``tmp`` at ``out``: a rename when ``out`` does not exist; else
    ``out`` is checked again (:func:`check_plan_folder`), exchanged with ``tmp`` in one step
    (:func:`_exchange`; elsewhere two renames, the old folder first moved aside and put back if
    the second fails) and the old folder removed."""
    if not out.exists():
        os.rename(tmp, out)
        return
    check_plan_folder(out, what)
    if _exchange(tmp, out):
        shutil.rmtree(tmp, ignore_errors=True)        # now the old folder
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.rename(out, old / out.name)
    try:
        os.rename(tmp, out)
    except BaseException:
        os.rename(old / out.name, out)       # if this fails too, the old plan stays in ``old``
        old.rmdir()
        raise
    shutil.rmtree(old, ignore_errors=True)


def _load_subtitle(result: PlanResult) -> str:
    """The load results for plan.png: cases held and the smallest margin."""
    if result.loads is None:
        return ""
    cases = result.loads["cases"]
    mults = [x for c in cases for x in (c["lift_off_multiplier"], c["stress_multiplier"])
             if x is not None]
    low = f", smallest margin {min(mults):.3g}×" if mults else ""
    text = f"; {len(cases)} load cases hold{low}"
    d = result.loads.get("deflection")
    if d and d["worst_m"] is not None:
        text += f"; worst |u_{d['point']}| {d['worst_m'] * 1e6:.3g} µm"
    return text


def picture_inputs(problem, finished, rows, loads_text="") -> dict:
    """The arguments of :func:`render.plan_scene` for plan.png of a finished plan: the part, the
    grasp's points, normals and forces, the stress ratios, the title and subtitle (``loads_text``
    from :func:`_load_subtitle`) and the contacts' face labels (rows (m,) of the problem's
    candidates the contacts came from)."""
    g, a = finished.grasp, finished.analysis
    unit = "Hz" if problem.settings.objective == "frequency" else ""
    faces = contact_geometry(problem, rows)
    return dict(
        mesh=problem.part.mesh, points=g.points, normals=g.normals, forces=g.forces,
        title=f"{Path(problem.part.path).name}: {g.m} contacts, tip r = "
              f"{problem.settings.tip_radius * 1e3:.3g} mm",
        subtitle=f"{problem.settings.objective}: {finished.quality:.4g} {unit}  "
                 f"(stable: {'yes' if a.stable else 'no'})" + loads_text,
        stress_ratio=np.array([c.stress_ratio for c in a.contacts]), units="mm",
        face_labels=None if faces is None else [f"{c.get('face', c.get('region'))} "
                                                f"{c['surface']}" for c in faces])


def picture_key(inputs: dict) -> str:
    """sha256 of everything plan.png is drawn from (:func:`picture_inputs`): two plans with the
    same key have the same picture, byte for byte (drawing is deterministic)."""
    h = hashlib.sha256()
    for name in sorted(inputs):
        value = inputs[name]
        if name == "mesh":
            value = (value.vertices, value.faces)
        for part in value if isinstance(value, tuple) else (value,):
            if isinstance(part, np.ndarray):
                h.update(f"{name}:{part.dtype}{part.shape}".encode())
                h.update(np.ascontiguousarray(part).tobytes())
            else:
                h.update(f"{name}={part!r}".encode())
    return h.hexdigest()


def convergence_inputs(problem, curves) -> dict:
    """The arguments of :func:`render.convergence_png` for a plan's convergence.png: its
    ``curves`` (Trace.curves()), the title and the quality axis' label."""
    s = problem.settings
    return dict(traces=curves, title=f"{s.planner}: best quality against time",
                ylabel="lowest natural frequency (Hz)" if s.objective == "frequency"
                else "λ_min of K̄")


def convergence_key(inputs: dict) -> str:
    """:func:`picture_key` of convergence.png's :func:`convergence_inputs`."""
    return picture_key(inputs["traces"] | {"title": inputs["title"], "ylabel": inputs["ylabel"]})


def _convergence_task(inputs):
    """convergence.png's bytes in a worker (:func:`render.convergence_png`)."""
    return convergence_png(inputs["traces"], title=inputs["title"], ylabel=inputs["ylabel"])


class PicturesAhead:
    """plan.png drawn while the last restarts of a parallel search run (``plan_part``'s
    ``ahead`` hook, called with the best set so far once it is refined and finished): one step
    per call — its orthographic half handed to a free worker (or drawn here if none is free) and
    its isometric half drawn here, then the two composed. :func:`write_plan` uses the bytes when
    the plan's own picture has the same :func:`picture_key` (the same picture: typically unless
    the last restart to end found a better set), and draws it otherwise."""

    def __init__(self, painter: Painter | None = None) -> None:
        #: with a painter (render.Painter), the pictures are drawn ahead there instead, one
        #: request each, and write_plan hands it the plan's
        self.painter = painter
        self.png: dict[str, bytes] = {}
        self.curves_png: dict[str, Future] = {}  # convergence.png: picture_key -> its bytes
        self._work: dict[str, Any] | None = None
        self._rows: np.ndarray | None = None     # the set last drawn (or being drawn)

    def convergence(self, problem, curves, submit, free) -> bool:
        """``plan_part``'s hook once the search is over and a set's refinement is done: the
        trace (``curves``, Trace.curves()) is the plan's if that set is the best, so
        convergence.png is drawn on a free worker (``submit``, when ``free`` >= 1) while
        this process goes on; :func:`write_plan` uses the bytes when its picture has the same
        key. True: a task was handed out."""
        if self.painter is not None:
            # not ahead: this hook is called as the search ends, and the painter serves its
            # requests in order, so that convergence.png drawn now delayed plan.png (~0.17 s
            # on l_bracket); the painter draws it in a child beside plan.png instead
            return False
        inputs = convergence_inputs(problem, curves)
        key = convergence_key(inputs)
        if free < 1 or key in self.curves_png:
            return False
        self.curves_png[key] = submit(_convergence_task, inputs)
        return True

    def __call__(self, problem, finished, rows, submit, free) -> bool:
        if self.painter is not None:
            if self._rows is not None and np.array_equal(self._rows, rows):
                return False
            self._rows = np.array(rows)
            inputs = picture_inputs(problem, finished, rows)
            return self.painter.ahead(picture_key(inputs), inputs)
        if self._rows is None or not np.array_equal(self._rows, rows):
            self._rows = np.array(rows)
            inputs = picture_inputs(problem, finished, rows)
            key = picture_key(inputs)
            if key in self.png:
                self._work = None
                return False
            # a failure here gives the picture up: write_plan draws it, raising as serially
            self._work = None
            try:
                scene = plan_scene(**inputs)
                iso, views = PLAN_HALVES
                new: dict[str, Any] = {
                    "key": key, "scene": scene,
                    "views": submit(draw_plan_half, scene, views) if free else None}
                new["iso"] = draw_plan_half(scene, iso)
            except Exception:       # noqa: BLE001
                return True
            self._work = new
            return True
        work = self._work
        if work is None:                          # drawn, or given up, for this set
            return False
        try:
            if work["views"] is None:
                work["views"] = _done(draw_plan_half(work["scene"], PLAN_HALVES[1]))
                return True
            if not work["views"].done():
                return False
            views = work["views"].result()
            self.png[work["key"]] = compose_plan([work["iso"], views])
        except Exception:           # noqa: BLE001
            pass
        self._work = None
        return True


def _done(value) -> Future:
    """A finished concurrent.futures.Future holding ``value``."""
    fut: Future = Future()
    fut.set_result(value)
    return fut


#: The pictures of a plan's folder (plan.png always, convergence.png when the trace has curves).
PICTURES = ("plan.png", "convergence.png")


def write_plan(result: PlanResult, out_dir, render=True, html=None, jobs=1,
               ahead: PicturesAhead | None = None, what: str = "--out",
               painter: Painter | None = None, deadline: float | None = None,
               late: list | None = None) -> dict:
    """Write the plan's folder ``out_dir``: plan.json first, then plan.png, convergence.png
    and plan.html, all into a hidden temporary folder beside it that is moved into place once
    every file is written (the module docstring; a folder holding files hertzfix did not write
    is refused, InvalidInput naming ``what``). On any failure nothing is left and ``out_dir``
    is as it was. ``render`` draws the PNGs; ``html`` writes the page (default: as ``render``).
    plan.png is taken from ``ahead`` when it was drawn there for the same picture; else, with
    ``jobs`` >= 2 (the cores ``hertzfix plan --jobs`` was given), its orthographic half and
    convergence.png are drawn in two forked child processes while this one draws its isometric
    half and the page (the same bytes as a serial run); if a child fails, its picture is drawn
    again here, so that its error is raised as in a serial run. With a ``painter``
    (render.Painter, or ``ahead``'s), the pictures are drawn there while this process writes
    plan.html, and what it fails to write is drawn here as above. ``deadline`` (a
    time.perf_counter() instant; with a painter and a list ``late``): when the painter has not
    written the pictures by then, the folder is moved into place without them and the painter
    is left to write them into it (the caller calls :meth:`render.Painter.detach`); when it
    has passed before plan.html is written, a child process that outlives this one writes the
    page (:func:`_page_later`). ``late`` receives the names of the files so left. Returns the
    plan dict."""
    out = check_plan_folder(out_dir, what)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)          # mkdtemp makes it 0700; a plain mkdir would not
        if painter is None and ahead is not None:
            painter = ahead.painter
        data = _write_files(result, tmp, render, html, jobs, ahead, painter, out,
                            deadline if late is not None else None, late)
        _move_into_place(tmp, out, what)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return data


def _write_files(result: PlanResult, out: Path, render, html, jobs, ahead,
                 painter=None, final: Path | None = None, deadline: float | None = None,
                 late: list | None = None) -> dict:
    """The files of :func:`write_plan` in the (temporary) folder ``out``, plan.json first
    (``final``: where ``out`` goes once written; ``deadline``, ``late``: :func:`write_plan`'s)."""
    data = result.to_dict()
    write_json_atomic(out / "plan.json", data)
    p = result.problem
    page = render if html is None else html
    if render and painter is not None and painter.alive:
        inputs = picture_inputs(p, result.finished, result.contact_rows, _load_subtitle(result))
        labels = convergence_inputs(p, result.trace.curves())
        curves = (convergence_key(labels), labels) if labels["traces"] else None
        want = set(PICTURES if curves else PICTURES[:1])
        if painter.draw(out, (picture_key(inputs), inputs), curves, moved_to=final):
            if page:
                if (deadline is not None and late is not None
                        and time.perf_counter() > deadline
                        and _page_later(out, final, data, p.part.mesh)):
                    late.append("plan.html")
                else:
                    write_page(out / "plan.html", data, p.part.mesh)
            if deadline is None or late is None:
                wrote = painter.wait()
            else:
                wrote = painter.wait(timeout=deadline - time.perf_counter())
                if wrote is None:       # drawn after the limit, into the folder in place
                    late[:0] = [n for n in PICTURES if n in want]
                    return data
            if want <= wrote:
                return data
            # what the painter did not write is drawn here, raising as a serial run would
            _draw_here(result, out, data, "plan.png" not in wrote,
                       curves is not None and "convergence.png" not in wrote, False, 1, None)
            return data
    _draw_here(result, out, data, render, render, page, jobs, ahead)
    return data


def _page_later(folder: Path, final: Path | None, data: dict, mesh) -> bool:
    """[issue 31] plan.html of the plan dict ``data`` written by a forked child that outlives
    this process (``plan``'s --time-limit has passed: the folder ``folder`` is moved into
    place at ``final`` without it, and the child writes it into that folder wherever it is
    then, as the painter does its pictures: files.open_folder, files.write_bytes_into). False
    where no child can be forked (the caller writes it)."""
    if final is None or not fork_available():
        return False
    start_detached(_write_page_into, folder_at(folder, final), data, mesh,
                   name="hertzfix-plan.html")
    return True


def _write_page_into(where, data: dict, mesh) -> None:
    """In :func:`_page_later`'s child: plan.html into the folder ``where`` names
    (files.open_folder's arguments); nothing if it is not there any more."""
    fd = open_folder(*where)          # first: the folder is held while the page is built
    if fd is None:
        return
    try:
        write_bytes_into(fd, "plan.html", build_page(data, mesh).encode("utf-8"))
    finally:
        os.close(fd)


def _draw_here(result: PlanResult, out: Path, data, render, curves_wanted, page, jobs,
               ahead) -> None:
    """plan.png (``render``), convergence.png (``curves_wanted``, when the trace has curves)
    and plan.html (``page``, of the plan dict ``data``) of :func:`write_plan`, drawn in this
    process (and, with ``jobs`` >= 2, two forked children)."""
    p = result.problem
    child = None            # draws plan.png's orthographic half
    curves_child = None     # draws convergence.png
    png = None
    forked = jobs >= 2 and fork_available()
    labels = convergence_inputs(p, result.trace.curves() if curves_wanted else {})
    curves = bool(labels["traces"])     # convergence.png still to draw

    def convergence():
        render_convergence(out / "convergence.png", labels["traces"], title=labels["title"],
                           ylabel=labels["ylabel"])
        return True

    if curves and ahead is not None:    # drawn on a worker once the search was over
        drawn = ahead.curves_png.get(convergence_key(labels))
        try:
            got = None if drawn is None else drawn.result()
        except Exception:       # noqa: BLE001 - drawn again below, raising as serially
            got = None
        if got is not None:
            write_bytes_atomic(out / "convergence.png", got)
            curves = False

    try:
        if render:
            inputs = picture_inputs(p, result.finished, result.contact_rows,
                                    _load_subtitle(result))
            png = None if ahead is None else ahead.png.get(picture_key(inputs))
            iso, views = PLAN_HALVES
            if png is None:
                scene = plan_scene(**inputs)
                if forked:
                    child = ForkedCall(lambda: draw_plan_half(scene, views),
                                       name="hertzfix-plan.png")
            if curves and forked:
                curves_child = ForkedCall(convergence, name="hertzfix-convergence.png")
            if png is None:
                pixels = {iso: draw_plan_half(scene, iso)}
                if child is None:
                    pixels[views] = draw_plan_half(scene, views)
            if curves and curves_child is None:
                convergence()
        if page:
            write_page(out / "plan.html", data, p.part.mesh)
        # a child's error, if it failed, is raised here as in a serial run
        if child is not None:
            got = child.result()
            pixels[views] = got if got is not None else draw_plan_half(scene, views)
        if curves_child is not None and curves_child.result() is None:
            convergence()
    finally:
        for c in (child, curves_child):
            if c is not None:
                c.close()
    if render:
        if png is None:
            png = compose_plan([pixels[h] for h in PLAN_HALVES])
        write_bytes_atomic(out / "plan.png", png)
