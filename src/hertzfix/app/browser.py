"""Open a page in headless Chromium and report what a viewer would see (standard library only).

Used by the test suite and ``benchmarks/bench_html.py`` to check plan.html in a real browser:
the browser is driven over the DevTools protocol on ``--remote-debugging-pipe`` (file
descriptors 3 and 4, NUL-terminated JSON messages), so no websocket client, npm or driver binary
is needed. :func:`load_page` returns a screenshot, the page's console errors and uncaught
exceptions, every network request that left the machine, and values evaluated in the page.

Chromium is looked up as ``$HERTZFIX_CHROMIUM``, then ``chromium``, ``chromium-browser``,
``google-chrome`` on the PATH (Debian: ``apt-get install chromium``).
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from hertzfix.errors import HertzfixError

__all__ = ["BROWSER_FLAGS", "find_chromium", "load_page", "PageReport", "BrowserError"]

#: Headless flags: no sandbox (containers, root), software WebGL (SwiftShader; plotly's 3-D view
#: needs WebGL and CI machines have no GPU), nothing that talks to the network by itself.
BROWSER_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--use-angle=swiftshader", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-extensions", "--mute-audio",
                 "--hide-scrollbars")


class BrowserError(HertzfixError):
    """The browser could not be started or did not answer in time."""


@dataclass
class PageReport:
    """What loading a page produced.

    status : str              the page's ``data-status`` at the end ("ready", "error", ...)
    screenshot : bytes        PNG of the viewport
    errors : list of str      console errors, uncaught exceptions, failed loads (Log domain)
    external_requests : list of str   http(s)/ws(s) URLs the page asked for
    values : dict             name -> result of each expression given to :func:`load_page`
    load_s : float            seconds from navigation to ``data-status`` leaving "loading"
    metrics : dict            the page's DevTools performance metrics at that moment, e.g.
                              ``TaskDuration`` / ``ScriptDuration`` (s of main-thread time, a
                              figure less sensitive to other load on the machine than load_s)
    """

    status: str
    screenshot: bytes
    errors: list = field(default_factory=list)
    external_requests: list = field(default_factory=list)
    values: dict = field(default_factory=dict)
    load_s: float = float("nan")
    metrics: dict = field(default_factory=dict)


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None."""
    env = os.environ.get("HERTZFIX_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _high_dup(fd: int) -> int:
    return fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)   # closed at exec


class _Pipe:
    """The DevTools protocol over the two pipes: call(method) -> result; events are kept."""

    def __init__(self, write_fd: int, read_fd: int, deadline: float):
        self.w, self.r, self.deadline = write_fd, read_fd, deadline
        self.buf = b""
        self.next_id = 0
        self.events: list[dict] = []

    def _read_message(self, until: float) -> dict | None:
        while b"\0" not in self.buf:
            left = min(until, self.deadline) - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self.r], [], [], left)
            if not ready:
                return None
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                raise BrowserError("chromium closed the DevTools pipe")
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self.next_id += 1
        mid = self.next_id
        msg = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read_message(self.deadline)
            if reply is None:
                raise BrowserError(f"chromium: no answer to {method} in time")
            if reply.get("id") == mid:
                if "error" in reply:
                    raise BrowserError(f"chromium: {method}: {reply['error'].get('message')}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def wait_event(self, name: str, timeout: float) -> dict | None:
        for ev in self.events:
            if ev["method"] == name:
                return ev
        until = time.monotonic() + timeout
        while True:
            msg = self._read_message(until)
            if msg is None:
                return None
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == name:
                    return msg


def _errors(events) -> tuple[list, list]:
    errors, external = [], []
    for ev in events:
        m, p = ev["method"], ev.get("params", {})
        if m == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            errors.append("exception: " + str(d.get("exception", {}).get("description")
                                              or d.get("text")))
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            errors.append("console: " + " ".join(str(a.get("value", a.get("description", "")))
                                                 for a in p.get("args", [])))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            errors.append("log: " + str(p["entry"].get("text")))
        elif m == "Network.requestWillBeSent":
            url = p.get("request", {}).get("url", "")
            if url.split(":", 1)[0].lower() in ("http", "https", "ws", "wss", "ftp"):
                external.append(url)
    return errors, external


def load_page(path, *, width: int = 1400, height: int = 900, timeout: float = 90.0,
              expressions: dict | None = None, actions: tuple = (),
              chromium: str | None = None) -> PageReport:
    """Load a local HTML file in headless Chromium and report on it.

    The page counts as loaded when its ``body[data-status]`` is no longer "loading" (plan.html
    sets "ready" two animation frames after its plots are drawn, or "error"); pages without that
    attribute are taken as loaded at the load event.

    Parameters
    ----------
    path : path-like           the HTML file
    width, height : int        viewport in CSS pixels (device scale 1)
    timeout : float, s         for the whole visit
    expressions : dict         name -> JavaScript expression, evaluated after loading (and after
                               ``actions``); results (JSON values, promises awaited) in ``values``
    actions : tuple of str     JavaScript statements run in order after loading, each awaited
    chromium : str             executable (default :func:`find_chromium`)

    Raises
    ------
    BrowserError   no Chromium, or it did not start or answer within ``timeout``.
    """
    exe = chromium or find_chromium()
    if not exe:
        raise BrowserError("chromium not found (Debian: apt-get install chromium, or set "
                           "HERTZFIX_CHROMIUM)")
    if not (Path(exe).exists() and os.access(exe, os.X_OK)):
        raise BrowserError(f"chromium: {exe} is not an executable file")
    if not Path(path).is_file():
        raise BrowserError(f"{path}: no such page")
    url = Path(path).resolve().as_uri()
    profile = tempfile.mkdtemp(prefix="hertzfix-chromium-")
    to_child_r, to_child_w = os.pipe()
    from_child_r, from_child_w = os.pipe()
    a, b = _high_dup(to_child_r), _high_dup(from_child_w)

    def wire():  # in the child: its fd 3 reads our commands, fd 4 carries its answers; every
        # other descriptor of ours is close-on-exec (PEP 446), so close_fds=False leaks none
        os.dup2(a, 3)
        os.dup2(b, 4)

    cmd = [exe, *BROWSER_FLAGS, "--remote-debugging-pipe", f"--user-data-dir={profile}",
           f"--window-size={width},{height}", "about:blank"]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, close_fds=False, preexec_fn=wire,
                            start_new_session=True)   # its own group: see the kill below
    for fd in (to_child_r, from_child_w, a, b):
        os.close(fd)
    pipe = _Pipe(to_child_w, from_child_r, time.monotonic() + timeout)
    try:
        target = pipe.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        s = pipe.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network", "Performance"):
            pipe.call(f"{domain}.enable", session=s)
        pipe.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height,
                                                         "deviceScaleFactor": 1,
                                                         "mobile": False}, session=s)
        t0 = time.monotonic()
        pipe.call("Page.navigate", {"url": url}, session=s)
        if pipe.wait_event("Page.loadEventFired", timeout) is None:
            raise BrowserError(f"{path}: no load event within {timeout:g} s")

        def evaluate(expr):
            r = pipe.call("Runtime.evaluate", {"expression": expr, "returnByValue": True,
                                               "awaitPromise": True}, session=s)
            if "exceptionDetails" in r:
                d = r["exceptionDetails"]
                raise BrowserError(f"{path}: {expr!r} raised "
                                   f"{d.get('exception', {}).get('description') or d.get('text')}")
            return r.get("result", {}).get("value")

        status = "loaded"
        while time.monotonic() < pipe.deadline:
            status = evaluate("document.body && document.body.getAttribute('data-status')")
            if status != "loading":
                break
            time.sleep(0.05)
        load_s = time.monotonic() - t0
        status = status or "loaded"
        metrics = {m["name"]: m["value"]
                   for m in pipe.call("Performance.getMetrics", session=s).get("metrics", [])}
        for act in actions:
            evaluate(f"(async () => {{ {act} }})()")
        values = {k: evaluate(e) for k, e in (expressions or {}).items()}
        shot = pipe.call("Page.captureScreenshot", {"format": "png"}, session=s)["data"]
        errors, external = _errors(pipe.events)
        try:
            pipe.call("Browser.close")
        except BrowserError:
            pass
        return PageReport(status, base64.b64decode(shot), errors, external, values, load_s,
                          metrics)
    finally:
        for fd in (to_child_w, from_child_r):
            os.close(fd)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:   # hung: end the browser and the helpers it started
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
