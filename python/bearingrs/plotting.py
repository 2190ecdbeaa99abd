"""Figures (communication graph, formation profile, observer, errors, safety) and a GIF."""

from __future__ import annotations

import math
import pathlib
from typing import Any, Sequence

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

__all__ = [
    "FOLLOWER_COLOR",
    "LEADER_COLOR",
    "animate",
    "plot_formation_profile",
    "plot_graph",
    "plot_lyapunov",
    "plot_min_distance",
    "plot_observer_states",
    "plot_position_errors",
    "save_figures",
]

LEADER_COLOR = "#d62728"
"""Colour of leaders in every figure (red, as in the paper)."""
FOLLOWER_COLOR = "#1f77b4"
"""Colour of followers in the graph and formation figures (blue, as in the paper)."""

_EDGE_COLOR = "0.25"
_TARGET_COLOR = "0.45"
_CERT_COLOR = "#2ca02c"
_PAPER_COLOR = "#9467bd"
_FIGURE_NAMES = (
    "graph",
    "formation_profile",
    "observer_states",
    "position_errors",
    "min_distance",
    "lyapunov",
)


# --------------------------------------------------------------------------- helpers


def _root_figure(ax: Any) -> Figure:
    fig = ax.figure
    while getattr(fig, "figure", fig) is not fig:  # a SubFigure: go up to the Figure
        fig = fig.figure
    return fig


def _is_3d(ax: Any) -> bool:
    return getattr(ax, "name", "") == "3d"


def _figure_and_axes(ax: Any, figsize: tuple[float, float], projection: str | None = None):
    if ax is not None:
        return _root_figure(ax), ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot(projection=projection)


def _formation_of(obj: Any) -> Any:
    """The formation of a Formation, Scenario or Result (None when there is none)."""
    if hasattr(obj, "edges") and hasattr(obj, "leaders") and hasattr(obj, "followers"):
        return obj
    if hasattr(obj, "formation"):
        return obj.formation
    scenario = getattr(obj, "scenario", None)
    return getattr(scenario, "formation", None)


def _roles(result: Any) -> tuple[list[int], list[int], np.ndarray]:
    """Leaders, followers and edges of a result's agents.

    Without a scenario (e.g. a loaded result) there are no edges; leaders are then the agents
    whose target is their own position at every sample (as :class:`Result` documents)."""
    f = _formation_of(result)
    if f is not None:
        return list(f.leaders), list(f.followers), np.asarray(f.edges, dtype=int).reshape(-1, 2)
    q, tgt = np.asarray(result.q), np.asarray(result.target)
    same = np.all(q == tgt, axis=(0, 2))
    leaders = [i for i in range(q.shape[1]) if same[i]]
    followers = [i for i in range(q.shape[1]) if not same[i]]
    return leaders, followers, np.zeros((0, 2), dtype=int)


def _follower_ids(result: Any) -> list[int]:
    nf = np.asarray(result.eta_hat).shape[1]
    f = _formation_of(result)
    if f is not None and len(f.followers) == nf:
        return list(f.followers)
    _, followers, _ = _roles(result)
    return followers if len(followers) == nf else list(range(nf))


def _series_colors(k: int) -> list[Any]:
    """``k`` distinguishable colours, one per follower, the same in every time plot."""
    from matplotlib import colormaps

    if k <= 10:
        cmap = colormaps["tab10"]
        return [cmap(i) for i in range(k)]
    if k <= 20:
        cmap = colormaps["tab20"]
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [cmap(order[i]) for i in range(k)]
    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.92, k)]


def _finite_max(a: Any) -> float:
    """The largest finite value of ``a`` (``-inf`` when there is none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else -math.inf


def _tex_num(x: float) -> str:
    """``x`` with 3 significant digits as mathtext (``$2.0 \\times 10^{-13}$``)."""
    x = float(x)
    if not math.isfinite(x):
        return f"${x}$"
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"${x:.3g}$"
    mant, exp = f"{x:.2e}".split("e")
    return rf"${float(mant):.3g} \times 10^{{{int(exp)}}}$"


def _legend_columns(entries: int, per_column: int = 12) -> int:
    return max(1, math.ceil(entries / per_column))


def _positive(y: Any) -> np.ndarray:
    """``y`` with non-finite and non-positive values replaced by NaN (for log axes)."""
    y = np.asarray(y, dtype=float)
    return np.where(np.isfinite(y) & (y > 0), y, np.nan)


def _log_limits(values: np.ndarray) -> tuple[float, float] | None:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    return lo / 2.0, hi * 2.0


def _padded_limits(points: np.ndarray, pad: float = 0.06) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis limits of ``points`` ``(..., d)`` with equal scale kept possible: every
    axis spans at least 15 % of the widest one."""
    pts = np.asarray(points, dtype=float).reshape(-1, points.shape[-1])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        d = points.shape[-1]
        return -np.ones(d), np.ones(d)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    widest = float(span.max()) if float(span.max()) > 0 else 1.0
    span = np.maximum(span, 0.15 * widest)
    mid = (lo + hi) / 2.0
    half = span / 2.0 * (1.0 + 2.0 * pad)
    return mid - half, mid + half


def _set_equal(ax: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    if _is_3d(ax):
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(float(x) for x in (hi - lo)))
    else:
        ax.set_aspect("equal", adjustable="box")


def _segments(pos: np.ndarray, edges: np.ndarray) -> np.ndarray:
    if len(edges) == 0:
        return np.zeros((0, 2, pos.shape[-1]))
    return np.stack([pos[edges[:, 0]], pos[edges[:, 1]]], axis=1)


def _edge_collection(ax: Any, segs: np.ndarray, **kw: Any) -> Any:
    if _is_3d(ax):
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        coll = Line3DCollection(list(segs), **kw)
        ax.add_collection3d(coll)
    else:
        coll = LineCollection(list(segs), **kw)
        ax.add_collection(coll)
    return coll


def _points(ax: Any, pts: np.ndarray, **kw: Any) -> Any:
    """A marker-only line through ``pts`` ``(k, d)`` (2-D or 3-D)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, pts.shape[-1])
    if _is_3d(ax):
        (line,) = ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], linestyle="none", **kw)
    else:
        (line,) = ax.plot(pts[:, 0], pts[:, 1], linestyle="none", **kw)
    return line


def _curve(ax: Any, pts: np.ndarray, **kw: Any) -> Any:
    if _is_3d(ax):
        (line,) = ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], **kw)
    else:
        (line,) = ax.plot(pts[:, 0], pts[:, 1], **kw)
    return line


def _set_curve(line: Any, pts: np.ndarray) -> None:
    if pts.shape[-1] == 3:
        line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
    else:
        line.set_data(pts[:, 0], pts[:, 1])


def _axis_labels(ax: Any, dim: int) -> None:
    ax.set_xlabel("$x$ (position)")
    ax.set_ylabel("$y$ (position)")
    if dim == 3 and _is_3d(ax):
        ax.set_zlabel("$z$ (position)")


def _spring_layout(n: int, edges: np.ndarray, iterations: int = 400) -> np.ndarray:
    """A deterministic Fruchterman-Reingold layout in ``[-1, 1]^2`` started on a circle."""
    ang = 2.0 * np.pi * np.arange(n) / max(n, 1) + np.pi / 2.0
    pos = np.c_[np.cos(ang), np.sin(ang)]
    if n <= 2:
        return pos
    adj = np.zeros((n, n))
    for i, j in edges:
        if i != j:
            adj[i, j] = adj[j, i] = 1.0
    k = 1.0 / math.sqrt(n)
    temperature = 0.1
    cooling = temperature / (iterations + 1)
    for _ in range(iterations):
        delta = pos[:, None, :] - pos[None, :, :]
        dist = np.maximum(np.linalg.norm(delta, axis=2), 1e-3)
        force = k * k / dist**2 - adj * dist / k
        np.fill_diagonal(force, 0.0)
        disp = np.einsum("ij,ijk->ik", force, delta)
        length = np.maximum(np.linalg.norm(disp, axis=1), 1e-9)
        pos += disp * (np.minimum(length, temperature) / length)[:, None]
        temperature -= cooling
    pos -= pos.mean(axis=0)
    scale = np.abs(pos).max()
    return pos / scale if scale > 0 else pos


def _circular_layout(n: int) -> np.ndarray:
    ang = 2.0 * np.pi * np.arange(n) / max(n, 1) + np.pi / 2.0
    return np.c_[np.cos(ang), np.sin(ang)]


def _well_separated(pos: np.ndarray, fraction: float = 0.04) -> bool:
    """Whether no two of ``pos`` are closer than ``fraction`` of the drawing's size."""
    pos = np.asarray(pos, dtype=float)
    if len(pos) < 2 or not np.all(np.isfinite(pos)):
        return False
    size = float(np.linalg.norm(pos.max(axis=0) - pos.min(axis=0)))
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    d[np.diag_indices(len(pos))] = np.inf
    return size > 0 and float(d.min()) > fraction * size


def _snapshot_indices(k: int, count: int) -> np.ndarray:
    count = max(1, min(int(count), k))
    return np.unique(np.round(np.linspace(0, k - 1, count)).astype(int))


def _role_handles(marker_size: float = 7.0) -> list[Line2D]:
    return [
        Line2D([], [], color=LEADER_COLOR, marker="o", ls="none", ms=marker_size, label="leader"),
        Line2D(
            [], [], color=FOLLOWER_COLOR, marker="o", ls="none", ms=marker_size, label="follower"
        ),
    ]


# --------------------------------------------------------------------------- figures


def plot_graph(formation: Any, positions: Any = None, ax: Any = None) -> Figure:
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
        Axes to draw into (3-D axes for 3-D positions); a new Figure is made when None.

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
    _edge_collection(ax, _segments(pos, edges), colors=_EDGE_COLOR, linewidths=1.2, zorder=1)
    node = 380 if n <= 12 else 260 if n <= 30 else 120
    font = 10 if n <= 12 else 8
    colors = [LEADER_COLOR if i in leaders else FOLLOWER_COLOR for i in range(n)]
    coords = [pos[:, k] for k in range(dim)]
    kw: dict[str, Any] = {"depthshade": False} if dim == 3 else {}
    ax.scatter(*coords, s=node, c=colors, edgecolors="white", linewidths=1.2, zorder=3, **kw)
    for i in range(n):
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


def plot_formation_profile(result: Any, snapshots: int = 5, ax: Any = None) -> Figure:
    """Draw the trajectories of all agents with formation snapshots and the target shape.

    Each snapshot shows the agents (leaders red, followers blue) joined by the graph's edges
    (solid) and, at the same time, the target formation ``q*`` (hollow markers, dashed
    edges), labelled with its time. Agent numbers are written at the last snapshot. 3-D
    formations are drawn in 3-D axes; the scale is equal on every axis.

    Parameters
    ----------
    result : Result
        A simulation result (its scenario supplies the edges and the roles).
    snapshots : int, optional
        Number of snapshots, evenly spaced in time from the first sample to the last.
    ax : matplotlib Axes, optional
        Axes to draw into (3-D axes for a 3-D result, else only ``x, y`` are drawn).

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
        _curve(ax, q[:, i], color=role_color.get(i, "0.3"), lw=0.9, alpha=0.55, zorder=1)
    anchor = int(np.nanargmax(np.nanmean(q[idx, :, -1], axis=0)))  # the highest agent
    label_box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}
    for m, k in enumerate(idx):
        alpha = 0.45 + 0.55 * (m + 1) / len(idx)
        _edge_collection(
            ax, _segments(tgt[k], edges), colors=_TARGET_COLOR, linewidths=1.0, linestyles="--"
        )
        _edge_collection(
            ax, _segments(q[k], edges), colors=_EDGE_COLOR, linewidths=1.0, alpha=0.8 * alpha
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
            mid = np.nanmean(q[k], axis=0)
            where = (mid[0], mid[1], np.nanmax(pts[:, 2]) + 0.06 * span.max())
            ax.text(*where, label, ha="center", va="bottom", fontsize=9, bbox=label_box)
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
    handles = [
        *_role_handles(6.0),
        Line2D([], [], color="0.4", lw=0.9, alpha=0.7, label="trajectory"),
        Line2D([], [], color=_EDGE_COLOR, lw=1.1, label="formation (edges)"),
        Line2D(
            [], [], color=_TARGET_COLOR, lw=1.0, ls="--", marker="o", mfc="none", label="target"
        ),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.09 if dim == 2 else 0.02),
        ncol=len(handles),
        frameon=False,
    )
    return fig


def _label_agents(ax: Any, pos: np.ndarray, role_color: dict[int, str], span: np.ndarray) -> None:
    """Write the agent numbers beside ``pos``; agents at the same spot share one label."""
    tol = 0.01 * float(np.max(span))
    done: set[int] = set()
    offset = np.zeros(pos.shape[1])
    offset[0] = 0.012 * float(np.max(span))
    for i in range(len(pos)):
        if i in done:
            continue
        near = [j for j in range(len(pos)) if np.linalg.norm(pos[j] - pos[i]) <= tol]
        done.update(near)
        colors = {role_color.get(j, "0.3") for j in near}
        color = colors.pop() if len(colors) == 1 else "0.15"
        ax.text(*(pos[i] + offset), ",".join(map(str, near)), fontsize=8, color=color, zorder=6)


def _orient_3d(ax: Any, q: np.ndarray) -> None:
    """A view in which the main horizontal motion runs along the screen's diagonal, and
    fewer ticks on the short axes."""
    from matplotlib.ticker import MaxNLocator

    shift = np.nanmean(q[-1], axis=0) - np.nanmean(q[0], axis=0)
    if np.hypot(shift[0], shift[1]) > 1e-12:
        azim = math.degrees(math.atan2(shift[1], shift[0])) - 35.0
    else:
        azim = -60.0
    ax.view_init(elev=28.0, azim=azim)
    spans = np.array([np.ptp(ax.get_xlim3d()), np.ptp(ax.get_ylim3d()), np.ptp(ax.get_zlim3d())])
    for axis, span in zip((ax.xaxis, ax.yaxis, ax.zaxis), spans):
        axis.set_major_locator(MaxNLocator(max(2, round(6 * span / spans.max()))))
    ax.xaxis.labelpad = 10
    if spans.max() > 3.0 * spans.min():  # a long box: use more of the square 3-D axes
        ax.set_box_aspect(tuple(float(x) for x in spans), zoom=1.2)


def plot_observer_states(result: Any, axes: Sequence[Any] | None = None) -> Figure:
    """Draw the followers' observer states against the leader system's state.

    One panel per component ``k`` of ``eta``: every follower's ``eta_hat_{i,k}`` (thin
    lines, one colour per follower, the same as in :func:`plot_position_errors`) and
    ``eta_k`` (thick black dashed). Components are numbered from 1, agents in the user's
    numbering.

    Parameters
    ----------
    result : Result
        A simulation result.
    axes : sequence of matplotlib Axes, optional
        One Axes per component of ``eta`` to draw into; a new Figure is made when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the panels.
    """
    t = np.asarray(result.t, dtype=float)
    eta = np.asarray(result.eta, dtype=float)
    eta_hat = np.asarray(result.eta_hat, dtype=float)
    w = eta.shape[1]
    ids = _follower_ids(result)
    colors = _series_colors(len(ids))
    if axes is None:
        fig = Figure(figsize=(9.0, 1.2 + 1.9 * w), layout="constrained")
        axes = list(np.atleast_1d(fig.subplots(w, 1, sharex=True, squeeze=False)[:, 0]))
    else:
        axes = list(axes)
        if len(axes) != w:
            raise ValueError(f"axes: {len(axes)} given for {w} components of eta")
        fig = _root_figure(axes[0])
    for k, ax in enumerate(axes):
        for m, i in enumerate(ids):
            ax.plot(t, eta_hat[:, m, k], color=colors[m], lw=1.0, label=rf"$\hat\eta_{{{i},k}}$")
        ax.plot(t, eta[:, k], color="k", lw=2.4, ls="--", label=r"$\eta_k$ (leader system)")
        ax.set_ylabel(rf"$\eta_{{{k + 1}}}$, $\hat\eta_{{i,{k + 1}}}$")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    axes[-1].set_xlabel("$t$ [s]")
    axes[0].set_title("States of the distributed observer")
    handles, labels = axes[0].get_legend_handles_labels()
    handles, labels = handles[-1:] + handles[:-1], labels[-1:] + labels[:-1]
    axes[0].legend(
        handles,
        labels,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        ncol=_legend_columns(len(labels), max(6, 2 * w)),
        frameon=False,
        borderaxespad=0.0,
        fontsize=9,
    )
    return fig


def plot_position_errors(result: Any, ax: Any = None, log: bool | None = None) -> Figure:
    """Draw every follower's position error ``|q_i - q_i^*|`` over time.

    Parameters
    ----------
    result : Result
        A simulation result.
    ax : matplotlib Axes, optional
        Axes to draw into; a new Figure is made when None.
    log : bool, optional
        Logarithmic y-axis. By default it is used when the positive errors span more than
        two decades. Zero and non-finite errors are left out of a log axis.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the drawing.
    """
    t = np.asarray(result.t, dtype=float)
    err = np.asarray(result.position_error, dtype=float)
    ids = _follower_ids(result)
    colors = _series_colors(len(ids))
    fig, ax = _figure_and_axes(ax, (9.0, 4.8))
    pos = _positive(err)
    limits = _log_limits(pos)
    if log is None:
        log = limits is not None and limits[1] / limits[0] > 400.0
    if limits is None:  # no positive error: a log axis has nothing to show
        log = False
    data = pos if log else np.where(np.isfinite(err), err, np.nan)
    for m, i in enumerate(ids):
        ax.plot(t, data[:, m], color=colors[m], lw=1.2, label=rf"$|q_{{{i}}} - q_{{{i}}}^*|$")
    if log and limits is not None:
        ax.set_yscale("log")
        ax.set_ylim(*limits)
    else:
        top = float(np.nanmax(data)) if np.any(np.isfinite(data)) else 0.0
        ax.set_ylim(0.0, top * 1.05 if top > 0 else 1.0)
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.set_xlabel("$t$ [s]")
    ax.set_ylabel(r"$|q_i - q_i^*|$ (position)")
    ax.set_title("Position errors of the followers")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        ncol=_legend_columns(len(ids)),
        frameon=False,
        borderaxespad=0.0,
        fontsize=9,
    )
    return fig


def plot_min_distance(
    result: Any,
    safety_distance: float | None = None,
    certificate: Any = None,
    ax: Any = None,
) -> Figure:
    """Draw the least inter-agent distance over time with the safety distance and bounds.

    With a certificate (:meth:`Scenario.certificate`), also draws the certified lower bound
    ``d* - c e(t)`` (``d*`` the least target distance, ``e(t) = certificate.envelope_at(t)``
    the bound on ``|q~_f(t)|``, ``c = sqrt(2)``, or 1 with a single follower; gid
    ``"certified_bound"``) and the paper's constant bound ``d* - sqrt(n) envelope`` (gid
    ``"paper_bound"``) when it is above 0. Bounds below 0 are named in the legend with their
    value. When the certificate's premises fail the legend says so: the curves are then no
    guarantee.

    Parameters
    ----------
    result : Result
        A simulation result.
    safety_distance : float, optional
        ``gamma``, drawn when positive; defaults to ``certificate.safety_distance`` when a
        certificate is given.
    certificate : Certificate, optional
        Proposition 1 for the result's scenario.
    ax : matplotlib Axes, optional
        Axes to draw into; a new Figure is made when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the drawing.
    """
    t = np.asarray(result.t, dtype=float)
    dist = np.asarray(result.min_distance, dtype=float)
    fig, ax = _figure_and_axes(ax, (9.0, 5.2))
    floor = 0.0
    tops = [_finite_max(dist)]
    ax.plot(
        t,
        dist,
        color="k",
        lw=1.8,
        label=r"simulated $\min_{i \neq j}\,|q_i(t) - q_j(t)|$",
        gid="min_distance",
    )
    gamma = safety_distance
    if gamma is None and certificate is not None:
        gamma = certificate.safety_distance
    if gamma is not None and float(gamma) > 0:  # gamma = 0 would lie on the axis
        gamma = float(gamma)
        ax.axhline(
            gamma,
            color=LEADER_COLOR,
            ls="--",
            lw=1.4,
            label=rf"safety distance $\gamma = {gamma:g}$",
            gid="safety_distance",
        )
        tops.append(gamma)
    title = None
    if certificate is not None:
        nf = np.asarray(result.eta_hat).shape[1]
        c, c_tex = (math.sqrt(2.0), r"\sqrt{2}") if nf > 1 else (1.0, "")
        dstar = float(certificate.target_min_distance)
        bound = dstar - c * np.asarray(certificate.envelope_at(t), dtype=float)
        bmax = _finite_max(bound)
        if not math.isfinite(bmax):
            below = ", not available"
        elif bmax <= floor:
            below = f", below 0 (max {_tex_num(bmax)})"
        else:
            below = ""
        ax.plot(
            t,
            bound,
            color=_CERT_COLOR,
            lw=1.8,
            label=rf"certified bound (sharper) $d^* - {c_tex}\,e(t)${below}"
            "\n"
            r"$e(t) = \mathrm{e}^{-\lambda t}|\tilde q_f(0)|"
            r" + (1 - \mathrm{e}^{-\lambda t})\,\bar D/\lambda \geq |\tilde q_f(t)|$,"
            r" $\lambda = \lambda_{\min}(\mathcal{B}_{ff})$",
            gid="certified_bound",
        )
        tops.append(bmax)
        paper = dstar - math.sqrt(float(certificate.n)) * float(certificate.envelope)
        paper_label = r"paper's bound $d^* - \sqrt{n}\,(|\tilde q_f(0)| + \bar D/\lambda)$"
        if paper > floor:
            ax.axhline(
                paper,
                color=_PAPER_COLOR,
                ls="-.",
                lw=1.4,
                label=f"{paper_label} = {_tex_num(paper)}",
                gid="paper_bound",
            )
            tops.append(paper)
        else:
            ax.plot(
                [],
                [],
                color=_PAPER_COLOR,
                ls="-.",
                lw=1.4,
                label=f"{paper_label} = {_tex_num(paper)}"
                + (", below 0" if math.isfinite(paper) else ", not available"),
                gid="paper_bound_off_axis",
            )
        ax.axhline(
            dstar,
            color=_TARGET_COLOR,
            ls=":",
            lw=1.4,
            label=r"least target distance $d^* = \min_{i \neq j}|q_i^* - q_j^*| = "
            + _tex_num(dstar)[1:],
            gid="target_min_distance",
        )
        tops.append(dstar)
        if not certificate.valid:
            title = "premises fail: not a guarantee"
    top = max([x for x in tops if math.isfinite(x)], default=0.0)
    ax.set_ylim(floor, top * 1.08 if top > floor else 1.0)
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.set_xlabel("$t$ [s]")
    ax.set_ylabel("distance (position units)")
    ax.set_title("Least inter-agent distance")
    ax.grid(True, alpha=0.3)
    legend = ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=1 if certificate is not None else 2,
        frameon=False,
        fontsize=9,
        title=title,
    )
    if title is not None:
        legend.get_title().set_color(LEADER_COLOR)
        legend.get_title().set_fontweight("bold")
    return fig


def plot_lyapunov(result: Any, ax: Any = None) -> Figure:
    """Draw the paper's Lyapunov functions ``V1`` and ``V2`` over time on log axes.

    ``V1 = s_f^T M_f s_f + theta~_f^T Lambda_theta^{-1} theta~_f`` (sliding variables and
    parameter errors) and ``V2 = eta~_f^T P_f eta~_f`` (observer errors). Zero, negative
    and NaN samples (``V2`` is NaN where ``P_f`` is not available) are left out.

    Parameters
    ----------
    result : Result
        A simulation result.
    ax : matplotlib Axes, optional
        A single Axes to draw both curves into; by default a new Figure with one panel for
        each function.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the drawing.
    """
    t = np.asarray(result.t, dtype=float)
    series = [
        (
            "V_1",
            np.asarray(result.V1, dtype=float),
            r"$V_1 = s_f^\top M_f\, s_f + \tilde\theta_f^\top \Lambda_\theta^{-1} \tilde\theta_f$",
            "#1f77b4",
        ),
        (
            "V_2",
            np.asarray(result.V2, dtype=float),
            r"$V_2 = \tilde\eta_f^\top P_f\, \tilde\eta_f$",
            "#ff7f0e",
        ),
    ]
    if ax is None:
        fig = Figure(figsize=(9.0, 6.0), layout="constrained")
        axes = list(fig.subplots(2, 1, sharex=True))
    else:
        fig, axes = _root_figure(ax), [ax, ax]
    single = axes[0] is axes[1]
    xmax = t[-1] if t[-1] > t[0] else t[0] + 1.0
    drawn = []
    for (name, v, label, color), a in zip(series, axes):
        pos = _positive(v)
        limits = _log_limits(pos)
        if limits is None:
            if not single:
                a.text(
                    0.5,
                    0.5,
                    f"${name}$ not available (no positive finite samples)",
                    transform=a.transAxes,
                    ha="center",
                    va="center",
                    color="0.4",
                )
                a.set_ylim(0.0, 1.0)
                a.set_ylabel(f"${name}$")
            continue
        a.plot(t, pos, color=color, lw=1.6, label=label)
        drawn.append(limits)
        if not single:
            a.set_yscale("log")
            a.set_ylim(*limits)
            a.set_ylabel(f"${name}$")
            a.legend(loc="upper right", fontsize=9, framealpha=0.9)
        a.grid(True, which="major", alpha=0.3)
        a.set_xlim(t[0], xmax)
    if single:
        if drawn:
            ax.set_yscale("log")
            ax.set_ylim(min(lo for lo, _ in drawn), max(hi for _, hi in drawn))
            ax.legend(loc="upper right", fontsize=9, framealpha=0.9)
        ax.set_ylabel("$V_1$, $V_2$")
        ax.set_xlim(t[0], xmax)
    axes[-1].set_xlabel("$t$ [s]")
    axes[0].set_title("Lyapunov functions")
    return fig


# --------------------------------------------------------------------------- animation


def _frame_indices(k: int, max_frames: int) -> np.ndarray:
    return _snapshot_indices(k, max(1, int(max_frames)))


def animate(
    result: Any,
    path: Any,
    fps: int = 20,
    max_frames: int = 150,
    dpi: int = 80,
) -> pathlib.Path:
    """Write an animated GIF of the formation with :class:`matplotlib.animation.PillowWriter`.

    Every frame shows the agents (leaders red, followers blue), the graph's edges, the
    trails travelled so far, the target formation (hollow markers, dashed edges) and the
    time in the title. The view is fixed and of equal scale; 3-D results are drawn in 3-D.
    No display is needed.

    Parameters
    ----------
    result : Result
        A simulation result.
    path : str or os.PathLike
        Where to write the GIF.
    fps : int, optional
        Frames per second of the GIF.
    max_frames : int, optional
        At most this many frames, evenly subsampled from the result's samples.
    dpi : int, optional
        Resolution of the frames.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from matplotlib.animation import PillowWriter

    path = pathlib.Path(path)
    q = np.asarray(result.q, dtype=float)
    tgt = np.asarray(result.target, dtype=float)
    t = np.asarray(result.t, dtype=float)
    _, n, dim = q.shape
    leaders, followers, edges = _roles(result)
    lo, hi = _padded_limits(np.concatenate([q, tgt], axis=0), pad=0.05)
    # a fixed layout (no layout engine): the frames do not jitter and each is drawn once
    if dim == 3:
        fig = _fixed_figure((6.4, 6.0))
        ax = fig.add_subplot(projection="3d")
        fig.subplots_adjust(left=0.0, right=0.95, bottom=0.02, top=0.95)
    else:
        span = hi - lo
        width = 6.0
        height = float(np.clip(width * span[1] / span[0], 2.0, 6.0))
        margins = (0.8, 0.25, 0.55, 0.4)  # left, right, bottom, top, inches
        fw, fh = width + margins[0] + margins[1], height + margins[2] + margins[3]
        fig = _fixed_figure((fw, fh))
        ax = fig.add_subplot()
        fig.subplots_adjust(
            left=margins[0] / fw,
            right=1 - margins[1] / fw,
            bottom=margins[2] / fh,
            top=1 - margins[3] / fh,
        )
    _set_equal(ax, lo, hi)
    if dim == 3:
        _orient_3d(ax, q)
    _axis_labels(ax, dim)
    color = {i: LEADER_COLOR for i in leaders} | {i: FOLLOWER_COLOR for i in followers}
    trails = [_curve(ax, q[:1, i], color=color.get(i, "0.3"), lw=0.9, alpha=0.5) for i in range(n)]
    target_edges = _edge_collection(
        ax, _segments(tgt[0], edges), colors=_TARGET_COLOR, linewidths=1.0, linestyles="--"
    )
    formation_edges = _edge_collection(
        ax, _segments(q[0], edges), colors=_EDGE_COLOR, linewidths=1.2
    )
    groups = [(g, c) for g, c in ((leaders, LEADER_COLOR), (followers, FOLLOWER_COLOR)) if g]
    target_marks = [
        _points(ax, tgt[0, g], marker="o", ms=8, mfc="none", mec=c, mew=1.0) for g, c in groups
    ]
    agent_marks = [_points(ax, q[0, g], marker="o", ms=6.5, color=c) for g, c in groups]
    legend = ax.legend(
        handles=[
            *_role_handles(6.0),
            Line2D([], [], color=_EDGE_COLOR, lw=1.2, label="formation"),
            Line2D([], [], color=_TARGET_COLOR, ls="--", marker="o", mfc="none", label="target"),
        ],
        loc="upper left",
        fontsize=8,
        framealpha=0.85,
    )
    title = ax.set_title("")
    dynamic = [*trails, target_edges, formation_edges, *target_marks, *agent_marks]
    if dim == 3:
        legend.set_zorder(10)

    # the axes, ticks and legend do not change: render them once as a background image and
    # draw only the moving artists (and the title) in every frame
    _freeze_background(fig, ax, dynamic, [legend], dpi)

    def draw(k: int) -> None:
        for i, line in enumerate(trails):
            _set_curve(line, q[: k + 1, i])
        target_edges.set_segments(list(_segments(tgt[k], edges)))
        formation_edges.set_segments(list(_segments(q[k], edges)))
        for (g, _), tm, am in zip(groups, target_marks, agent_marks):
            _set_curve(tm, tgt[k, g])
            _set_curve(am, q[k, g])
        title.set_text(f"Formation at t = {t[k]:.2f} s")

    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi):
        for k in _frame_indices(len(t), max_frames):
            draw(int(k))
            writer.grab_frame()
    fig.clear()
    return path


def _fixed_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size)
    if fig.get_layout_engine() is not None:  # rcParams asked for one
        fig.set_layout_engine("none")
    return fig


def _freeze_background(fig: Figure, ax: Any, dynamic: list[Any], static: list[Any], dpi: float):
    """Render ``fig`` without ``dynamic`` at ``dpi`` into an image placed behind the figure's
    artists, then hide what the image shows (the axes' decorations and ``static``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    for a in dynamic:
        a.set_visible(False)
    canvas = FigureCanvasAgg(fig)
    old_dpi = fig.dpi
    fig.dpi = dpi
    canvas.draw()
    background = np.asarray(canvas.buffer_rgba()).copy()
    fig.dpi = old_dpi
    for a in dynamic:
        a.set_visible(True)
    for a in static:
        a.set_visible(False)
    ax.set_axis_off()
    ax.patch.set_visible(False)  # 3-D axes draw their patch even with the axis off
    fig.figimage(background, xo=0, yo=0, origin="upper", zorder=-1)


# --------------------------------------------------------------------------- all at once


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
    carries no scenario (no edges known). Every figure is released after writing.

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
        fig = makers[name]()
        try:
            p = out / f"{name}.png"
            fig.savefig(p, dpi=150)
            paths[name] = p
        finally:
            fig.clear()
    if gif:
        paths["formation"] = animate(result, out / "formation.gif", max_frames=max_frames)
    return paths
