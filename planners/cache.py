"""The prepared-part cache: a part's planning problem kept on disk between runs.

Preparing a mesh part (loading and repairing it, splitting it into regions and recognizing
their surfaces, sampling the candidates with their curvature, the reach and edge filters, the
candidates' stiffness terms) takes 0.3 s for the 1k-face demo part and 2–3 s at 100k faces;
planning it again with the same shaping settings finds it here instead, in a few tens of ms.

An entry is the pickled (Part, Problem, warnings raised, Hertz table) of
:func:`planners.api.prepare_part`, stored under the sha256 of its key: the part file's sha256,
the units and loading options, every setting that shapes the problem (all of
``PlanSettings.to_dict()`` but :data:`SEARCH_ONLY`) and a fingerprint of the code that prepares
it (the source of the hertzfix core and planner modules: an edited or upgraded hertzfix never
reads an entry written by another version). Entries are written atomically (a temporary file
and a rename) and read with pickle: the folder is the user's own, like the part files it
caches; a damaged or unreadable entry is a miss. When the folder grows past its size cap, the
least recently used entries are removed.

Beside each entry, a small JSON record of the runs planned on it (``<key>.runs.json``): the
time limits at which the search converged, so that a plan cut by a shorter limit can say which
limit was enough on this part (:meth:`PartCache.converged_limit`).

The folder: ``--cache-dir``, else ``$HERTZFIX_CACHE_DIR``, else ``$XDG_CACHE_HOME/hertzfix``,
else ``~/.cache/hertzfix``; ``--no-cache`` or ``HERTZFIX_NO_CACHE=1`` turns it off (and so
does running under pytest, unless ``$HERTZFIX_CACHE_DIR`` names a folder), and
``--cache-size MB`` / ``$HERTZFIX_CACHE_SIZE_MB`` sets the cap (default 2000 MB).
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import pickle
import threading
import time
from pathlib import Path

from hertzfix.files import write_bytes_atomic, write_json_atomic

__all__ = ["PartCache", "default_cache", "cache_folder", "part_key", "SEARCH_ONLY",
           "DEFAULT_SIZE_MB", "CACHE_FORMAT"]

#: Version of the entries' layout (part of every key).
CACHE_FORMAT = 1
#: PlanSettings.to_dict() keys that steer only the search, not the prepared problem (the
#: problem is stored with the settings it was built with; a hit gets the caller's settings).
SEARCH_ONLY = ("planner", "restarts", "time_limit")
#: Default size cap of the folder, MB (the 96k-face bracket's entry is 59 MB, the demo's 8 MB).
DEFAULT_SIZE_MB = 2000.0

_fingerprint: str | None = None


def code_fingerprint() -> str:
    """sha256 of the source of the modules that load and prepare a part: every .py file of the
    hertzfix package outside its application layer, and of the planners (~3 ms, once)."""
    global _fingerprint
    if _fingerprint is None:
        import hertzfix

        roots = [Path(hertzfix.__file__).resolve().parent, Path(__file__).resolve().parent]
        h = hashlib.sha256(str(CACHE_FORMAT).encode())
        for root in roots:
            for f in sorted(root.rglob("*.py")):
                if "app" in f.relative_to(root).parts:
                    continue
                h.update(f.name.encode())
                h.update(f.read_bytes())
        _fingerprint = h.hexdigest()
    return _fingerprint


def part_key(file_sha256: str, settings, units: str, max_faces: int,
             largest_body: bool) -> str:
    """The entry's name: sha256 of the part file's sha256, its loading options, the settings
    that shape the problem (PlanSettings.to_dict() without SEARCH_ONLY) and the code's
    fingerprint."""
    shaping = {k: v for k, v in settings.to_dict().items() if k not in SEARCH_ONLY}
    text = json.dumps({"format": CACHE_FORMAT, "code": code_fingerprint(),
                       "part": file_sha256, "units": units, "max_faces": int(max_faces),
                       "largest_body": bool(largest_body), "settings": shaping},
                      sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def cache_folder() -> Path:
    """The user's cache folder: $HERTZFIX_CACHE_DIR, $XDG_CACHE_HOME/hertzfix or
    ~/.cache/hertzfix."""
    given = os.environ.get("HERTZFIX_CACHE_DIR")
    if given:
        return Path(given).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "hertzfix"


def default_cache() -> PartCache | None:
    """The cache the environment asks for (module docstring), or None when it is turned off."""
    if os.environ.get("HERTZFIX_NO_CACHE", "").strip() not in ("", "0"):
        return None
    if os.environ.get("PYTEST_CURRENT_TEST") and not os.environ.get("HERTZFIX_CACHE_DIR"):
        # under pytest the user's folder is never used: a test must not depend on (or fill)
        # what an earlier run left there; a test that wants the default cache names a folder
        return None
    size = os.environ.get("HERTZFIX_CACHE_SIZE_MB")
    try:
        mb = float(size) if size else DEFAULT_SIZE_MB
    except ValueError:
        mb = DEFAULT_SIZE_MB
    return PartCache(cache_folder(), max_mb=mb)


class PartCache:
    """Prepared parts in ``folder`` (created on first write), at most ``max_mb`` MB in all.

    ``get(key)`` returns the stored value or None; ``put(key, value)`` stores it in a background
    thread (``wait()`` joins it: a process that ends with os._exit must call it first)."""

    def __init__(self, folder, max_mb: float = DEFAULT_SIZE_MB):
        self.folder = Path(folder)
        self.max_bytes = int(max_mb * 1e6)
        self._writer: threading.Thread | None = None
        self._at_exit = False

    def _entry(self, key: str) -> Path:
        return self.folder / f"{key}.pickle"

    def get(self, key: str):
        """The value stored under ``key`` (its access time renewed: see the size cap), or None
        (not there, unreadable, or damaged)."""
        path = self._entry(key)
        try:
            with open(path, "rb") as f:
                stored_key, value = pickle.load(f)
        except FileNotFoundError:
            return None
        except Exception:       # noqa: BLE001 - a damaged or foreign entry is a miss
            return None
        if stored_key != key:
            return None
        try:
            os.utime(path)
        except OSError:
            pass
        return value

    def has(self, key: str) -> bool:
        """Whether an entry is stored under ``key`` (a file by its name: it may still turn out
        damaged or foreign when read, :meth:`get`)."""
        return self._entry(key).is_file()

    def put(self, key: str, value) -> None:
        """Store ``value`` under ``key`` in a background thread (errors are ignored: a cache
        that cannot be written is no cache), then trim the folder to its cap."""
        if self.max_bytes <= 0:
            return
        # pickled here, not in the thread: the caller goes on using ``value`` (trimesh fills
        # its caches lazily), which must not change while it is pickled (0.1 s for 59 MB)
        try:
            data = pickle.dumps((key, value), protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):
            return                       # an entry that cannot be pickled: no entry
        if len(data) > self.max_bytes:
            return
        self.wait()
        self._writer = threading.Thread(target=self._write, args=(key, data),
                                        name="hertzfix-cache", daemon=True)
        self._writer.start()
        if not self._at_exit:          # hertzfix's entry runs the exit handlers, then os._exit
            atexit.register(self.wait)
            self._at_exit = True

    def put_pickled(self, key: str, data: bytes) -> None:
        """Store an entry already pickled, ``data`` = pickle of (``key``, value) (a child process
        that sent it so to its parent writes it here, in that child: the parent does not pickle
        it again), then trim the folder; errors are ignored, as by :meth:`put`."""
        if self.max_bytes <= 0 or len(data) > self.max_bytes:
            return
        self._write(key, data)

    def wait(self) -> None:
        """Wait for the entry being written, if any."""
        if self._writer is not None:
            self._writer.join()
            self._writer = None

    def _write(self, key: str, data: bytes) -> None:
        try:
            write_bytes_atomic(self._entry(key), data, durable=False)
            self.trim(keep=key)
        except OSError:
            pass                 # a cache that cannot be written is no cache

    def trim(self, keep: str | None = None) -> None:
        """Remove the least recently used entries (and their run records) until the folder's
        entries total at most the cap; ``keep`` (a key) is never removed."""
        entries = []
        for p in self.folder.glob("*.pickle"):
            try:
                st = p.stat()
            except OSError:
                continue
            entries.append((st.st_mtime, st.st_size, p))
        total = sum(size for _, size, _ in entries)
        for _, size, p in sorted(entries):
            if total <= self.max_bytes:
                break
            if p.stem == keep:
                continue
            for f in (p, p.with_suffix(".runs.json")):
                try:
                    f.unlink()
                except OSError:
                    pass
            total -= size

    # --- runs planned on an entry ------------------------------------------------------------

    def _runs(self, key: str) -> Path:
        return self.folder / f"{key}.runs.json"

    def record_run(self, key: str, search: dict, limit: float, converged: bool,
                   seconds: float, quality: float) -> None:
        """Note a run on entry ``key`` with the search settings ``search`` (planner, restarts,
        jobs): its time limit, whether the search converged, its wall seconds and quality."""
        path = self._runs(key)
        try:
            runs = json.loads(path.read_text())["runs"]
        except (OSError, ValueError, KeyError, TypeError):
            runs = []
        runs = (runs + [{"search": search, "time_limit": float(limit),
                         "converged": bool(converged), "seconds": float(seconds),
                         "quality": float(quality), "at": time.time()}])[-50:]
        try:
            write_json_atomic(path, {"runs": runs})
        except (OSError, ValueError):
            pass

    def converged_limit(self, key: str, search: dict) -> dict | None:
        """The smallest time limit at which a run on entry ``key`` with the same search settings
        converged: {"time_limit": s, "seconds": s, "quality": ..}, or None (none known)."""
        try:
            runs = json.loads(self._runs(key).read_text())["runs"]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        done = [r for r in runs if r.get("converged") and r.get("search") == search]
        if not done:
            return None
        best = min(done, key=lambda r: (r["time_limit"], r["seconds"]))
        return {k: best[k] for k in ("time_limit", "seconds", "quality")}
