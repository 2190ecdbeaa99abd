"""The small drawing steps the figures and the animation share: matplotlib keyword
handling, limits, layouts, roles and artists."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib import cbook
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ._style import FOLLOWER_COLOR, LEADER_COLOR, _new_figure


def _line_kw(defaults: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` updated by the user's ``Line2D`` keywords (aliases such as ``lw``,
    ``c``, ``ls`` included)."""
    return {**cbook.normalize_kwargs(defaults, Line2D), **cbook.normalize_kwargs(user, Line2D)}


_COLLECTION_ALIASES = {
    "colors": "color",
    "c": "color",
    "edgecolors": "edgecolor",
    "ec": "edgecolor",
    "linewidths": "linewidth",
    "lw": "linewidth",
    "lws": "linewidth",
    "linestyles": "linestyle",
    "ls": "linestyle",
    "dashes": "linestyle",
    "antialiaseds": "antialiased",
    "aa": "antialiased",
}


def _collection_kw(defaults: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` updated by the user's ``LineCollection`` keywords (aliases included)."""
    user = {_COLLECTION_ALIASES.get(k, k): v for k, v in user.items()}
    out = dict(defaults)
    if "edgecolor" in user:
        out.pop("color", None)
    out.update(user)
    return out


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
    fig = _new_figure(figsize)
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


#: Above this many agents a graph without positions is drawn on a circle (a force-directed
#: layout would need ``n^2`` memory per iteration).
SPRING_LIMIT = 2000


def _spring_layout(n: int, edges: np.ndarray, iterations: int = 400) -> np.ndarray:
    """A deterministic Fruchterman-Reingold layout in ``[-1, 1]^2`` started on a circle.

    Each iteration costs ``n^2`` in time and memory: the iterations are cut to a budget of
    about ``4e7 / n^2`` (at least 30), and beyond :data:`SPRING_LIMIT` agents the circle is
    kept as it is."""
    ang = 2.0 * np.pi * np.arange(n) / max(n, 1) + np.pi / 2.0
    pos = np.c_[np.cos(ang), np.sin(ang)]
    if n <= 2 or n > SPRING_LIMIT:
        return pos
    iterations = min(iterations, max(30, int(4e7 / n**2)))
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


def _snapshots_apart(q: np.ndarray, tgt: np.ndarray, least: int, most: int) -> int:
    """How many snapshots, from ``least`` to ``most``, the formation's travel leaves one
    formation size apart (the size: the target's bounding-box diagonal)."""
    centre = np.nanmean(q, axis=1)
    steps = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    travel = float(np.nansum(steps)) if steps.size else 0.0
    first = tgt[0][np.all(np.isfinite(tgt[0]), axis=1)]
    size = float(np.linalg.norm(np.ptp(first, axis=0))) if len(first) else 0.0
    if not (size > 0 and math.isfinite(travel)):
        return least
    return int(np.clip(1 + math.floor(travel / size), least, most))


def _label_agents(ax: Any, pos: np.ndarray, role_color: dict[int, str], span: np.ndarray) -> None:
    """Write the agent numbers beside ``pos``; agents at the same spot share one label."""
    tol = 0.01 * float(np.max(span))
    done: set[int] = set()
    offset = np.zeros(pos.shape[1])
    offset[0] = (0.012 if len(offset) == 2 else 0.025) * float(np.max(span))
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
        ax.set_box_aspect(tuple(float(x) for x in spans), zoom=1.1)
