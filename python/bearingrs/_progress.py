"""Progress bars for long runs: a dependency-free one on a terminal, and in a Jupyter
notebook tqdm's (``tqdm.auto``, the convention notebook users know) when tqdm is installed,
else the text bar in the cell's output."""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO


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


def _in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (IPython's ZMQ shell)."""
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    try:
        ip = shell.get_ipython()  # type: ignore[attr-defined]
    except Exception:  # pragma: no cover - an IPython without get_ipython
        return False
    return ip is not None and type(ip).__name__ == "ZMQInteractiveShell"


class NotebookBar:
    """tqdm's bar (``tqdm.auto``: a widget in a notebook), made once the work has taken
    longer than ``delay`` seconds, closed at the end."""

    def __init__(self, label: str, factory: Callable[..., Any], delay: float = 1.0):
        self.label = label
        self.factory = factory
        self.delay = delay
        self.start = time.monotonic()
        self.bar: Any = None

    def __call__(self, step: int, total: int) -> None:
        if self.bar is None:
            if time.monotonic() - self.start < self.delay or step >= total:
                return
            self.bar = self.factory(total=total, desc=self.label, leave=True)
        self.bar.update(step - self.bar.n)
        if step >= total:
            self.bar.close()


def _notebook(label: str) -> Any:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        bar = ProgressBar(label)
        bar.enabled = True  # the cell's output shows stderr, though it is not a terminal
        return bar
    return NotebookBar(label, tqdm)


def resolve(progress: bool | Callable[[int, int], None] | None, label: str):
    """``None``: a bar on a terminal or in a notebook; ``False``: nothing; ``True``: a bar;
    a callable: called as ``progress(step, total)``."""
    if progress is None:
        if _in_notebook():
            return _notebook(label)
        return ProgressBar(label)
    if progress is False:
        return None
    if progress is True:
        bar = ProgressBar(label)
        bar.enabled = True
        return bar
    return progress
