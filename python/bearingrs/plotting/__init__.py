"""Figures (communication graph, formation profile, observer, errors, safety) and the
formation's animation.

Figures are made through pyplot (``plt.figure``), so that ``plt.show()``, ``plt.savefig``
and a notebook's inline backend work as with any matplotlib figure; ``use_pyplot(False)``
makes plain :class:`~matplotlib.figure.Figure` objects that pyplot does not hold (servers,
threads, batch jobs). Importing this module imports neither pyplot nor a backend; pyplot
is imported when the first figure is made through it. Every plot function draws into a
given ``ax=`` and forwards its ``**kwargs`` to its main artists.

The rooms: ``_style`` (colours, the pyplot switch), ``_drawing`` (shared drawing steps),
``_graph`` (figures in space), ``_series`` (figures over time), ``_animation`` and
``_saving`` (every figure of a run to files).
"""

from __future__ import annotations

from ._animation import MAX_FRAMES, FormationAnimation, animate
from ._graph import plot_formation_profile, plot_graph
from ._saving import save_figures
from ._series import (
    plot_lyapunov,
    plot_min_distance,
    plot_observer_states,
    plot_position_errors,
)
from ._style import FOLLOWER_COLOR, LEADER_COLOR, use_pyplot

# public constants that `from bearingrs.plotting import *` leaves out
from ._style import LEGEND_LIMIT as LEGEND_LIMIT
from ._style import NUMBERED_AGENTS as NUMBERED_AGENTS

__all__ = [
    "FOLLOWER_COLOR",
    "LEADER_COLOR",
    "MAX_FRAMES",
    "FormationAnimation",
    "animate",
    "plot_formation_profile",
    "plot_graph",
    "plot_lyapunov",
    "plot_min_distance",
    "plot_observer_states",
    "plot_position_errors",
    "save_figures",
    "use_pyplot",
]
