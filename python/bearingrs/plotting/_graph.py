"""Figures of the formation in space: the communication graph and the formation's
profile over time."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ._drawing import (
    _axis_labels,
    _circular_layout,
    _collection_kw,
    _curve,
    _edge_collection,
    _figure_and_axes,
    _formation_of,
    _is_3d,
    _label_agents,
    _line_kw,
    _orient_3d,
    _padded_limits,
    _points,
    _role_handles,
    _roles,
    _segments,
    _set_equal,
    _snapshot_indices,
    _snapshots_apart,
    _spring_layout,
)
from ._style import (
    _EDGE_COLOR,
    _TARGET_COLOR,
    FOLLOWER_COLOR,
    LEADER_COLOR,
    NUMBERED_AGENTS,
)


def plot_graph(formation: Any, positions: Any = None, ax: Any = None, **kwargs: Any) -> Figure:
    """Draw the communication graph: leaders red, followers blue, edges, agent numbers.

    Parameters
    ----------
    formation : Formation (or a Scenario or Result carrying one)
        The graph and the roles of the agents.
    positions : array-like or str, optional
        Where to draw the agents: ``(n, 2)`` or ``(n, 3)`` positions of every agent; or
        ``(n_l, d)`` positions of the leaders only, in which case the agents are drawn at the
        target ``formation.target(positions)``; or ``"spring"`` (the default when None, a
        deterministic force-directed layout) or ``"circular"``. Physical positions keep
        their axes (equal scale); a layout hides them.
    ax : matplotlib Axes, optional
        Axes to draw into (3-D axes for 3-D positions); a new figure is made when None.
    **kwargs
        Passed to the edges' :class:`~matplotlib.collections.LineCollection` (e.g.
        ``color``, ``linewidth``, ``linestyle``, ``alpha``); the agents keep their roles'
        colours.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the drawing.
    """
    f = _formation_of(formation)
    if f is None:
        raise ValueError("plot_graph needs a Formation (or a Scenario or Result with one)")
    n, leaders = f.n, set(f.leaders)
    edges = np.asarray(f.edges, dtype=int).reshape(-1, 2)
    physical = True
    if positions is None or isinstance(positions, str):
        layout = positions or "spring"
        if layout not in ("spring", "circular"):
            raise ValueError(f"positions: {layout!r}; expected an array, 'spring' or 'circular'")
        pos = _spring_layout(n, edges) if layout == "spring" else _circular_layout(n)
        physical = False
    else:
        pos = np.asarray(positions, dtype=float)
        if pos.ndim != 2 or pos.shape[1] not in (2, 3):
            raise ValueError(f"positions: shape {pos.shape}; expected (n, 2) or (n, 3)")
        if pos.shape[0] == len(f.leaders) and pos.shape[0] != n:
            pos = np.asarray(f.target(pos), dtype=float)
        if pos.shape[0] != n:
            raise ValueError(
                f"positions: {pos.shape[0]} rows; expected {n} agents or {len(f.leaders)} leaders"
            )
    dim = pos.shape[1]
    if ax is not None and (dim == 3) != _is_3d(ax):
        pos = pos[:, :2] if dim == 3 else np.c_[pos, np.zeros(n)]
        dim = pos.shape[1]
    lo, hi = _padded_limits(pos, pad=0.12)
    if dim == 3:
        size = (6.4, 5.6)
    else:
        width = 5.2
        height = float(np.clip(width * (hi[1] - lo[1]) / (hi[0] - lo[0]), 2.4, 6.0))
        size = (width + 0.8, height + (1.5 if physical else 1.0))
    fig, ax = _figure_and_axes(ax, size, "3d" if dim == 3 else None)
    edge_kw = _collection_kw({"color": _EDGE_COLOR, "linewidth": 1.2, "zorder": 1}, kwargs)
    _edge_collection(ax, _segments(pos, edges), **edge_kw)
    node = 380 if n <= 12 else 260 if n <= 30 else 120
    font = 10 if n <= 12 else 8
    colors = [LEADER_COLOR if i in leaders else FOLLOWER_COLOR for i in range(n)]
    coords = [pos[:, k] for k in range(dim)]
    kw: dict[str, Any] = {"depthshade": False} if dim == 3 else {}
    ax.scatter(*coords, s=node, c=colors, edgecolors="white", linewidths=1.2, zorder=3, **kw)
    # agent numbers where they can be read (and typeset in reasonable time)
    for i in range(n if n <= NUMBERED_AGENTS else 0):
        ax.text(
            *pos[i],
            str(i),
            color="white",
            fontsize=font,
            fontweight="bold",
            ha="center",
            va="center",
            zorder=4,
        )
    _set_equal(ax, lo, hi)
    if physical:
        _axis_labels(ax, dim)
    elif dim == 2:
        ax.set_axis_off()
    ax.set_title(f"Communication graph ({n} agents, {len(edges)} edges)")
    ax.legend(
        handles=_role_handles(9.0),
        loc="upper center",
        bbox_to_anchor=(0.5, -0.16 if physical and dim == 2 else 0.0),
        ncol=2,
        frameon=False,
    )
    return fig


def plot_formation_profile(
    result: Any,
    snapshots: int | None = None,
    ax: Any = None,
    *,
    labels: bool | None = None,
    **kwargs: Any,
) -> Figure:
    """Draw the trajectories of all agents with formation snapshots and the target shape.

    Each snapshot shows the agents (leaders red, followers blue) joined by the graph's edges
    (solid) and, at the same time, the target formation ``q*`` (hollow markers; in 2-D also
    its edges, dashed), labelled with its time. Agent numbers are written at the last
    snapshot. 3-D formations are drawn in 3-D axes; the scale is equal on every axis.

    Parameters
    ----------
    result : Result
        A simulation result (its scenario supplies the edges and the roles).
    snapshots : int, optional
        Number of snapshots, evenly spaced in time from the first sample to the last. By
        default 5 in 2-D; in 3-D as many (2 to 4) as the formation's travel leaves apart,
        one formation size from the next, so that the snapshots do not overlap.
    ax : matplotlib Axes, optional
        Axes to draw into (3-D axes for a 3-D result, else only ``x, y`` are drawn); a new
        figure is made when None.
    labels : bool, optional
        Write the agent numbers at the last snapshot; by default when there are at most
        30 agents.
    **kwargs
        Passed to every agent's trajectory line (:class:`~matplotlib.lines.Line2D`: e.g.
        ``linewidth``, ``alpha``, ``color``, ``linestyle``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the drawing.
    """
    q = np.asarray(result.q, dtype=float)
    tgt = np.asarray(result.target, dtype=float)
    t = np.asarray(result.t, dtype=float)
    _, n, dim = q.shape
    leaders, followers, edges = _roles(result)
    projected = ax is not None and dim == 3 and not _is_3d(ax)
    if projected:
        q, tgt, dim = q[..., :2], tgt[..., :2], 2
    if snapshots is None:
        snapshots = 5 if dim == 2 else _snapshots_apart(q, tgt, 2, 4)
    if isinstance(snapshots, bool) or not isinstance(snapshots, (int, np.integer)) or snapshots < 1:
        raise ValueError(f"snapshots: {snapshots!r}; expected an integer >= 1")
    if labels is None:
        labels = n <= 30
    idx = _snapshot_indices(len(t), snapshots)
    lo, hi = _padded_limits(np.concatenate([q, tgt], axis=0), pad=0.05)
    span = hi - lo
    if dim == 2:
        hi[1] += 0.07 * span[1]  # room for the time labels above the top snapshot
        span = hi - lo
        width = 8.0
        height = float(np.clip(width * span[1] / span[0], 2.5, 7.5))
        size = (width + 1.0, height + 1.4)
    else:
        size = (8.5, 7.5)
    fig, ax = _figure_and_axes(ax, size, "3d" if dim == 3 else None)
    role_color = {i: LEADER_COLOR for i in leaders} | {i: FOLLOWER_COLOR for i in followers}
    for i in range(n):
        style = {"color": role_color.get(i, "0.3"), "linewidth": 0.9, "alpha": 0.55, "zorder": 1}
        _curve(ax, q[:, i], **_line_kw(style, kwargs))
    anchor = int(np.nanargmax(np.nanmean(q[idx, :, -1], axis=0)))  # the highest agent
    label_box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}
    for m, k in enumerate(idx):
        alpha = 0.45 + 0.55 * (m + 1) / len(idx)
        if dim == 2:  # in 3-D the target's edges would double the lines: markers only
            _edge_collection(
                ax, _segments(tgt[k], edges), colors=_TARGET_COLOR, linewidths=1.0, linestyles="--"
            )
        _edge_collection(
            ax,
            _segments(q[k], edges),
            colors=_EDGE_COLOR,
            linewidths=1.0 if dim == 2 else 0.8,
            alpha=(0.8 if dim == 2 else 0.6) * alpha,
        )
        for group, color in ((leaders, LEADER_COLOR), (followers, FOLLOWER_COLOR)):
            if not group:
                continue
            _points(ax, tgt[k, group], marker="o", ms=7, mfc="none", mec=color, mew=1.0, zorder=2)
            _points(ax, q[k, group], marker="o", ms=5.5, color=color, alpha=alpha, zorder=3)
        label = f"t = {t[k]:.3g} s"
        pts = np.concatenate([q[k], tgt[k]])
        if dim == 2:
            ax.annotate(
                label,
                xy=(q[k, anchor, 0], np.nanmax(pts[:, 1])),
                xytext=(0, 7),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=9,
                bbox=label_box,
                zorder=5,
            )
        else:
            mid = np.nanmean(pts, axis=0)
            where = (mid[0], mid[1], np.nanmax(pts[:, 2]) + 0.06 * span.max())
            ax.text(*where, label, ha="center", va="bottom", fontsize=9, bbox=label_box, zorder=7)
    if labels:
        _label_agents(ax, q[idx[-1]], role_color, span)
    if dim == 3:
        hi[2] += 0.08 * span.max()
        _set_equal(ax, lo, hi)
        _orient_3d(ax, q)
    else:
        _set_equal(ax, lo, hi)
    _axis_labels(ax, dim)
    times = ", ".join(f"{t[k]:.3g}" for k in idx)
    note = ", projected on x-y" if projected else ""
    ax.set_title(f"Formation profile (snapshots at t = {times} s{note})")
    target_style = {"ls": "--"} if dim == 2 else {"ls": "none"}
    handles = [
        *_role_handles(6.0),
        Line2D([], [], color="0.4", lw=0.9, alpha=0.7, label="trajectory"),
        Line2D([], [], color=_EDGE_COLOR, lw=1.1, label="formation (edges)"),
        Line2D(
            [],
            [],
            color=_TARGET_COLOR,
            lw=1.0,
            marker="o",
            mfc="none",
            label="target",
            **target_style,
        ),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        # in 2-D below the tick labels and the axis label, whatever the axes' height
        bbox_to_anchor=(0.5, 0.0 if dim == 2 else 0.02),
        borderaxespad=3.0 if dim == 2 else 0.5,
        ncol=len(handles),
        frameon=False,
    )
    return fig
