"""Output files written atomically, and the check of an output folder.

Every file hertzfix writes goes through :func:`write_bytes_atomic` (a temporary file in the same
folder, fsync, rename), so an interrupted run never leaves a partial file behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .errors import InvalidInput

__all__ = ["write_bytes_atomic", "write_json_atomic", "check_output_folder"]


def write_bytes_atomic(path, data: bytes) -> None:
    """Write a file atomically: a temporary file in the same folder, fsync, then rename.

    The folder is created if needed; the file gets the mode a plain ``open()`` would give it.
    On any failure the temporary file is removed and an existing file at ``path`` is untouched.

    Parameters
    ----------
    path : str or Path
        The file to write.
    data : bytes
        Its whole content.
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
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_json_atomic(path, obj) -> None:
    """Write JSON atomically (indented, UTF-8, a final newline) with :func:`write_bytes_atomic`.

    Parameters
    ----------
    path : str or Path
        The file to write.
    obj : object
        Anything :func:`json.dumps` takes. NaN and infinities are refused (``ValueError``): a
        result with NaN in it is a bug, and JSON has no such numbers.
    """
    text = json.dumps(obj, indent=2, allow_nan=False) + "\n"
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
