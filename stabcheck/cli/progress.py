"""A minimal progress display on standard error (only when it is a terminal)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``Progress(label)(done, total)`` redraws one status line; silent when disabled."""

    def __init__(self, label: str, enabled: bool = True, min_interval: float = 0.1) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.min_interval = min_interval
        self.start = time.monotonic()
        self.last = 0.0

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if done < total and now - self.last < self.min_interval:
            return
        self.last = now
        elapsed = now - self.start
        eta = elapsed / done * (total - done) if done else float("nan")
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                         f"{elapsed:5.1f}s elapsed, {eta:5.1f}s left ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
