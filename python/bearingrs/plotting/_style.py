"""The figures' look and where they are made: the roles' colours, and whether figures are
made through pyplot (:class:`use_pyplot`) or as plain figures."""

from __future__ import annotations

import contextvars

import numpy as np
from matplotlib.figure import Figure

LEADER_COLOR = "#d62728"
"""Colour of leaders in every figure (red, as in the paper)."""
FOLLOWER_COLOR = "#1f77b4"
"""Colour of followers in the graph and formation figures (blue, as in the paper)."""

_EDGE_COLOR = "0.25"
_TARGET_COLOR = "0.45"
_CERT_COLOR = "#2ca02c"
_PAPER_COLOR = "#9467bd"

#: Above this many followers a figure's legend names the group, not each follower.
LEGEND_LIMIT = 24

#: Up to this many agents the graph writes each agent's number on its node.
NUMBERED_AGENTS = 100


# --------------------------------------------------------------------------- pyplot or not

_USE_PYPLOT = True
# set by save_figures for the figures it writes and releases, whatever the setting
_OFF_PYPLOT: contextvars.ContextVar[bool] = contextvars.ContextVar(
    "bearingrs_plotting_off_pyplot", default=False
)


class use_pyplot:
    """Whether the plot functions make their figures through pyplot.

    ``use_pyplot(True)`` (the default state) makes every new figure with ``plt.figure``:
    it shows with ``plt.show()``, inline in a notebook, and stays open in pyplot until
    ``plt.close(fig)``. ``use_pyplot(False)`` makes plain ``Figure`` objects that pyplot
    does not know (no backend chosen, nothing to close; save them with ``fig.savefig``),
    for servers and batch jobs. Called, it changes the setting for the process; used in a
    ``with`` block, it restores the previous setting at the end::

        br.plotting.use_pyplot(False)            # from now on
        with br.plotting.use_pyplot(False):      # only inside the block
            fig = br.plotting.plot_lyapunov(res)

    Figures drawn into a given ``ax=`` belong to that axes' figure either way.
    :func:`save_figures` and animations never use pyplot.
    """

    def __init__(self, enabled: bool):
        if not isinstance(enabled, (bool, np.bool_)):
            from ..errors import InvalidInput

            raise InvalidInput(f"enabled: {enabled!r}; expected True or False")
        global _USE_PYPLOT
        self.previous = _USE_PYPLOT
        self.enabled = bool(enabled)
        _USE_PYPLOT = self.enabled

    def __enter__(self) -> use_pyplot:
        return self

    def __exit__(self, *exc: object) -> None:
        global _USE_PYPLOT
        _USE_PYPLOT = self.previous

    def __repr__(self) -> str:
        return f"use_pyplot({self.enabled})"


def _new_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Figure:
    """A new figure, through pyplot unless :class:`use_pyplot` or :func:`save_figures`
    says otherwise."""
    if _USE_PYPLOT and not _OFF_PYPLOT.get():
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout=layout)
    return Figure(figsize=figsize, layout=layout)
