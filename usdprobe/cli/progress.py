"""A progress bar on stderr for long bakes and validations: drawn only on a terminal, after a
short delay, at most ten times a second."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Callable ``(done, total)`` that redraws one stderr line; silent when not a TTY."""

    INTERVAL = 0.1  # seconds between redraws (the last one always draws)

    def __init__(self, label: str, stream=None, delay: float = 0.5, width: int = 30):
        self.label = label
        self.stream = stream or sys.stderr
        self.delay = delay
        self.width = width
        self.started = time.perf_counter()
        self.drawn = False
        self.last = 0.0
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.started < self.delay or (now - self.last < self.INTERVAL and done < total):
            return
        self.last = now
        filled = self.width * done // max(total, 1)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
