"""A terminal progress line for long work: shown only when the stream is a terminal."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``Progress()(stage, fraction)`` redraws one line ``[#####-----]  42%  stage  12.3 s`` on
    stderr when it is a terminal; does nothing otherwise (logs and CI stay quiet)."""

    def __init__(self, stream=None, width=30, enabled=None):
        self.stream = stream or sys.stderr
        self.width = width
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, stage: str, fraction: float):
        if not self.enabled:
            return
        frac = min(max(float(fraction), 0.0), 1.0)
        done = int(round(frac * self.width))
        bar = "#" * done + "-" * (self.width - done)
        secs = time.perf_counter() - self.t0
        line = f"\r[{bar}] {frac * 100:3.0f}%  {stage:<36.36}  {secs:6.1f} s"
        self.stream.write(line)
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.enabled and self.shown:
            self.stream.write("\n")
            self.stream.flush()
