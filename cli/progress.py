"""A progress bar on stderr, drawn only when stderr is a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
    """``progress(stage, done, total)`` callable drawing one line on stderr.

    Nothing is drawn when stderr is not a terminal (pipes, CI, tests) or before ``delay``
    seconds have passed, so short jobs stay quiet. Redraws at most ten times a second.
    """

    def __init__(self, enabled: bool | None = None, delay: float = 1.0, width: int = 30):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.start = time.monotonic()
        self.delay = delay
        self.width = width
        self._last = 0.0
        self._drawn = False

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < self.delay or (now - self._last < 0.1 and done < total):
            return
        self._last = now
        frac = min(max(done / total, 0.0), 1.0) if total else 1.0
        fill = int(round(frac * self.width))
        bar = "#" * fill + "-" * (self.width - fill)
        sys.stderr.write(f"\r{stage:<18} [{bar}] {100 * frac:5.1f}%")
        sys.stderr.flush()
        self._drawn = True

    def close(self) -> None:
        """Erase the bar."""
        if self._drawn:
            sys.stderr.write("\r" + " " * (self.width + 30) + "\r")
            sys.stderr.flush()
            self._drawn = False
