"""Every figure (and the animation) of a run written to a folder at once."""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np

from ._animation import animate
from ._drawing import (
    _formation_of,
    _well_separated,
)
from ._graph import plot_formation_profile, plot_graph
from ._series import plot_lyapunov, plot_min_distance, plot_observer_states, plot_position_errors
from ._style import (
    _OFF_PYPLOT,
)

_FIGURE_NAMES = (
    "graph",
    "formation_profile",
    "observer_states",
    "position_errors",
    "min_distance",
    "lyapunov",
)


def _graph_positions(result: Any) -> np.ndarray | None:
    """The initial target when its agents are apart, else None (a layout)."""
    tgt = np.asarray(result.target, dtype=float)
    if tgt.ndim == 3 and len(tgt) and _well_separated(tgt[0]):
        return tgt[0]
    return None


def save_figures(
    result: Any,
    out_dir: Any,
    safety_distance: float | None = None,
    certificate: Any = None,
    gif: bool = True,
    *,
    max_frames: int = 150,
) -> dict[str, pathlib.Path]:
    """Write every figure as PNG (dpi 150) and, optionally, the animation as GIF.

    File names are stable: ``graph.png``, ``formation_profile.png``,
    ``observer_states.png``, ``position_errors.png``, ``min_distance.png``,
    ``lyapunov.png`` and ``formation.gif``. The graph is drawn at the initial target when
    its agents are apart, else with a force-directed layout; it is left out when the result
    carries no scenario (no edges known). The figures are made off pyplot, whatever
    :class:`use_pyplot` says, and released after writing: none is left open.

    Parameters
    ----------
    result : Result
        A simulation result.
    out_dir : str or os.PathLike
        Output folder (made when missing).
    safety_distance : float, optional
        ``gamma`` for :func:`plot_min_distance`.
    certificate : Certificate, optional
        Proposition 1 for :func:`plot_min_distance`.
    gif : bool, optional
        Whether to write ``formation.gif`` with :func:`animate`.
    max_frames : int, optional
        At most this many frames in the GIF.

    Returns
    -------
    dict of str to pathlib.Path
        Figure name (file name without extension) to the file written.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    makers = {
        "graph": lambda: plot_graph(_formation_of(result), _graph_positions(result)),
        "formation_profile": lambda: plot_formation_profile(result),
        "observer_states": lambda: plot_observer_states(result),
        "position_errors": lambda: plot_position_errors(result),
        "min_distance": lambda: plot_min_distance(result, safety_distance, certificate),
        "lyapunov": lambda: plot_lyapunov(result),
    }
    if _formation_of(result) is None:
        del makers["graph"]
    paths: dict[str, pathlib.Path] = {}
    for name in _FIGURE_NAMES:
        if name not in makers:
            continue
        token = _OFF_PYPLOT.set(True)
        try:
            fig = makers[name]()
        finally:
            _OFF_PYPLOT.reset(token)
        try:
            p = out / f"{name}.png"
            fig.savefig(p, dpi=150)
            paths[name] = p
        finally:
            fig.clear()
    if gif:
        paths["formation"] = animate(result, out / "formation.gif", max_frames=max_frames)
    return paths
