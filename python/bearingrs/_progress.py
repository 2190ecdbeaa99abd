"""A dependency-free progress bar for long runs, shown only on a terminal."""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO


class ProgressBar:
    """Prints ``label [#####.....]  42%  eta 3.1 s`` on ``stream`` once the work has taken
    longer than ``delay`` seconds, and only when ``stream`` is a terminal."""

    def __init__(self, label: str, stream: TextIO | None = None, delay: float = 1.0):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.delay = delay
        self.start = time.monotonic()
        self.shown = False
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, step: int, total: int) -> None:
        if not self.enabled:
            return
        elapsed = time.monotonic() - self.start
        if elapsed < self.delay and step < total:
            return
        if not self.shown and step >= total:
            return
        self.shown = True
        frac = step / total if total else 1.0
        width = 30
        filled = round(width * frac)
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("inf")
        bar = "#" * filled + "." * (width - filled)
        try:
            self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  eta {eta:6.1f} s")
            if step >= total:
                self.stream.write("\n")
            self.stream.flush()
        except (OSError, ValueError):
            # a terminal gone (closed pipe, closed stream) ends the bar, not the work: an
            # exception from here would stop the run it reports on
            self.enabled = False


def resolve(progress: bool | Callable[[int, int], None] | None, label: str):
    """``None``: a bar on a terminal; ``False``: nothing; ``True``: a bar; a callable:
    called as ``progress(step, total)``."""
    if progress is None:
        return ProgressBar(label)
    if progress is False:
        return None
    if progress is True:
        bar = ProgressBar(label)
        bar.enabled = True
        return bar
    return progress
