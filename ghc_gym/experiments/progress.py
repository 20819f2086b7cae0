"""A plain-text progress bar on stderr (ticks done, rate, time left), safe to feed from worker processes."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Progress over a known number of units (control ticks), redrawn at most every 0.2 s.

    On a terminal the bar redraws in place; otherwise (a log file, CI) it prints a line every 10 %.

    Args:
        total: number of units.
        label: text before the bar.
        stream: where to draw (stderr by default).
        enabled: False draws nothing.
    """

    def __init__(
        self, total: int, label: str = "", stream: TextIO | None = None, enabled: bool = True
    ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.done = 0
        self.status = ""
        self._start = time.perf_counter()
        self._last_draw = 0.0
        self._last_decile = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int, status: str | None = None) -> None:
        """Add ``n`` units done; ``status`` replaces the text after the bar."""
        self.done = min(self.done + int(n), self.total)
        if status is not None:
            self.status = status
        self._draw()

    def _line(self) -> str:
        frac = self.done / self.total
        elapsed = time.perf_counter() - self._start
        left = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        width = 30
        fill = int(round(width * frac))
        eta = f"{left:4.0f} s left" if left == left else "   ? s left"
        return (
            f"{self.label} [{'#' * fill}{'.' * (width - fill)}] {frac:4.0%} "
            f"{elapsed:5.0f} s, {eta} {self.status}"
        )

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._tty:
            if force or now - self._last_draw > 0.2:
                self.stream.write("\r" + self._line()[:150].ljust(150))
                self.stream.flush()
                self._last_draw = now
            return
        decile = int(10 * self.done / self.total)
        if force or decile > self._last_decile:
            self.stream.write(self._line() + "\n")
            self.stream.flush()
            self._last_decile = decile

    def close(self) -> None:
        """Draw the final state and end the line."""
        if not self.enabled:
            return
        if self._tty:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()
        elif self._last_decile < 10:
            self._draw(force=True)
