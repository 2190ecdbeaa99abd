"""HTML for notebooks: the ``_repr_html_`` of scenarios and results, small tables with the
numbers a person looks at first, and a figure where one says more than the numbers."""

from __future__ import annotations

import base64
import html
import io
import math
from typing import Any, Iterable

import numpy as np

STYLE = "border-collapse:collapse;font-family:monospace;font-size:12px;margin:4px 0;text-align:left"
CELL = "padding:2px 8px;border-bottom:1px solid #ddd"


def number(x: Any) -> str:
    """A number with 6 significant digits (integers and text as they are)."""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "-"
        return f"{x:.6g}"
    return str(x)


def table(rows: Iterable[tuple[Any, ...]], header: tuple[str, ...] | None = None) -> str:
    """An HTML table of ``rows`` (cells escaped; numbers to 6 significant digits)."""
    out = [f'<table style="{STYLE}">']
    if header:
        out.append(
            "<tr>" + "".join(f'<th style="{CELL}">{html.escape(h)}</th>' for h in header) + "</tr>"
        )
    for row in rows:
        out.append(
            "<tr>"
            + "".join(f'<td style="{CELL}">{html.escape(number(c))}</td>' for c in row)
            + "</tr>"
        )
    out.append("</table>")
    return "".join(out)


def figure_png(fig: Any, dpi: int = 80) -> str:
    """``fig`` as an inline ``<img>`` (PNG, base64), drawn without pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}"/>'


def heading(text: str) -> str:
    return f'<div style="font-weight:bold;margin-top:4px">{html.escape(text)}</div>'


def scenario_html(sc: Any, graph: bool = True) -> str:
    """A scenario: formation, leader system, models, gains and settings, and (``graph``,
    up to :data:`GRAPH_AGENTS` agents) its graph."""
    f = sc.formation
    models = sc.model_list()
    kinds: dict[str, int] = {}
    for m in models:
        kinds[type(m).__name__] = kinds.get(type(m).__name__, 0) + 1
    from ._controller import gain_text

    ctrl = sc.controller
    rows = [
        ("agents", f.n),
        ("dimension d", f.dim),
        ("edges", len(f.edges)),
        ("leaders (in order)", ", ".join(str(f.agents[k]) for k in f.leaders)),
        ("followers", f.n_followers),
        ("leader system w", sc.leader.w),
        ("models", ", ".join(f"{k} x {v}" for k, v in kinds.items())),
        ("observer gain mu", ctrl.observer_gain),
        ("k_s", gain_text(ctrl.k_s) if ctrl.per_follower is None else "per follower"),
        ("k_theta", gain_text(ctrl.k_theta) if ctrl.per_follower is None else "per follower"),
    ]
    s = sc.settings
    if s is not None:
        rows.append(("settings", f"t_final={s.t_final:.6g}, dt={s.dt:.6g}, every {s.sample_every}"))
        if s.safety_distance is not None:
            rows.append(("safety distance", s.safety_distance))
    link = getattr(sc, "communication", None)
    rows.append(("communication", "ideal" if link is None or link.ideal else repr(link)))
    out = heading("bearingrs Scenario") + table(rows)
    if graph and f.n <= GRAPH_AGENTS:
        from . import plotting

        # the graph at the target of the initial leader positions, drawn off pyplot
        with plotting.use_pyplot(False):
            fig = plotting.plot_graph(f, np.asarray(f.target(sc.initial.leader_positions)))
        fig.set_size_inches(4.0, 3.2)
        out += figure_png(fig)
    return out


#: Up to this many agents a scenario's HTML shows its graph.
GRAPH_AGENTS = 200


def result_html(result: Any) -> str:
    """A result: its summary numbers, and the position errors over time."""
    summary = result.summary()
    rows = [(k.replace("_", " "), v) for k, v in summary.items()]
    out = heading(f"bearingrs Result ({len(result.t)} samples)") + table(rows)
    if len(result.t) > 1 and result.position_error.size:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4.5, 2.4), layout="constrained")
        ax = fig.add_subplot()
        ax.plot(result.t, result.position_error, linewidth=1.0)
        ax.set_xlabel("t")
        ax.set_ylabel("|q_i - q*_i|")
        ax.set_title("position errors", fontsize=9)
        out += figure_png(fig)
    return out
