"""The formation's animation: inline in a notebook (HTML5/JS), a GIF, an MP4 (ffmpeg) or a
self-contained HTML file, drawn without pyplot.

Every frame is drawn into a fixed figure whose axes, ticks and legend are rendered once as
a background image; only the moving artists are drawn again. The number of frames is
bounded (``max_frames``, at most :data:`MAX_FRAMES`), so an animation of a long run costs
what its frames cost, not what its samples would.
"""

from __future__ import annotations

import pathlib
import tempfile
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ._drawing import (
    _axis_labels,
    _curve,
    _edge_collection,
    _orient_3d,
    _padded_limits,
    _points,
    _role_handles,
    _roles,
    _segments,
    _set_curve,
    _set_equal,
    _snapshot_indices,
)
from ._style import _EDGE_COLOR, _TARGET_COLOR, FOLLOWER_COLOR, LEADER_COLOR

MAX_FRAMES = 1000
"""The most frames an animation may have (each is drawn and, inline, embedded as an
image)."""

_VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi")


def _positive_int(name: str, value: Any, most: int | None = None) -> int:
    from ..errors import InvalidInput

    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InvalidInput(f"{name}: {value!r}; expected an integer >= 1")
    if most is not None and value > most:
        raise InvalidInput(
            f"{name}: {value}; expected at most {most} (each frame is drawn and stored)"
        )
    return int(value)


def _positive_number(name: str, value: Any) -> float:
    from ..errors import InvalidInput

    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))
    if not ok or not (np.isfinite(value) and value > 0):
        raise InvalidInput(f"{name}: {value!r}; expected a finite number > 0")
    return float(value)


class FormationAnimation:
    """The formation of a result over time, as an animation.

    Each frame shows the agents (leaders red, followers blue), the graph's edges, the
    trails travelled so far, the target formation (hollow markers, dashed edges) and the
    time in the title; the view is fixed and of equal scale, 3-D results are drawn in 3-D.

    In a notebook the object plays inline (``_repr_html_``, matplotlib's JavaScript
    player with the frames embedded); :meth:`save` writes a GIF (Pillow), an MP4 or other
    video (ffmpeg, where installed) or a self-contained HTML page. No display and no
    pyplot are needed. Made by :func:`bearingrs.plotting.animate` and
    :meth:`bearingrs.Result.animate`.

    Attributes
    ----------
    result : Result
        The animated result.
    frames : ndarray of int
        The samples shown, at most ``max_frames`` of them evenly spaced from the first
        sample to the last.
    fps : float
        Frames per second.
    dpi : float
        Resolution of the frames.
    """

    def __init__(self, result: Any, *, fps: float = 20, max_frames: int = 100, dpi: float = 80):
        self.result = result
        self.fps = _positive_number("fps", fps)
        self.dpi = _positive_number("dpi", dpi)
        max_frames = _positive_int("max_frames", max_frames, MAX_FRAMES)
        samples = len(np.asarray(result.t))
        if samples == 0:
            from ..errors import InvalidInput

            raise InvalidInput("result: no samples to animate")
        self.frames = _snapshot_indices(samples, max_frames)
        self._html: str | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        return f"FormationAnimation({len(self)} frames, fps={self.fps:g}, dpi={self.dpi:g})"

    def save(
        self, path: Any, *, fps: float | None = None, dpi: float | None = None, writer: Any = None
    ) -> pathlib.Path:
        """Write the animation to ``path`` and return it as a :class:`pathlib.Path`.

        The suffix chooses the format: ``.gif`` (Pillow), ``.html`` (one self-contained
        page, frames embedded), ``.mp4``, ``.m4v``, ``.mov``, ``.mkv``, ``.webm``, ``.avi``
        (ffmpeg, which must be installed: :class:`~bearingrs.errors.OutputError` says so
        otherwise). ``writer``, a :class:`matplotlib.animation.MovieWriter` instance,
        replaces the choice (its own ``fps`` applies).
        """
        from matplotlib import animation

        from ..errors import InvalidInput, OutputError

        p = pathlib.Path(path)
        fps = self.fps if fps is None else _positive_number("fps", fps)
        dpi = self.dpi if dpi is None else _positive_number("dpi", dpi)
        suffix = p.suffix.lower()
        if writer is None:
            if suffix == ".gif":
                writer = animation.PillowWriter(fps=fps)
            elif suffix in (".html", ".htm"):
                writer = animation.HTMLWriter(fps=fps, embed_frames=True, default_mode="loop")
            elif suffix in _VIDEO_SUFFIXES:
                if not animation.writers.is_available("ffmpeg"):
                    raise OutputError(
                        f"path: {p}: writing {suffix} needs ffmpeg, which is not installed; "
                        "save as .gif or .html instead",
                        path=p,
                    )
                writer = animation.FFMpegWriter(fps=fps)
            else:
                raise InvalidInput(
                    f"path: {str(p)!r} has suffix {p.suffix!r}; expected .gif, .html or a "
                    f"video ({', '.join(_VIDEO_SUFFIXES)})"
                )
        try:
            _render(self.result, self.frames, writer, p, dpi)
        except OSError as exc:
            raise OutputError(f"path: {p} cannot be written ({exc})", path=p) from exc
        return p

    def to_jshtml(self, *, fps: float | None = None, default_mode: str = "loop") -> str:
        """The animation as HTML with matplotlib's JavaScript player, every frame embedded
        as an image (what a notebook shows; ``animation.embed_limit`` in rcParams bounds
        its size)."""
        from matplotlib import animation

        fps = self.fps if fps is None else _positive_number("fps", fps)
        with tempfile.TemporaryDirectory() as tmp:
            path = pathlib.Path(tmp, "animation.html")
            writer = animation.HTMLWriter(fps=fps, embed_frames=True, default_mode=default_mode)
            _render(self.result, self.frames, writer, path, self.dpi)
            return path.read_text()

    def to_html5_video(self) -> str:
        """The animation as an HTML5 ``<video>`` tag with the video embedded (needs
        ffmpeg)."""
        import base64

        from ..errors import OutputError

        with tempfile.TemporaryDirectory() as tmp:
            path = self.save(pathlib.Path(tmp, "animation.mp4"))
            data = base64.b64encode(path.read_bytes()).decode("ascii")
        if not data:  # pragma: no cover - ffmpeg wrote nothing
            raise OutputError("ffmpeg wrote an empty video", path="animation.mp4")
        return (
            '<video controls autoplay loop><source type="video/mp4" '
            f'src="data:video/mp4;base64,{data}"></video>'
        )

    def _repr_html_(self) -> str:
        """Plays inline in a notebook (the :meth:`to_jshtml` player, made once)."""
        if self._html is None:
            self._html = self.to_jshtml()
        return self._html


def _render(result: Any, frames: np.ndarray, writer: Any, path: pathlib.Path, dpi: float) -> None:
    """Draw ``frames`` (sample indices) of ``result`` with ``writer`` into ``path``."""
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
    if dim == 3:
        _fit_inside(fig, ax)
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

    try:
        with writer.saving(fig, str(path), dpi):
            for k in frames:
                draw(int(k))
                writer.grab_frame()
    finally:
        fig.clear()


def _fit_inside(fig: Figure, ax: Any, margin: float = 4.0) -> None:
    """Narrow ``ax`` until its labels lie inside the figure (3-D axes keep their aspect, so
    their labels may stick out of a fixed layout)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    width = fig.bbox.width
    for _ in range(3):
        box = ax.get_tightbbox(renderer)
        left = max(0.0, margin - box.x0) / width
        right = max(0.0, box.x1 - (width - margin)) / width
        if left == 0 and right == 0:
            return
        pos = ax.get_position()
        fig.subplots_adjust(left=pos.x0 + left, right=pos.x1 - right)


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
