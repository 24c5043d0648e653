"""Output files written atomically, the one strict JSON writer, and the check of an output folder.

Every file hertzfix writes goes through :func:`write_bytes_atomic` (a temporary file in the same
folder, fsync, rename), so an interrupted run never leaves a partial file behind. Every JSON text
hertzfix writes — files, stdout, the data inside a page — is made by :func:`dumps_strict`, which
refuses NaN and infinities and names where one is: JSON has no such numbers, and one in a result
is a bug. A quantity that legitimately has no finite value (the distance to the nearest sharp edge
of a part that has none) is made ``None`` where it is produced, with :func:`finite_or_none`, and
its meaning is documented in docs/formats.md; the writer never turns infinities into null itself.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import uuid
from pathlib import Path

from hertzfix.errors import InvalidInput

__all__ = ["write_bytes_atomic", "write_json_atomic", "dumps_strict", "finite_or_none",
           "non_finite_path", "NonFiniteOutput", "check_output_folder"]


class NonFiniteOutput(ValueError):
    """A NaN or an infinity reached a JSON writer (a bug: see :func:`dumps_strict`)."""


def finite_or_none(x) -> float | None:
    """``float(x)``, or None where ``x`` is None, NaN or infinite.

    For a quantity whose missing finite value has a documented meaning (docs/formats.md), at the
    place where the output field is made, e.g. the distance (m) to the nearest sharp edge: None
    on a part that has no sharp edge.

    Parameters
    ----------
    x : float, numpy scalar or None

    Returns
    -------
    float or None
    """
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def non_finite_path(obj, where: str = "") -> tuple[str, float] | None:
    """Where the first NaN or infinity in a JSON-like object is: (key path, value), or None.

    The path reads like ``verification.contacts[0].edge_distance_m``. Numpy scalars and arrays
    are looked into too (they are not JSON, but a message naming the field helps more).
    """
    if isinstance(obj, float) or (hasattr(obj, "dtype") and getattr(obj, "ndim", 1) == 0):
        try:
            x = float(obj)
        except (TypeError, ValueError):
            return None
        return None if math.isfinite(x) else (where or "(the value)", x)
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = non_finite_path(v, f"{where}.{k}" if where else str(k))
            if hit is not None:
                return hit
    elif isinstance(obj, (list, tuple)) or hasattr(obj, "tolist"):
        items = obj.tolist() if hasattr(obj, "tolist") else obj
        if isinstance(items, list):
            for i, v in enumerate(items):
                hit = non_finite_path(v, f"{where}[{i}]")
                if hit is not None:
                    return hit
    return None


def dumps_strict(obj, *, what: str = "JSON output", indent: int | None = 2, **kwargs) -> str:
    """JSON text of ``obj`` with NaN and infinities refused: the one JSON writer of hertzfix.

    Parameters
    ----------
    obj : object
        Anything :func:`json.dumps` takes.
    what : str
        How the message names the output (a file name, "stdout").
    indent : int or None
        As :func:`json.dumps` (default 2; None: one line).
    **kwargs
        Passed to :func:`json.dumps` (``separators``, ``sort_keys``); ``allow_nan`` is always
        False.

    Raises
    ------
    NonFiniteOutput
        (a ValueError) naming the first non-finite value's key path, e.g. ``plan.json:
        verification.worst.edge_distance_m is inf``.
    """
    kwargs.pop("allow_nan", None)
    try:
        return json.dumps(obj, indent=indent, allow_nan=False, **kwargs)
    except ValueError as exc:
        hit = non_finite_path(obj)
        if hit is None:
            raise
        raise NonFiniteOutput(f"{what}: {hit[0]} is {hit[1]}; JSON has no NaN or infinities "
                              "(a value without a finite value must be made null where it is "
                              "produced)") from exc


def write_bytes_atomic(path, data: bytes, durable: bool = True) -> None:
    """Write a file atomically: a temporary file in the same folder, fsync, then rename.

    The folder is created if needed; the file gets the mode a plain ``open()`` would give it.
    On any failure the temporary file is removed and an existing file at ``path`` is untouched.

    Parameters
    ----------
    path : str or Path
        The file to write.
    data : bytes
        Its whole content.
    durable : bool
        fsync before the rename (default). False for data that may be lost on a crash, such as
        a cache entry: the rename is still atomic, so a reader sees the old file or the new one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp creates the file 0600; give it the mode a plain open() would (0666 & ~umask)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_bytes_into(folder_fd: int, name: str, data: bytes) -> None:
    """Write the file ``name`` atomically into the folder open as ``folder_fd`` (a descriptor
    from ``os.open(folder, os.O_RDONLY | os.O_DIRECTORY)``): a temporary file in it, fsync,
    then a rename inside it — as :func:`write_bytes_atomic`, but into that folder wherever it is
    now, even if it was renamed since it was opened (a plan's pictures drawn after the command
    moved its folder into place: render.Painter.detach).

    Parameters
    ----------
    folder_fd : int
        The open folder.
    name : str
        The file's name in it (no folder part).
    data : bytes
        Its whole content.
    """
    if os.sep in name or name in ("", ".", ".."):
        raise ValueError(f"write_bytes_into: {name!r} is not a file name")
    tmp = f".{name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
    umask = os.umask(0)
    os.umask(umask)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~umask, dir_fd=folder_fd)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, name, src_dir_fd=folder_fd, dst_dir_fd=folder_fd)
    except BaseException:
        try:
            os.unlink(tmp, dir_fd=folder_fd)
        except OSError:
            pass
        raise


def folder_at(folder, moved_to=None) -> tuple:
    """:func:`open_folder`'s arguments for the folder ``folder`` (path-like), which its writer
    may move to ``moved_to`` before another process writes into it: (its path, that path or
    None, its (st_dev, st_ino))."""
    st = os.stat(folder)
    return (str(folder), None if moved_to is None else str(moved_to), (st.st_dev, st.st_ino))


def open_folder(folder: str, moved_to: str | None, ident: tuple) -> int | None:
    """A folder another process is to write into (:func:`write_bytes_into`), open (os.open's
    descriptor): ``folder`` or, once its writer has moved it, ``moved_to`` — whichever is still
    that folder (``ident``: its (st_dev, st_ino), :func:`folder_at`); None if neither is (it
    was replaced or removed: nothing is written into another folder)."""
    for path in (folder, moved_to):
        if path is None:
            continue
        try:
            fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        except OSError:
            continue
        st = os.fstat(fd)
        if (st.st_dev, st.st_ino) == tuple(ident):
            return fd
        os.close(fd)
    return None


def write_json_atomic(path, obj) -> None:
    """Write JSON atomically (indented, UTF-8, a final newline) with :func:`write_bytes_atomic`.

    Parameters
    ----------
    path : str or Path
        The file to write.
    obj : object
        Anything :func:`json.dumps` takes. NaN and infinities are refused
        (:class:`NonFiniteOutput`, a ``ValueError`` naming the field; :func:`dumps_strict`): a
        result with NaN in it is a bug, and JSON has no such numbers.
    """
    text = dumps_strict(obj, what=Path(path).name) + "\n"
    write_bytes_atomic(path, text.encode("utf-8"))


def check_output_folder(path, what: str = "--out") -> Path:
    """Refuse an output folder that exists as something else than a folder.

    Parameters
    ----------
    path : str or Path
        The folder the outputs go to; it need not exist yet (the writers create it).
    what : str
        How the caller names it in the message (the option, e.g. ``--out``).

    Returns
    -------
    Path
        ``path`` as a Path.

    Raises
    ------
    InvalidInput
        ``"--out plan.json: exists and is not a folder"``.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidInput(f"{what} {out}: exists and is not a folder")
    return out
