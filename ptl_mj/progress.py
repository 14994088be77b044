"""The one progress line for long work (training, rendering, CMC): done/total, rate, time left.

On a terminal the line is redrawn in place (at most every ``interval`` s); on a pipe or a log
file it is printed as a new line every ``log_interval`` s, so logs stay readable. The caller
adds what it measures (``detail``: for training d, ē_T, ē_R and the error).
"""

from __future__ import annotations

import sys
import time


def hms(seconds: float) -> str:
    """``H:MM:SS``."""
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """``Progress(total, what="iteration", rate_unit="steps", per_item=T)``; ``update(done, detail)``.

    ``count_unit``, if given, follows the count (``300/300 steps``)."""

    WIDTH = 24

    def __init__(self, total: int, what: str = "step", rate_unit: str | None = None, per_item: float = 1.0,
                 stream=None, enabled: bool = True, interval: float = 0.2, log_interval: float = 5.0,
                 start: int = 0, count_unit: str = ""):
        self.total, self.what, self.per_item = total, what, per_item
        self.count_unit = f" {count_unit}" if count_unit else ""
        self.rate_unit = rate_unit or f"{what}s"
        self.stream = stream or sys.stderr
        self.enabled = enabled
        try:
            self.tty = self.stream.isatty()
        except (AttributeError, ValueError):
            self.tty = False
        self.interval = interval if self.tty else log_interval
        self.t0 = self.last = time.perf_counter()
        self.done0 = start
        self.shown = False

    def update(self, done: int, detail: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < self.interval and done < self.total and self.shown:
            return
        self.last, self.shown = now, True
        elapsed = max(now - self.t0, 1e-9)
        rate = (done - self.done0) * self.per_item / elapsed
        left = (self.total - done) * self.per_item / rate if rate > 0 else float("nan")
        filled = int(self.WIDTH * done / max(self.total, 1))
        line = (f"[{'#' * filled}{'.' * (self.WIDTH - filled)}] {done}/{self.total}{self.count_unit}"
                f"{'  ' + detail if detail else ''}  {rate:,.0f} {self.rate_unit}/s"
                f"  left {hms(left) if left == left else '?'}")
        self.stream.write(f"\r{line} " if self.tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
