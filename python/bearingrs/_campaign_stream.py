"""Where a campaign's runs execute: this process's threads, any
``concurrent.futures.Executor``, or a Dask cluster, a window of runs at a time."""

from __future__ import annotations

import os
import threading
from concurrent.futures import FIRST_COMPLETED, Executor, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator

from ._sweep_metrics import nan_metrics, run_task

if TYPE_CHECKING:
    from ._campaign_plan import Campaign, Run


def is_dask(client: Any) -> bool:
    return type(client).__module__.split(".")[0] == "distributed"


class Stream:
    """The records of a campaign's runs as they finish, with at most ``window`` runs
    submitted at a time: a run is made (its overrides drawn, its task built) only when a
    place in the window frees, so a campaign of any length starts at once and holds a
    window's worth of tasks.

    :meth:`stop` ends it early (Ctrl-C, an exception from the progress callback, a failed
    write): runs not started are cancelled, runs on this process's threads are told to stop
    (at their next progress check, at most 0.1 s of simulation later) and waited for, and the
    records of every run that finished are returned, so the caller can still write them.
    """

    def __init__(
        self,
        campaign: Campaign,
        runs: Iterator[Run],
        window: int,
        submit: Callable[[Run], Any],
        wait: Callable[[list], tuple[Iterable, Any]],
        stop: threading.Event | None,
        lost_is_a_record: bool,
    ):
        self.campaign = campaign
        self.runs = runs
        self.window = max(1, window)
        self.submit = submit
        self.wait = wait
        self.stop_event = stop
        self.lost_is_a_record = lost_is_a_record
        self.pending: dict[Any, Run] = {}

    def _fill(self) -> None:
        while len(self.pending) < self.window:
            run = next(self.runs, None)
            if run is None:
                return
            self.pending[self.submit(run)] = run

    def _record(self, fut: Any, run: Run) -> dict:
        if not self.lost_is_a_record:
            return fut.result()
        try:
            return fut.result()
        except Exception as exc:
            # the worker was lost or the task could not be sent: not a result of the run,
            # so it is reported but not recorded, and a rerun tries it again
            return {
                "index": run.index,
                "key": run.key,
                "seed": run.seed,
                "inputs": run.inputs,
                "status": "lost",
                "error": f"{type(exc).__name__}: {exc}",
                "metrics": nan_metrics(self.campaign.metrics),
            }

    def __iter__(self) -> Iterator[dict]:
        self._fill()
        while self.pending:
            done, _ = self.wait(list(self.pending))
            for fut in sorted(done, key=lambda f: self.pending[f].index):
                run = self.pending.pop(fut)
                yield self._record(fut, run)
            self._fill()

    def stop(self) -> list[dict]:
        """Stops what is running and returns the records of the runs that finished."""
        if self.stop_event is not None:
            self.stop_event.set()
        for fut in self.pending:
            if not _finished(fut):
                fut.cancel()
        if self.stop_event is not None:
            # threads of this process: each stops within a progress interval
            futures_wait(list(self.pending))
        finished = sorted((run.index, fut) for fut, run in self.pending.items() if _finished(fut))
        self.pending.clear()
        return [fut.result() for _, fut in finished]


def _finished(fut: Any) -> bool:
    """Whether a future holds a result (not cancelled, not failed)."""
    if hasattr(fut, "status"):  # dask
        return fut.status == "finished"
    return fut.done() and not fut.cancelled() and fut.exception() is None


def local_stream(campaign: Campaign, runs: Iterator[Run], executor: Executor) -> Stream:
    threads = isinstance(executor, ThreadPoolExecutor)
    stop = threading.Event() if threads else None
    # threads are started as tasks are submitted: the window bounds them too
    width = min(getattr(executor, "_max_workers", None) or os.cpu_count() or 1, 1024)

    def submit(run: Run):
        if stop is None:
            return executor.submit(run_task, *campaign.task(run))
        return executor.submit(run_task, *campaign.task(run), stop=stop)

    def wait(pending: list):
        return futures_wait(pending, return_when=FIRST_COMPLETED)

    return Stream(campaign, runs, 2 * width, submit, wait, stop, lost_is_a_record=False)


def dask_stream(campaign: Campaign, runs: Iterator[Run], client: Any) -> Stream:
    import distributed

    try:
        width = sum(client.nthreads().values())
    except Exception:  # a scheduler that does not say: a window of a typical cluster
        width = 8

    def submit(run: Run):
        return client.submit(
            run_task, *campaign.task(run), key=f"bearingrs-sweep-{run.key}", pure=False
        )

    def wait(pending: list):
        return distributed.wait(pending, return_when="FIRST_COMPLETED")

    return Stream(campaign, runs, max(16, 4 * width), submit, wait, None, lost_is_a_record=True)
