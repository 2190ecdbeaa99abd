"""The robustness study's figures and tables (docs/robustness.md), read off the folders that
``bearingrs sweep scenarios/robustness_NAME.toml --out STUDY/NAME`` writes.

    python docs/robustness_figures.py STUDY [--figures DIR]

reads ``STUDY/NAME/runs.csv`` (and the campaign's tolerance and base from the header of
``STUDY/NAME/runs.jsonl``) for every study below, writes ``DIR/robustness_*.png`` (default
``docs/figures``) and prints the tables of docs/robustness.md, which it also writes to
``STUDY/tables.md``. A study whose folder is missing is left out.

A run *converged* when it did not diverge and the worst follower's position error stays
below the campaign's tolerance from half the horizon on (``convergence_time <= t_final /
2``): a run that is still drifting away at the end, slowly enough to stay finite within its
horizon, does not count.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

ROOT = pathlib.Path(__file__).resolve().parent.parent

#: study -> (swept column, axis label, scale of the axis)
STUDIES = {
    "period": ("communication.period", "sampling period T (s)", "log"),
    "delay": ("communication.delay", "delay tau (s)", "log"),
    "loss": ("communication.loss", "loss rate p", "linear"),
    "position_noise": (
        "communication.position_noise",
        "noise standard deviation (position: length; velocity: length / s)",
        "log",
    ),
    "velocity_noise": (
        "communication.velocity_noise",
        "noise standard deviation (position: length; velocity: length / s)",
        "log",
    ),
    "gain_delay": ("communication.delay", "delay tau (s)", "linear"),
    "gain_period": ("communication.period", "sampling period T (s)", "linear"),
    "lattice_delay": ("communication.delay", "delay tau (s)", "log"),
    "lattice_period": ("communication.period", "sampling period T (s)", "log"),
}
GAIN = "controller.observer_gain"
#: the lag error is fitted as a + b x over FIT_FROM <= x <= FIT_UP_TO (seconds): below
#: FIT_FROM the seed example's lag error is within a factor 10 of its ideal error
FIT_FROM, FIT_UP_TO = 0.005, 0.1
COLORS = {"converged": "tab:blue", "not converged": "tab:orange", "diverged": "tab:red"}


class Study:
    """One campaign's rows, with whether each converged."""

    def __init__(self, folder: pathlib.Path, name: str):
        self.name = name
        self.column, self.label, self.scale = STUDIES[name]
        with (folder / "runs.jsonl").open() as runs:
            header = json.loads(runs.readline())
        spec = header["spec"]
        self.tolerance = float(spec["tolerance"])
        self.base = spec["bases"][0]
        fixed = spec.get("fixed", {})
        self.t_final = float(
            fixed.get("simulation.t_final", self.base.get("simulation", {}).get("t_final", 60.0))
        )
        self.fixed = fixed
        rows = pd.read_csv(folder / "runs.csv")
        ok = rows["status"] == "ok"
        settled = rows["convergence_time"] <= self.t_final / 2
        rows["outcome"] = np.where(
            rows["status"] == "diverged",
            "diverged",
            np.where(ok & settled, "converged", np.where(ok, "not converged", "error")),
        )
        self.rows = rows

    def initial_least_distance(self) -> float:
        """The least distance between two agents at t = 0, from the base's positions."""
        initial = self.base["initial"]
        q = np.vstack([initial["leader_positions"], initial["follower_positions"]])
        d = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1)
        return float(d[np.triu_indices(len(q), 1)].min())

    def lambda_min_laplacian_ff(self) -> float:
        import bearingrs as br

        scenario, _ = br.scenario_file.from_document(json.loads(json.dumps(self.base)))
        return scenario.formation.lambda_min_laplacian_ff()


def fit_lag(rows: pd.DataFrame, column: str) -> dict[str, float]:
    """The least-squares power law ``c x^p`` through the final position errors ``e`` of the
    converged runs with ``FIT_FROM <= x <= FIT_UP_TO``: ``c``, ``p``, its worst relative
    residual, and the least and largest ``e / x`` there."""
    r = rows[
        (rows["outcome"] == "converged")
        & (rows[column] >= FIT_FROM - 1e-12)
        & (rows[column] <= FIT_UP_TO + 1e-12)
    ]
    x = r[column].to_numpy(float)
    y = r["final_position_error"].to_numpy(float)
    p, log_c = np.polyfit(np.log(x), np.log(y), 1)
    c = float(np.exp(log_c))
    return {
        "c": c,
        "p": float(p),
        "residual": float(np.max(np.abs(c * x**p - y) / y)),
        "ratio_min": float((y / x).min()),
        "ratio_max": float((y / x).max()),
    }


def _outcomes(
    ax, rows: pd.DataFrame, column: str, y: str, *, color=None, label="converged", legend=True
):
    """Converged runs as filled dots, runs that did not converge as open circles at their
    value, diverged runs (which have no value) as crosses in a band along the top of a log
    axis (none on a linear one). ``legend=False`` labels nothing."""
    done = rows[rows["outcome"] == "converged"]
    color = color or COLORS["converged"]
    if len(done):
        ax.scatter(
            done[column], done[y], s=18, color=color, label=label if legend else None, zorder=3
        )
    late = rows[rows["outcome"] == "not converged"]
    if len(late):
        ax.scatter(
            late[column],
            late[y],
            s=30,
            facecolors="none",
            edgecolors=COLORS["not converged"],
            lw=1.2,
            label="did not converge (over the tolerance after t_final / 2)" if legend else None,
            zorder=3,
        )
    gone = rows[rows["outcome"] == "diverged"]
    if len(gone) and ax.get_yscale() == "log":
        ax.add_patch(
            Rectangle((0, 0.9), 1, 0.1, transform=ax.transAxes, color="tab:red", alpha=0.07)
        )
        ax.scatter(
            gone[column],
            np.full(len(gone), 0.95),
            marker="x",
            s=30,
            color=COLORS["diverged"],
            transform=ax.get_xaxis_transform(),
            label="diverged (no value; top band)" if legend else None,
            zorder=3,
        )
        for x, n in gone.groupby(column).size().items():
            if n > 1:
                ax.annotate(
                    f"{n} runs",
                    (x, 0.95),
                    xycoords=ax.get_xaxis_transform(),
                    xytext=(6, -3),
                    textcoords="offset points",
                    fontsize=7,
                    color=COLORS["diverged"],
                )


def _headroom(ax, tolerance: float) -> None:
    """Room above the data and the tolerance on a log axis for the band of diverged runs."""
    lo, hi = ax.get_ylim()
    hi = max(hi, 3 * tolerance)
    ax.set_ylim(lo, hi * (hi / lo) ** 0.15)


def _median(ax, rows: pd.DataFrame, column: str, y: str, color: str, label: str) -> None:
    m = rows[rows["status"] == "ok"].groupby(column)[y].median()
    ax.plot(m.index, m.to_numpy(), color=color, lw=1, label=label)


def _fit_line(ax, s: Study) -> None:
    fit = fit_lag(s.rows, s.column)
    x = np.geomspace(FIT_FROM, FIT_UP_TO, 50)
    label = f"fit {fit['c']:.3g} x^{fit['p']:.3f} on [{FIT_FROM}, {FIT_UP_TO}] s"
    ax.plot(x, fit["c"] * x ** fit["p"], color="k", lw=0.8, label=label)


def _distance_axis(ax, study: Study) -> None:
    d0 = study.initial_least_distance()
    ax.axhline(d0, color="0.4", lw=0.8, ls="--", label=f"at t = 0: {d0:.2f}")
    ax.set_ylabel("least inter-agent distance over the run")
    ax.legend(fontsize=7, loc="lower left")


def _panels(ax, bx, s: Study, ideal: float | None, fit: bool) -> None:
    """The final position error (``ax``, log) and the least distance (``bx``) against the
    study's parameter; the parameter's 0 (the ideal case) is the dashed line ``ideal``."""
    rows = s.rows[s.rows[s.column] > 0] if s.scale == "log" else s.rows
    ax.set_yscale("log")
    _outcomes(ax, rows, s.column, "final_position_error")
    if ideal is not None:
        ax.axhline(ideal, color="0.4", lw=0.8, ls="--", label=f"ideal links: {ideal:.2g}")
    if fit:
        _fit_line(ax, s)
    ax.axhline(s.tolerance, color="tab:orange", lw=0.8, ls=":", label=f"tolerance {s.tolerance:g}")
    _headroom(ax, s.tolerance)
    ax.set_ylabel(f"final position error at t = {s.t_final:g} s")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0, 0.89), framealpha=0.9)
    _outcomes(bx, rows, s.column, "min_distance", legend=False)
    _distance_axis(bx, s)
    bx.set_xscale(s.scale)
    bx.set_xlabel(s.label)
    _xlim(bx, rows[s.column])


def _xlim(ax, x: pd.Series) -> None:
    """Every swept value in view (the crosses of diverged runs do not widen the axis)."""
    lo, hi = float(x.min()), float(x.max())
    if ax.get_xscale() == "log":
        ax.set_xlim(lo / 1.4, hi * 1.4)
    else:
        pad = 0.04 * (hi - lo)
        ax.set_xlim(lo - pad, hi + pad)


def _ideal(studies: dict[str, Study], name: str) -> float | None:
    """The ideal run's final position error: the delay study's run with delay 0."""
    if name not in studies:
        return None
    r = studies[name].rows
    r = r[r["communication.delay"] == 0]
    return float(r["final_position_error"].iloc[0]) if len(r) else None


def figure_parameter(studies: dict[str, Study], name: str, path: pathlib.Path) -> None:
    """Final position error (top) and least distance (bottom) against one parameter."""
    s = studies[name]
    fig = Figure(figsize=(6.4, 6.4), layout="constrained")
    ax, bx = fig.subplots(2, 1, sharex=True)
    _panels(ax, bx, s, _ideal(studies, "delay"), fit=True)
    fig.suptitle(_title(s), fontsize=9)
    fig.savefig(path, dpi=130)


def figure_lattice(studies: dict[str, Study], path: pathlib.Path) -> None:
    """:func:`figure_parameter` for the lattice's sweeps, side by side."""
    names = [n for n in ("lattice_delay", "lattice_period") if n in studies]
    fig = Figure(figsize=(5.6 * len(names), 6.4), layout="constrained")
    axes = np.array(fig.subplots(2, len(names), sharex="col")).reshape(2, len(names))
    for k, name in enumerate(names):
        _panels(*axes[:, k], studies[name], _ideal(studies, "lattice_delay"), fit=False)
    fig.suptitle(_title(studies[names[0]]), fontsize=9)
    fig.savefig(path, dpi=130)


def _title(s: Study) -> str:
    extra = ", ".join(f"{k.split('.')[-1]} = {v} s" for k, v in s.fixed.items())
    what = "36-agent lattice" if s.name.startswith("lattice") else "certified seed example"
    return f"{what}, {s.t_final:g} s horizon" + (f", {extra}" if extra else "")


def figure_seeds(studies: dict[str, Study], names: list[str], path: pathlib.Path, labels):
    """Like :func:`figure_parameter` for studies with several communication seeds per value:
    every run a dot, the median over seeds a line."""
    first = studies[names[0]]
    fig = Figure(figsize=(6.4, 6.4), layout="constrained")
    ax, bx = fig.subplots(2, 1, sharex=True)
    ax.set_yscale("log")
    colors = ["tab:blue", "tab:green"]
    for k, name in enumerate(names):
        s = studies[name]
        rows = s.rows if k == 0 else s.rows[s.rows["outcome"] != "diverged"]
        label = f"{labels[k]}: converged run" if labels[k] else "converged run"
        _outcomes(ax, rows, s.column, "final_position_error", color=colors[k], label=label)
        label = f"{labels[k]}: median over seeds" if labels[k] else "median over seeds"
        _median(ax, s.rows, s.column, "final_position_error", colors[k], label)
        _outcomes(bx, s.rows, s.column, "min_distance", color=colors[k], legend=False)
        _median(bx, s.rows, s.column, "min_distance", colors[k], labels[k] or "median over seeds")
    later = pd.concat([studies[n].rows for n in names[1:]] + [first.rows.iloc[:0]])
    _outcomes(ax, later[later["outcome"] == "diverged"], first.column, "final_position_error")
    ax.axhline(
        first.tolerance, color="tab:orange", lw=0.8, ls=":", label=f"tolerance {first.tolerance:g}"
    )
    _headroom(ax, first.tolerance)
    ax.set_ylabel(f"final position error at t = {first.t_final:g} s")
    handles, texts = ax.get_legend_handles_labels()
    unique = dict(zip(texts, handles))  # "did not converge" once
    ax.legend(
        unique.values(),
        unique.keys(),
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(0, 0.89),
        framealpha=0.9,
    )
    _distance_axis(bx, first)
    bx.set_xscale(first.scale)
    bx.set_xlabel(first.label)
    _xlim(bx, pd.concat([studies[n].rows[studies[n].column] for n in names]))
    runs = first.rows.groupby(first.column).size().max()
    fig.suptitle(
        f"{_title(first)}\n{runs} communication seeds per value: runs (dots), median (line)",
        fontsize=9,
    )
    fig.savefig(path, dpi=130)


def largest_converging(s: Study) -> pd.DataFrame:
    """Per gain: the largest value below which every value of the grid converges, the first
    value that does not, the largest converging value of all, and the first divergence."""
    out = []
    for gain, g in s.rows.groupby(GAIN):
        g = g.sort_values(s.column)
        x = g[s.column].to_numpy(float)
        good = (g["outcome"] == "converged").to_numpy()
        first_bad = int(np.argmin(good)) if not good.all() else len(good)
        gone = x[(g["outcome"] == "diverged").to_numpy()]
        out.append(
            {
                "gain": gain,
                "every_below": x[first_bad - 1] if first_bad > 0 else np.nan,
                "first_failure": x[first_bad] if first_bad < len(x) else np.nan,
                "largest": x[good].max() if good.any() else np.nan,
                "first_divergence": gone.min() if len(gone) else np.nan,
            }
        )
    return pd.DataFrame(out)


def figure_gain(studies: dict[str, Study], path: pathlib.Path) -> None:
    """The outcome of every run of the gain grids, and the largest converging delay and
    period against the observer gain, with the paper's gain condition."""
    names = [n for n in ("gain_delay", "gain_period") if n in studies]
    fig = Figure(figsize=(6.0 * len(names), 5.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    for ax, name in zip(axes, names):
        s = studies[name]
        gains = sorted(s.rows[GAIN].unique())
        for outcome, marker in (("converged", "s"), ("not converged", "s"), ("diverged", "x")):
            r = s.rows[s.rows["outcome"] == outcome]
            ax.scatter(
                r[GAIN],
                r[s.column],
                marker=marker,
                s=8,
                color=COLORS[outcome],
                label=f"run {outcome}",
            )
        lc = largest_converging(s)
        ax.plot(
            lc["gain"],
            lc["every_below"],
            "k-o",
            ms=4,
            lw=1.2,
            label="largest, with every smaller converging",
        )
        if (lc["largest"] > lc["every_below"]).any():
            ax.plot(lc["gain"], lc["largest"], "k--^", ms=4, lw=1, label="largest converging")
        mu = 1.0 / (2.0 * s.lambda_min_laplacian_ff())
        left = min(gains) / 1.5
        ax.axvspan(left, mu, color="tab:purple", alpha=0.12, label="paper's gain condition fails")
        ax.axvline(mu, color="tab:purple", lw=1.2, ls="-.")
        ax.text(
            mu * 1.08,
            0.985,
            f"2 lambda_min(L_ff) mu = 1 at mu = {mu:.3f}\n"
            "(the paper's condition holds right of it)",
            transform=ax.get_xaxis_transform(),
            va="top",
            fontsize=7,
            color="tab:purple",
        )
        ax.set_xscale("log")
        ax.set_xlim(left, max(gains) * 1.5)
        ax.set_ylim(0, s.rows[s.column].max() * 1.15)
        ax.set_xlabel("observer gain mu")
        ax.set_ylabel(s.label)
        ax.set_title(f"certified seed example, {s.t_final:g} s horizon", fontsize=9)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
    fig.savefig(path, dpi=130)


def _f(x: float, digits: int = 3) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}g}"


def table_parameter(s: Study) -> str:
    lines = [
        f"| {s.label} | converged | final position error | least distance | convergence time (s) |",
        "|---|---|---|---|---|",
    ]
    for x, g in s.rows.groupby(s.column):
        n_ok = int((g["outcome"] == "converged").sum())
        gone = int((g["outcome"] == "diverged").sum())
        e = g["final_position_error"].dropna()
        d = g["min_distance"].dropna()
        c = g["convergence_time"].dropna()
        err = (
            "-"
            if e.empty
            else (
                _f(e.iloc[0])
                if len(g) == 1
                else f"{_f(e.median())} ({_f(e.min())} to {_f(e.max())})"
            )
        )
        status = f"{n_ok} of {len(g)}" + (f", {gone} diverged" if gone else "")
        lines.append(
            f"| {x:g} | {status} | {err} | {_f(d.min(), 5) if len(d) else '-'} | "
            f"{_f(c.max()) if len(c) else '-'} |"
        )
    return "\n".join(lines)


def table_gain(s: Study) -> str:
    lam = s.lambda_min_laplacian_ff()
    what = s.label.split(" (")[0]
    lines = [
        f"| observer gain | 2 lambda_min(L_ff) mu | largest {what}, every smaller converging | "
        "first that fails | largest converging | first divergence |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in largest_converging(s).iterrows():
        lines.append(
            f"| {r['gain']:g} | {2 * lam * r['gain']:.3g} | {_f(r['every_below'])} | "
            f"{_f(r['first_failure'])} | {_f(r['largest'])} | {_f(r['first_divergence'])} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=pathlib.Path, help="the folder holding one folder per study")
    parser.add_argument("--figures", type=pathlib.Path, default=ROOT / "docs" / "figures")
    args = parser.parse_args(argv)
    studies = {
        name: Study(args.study / name, name)
        for name in STUDIES
        if (args.study / name / "runs.csv").exists()
    }
    if not studies:
        print(f"{args.study}: no study folder with a runs.csv", file=sys.stderr)
        return 1
    args.figures.mkdir(parents=True, exist_ok=True)
    out = []
    for name in ("period", "delay"):
        if name in studies:
            figure_parameter(studies, name, args.figures / f"robustness_{name}.png")
    if "loss" in studies:
        figure_seeds(studies, ["loss"], args.figures / "robustness_loss.png", [""])
    noise = [n for n in ("position_noise", "velocity_noise") if n in studies]
    if noise:
        labels = [n.replace("_", " ") for n in noise]
        figure_seeds(studies, noise, args.figures / "robustness_noise.png", labels)
    if "gain_delay" in studies or "gain_period" in studies:
        figure_gain(studies, args.figures / "robustness_gain.png")
        for name in ("gain_delay", "gain_period"):
            if name in studies:
                out.append(f"## {name} (s)\n\n" + table_gain(studies[name]))
    if "lattice_delay" in studies or "lattice_period" in studies:
        figure_lattice(studies, args.figures / "robustness_lattice.png")
    for name, s in studies.items():
        if not name.startswith("gain"):
            out.append(f"## {name}\n\n" + table_parameter(s))
        if name in ("period", "delay", "lattice_period", "lattice_delay"):
            fit = fit_lag(s.rows, s.column)
            out.append(
                f"{name}: over {FIT_FROM} <= x <= {FIT_UP_TO}, final position error = "
                f"{fit['c']:.4g} x^{fit['p']:.3f} (worst relative residual "
                f"{fit['residual']:.1%}); error / x from {fit['ratio_min']:.4g} to "
                f"{fit['ratio_max']:.4g}"
            )
    text = "\n\n".join(out) + "\n"
    (args.study / "tables.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
