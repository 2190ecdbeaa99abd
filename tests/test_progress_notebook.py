"""Progress in a Jupyter notebook: tqdm's bar (``tqdm.auto``) when tqdm is there, the text
bar in the cell's output when it is not, nothing changed on a terminal."""

from __future__ import annotations

import sys
import types
from typing import ClassVar

import bearingrs as br
from bearingrs import _progress


class FakeBar:
    made: ClassVar[list[FakeBar]] = []

    def __init__(self, total, desc, leave):
        self.total, self.desc, self.n, self.closed = total, desc, 0, False
        FakeBar.made.append(self)

    def update(self, k):
        self.n += k

    def close(self):
        self.closed = True


def _kernel(monkeypatch):
    """Pretend to run in a Jupyter kernel: IPython's get_ipython() returns a ZMQ shell."""
    shell = type("ZMQInteractiveShell", (), {})()
    fake = types.ModuleType("IPython")
    fake.get_ipython = lambda: shell  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "IPython", fake)


def test_a_kernel_is_told_from_a_terminal(monkeypatch):
    terminal = types.ModuleType("IPython")
    terminal.get_ipython = lambda: type("TerminalInteractiveShell", (), {})()  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "IPython", terminal)
    assert not _progress._in_notebook()
    assert isinstance(_progress.resolve(None, "x"), _progress.ProgressBar)
    _kernel(monkeypatch)
    assert _progress._in_notebook()


def test_in_a_notebook_the_bar_is_tqdm_and_reaches_the_end(monkeypatch):
    _kernel(monkeypatch)
    bar = _progress.resolve(None, "simulating")
    assert isinstance(bar, _progress.NotebookBar)
    # the bar follows the steps to the total and closes; work done by the first report
    # shows no bar at all
    FakeBar.made.clear()
    bar = _progress.NotebookBar("simulating", FakeBar, delay=0.0)
    for step in (1000, 2500, 5000):
        bar(step, 5000)
    (made,) = FakeBar.made
    assert (made.total, made.n, made.closed, made.desc) == (5000, 5000, True, "simulating")
    quick = _progress.NotebookBar("simulating", FakeBar, delay=0.0)
    quick(5000, 5000)
    assert len(FakeBar.made) == 1
    # and a run reports to it like to any callable
    seen = []
    br.scenarios.seed_example_certified().simulate(
        0.1, 1e-3, 10, progress=lambda s, t: seen.append((s, t))
    )
    assert seen[-1] == (100, 100)


def test_without_tqdm_a_notebook_shows_the_text_bar(monkeypatch):
    _kernel(monkeypatch)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # import fails
    bar = _progress.resolve(None, "simulating")
    assert isinstance(bar, _progress.ProgressBar) and bar.enabled
