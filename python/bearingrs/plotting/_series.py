"""Figures over time: observer states, position errors, the least inter-agent distance
against the safety distance and the certificate, and the Lyapunov functions."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ._drawing import (
    _figure_and_axes,
    _finite_max,
    _follower_ids,
    _legend_columns,
    _line_kw,
    _log_limits,
    _positive,
    _root_figure,
    _series_colors,
    _tex_num,
)
from ._style import (
    _CERT_COLOR,
    _PAPER_COLOR,
    _TARGET_COLOR,
    LEADER_COLOR,
    LEGEND_LIMIT,
    _new_figure,
)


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

    With a certificate (:meth:`Scenario.certificate <bearingrs.Scenario.certificate>`),
    also draws the certified lower bound ``d* - c e(t)`` (``d*`` the least target distance,
    ``e(t) = certificate.envelope_at(t)`` the bound on ``|q~_f(t)|``, ``c = sqrt(2)``, or 1
    with a single follower; gid ``"certified_bound"``) and the paper's constant bound
    ``d* - sqrt(n) envelope`` (gid ``"paper_bound"``) when it is above 0. Bounds below 0 are
    named in the legend with their value. When the certificate's premises fail the legend
    says so: the curves are then no guarantee.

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
