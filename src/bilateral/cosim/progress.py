"""A progress bar on stderr: the one drawing routine of every progress bar in the project
(``bilateral simulate``, the campaigns, the report).

A run's bar is a ``progress(k, n, t, t_stop)`` callable for :func:`bilateral.cosim.simulate_system`;
other jobs call :meth:`ProgressBar.draw` themselves.
"""

from __future__ import annotations

import sys
import time
from typing import Optional


class ProgressBar:
    """A progress bar on stderr, shown once a run has taken more than ``delay`` seconds."""

    DELAY = 1.0

    def __init__(self, stream=None, delay: Optional[float] = None, width: int = 30, force: bool = False):
        self.stream = stream or sys.stderr
        self.delay = self.DELAY if delay is None else delay
        self.width = width
        self.enabled = force or getattr(self.stream, "isatty", lambda: False)()
        self.t_start = time.perf_counter()
        self.shown = False
        self._last = 0.0

    def __call__(self, k: int, n: int, t: float, t1: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        el = now - self.t_start
        if el < self.delay or (now - self._last < 0.1 and k < n):
            return
        self._last = now
        frac = k / n if n else 1.0
        eta = el / frac * (1 - frac) if frac > 0 else float("inf")
        self.draw(frac, f"{100 * frac:5.1f}%  t = {t:.4g} s  elapsed {el:.1f} s  eta {eta:.1f} s ")

    def draw(self, frac: float, text: str) -> None:
        """Redraw the bar at ``frac`` (0..1) followed by ``text`` (the one drawing routine of
        every progress bar in the project: runs, campaigns, the report)."""
        fill = int(round(self.width * frac))
        self.stream.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] {text}")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
