"""Figures (communication graph, formation profile, observer, errors, safety) and the
formation's animation.

Figures are made through pyplot (``plt.figure``), so that ``plt.show()``, ``plt.savefig``
and a notebook's inline backend work as with any matplotlib figure; ``use_pyplot(False)``
makes plain :class:`~matplotlib.figure.Figure` objects that pyplot does not hold (servers,
threads, batch jobs). Importing this module imports neither pyplot nor a backend; pyplot
is imported when the first figure is made through it. Every plot function draws into a
given ``ax=`` and forwards its ``**kwargs`` to its main artists.
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ._animation import MAX_FRAMES, FormationAnimation
from ._drawing import (
    _CERT_COLOR,
    _EDGE_COLOR,
    _OFF_PYPLOT,
    _PAPER_COLOR,
    _TARGET_COLOR,
    FOLLOWER_COLOR,
    LEADER_COLOR,
    _axis_labels,
    _circular_layout,
    _collection_kw,
    _curve,
    _edge_collection,
    _figure_and_axes,
    _finite_max,
    _follower_ids,
    _formation_of,
    _is_3d,
    _label_agents,
    _legend_columns,
    _line_kw,
    _log_limits,
    _new_figure,
    _orient_3d,
    _padded_limits,
    _points,
    _positive,
    _role_handles,
    _roles,
    _root_figure,
    _segments,
    _series_colors,
    _set_equal,
    _snapshot_indices,
    _snapshots_apart,
    _spring_layout,
    _tex_num,
    _well_separated,
    use_pyplot,
)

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

_FIGURE_NAMES = (
    "graph",
    "formation_profile",
    "observer_states",
    "position_errors",
    "min_distance",
    "lyapunov",
)


# --------------------------------------------------------------------------- figures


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


def plot_observer_states(result: Any, ax: Any = None, **kwargs: Any) -> Figure:
    """Draw the followers' observer states against the leader system's state.

    One panel per component ``k`` of ``eta``: every follower's ``eta_hat_{i,k}`` (thin
    lines, one colour per follower, the same as in :func:`plot_position_errors`) and
    ``eta_k`` (thick black dashed). Components are numbered from 1, agents in the user's
    numbering.

    Parameters
    ----------
    result : Result
        A simulation result.
    ax : matplotlib Axes or sequence of Axes, optional
        One Axes per component of ``eta`` to draw into (a single Axes when ``eta`` has one
        component); a new figure with one panel per component is made when None.
    **kwargs
        Passed to every follower's ``eta_hat`` line (:class:`~matplotlib.lines.Line2D`:
        e.g. ``linewidth``, ``alpha``, ``color``); the leader system's ``eta`` keeps its
        style.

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
    if ax is None:
        fig = _new_figure((9.0, 1.2 + 1.9 * w))
        axes = list(np.atleast_1d(fig.subplots(w, 1, sharex=True, squeeze=False)[:, 0]))
    else:
        axes = [ax] if hasattr(ax, "plot") else list(np.ravel(np.asarray(ax, dtype=object)))
        if len(axes) != w:
            raise ValueError(
                f"ax: {len(axes)} Axes given for {w} components of eta; expected {w} Axes"
            )
        fig = _root_figure(axes[0])
    many = len(ids) > LEGEND_LIMIT
    for k, a in enumerate(axes):
        for m, i in enumerate(ids):
            style = {"color": colors[m], "linewidth": 0.6 if many else 1.0}
            if not many:
                style["label"] = rf"$\hat\eta_{{{i},k}}$"
            a.plot(t, eta_hat[:, m, k], **_line_kw(style, kwargs))
        if many:
            a.plot([], [], color="0.5", lw=0.6, label=f"each of the {len(ids)} followers")
        a.plot(t, eta[:, k], color="k", lw=2.4, ls="--", label=r"$\eta_k$ (leader system)")
        a.set_ylabel(rf"$\eta_{{{k + 1}}}$, $\hat\eta_{{i,{k + 1}}}$")
        a.grid(True, alpha=0.3)
        a.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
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


#: Above this many followers a figure's legend names the group, not each follower.
LEGEND_LIMIT = 24

#: Up to this many agents the graph writes each agent's number on its node.
NUMBERED_AGENTS = 100


def plot_position_errors(
    result: Any, ax: Any = None, log: bool | None = None, **kwargs: Any
) -> Figure:
    """Draw every follower's position error ``|q_i - q_i^*|`` over time.

    Parameters
    ----------
    result : Result
        A simulation result.
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is made when None.
    log : bool, optional
        Logarithmic y-axis. By default it is used when the positive errors span more than
        two decades. Zero and non-finite errors are left out of a log axis.
    **kwargs
        Passed to every follower's line (:class:`~matplotlib.lines.Line2D`: e.g.
        ``linewidth``, ``alpha``, ``color``, ``marker``).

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
    many = len(ids) > LEGEND_LIMIT
    for m, i in enumerate(ids):
        style = {"color": colors[m], "linewidth": 0.6 if many else 1.2}
        if not many:
            style["label"] = rf"$|q_{{{i}}} - q_{{{i}}}^*|$"
        ax.plot(t, data[:, m], **_line_kw(style, kwargs))
    if many:
        # a legend of hundreds of entries says nothing, and each is a mathtext label to
        # typeset: one entry for the followers, and the largest error over them drawn on top
        ax.plot([], [], color="0.5", lw=0.6, label=f"each of the {len(ids)} followers")
        largest = np.nanmax(np.where(np.isfinite(data), data, np.nan), axis=1)
        ax.plot(t, largest, color="k", lw=2.0, label=r"largest, $\max_i |q_i - q_i^*|$")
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
        ncol=1 if many else _legend_columns(len(ids)),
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
    **kwargs: Any,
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
        Axes to draw into; a new figure is made when None.
    **kwargs
        Passed to the simulated distance's line (:class:`~matplotlib.lines.Line2D`: e.g.
        ``color``, ``linewidth``, ``marker``); the bounds keep their styles.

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
    style = {
        "color": "k",
        "linewidth": 1.8,
        "label": r"simulated $\min_{i \neq j}\,|q_i(t) - q_j(t)|$",
        "gid": "min_distance",
    }
    ax.plot(t, dist, **_line_kw(style, kwargs))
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


def plot_lyapunov(result: Any, ax: Any = None, log: bool | None = None, **kwargs: Any) -> Figure:
    """Draw the paper's Lyapunov functions ``V1`` and ``V2`` over time.

    ``V1 = s_f^T M_f s_f + theta~_f^T Lambda_theta^{-1} theta~_f`` (sliding variables and
    parameter errors) and ``V2 = eta~_f^T P_f eta~_f`` (observer errors). A function with
    positive samples is drawn on a log axis, its zero, negative and NaN samples left out
    (``V2`` is NaN where ``P_f`` is not available). A function that is zero at every
    sample, or zero to rounding (its states ``s_f``, ``theta~_f``, resp. ``eta~_f`` below
    ``1e-10`` of the states' scale), is drawn as the flat line it is, on a linear axis,
    with a note saying so; on a log axis shared with the other function it is named in the
    legend only.

    Parameters
    ----------
    result : Result
        A simulation result.
    ax : matplotlib Axes, optional
        A single Axes to draw both curves into; by default a new figure with one panel for
        each function.
    log : bool, optional
        Log axes for functions with positive samples (the default); ``False`` draws every
        function on a linear axis.
    **kwargs
        Passed to both functions' lines (:class:`~matplotlib.lines.Line2D`: e.g.
        ``linewidth``, ``marker``, ``color``); their gids are ``"V1"`` and ``"V2"``.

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
        fig = _new_figure((9.0, 6.0))
        axes = list(fig.subplots(2, 1, sharex=True))
    else:
        fig, axes = _root_figure(ax), [ax, ax]
    single = axes[0] is axes[1]
    log = True if log is None else bool(log)
    xmax = t[-1] if t[-1] > t[0] else t[0] + 1.0
    kinds = [_lyapunov_kind(result, name, v) for name, v, _, _ in series]
    shared_log = single and log and "positive" in kinds
    drawn = []
    for (name, v, label, color), kind, a in zip(series, kinds, axes):
        gid = name.replace("_", "")
        style = {"color": color, "linewidth": 1.6, "label": label, "gid": gid}
        if kind == "missing":
            if not single:
                a.text(
                    0.5,
                    0.5,
                    f"${name}$ not available (no finite samples)",
                    transform=a.transAxes,
                    ha="center",
                    va="center",
                    color="0.4",
                )
                a.set_ylim(0.0, 1.0)
                a.set_ylabel(f"${name}$")
            continue
        if kind in ("zero", "rounding"):
            finite = v[np.isfinite(v)]
            largest = float(np.abs(finite).max())
            what = "at every sample" if kind == "zero" else "to rounding"
            note = f"${name} = 0$ {what}"
            if kind == "rounding":
                note += f" (largest |sample| {_tex_num(largest)})"
            if shared_log:  # a log axis cannot show 0: name it in the legend
                style["label"] = f"{label}: {note}, not on a log axis"
                a.plot([], [], **_line_kw(style, kwargs))
                continue
            style["label"] = f"{label} $\\equiv 0$"
            a.plot(t, np.where(np.isfinite(v), v, np.nan), **_line_kw(style, kwargs))
            drawn.append(("flat", 0.0, 0.0))
            if not single:
                a.text(0.5, 0.62, note, transform=a.transAxes, ha="center", va="center")
                a.set_ylim(-1.0, 1.0)
                a.set_ylabel(f"${name}$")
                a.legend(loc="upper right", fontsize=9, framealpha=0.9)
            a.grid(True, which="major", alpha=0.3)
            a.set_xlim(t[0], xmax)
            continue
        limits = _log_limits(_positive(v)) if log else None
        data = _positive(v) if limits is not None else np.where(np.isfinite(v), v, np.nan)
        a.plot(t, data, **_line_kw(style, kwargs))
        if limits is not None:
            drawn.append(("log", *limits))
        else:
            drawn.append(("linear", float(np.nanmin(data)), float(np.nanmax(data))))
        if not single:
            if limits is not None:
                a.set_yscale("log")
                a.set_ylim(*limits)
            a.set_ylabel(f"${name}$")
            a.legend(loc="upper right", fontsize=9, framealpha=0.9)
        a.grid(True, which="major", alpha=0.3)
        a.set_xlim(t[0], xmax)
    if single:
        logs = [(lo, hi) for scale, lo, hi in drawn if scale == "log"]
        if shared_log and logs:
            ax.set_yscale("log")
            ax.set_ylim(min(lo for lo, _ in logs), max(hi for _, hi in logs))
        elif drawn and all(scale == "flat" for scale, _, _ in drawn):
            ax.set_ylim(-1.0, 1.0)
        if ax.lines:
            ax.legend(loc="upper right", fontsize=9, framealpha=0.9)
        ax.set_ylabel("$V_1$, $V_2$")
        ax.set_xlim(t[0], xmax)
    axes[-1].set_xlabel("$t$ [s]")
    axes[0].set_title("Lyapunov functions")
    return fig


_ROUNDING = 1e-10


def _lyapunov_kind(result: Any, name: str, v: np.ndarray) -> str:
    """``"missing"`` (no finite sample), ``"zero"`` (every finite sample 0), ``"rounding"``
    (the function's states are zero to rounding at every sample), ``"positive"`` (some
    sample > 0) or ``"nonpositive"``."""
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return "missing"
    if np.all(finite == 0):
        return "zero"
    try:
        if name == "V_2":
            eta = np.asarray(result.eta, dtype=float)
            tilde = np.asarray(result.eta_hat, dtype=float) - eta[:, None, :]
            scale = float(np.max(np.abs(eta), initial=0.0))
            small = float(np.max(np.abs(tilde), initial=0.0)) <= _ROUNDING * max(scale, 1e-300)
        else:
            s = np.asarray(result.s, dtype=float)
            qdot = np.asarray(result.qdot, dtype=float)
            scale = float(np.max(np.abs(qdot), initial=0.0))
            small = float(np.max(np.abs(s), initial=0.0)) <= _ROUNDING * max(scale, 1e-300)
            if small:  # theta~ needs the models: without a scenario, not known to be small
                thetas = [np.asarray(m.theta, dtype=float) for m in result.scenario.model_list()]
                stacked = np.asarray(result.theta_hat.stacked, dtype=float)
                theta = np.concatenate(thetas) if thetas else np.zeros(0)
                scale = float(np.max(np.abs(theta), initial=1.0))
                small = float(np.max(np.abs(stacked - theta), initial=0.0)) <= _ROUNDING * scale
    except (AttributeError, TypeError, ValueError):
        small = False
    if small:
        return "rounding"
    return "positive" if np.any(finite > 0) else "nonpositive"


# --------------------------------------------------------------------------- animation


def animate(
    result: Any,
    path: Any = None,
    fps: float = 20,
    max_frames: int = 100,
    dpi: float = 80,
) -> Any:
    """The formation over time as an animation (a :class:`FormationAnimation`).

    The returned object plays inline when it is the last value of a notebook cell
    (HTML5/JavaScript), and writes files with ``.save("formation.gif")`` (Pillow),
    ``.save("formation.mp4")`` (ffmpeg, where installed) or ``.save("formation.html")``.
    Every frame shows the agents (leaders red, followers blue), the graph's edges, the
    trails travelled so far, the target formation (hollow markers, dashed edges) and the
    time; the view is fixed and of equal scale, 3-D results are drawn in 3-D. No display
    and no pyplot are needed.

    Parameters
    ----------
    result : Result
        A simulation result.
    path : str or os.PathLike, optional
        When given, the animation is written there at once (the suffix chooses the format,
        as in :meth:`FormationAnimation.save`) and the path is returned.
    fps : float, optional
        Frames per second.
    max_frames : int, optional
        At most this many frames (at most :data:`MAX_FRAMES`), evenly subsampled from the
        result's samples: the cost of drawing, and the size of what is embedded inline, is
        bounded by it.
    dpi : float, optional
        Resolution of the frames.

    Returns
    -------
    FormationAnimation or pathlib.Path
        The animation; with ``path``, the file written.
    """
    anim = FormationAnimation(result, fps=fps, max_frames=max_frames, dpi=dpi)
    return anim if path is None else anim.save(path)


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
