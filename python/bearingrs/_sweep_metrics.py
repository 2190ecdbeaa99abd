"""What one run of a campaign computes (its scenario, its metrics, its record) and what a
campaign's rows say about Proposition 1 (the summary and figure of ``bearingrs sweep``)."""

from __future__ import annotations

import copy
import time
from typing import Any, Mapping, Sequence

import numpy as np

from . import scenario_file
from ._convergence import convergence_time
from .errors import InvalidInput, SimulationDiverged, SimulationInterrupted

#: What a run can report. ``certificate`` stands for every column of :data:`CERTIFICATE`.
METRICS = (
    "final_position_error",
    "max_position_error",
    "max_formation_error",
    "min_distance",
    "convergence_time",
    "certificate",
    "wall_time",
)

#: The certificate's columns: Proposition 1's terms and verdicts (see
#: :class:`bearingrs.report.Certificate`) and the two least distances it guarantees,
#: ``paper_bound = target_min_distance - sqrt(n) (|q~_f(0)| + D_bar / lambda_min(B_ff))``
#: and ``sharp_bound = target_min_distance - sqrt(2) max(|q~_f(0)|, D_bar / lambda_min(B_ff))``
#: (``sqrt(2)`` is 1 with one follower), which hold along the whole run when ``valid``.
CERTIFICATE = (
    "safety_distance",
    "target_min_distance",
    "q_tilde0",
    "lambda_min_bff",
    "D_s",
    "D_v",
    "D_bar",
    "envelope",
    "paper_rhs",
    "sharp_rhs",
    "paper_bound",
    "sharp_bound",
    "valid",
    "paper_holds",
    "sharp_holds",
)


def _assign(doc: dict, path: str, value: Any) -> None:
    """Sets (or, for ``None``, removes) the field at ``path`` (dotted; list indices as
    numbers) of ``doc``."""
    parts = path.split(".")
    node: Any = doc
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            try:
                idx = int(part)
                node[idx]
            except (ValueError, IndexError):
                raise InvalidInput(
                    f"{path}: {'.'.join(parts[:depth])} has {len(node)} entries; "
                    f"{part!r} is not one of their indices"
                ) from None
            if last:
                node[idx] = copy.deepcopy(value)
                return
            node = node[idx]
        elif isinstance(node, dict):
            if last:
                if value is None:
                    node.pop(part, None)
                else:
                    node[part] = copy.deepcopy(value)
                return
            node = node.setdefault(part, {})
        else:
            raise InvalidInput(
                f"{path}: {'.'.join(parts[:depth])} is a value, not a table or a list"
            )


def build_document(base: Mapping, overrides: Mapping[str, Any], seed: int, source: str = ""):
    """``(Scenario, Settings, document)`` of one run: ``base`` with ``overrides`` and
    ``[initial].seed = seed``, read by :func:`bearingrs.scenario_file.from_document`."""
    doc = copy.deepcopy(dict(base))
    for k, v in overrides.items():
        _assign(doc, k, v)
    if not isinstance(doc.get("initial"), dict):
        raise InvalidInput(f"{source}: [initial]: missing section")
    doc["initial"]["seed"] = int(seed)
    scenario, settings = scenario_file.from_document(doc, source or "<campaign>")
    return scenario, settings, doc


def nan_metrics(metrics: Sequence[str]) -> dict[str, Any]:
    """Every column of ``metrics`` as NaN (a run that failed before computing them)."""
    out: dict[str, Any] = {}
    for m in metrics:
        if m == "certificate":
            out.update({c: float("nan") for c in CERTIFICATE})
        else:
            out[m] = float("nan")
    return out


def _certificate_columns(cert) -> dict[str, Any]:
    gamma = cert.safety_distance
    bounds = {
        "paper_bound": cert.target_min_distance - (cert.paper_rhs - gamma),
        "sharp_bound": cert.target_min_distance - (cert.sharp_rhs - gamma),
    }
    out: dict[str, Any] = {}
    for c in CERTIFICATE:
        v = bounds[c] if c in bounds else getattr(cert, c)
        out[c] = bool(v) if c in ("valid", "paper_holds", "sharp_holds") else float(v)
    return out


def trajectory_metrics(result, metrics: Sequence[str], tolerance: float) -> dict[str, float]:
    """The per-run numbers of a :class:`bearingrs.Result` (see :func:`sweep`)."""
    out: dict[str, float] = {}
    err = result.position_error
    if "final_position_error" in metrics:
        out["final_position_error"] = float(err[-1].max())
    if "max_position_error" in metrics:
        out["max_position_error"] = float(err.max())
    if "max_formation_error" in metrics:
        out["max_formation_error"] = float(np.sqrt((err**2).sum(axis=1)).max())
    if "min_distance" in metrics:
        out["min_distance"] = float(result.min_distance.min())
    if "convergence_time" in metrics:
        out["convergence_time"] = convergence_time(result.t, err, tolerance)
    return out


class RunStopped(BaseException):
    """Raised inside a run whose campaign is stopping: the run has no result and is not
    recorded. A ``BaseException``, so that no handler meant for a failing run records it."""


def _stopper(stop):
    """A progress callback that ends the run once ``stop`` (a ``threading.Event``) is set."""

    def check(step: int, total: int) -> None:
        if stop.is_set():
            raise RunStopped

    return check


def _simulate(scenarios, settings, tolerance, progress=False):
    """The metrics of runs that differ only in their initial states, simulated as one
    ensemble (member ``k`` is the run of ``scenarios[k]`` alone, bit for bit). One
    indirection so that the tests can make chosen runs fail."""
    if getattr(settings, "method", "rk4") != "rk4":
        # an ensemble is fixed-step RK4: a dopri5 setting is refused, never run as RK4
        raise InvalidInput(
            f"simulation.method: {settings.method!r}; a campaign's runs are RK4 ensembles "
            "(simulate dopri5 runs with Scenario.simulate(method='dopri5'))"
        )
    if not scenarios[0].communication.ideal:
        return _simulate_each(scenarios, settings, tolerance, progress)
    return scenarios[0].simulate_ensemble(
        [s.initial for s in scenarios],
        t_final=settings.t_final,
        dt=settings.dt,
        sample_every=settings.sample_every,
        metrics_only=True,
        tolerance=tolerance,
        progress=progress,
    )


class _Each:
    """The metrics of runs simulated one by one, as an ensemble's read (``status``,
    ``errors``, ``columns``)."""

    def __init__(self, n: int) -> None:
        self.status = ["ok"] * n
        self.errors = [""] * n
        self.columns: dict[str, list[float]] = {m: [float("nan")] * n for m in _FROM_ENSEMBLE}


def _simulate_each(scenarios, settings, tolerance, progress):
    """Runs with communication, which the ensemble engine does not take: one by one, with
    the metrics read off each run's samples (the same samples the ensemble folds)."""
    out = _Each(len(scenarios))
    for k, sc in enumerate(scenarios):
        try:
            result = sc.simulate(
                settings.t_final, settings.dt, settings.sample_every, progress=progress
            )
        except SimulationDiverged as exc:
            out.status[k], out.errors[k] = "diverged", f"SimulationDiverged: {exc}"
            continue
        for m, v in trajectory_metrics(result, _FROM_ENSEMBLE, tolerance).items():
            out.columns[m][k] = v
    return out


#: What :func:`run_tasks` takes from an ensemble member's metrics for each of :data:`METRICS`.
_FROM_ENSEMBLE = (
    "final_position_error",
    "max_position_error",
    "max_formation_error",
    "min_distance",
    "convergence_time",
)


def _shared_key(run) -> tuple:
    """What two runs of a campaign must share to go to one batch: their base and their
    overrides outside ``[initial]``."""
    return (
        run.base,
        sorted((k, repr(v)) for k, v in run.overrides.items() if not k.startswith("initial.")),
    )


def _shared(scenario, settings) -> tuple:
    """What runs must share to be simulated as one ensemble: all but the initial state."""
    models = scenario.models
    return (
        scenario.formation,
        scenario.leader,
        models if not isinstance(models, list) else tuple(models),
        scenario.controller,
        scenario.communication,
        settings.t_final,
        settings.dt,
        settings.sample_every,
    )


def run_task(
    base: Mapping,
    overrides: Mapping[str, Any],
    seed: int,
    metrics: Sequence[str],
    tolerance: float,
    index: int = 0,
    key: str = "",
    inputs: Mapping[str, Any] | None = None,
    stop: Any = None,
) -> dict[str, Any]:
    """Computes one run and returns its record; never raises for a failing run.

    A pure function of its arguments (``wall_time`` aside): the same arguments give the same
    numbers on any machine, thread or worker, alone or in a batch of :func:`run_tasks`. The
    record has ``status`` ``"ok"``, ``"diverged"`` (:class:`~bearingrs.SimulationDiverged`;
    the certificate columns are kept) or ``"error"`` (any other exception, with its type
    and message in ``error``).

    ``stop``, a ``threading.Event`` shared by the runs of one campaign on one process, ends
    the run with ``RunStopped`` (no record) once set, before it starts or at its next
    progress check.
    """
    return run_tasks([(base, overrides, seed, metrics, tolerance, index, key, inputs)], stop)[0]


def run_tasks(tasks: Sequence[tuple], stop: Any = None) -> list[dict[str, Any]]:
    """The records of several runs (each task the arguments of :func:`run_task`), equal to
    theirs one by one: runs that share everything but their initial state (formation,
    leader system, models, gains, run settings) are simulated as one ensemble, with the
    set-up paid once and the members side by side in the core. ``wall_time`` of a run
    simulated in an ensemble is the ensemble's time shared equally among its members."""
    if stop is not None and stop.is_set():
        raise RunStopped
    records: list[dict[str, Any]] = []
    values: list[dict[str, Any]] = []
    groups: dict[tuple, list[tuple[int, Any]]] = {}
    for j, (base, overrides, seed, metrics, tolerance, index, key, inputs) in enumerate(tasks):
        record: dict[str, Any] = {
            "index": int(index),
            "key": key,
            "seed": int(seed),
            "inputs": dict(inputs or {}),
            "status": "ok",
            "error": "",
        }
        records.append(record)
        values.append(nan_metrics(metrics))
        try:
            scenario, settings, _ = build_document(base, overrides, seed, f"run {index}")
            if "certificate" in metrics:
                gamma = settings.safety_distance if settings.safety_distance is not None else 0.0
                values[j].update(_certificate_columns(scenario.certificate(gamma)))
            share = (_shared(scenario, settings), tuple(metrics), float(tolerance))
            groups.setdefault(share, []).append((j, scenario, settings))
        except Exception as exc:  # a failing run is a row, not the end of the campaign
            _failed(record, exc)
    for (share, metrics, tolerance), members in groups.items():
        _simulate_group(members, share, metrics, tolerance, records, values, stop)
    for record, v in zip(records, values):
        record["metrics"] = v
    return records


def _failed(record: dict[str, Any], exc: BaseException) -> None:
    if isinstance(exc, SimulationDiverged):
        record["status"] = "diverged"
        record["error"] = f"SimulationDiverged: {exc}"
    else:
        record["status"] = "error"
        record["error"] = f"{type(exc).__name__}: {exc}"


def _simulate_group(members, share, metrics, tolerance, records, values, stop) -> None:
    """Simulates runs that share everything but their initial state as one ensemble and
    fills in their records; an ensemble refused as a whole (a member's bad input, an
    injected failure) is redone one member at a time, so that only the failing run is
    recorded as failing."""
    scenarios = [sc for _, sc, _ in members]
    settings = members[0][2]
    progress = False if stop is None else _stopper(stop)
    start = time.perf_counter()
    try:
        ensemble = _simulate(scenarios, settings, tolerance, progress=progress)
    except (SimulationInterrupted, RunStopped):
        raise
    except Exception as exc:
        if len(members) > 1:
            for member in members:
                _simulate_group([member], share, metrics, tolerance, records, values, stop)
            return
        _failed(records[members[0][0]], exc)
        return
    wall = (time.perf_counter() - start) / len(members)
    for k, (j, _, _) in enumerate(members):
        status = str(ensemble.status[k])
        if status != "ok":
            records[j]["status"] = status
            records[j]["error"] = ensemble.errors[k]
            continue
        for m in _FROM_ENSEMBLE:
            if m in metrics:
                values[j][m] = float(ensemble.columns[m][k])
        if "wall_time" in metrics:
            values[j]["wall_time"] = wall


# ----------------------------------------------------------------------------------------
# Over a campaign: how the certified least distances compare with the simulated ones


def certificate_summary(frame, by: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Proposition 1 against the simulation, over the finished runs of a campaign (rows with
    ``status == "ok"`` and the ``min_distance`` and certificate columns), one dict per group
    of the columns ``by`` (all runs together when empty).

    For each group: ``runs``; ``paper_certified`` / ``sharp_certified``, how many runs the
    condition certifies at their safety distance; ``paper_violations`` /
    ``sharp_violations``, runs whose premises hold (``valid``) and whose simulated least
    distance is below the bound (a theorem says none); the least and median simulated
    least distance; the median bounds; and, over runs with a positive bound, the median
    and least ratio ``min_distance / bound``. ``*_loss_ratio`` is the median of
    ``(target_min_distance - min_distance) / (target_min_distance - bound)``: the share of
    the distance the bound allows to be lost that the run actually lost (1 would be a tight
    bound).
    """
    ok = frame[frame["status"] == "ok"]
    groups = ok.groupby(list(by), sort=True) if by else [((), ok)]
    out = []
    for key, g in groups:
        row: dict[str, Any] = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        row["runs"] = len(g)
        dist = g["min_distance"].to_numpy(float)
        row["min_distance_least"] = float(dist.min()) if len(g) else float("nan")
        row["min_distance_median"] = float(np.median(dist)) if len(g) else float("nan")
        valid = g["valid"].to_numpy(bool)
        target = g["target_min_distance"].to_numpy(float)
        for form in ("paper", "sharp"):
            bound = g[f"{form}_bound"].to_numpy(float)
            row[f"{form}_certified"] = int(g[f"{form}_holds"].to_numpy(bool).sum())
            # a relative slack for the rounding of the sampled distance and of the bound
            slack = 1e-9 * np.maximum(1.0, np.abs(target))
            row[f"{form}_violations"] = int(np.sum(valid & (dist < bound - slack)))
            row[f"{form}_bound_median"] = float(np.median(bound)) if len(g) else float("nan")
            positive = bound > 0
            ratio = dist[positive] / bound[positive]
            row[f"{form}_positive_bounds"] = int(positive.sum())
            row[f"{form}_ratio_median"] = float(np.median(ratio)) if len(ratio) else float("nan")
            row[f"{form}_ratio_least"] = float(ratio.min()) if len(ratio) else float("nan")
            loss = (target - dist) / (target - bound)
            row[f"{form}_loss_ratio"] = float(np.median(loss)) if len(g) else float("nan")
        out.append(row)
    return out


def summary_markdown(rows: list[dict[str, Any]], by: Sequence[str] = ()) -> str:
    """The rows of :func:`certificate_summary` as a Markdown table."""

    def f(x: Any) -> str:
        if isinstance(x, float):
            return "-" if np.isnan(x) else f"{x:.3g}"
        return str(x)

    head = [
        *by,
        "runs",
        "certified (paper)",
        "certified (sharper)",
        "least d (simulated)",
        "median d",
        "median bound (paper)",
        "median bound (sharper)",
        "median d / bound (sharper, bound > 0)",
        "median loss ratio (paper)",
        "median loss ratio (sharper)",
        "violations (paper, sharper)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            *(f(r[b]) for b in by),
            f(r["runs"]),
            f(r["paper_certified"]),
            f(r["sharp_certified"]),
            f(r["min_distance_least"]),
            f(r["min_distance_median"]),
            f(r["paper_bound_median"]),
            f(r["sharp_bound_median"]),
            f(r["sharp_ratio_median"]),
            f(r["paper_loss_ratio"]),
            f(r["sharp_loss_ratio"]),
            f"{r['paper_violations']}, {r['sharp_violations']}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_certificate(frame, path, by: Sequence[str] = ()) -> None:
    """Two panels over the finished runs: the simulated least distance against each run's
    certified least distance (paper's form hollow, sharper form filled; every point must
    lie above the diagonal when the premises hold), and histograms of the loss ratio."""
    # a bare Figure, as bearingrs.plotting does: no pyplot state, no backend switched
    from matplotlib import rcParams
    from matplotlib.figure import Figure

    ok = frame[frame["status"] == "ok"]
    groups = list(ok.groupby(list(by), sort=True)) if by else [("all runs", ok)]
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    ax, bx = fig.subplots(1, 2)
    colors = rcParams["axes.prop_cycle"].by_key()["color"]
    hi = float(ok["min_distance"].max())
    # bounds far below zero certify nothing and would squeeze the rest: drawn at the edge
    floor = -hi
    lo = max(float(min(ok["paper_bound"].min(), ok["sharp_bound"].min())), floor)
    ax.plot([lo, hi], [lo, hi], color="0.5", lw=1, label="simulated = bound")
    gamma = float(ok["safety_distance"].iloc[0]) if len(ok) else 0.0
    for k, (key, g) in enumerate(groups):
        c = colors[k % len(colors)]
        name = key if isinstance(key, str) else ", ".join(map(str, np.atleast_1d(key)))
        ax.scatter(
            np.maximum(g["paper_bound"], floor),
            g["min_distance"],
            s=9,
            facecolors="none",
            edgecolors=c,
            lw=0.6,
            label=f"{name}: paper",
        )
        ax.scatter(
            np.maximum(g["sharp_bound"], floor),
            g["min_distance"],
            s=7,
            color=c,
            label=f"{name}: sharper",
        )
        target = g["target_min_distance"].to_numpy(float)
        for form, style in (("paper", "--"), ("sharp", "-")):
            loss = (target - g["min_distance"].to_numpy(float)) / (
                target - g[f"{form}_bound"].to_numpy(float)
            )
            bx.hist(
                loss,
                bins=40,
                range=(0, 1),
                histtype="step",
                ls=style,
                color=c,
                label=f"{name}: {'paper' if form == 'paper' else 'sharper'}",
            )
    ax.axvline(gamma, color="k", lw=0.8, ls=":", label=f"gamma = {gamma:g}")
    ax.set_xlabel(f"certified least distance (Proposition 1; below {floor:.3g} drawn at the edge)")
    ax.set_ylabel("simulated least distance")
    ax.legend(fontsize=7, loc="lower right")
    bx.set_xlabel("distance lost / distance the bound allows to lose")
    bx.set_ylabel("runs")
    bx.legend(fontsize=7)
    fig.savefig(path, dpi=130)
