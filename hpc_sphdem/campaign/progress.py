"""Concise progress reporting: a one-line bar on a terminal, a line per change otherwise."""
from __future__ import annotations

import sys
import time
from typing import TextIO


def fmt_duration(s: float) -> str:
    s = int(max(0, s))
    h, r = divmod(s, 3600)
    m, s = divmod(r, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    def __init__(self, total: int, label: str = "", stream: TextIO | None = None,
                 width: int = 28, tty: bool | None = None):
        self.total = max(1, total)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = self.stream.isatty() if tty is None else tty
        self.t0 = time.monotonic()
        self._last_counts = None
        self._last_draw = 0.0

    def update(self, done: int, running: int, failed: int, fraction: float | None = None,
               force: bool = False) -> None:
        frac = done / self.total if fraction is None else fraction
        frac = max(0.0, min(1.0, frac))
        counts = (done, running, failed)
        now = time.monotonic()
        el = fmt_duration(now - self.t0)
        text = (f"{self.label}{done}/{self.total} done, {running} running"
                + (f", {failed} failed/timed out" if failed else "") + f"  {el}")
        if self.tty:
            if not force and now - self._last_draw < 0.2 and counts == self._last_counts:
                return
            n = int(round(frac * self.width))
            bar = "#" * n + "-" * (self.width - n)
            self.stream.write(f"\r[{bar}] {100 * frac:5.1f}% {text}\x1b[K")
            self.stream.flush()
        elif counts != self._last_counts or force:
            self.stream.write(f"[{100 * frac:5.1f}%] {text}\n")
            self.stream.flush()
        self._last_counts = counts
        self._last_draw = now

    def message(self, text: str) -> None:
        """A line that scrolls above the bar."""
        if self.tty:
            self.stream.write(f"\r\x1b[K{text}\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._last_draw = 0.0

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
