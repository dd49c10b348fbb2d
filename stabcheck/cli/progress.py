"""Progress of long commands on standard error: a bar on a terminal, timestamped lines otherwise.

On a terminal the bar is redrawn at most every ``min_interval`` seconds.  When
stderr is not a terminal (a pipeline, a batch job's log), one line
``[2026-12-16 10:00:00] label: 40/100 (40.0%), 12.3 s elapsed, 18.4 s left``
is written every ``log_interval`` seconds, and one at the end, so a long run
is never silent and a log is never flooded.  ``--quiet`` disables both.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

#: seconds between progress lines when stderr is not a terminal
LOG_INTERVAL = 10.0


class Progress:
    """``Progress(label)(done, total)`` or ``Progress(label).fraction(f)`` reports progress.

    ``detail`` is appended to the line (a campaign's rate and failures).
    """

    def __init__(self, label: str, enabled: bool = True, min_interval: float = 0.1,
                 log_interval: float = LOG_INTERVAL, stream: TextIO | None = None) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = min_interval if self.terminal else log_interval
        self.start = time.monotonic()
        self.last = self.start
        self.drawn = False
        self.finished = False

    def __call__(self, done: int | float, total: int | float, detail: str = "") -> None:
        if not self.enabled or self.finished:
            return
        now = time.monotonic()
        complete = done >= total
        if not complete and now - self.last < self.interval:
            return
        self.last = now
        elapsed = now - self.start
        share = done / total if total else 1.0
        eta = elapsed / share * (1 - share) if share > 0 else float("nan")
        count = f"{done}/{total}" if isinstance(done, int) and isinstance(total, int) else ""
        if self.terminal:
            width = 30
            filled = int(width * min(1.0, share))
            self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {count} "
                              f"{100 * share:5.1f}% {elapsed:6.1f}s elapsed, {eta:6.1f}s left"
                              + (f", {detail} " if detail else " "))
            self.drawn = True
            if complete:
                self.stream.write("\n")
        else:
            stamp = time.strftime("%Y-%m-%d %H:%M:%S")
            self.stream.write(f"[{stamp}] {self.label}: {count + ' ' if count else ''}({100 * share:.1f}%), "
                              f"{elapsed:.1f} s elapsed, {eta:.1f} s left" + (f", {detail}" if detail else "") + "\n")
        if complete:
            self.finished = True
        self.stream.flush()

    def fraction(self, share: float) -> None:
        """Report a completed fraction in [0, 1] (the simulator's progress callback)."""
        self(min(max(float(share), 0.0), 1.0), 1.0)

    def close(self) -> None:
        """End the bar's line (if a bar was drawn and not completed)."""
        if self.enabled and self.terminal and self.drawn and not self.finished:
            self.stream.write("\n")
            self.stream.flush()
        self.finished = True
