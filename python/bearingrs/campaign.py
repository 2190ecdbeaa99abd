"""Campaigns: parameter sweeps and Monte Carlo over scenarios, on the local cores or on a
Dask cluster, streamed to a file and resumable.

A campaign is a base scenario (or several) plus what varies. Every field is named by its
path in the scenario document of :mod:`bearingrs.scenario_file` (``"controller.k_s"``,
``"initial.follower_positions"``, ``"models.0.theta"``, ``"simulation.dt"``,
``"certificate.safety_distance"``), so a run is fully described by plain data: the base
document, its overrides and its seed. Each run is a pure function of those three, which is
what makes a result independent of where, when and in which order it ran.

Sweep files (TOML) for ``bearingrs sweep``::

    [sweep]    base (a scenario file, relative to this file), seed, runs, metrics, tolerance,
               t_final, dt, sample_every, safety_distance (all but base optional)
    [fixed]    field = value, applied to every run
    [grid]     field = [value, ...], the Cartesian product over all grid fields
    [random]   field = {distribution = "uniform", low, high} or {distribution = "normal",
               mean, std}, drawn for every run from the run's seed

Keys are quoted paths (``"initial.s" = ...``) or tables per section (``[random.initial]``).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import _campaign_stream, _progress
from ._campaign_plan import MAX_RUNS as MAX_RUNS
from ._campaign_plan import MAX_SEED as MAX_SEED
from ._campaign_plan import Campaign, Run, run_seed
from ._campaign_store import _frame, _require_pandas, _runs_file, _Writer, load_runs
from ._sweep_metrics import (
    CERTIFICATE,
    METRICS,
    build_document,
    convergence_time,
    run_task,
    run_tasks,
    trajectory_metrics,
)
from .errors import InvalidInput, OutputError


def sweep(
    base: Any,
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    random: Mapping[str, Mapping[str, Any]] | None = None,
    fixed: Mapping[str, Any] | None = None,
    runs: int = 1,
    seed: int = 0,
    t_final: float | None = None,
    dt: float | None = None,
    sample_every: int | None = None,
    safety_distance: float | None = None,
    metrics: Sequence[str] | None = None,
    tolerance: float = 1.0,
    client: Any = None,
    workers: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
):
    """Runs a campaign of simulations and returns one row per run.

    Parameters
    ----------
    base : Scenario, scenario file path, scenario document, or an iterable of scenarios
        What every run starts from. With several bases, each is swept alike and the
        ``base`` column says which. Run settings (``t_final``, ``dt``, ``sample_every``,
        ``safety_distance``) come from the scenario's file sections and the arguments below.
    grid : dict of field -> list of values
        The Cartesian product over all fields; a field is a path in the scenario document
        (``"controller.observer_gain"``, ``"models.0.theta"``, ``"simulation.dt"``). A value
        may be a distribution table for a field of ``[initial]``; ``None`` removes a field.
    random : dict of field -> distribution table
        ``{"distribution": "uniform", "low": a, "high": b}`` or ``{"distribution":
        "normal", "mean": m, "std": s}``. Fields of ``[initial]`` that scenario files can
        draw (``follower_positions``, with ``around = "target"`` by default, and
        ``follower_velocities``, ``s``, ``eta_hat``, ``eta_tilde``, ``theta_hat``,
        ``theta_tilde``) are drawn by :mod:`bearingrs.scenario_file` from the run's seed;
        any other numeric field is drawn here, with the shape of its base value, and its
        value becomes a column.
    fixed : dict of field -> value
        Applied to every run.
    runs : int
        Draws per grid point (and base).
    seed : int
        The master seed. Run draw ``k`` gets :func:`run_seed` ``(seed, k)``, so a run's
        numbers depend on its inputs and seed only, never on where or in which order it ran.
    t_final, dt, sample_every, safety_distance : optional
        Shorthands for ``fixed["simulation.t_final"]`` etc.
    metrics : list of str, optional
        Any of :data:`METRICS` (default all): ``final_position_error`` (worst follower at the
        last sample), ``max_position_error`` (worst follower over the run),
        ``max_formation_error`` (``max_t |q~_f(t)|``, all followers stacked),
        ``min_distance`` (least distance between any two agents over the samples),
        ``convergence_time`` (:func:`convergence_time` with ``tolerance``), ``certificate``
        (the columns :data:`CERTIFICATE`, at ``safety_distance``, 0 if unset), ``wall_time``
        (seconds in the simulation; the one column that differs between two executions).
    tolerance : float
        Position error below which a run counts as converged.
    client : None, dask.distributed.Client or concurrent.futures.Executor
        ``None`` runs on a thread pool over ``workers`` threads (default: every core; the
        core releases the GIL while it simulates). A Dask client sends every run to its
        cluster.
    workers : int, optional
        Threads of the local pool.
    out : path, optional
        A ``.jsonl`` file, or a directory for ``runs.jsonl``. One JSON line per finished run
        is appended as it finishes; if the file already holds runs of this same campaign (its
        fingerprint in the first line), those are not run again. The file is locked for the
        whole campaign: a second campaign on it, in any process, raises
        :class:`~bearingrs.errors.CampaignBusy`. A file of another campaign, or with a
        damaged line, raises :class:`~bearingrs.errors.InvalidFile` naming the file and the
        line; a last line cut short (a process killed while writing it) is dropped and its
        run done again.
    progress : None, bool or callable
        A bar over runs on a terminal (``None``), none (``False``), or
        ``progress(done, total)``. An exception it raises stops the campaign as Ctrl-C does
        and propagates as itself.

    Stopping: on Ctrl-C (or an exception from ``progress``) runs not started are
    cancelled, runs in flight on the local threads stop within 0.1 s of simulation and are
    not recorded, every finished run is written, and the exception propagates; a rerun with
    the same ``out`` does the rest and gives the numbers of an uninterrupted campaign.

    Returns
    -------
    pandas.DataFrame
        One row per run, ordered by ``index``: ``index``, ``key``, ``seed``, the varied
        inputs, ``status`` (``ok``, ``diverged``, ``error``, or ``lost`` for a Dask task
        whose worker died, which is not recorded and is run again by a rerun), ``error``,
        then the metrics (NaN where a run failed before computing them).
    """
    _require_pandas()
    campaign = (
        base
        if isinstance(base, Campaign)
        else Campaign(
            base,
            grid=grid,
            random=random,
            fixed=fixed,
            runs=runs,
            seed=seed,
            t_final=t_final,
            dt=dt,
            sample_every=sample_every,
            safety_distance=safety_distance,
            metrics=metrics,
            tolerance=tolerance,
        )
    )
    return execute(campaign, client=client, workers=workers, out=out, progress=progress)


def execute(
    campaign: Campaign,
    client: Any = None,
    workers: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
):
    """Runs a :class:`Campaign` (see :func:`sweep` for the arguments) and returns its
    DataFrame.

    Runs are made as they are submitted, a few per worker ahead, never listed. With ``out``,
    the runs file is locked for the whole campaign (a second campaign on it gets
    :class:`~bearingrs.errors.CampaignBusy`) and each finished run is one line written as
    it finishes. When the campaign is stopped (Ctrl-C, an exception raised by ``progress``,
    a failed write), runs not started are cancelled, runs in flight on the local threads
    are stopped within a progress interval (0.1 s of simulation) and are not recorded (a
    rerun does them), every run that finished is written, and the exception propagates as
    it was raised.
    """
    if not isinstance(campaign, Campaign):
        raise InvalidInput(f"campaign: {type(campaign).__name__}; expected a Campaign")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
    ):
        raise InvalidInput(f"workers: {workers!r}; expected an integer >= 1")
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidInput(
            f"progress: {type(progress).__name__}; expected None, True, False or a callable "
            "progress(done, total)"
        )
    if not (client is None or _campaign_stream.is_dask(client) or hasattr(client, "submit")):
        raise InvalidInput(
            f"client: {type(client).__name__}; expected None, a dask.distributed.Client "
            "or a concurrent.futures.Executor"
        )
    writer = _Writer(_runs_file(out) if out is not None else None, campaign)
    own_pool = None
    try:
        records = dict(writer.done)
        total = max(0, len(campaign) - len(records))
        # under the header's fingerprint a record's index says which run it is: the runs
        # done are skipped without being made again
        done_index = {r["index"] for r in writer.done.values()}
        todo = (campaign.run(i) for i in range(len(campaign)) if i not in done_index)
        bar = _progress.resolve(progress, "sweep")
        if client is None:
            own_pool = ThreadPoolExecutor(max_workers=int(workers or os.cpu_count() or 1))
            stream = _campaign_stream.local_stream(campaign, todo, own_pool)
        elif _campaign_stream.is_dask(client):
            stream = _campaign_stream.dask_stream(campaign, todo, client)
        else:
            stream = _campaign_stream.local_stream(campaign, todo, client)
        unwritten = None
        try:
            for done, record in enumerate(stream, 1):
                records[record["key"]] = record
                if record["status"] != "lost":
                    unwritten = record
                    writer.write(record)
                    unwritten = None
                if bar is not None:
                    bar(done, total)
        except BaseException:
            # the record whose line the interruption cut, and every run that finished
            leftovers = [unwritten] if unwritten is not None else []
            leftovers += stream.stop()
            try:
                for record in leftovers:
                    writer.write(record)
                    records[record["key"]] = record
            except OutputError:
                pass  # the exception that stopped the campaign says more
            raise
    finally:
        if own_pool is not None:
            own_pool.shutdown(wait=True, cancel_futures=True)
        writer.close()
    return _frame(records.values())


__all__ = [
    "CERTIFICATE",
    "METRICS",
    "Campaign",
    "Run",
    "build_document",
    "convergence_time",
    "execute",
    "load_runs",
    "run_seed",
    "run_task",
    "run_tasks",
    "sweep",
    "trajectory_metrics",
]
