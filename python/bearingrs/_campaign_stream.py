"""Where a campaign's runs execute: this process's threads, any
``concurrent.futures.Executor``, or a Dask cluster, a window of runs at a time."""

from __future__ import annotations

import os
import threading
import uuid
from concurrent.futures import FIRST_COMPLETED, Executor, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator

from . import _core
from ._sweep_metrics import _shared_key, nan_metrics, run_tasks

if TYPE_CHECKING:
    from ._campaign_plan import Campaign, Run


def is_dask(client: Any) -> bool:
    return type(client).__module__.split(".")[0] == "distributed"


#: Runs per task at most: runs that share everything but their initial state go to one
#: task, simulated there as one ensemble (the set-up paid once, members side by side).
BATCH = 64


def batches(campaign: Campaign, runs: Iterator[Run], size: int = BATCH) -> Iterator[list[Run]]:
    """Consecutive runs that can share an ensemble, at most ``size`` at a time: same base
    and the same overrides outside ``[initial]`` (a grid point's draws, in campaign
    order). Which runs share a batch changes no number: each is its run alone, bit for
    bit."""
    batch: list[Run] = []
    for run in runs:
        if batch and (len(batch) >= size or _shared_key(batch[-1]) != _shared_key(run)):
            yield batch
            batch = []
        batch.append(run)
    if batch:
        yield batch


class Stream:
    """The records of a campaign's runs as they finish, with at most ``window`` batches of
    runs submitted at a time: a batch is made (its overrides drawn, its tasks built) only
    when a place in the window frees, so a campaign of any length starts at once and holds
    a window's worth of tasks.

    :meth:`stop` ends it early (Ctrl-C, an exception from the progress callback, a failed
    write): runs not started are cancelled, runs on this process's threads are told to stop
    (at their next progress check, at most 0.1 s of simulation later) and waited for, and the
    records of every run that finished are returned, so the caller can still write them.
    """

    def __init__(
        self,
        campaign: Campaign,
        runs: Iterator[list[Run]],
        window: int,
        submit: Callable[[list[Run]], Any],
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
        self.pending: dict[Any, list[Run]] = {}
        # records of a finished batch not yet handed out: written by stop() too
        self.ready: list[dict] = []

    def _fill(self) -> None:
        while len(self.pending) < self.window:
            batch = next(self.runs, None)
            if batch is None:
                return
            self.pending[self.submit(batch)] = batch

    def _records(self, fut: Any, batch: list[Run]) -> list[dict]:
        if not self.lost_is_a_record:
            return fut.result()
        try:
            return fut.result()
        except Exception as exc:
            # the worker was lost or the task could not be sent: not a result of the runs,
            # so they are reported but not recorded, and a rerun tries them again
            return [
                {
                    "index": run.index,
                    "key": run.key,
                    "seed": run.seed,
                    "inputs": run.inputs,
                    "status": "lost",
                    "error": f"{type(exc).__name__}: {exc}",
                    "metrics": nan_metrics(self.campaign.metrics),
                }
                for run in batch
            ]

    def __iter__(self) -> Iterator[dict]:
        self._fill()
        while self.pending:
            done, _ = self.wait(list(self.pending))
            for fut in sorted(done, key=lambda f: self.pending[f][0].index):
                batch = self.pending.pop(fut)
                self.ready.extend(self._records(fut, batch))
            while self.ready:
                yield self.ready.pop(0)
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
        finished = sorted(
            (batch[0].index, id(fut), fut) for fut, batch in self.pending.items() if _finished(fut)
        )
        self.pending.clear()
        ready, self.ready = self.ready, []
        return ready + [record for _, _, fut in finished for record in fut.result()]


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

    def submit(batch: list[Run]):
        tasks = [campaign.task(run) for run in batch]
        if stop is None:
            return executor.submit(run_tasks, tasks)
        return executor.submit(run_tasks, tasks, stop=stop)

    def wait(pending: list):
        return futures_wait(pending, return_when=FIRST_COMPLETED)

    # batches small enough that every thread has work and the progress moves
    size = _batch_size(campaign, width)
    return Stream(campaign, batches(campaign, runs, size), 2 * width, submit, wait, stop, False)


def dask_stream(campaign: Campaign, runs: Iterator[Run], client: Any) -> Stream:
    import distributed

    try:
        width = sum(client.nthreads().values())
    except Exception:  # a scheduler that does not say: a window of a typical cluster
        width = 8

    def submit(batch: list[Run]):
        tasks = [campaign.task(run) for run in batch]
        # a key of its own per submission: a rerun's task must not meet the cancelled
        # task of the run it resumes under the same key (the scheduler may still hold it)
        key = f"bearingrs-sweep-{batch[0].key}-{len(batch)}-{uuid.uuid4().hex[:12]}"
        return client.submit(run_tasks, tasks, key=key, pure=False)

    def wait(pending: list):
        return distributed.wait(pending, return_when="FIRST_COMPLETED")

    size = _batch_size(campaign, width)
    return Stream(
        campaign, batches(campaign, runs, size), max(16, 4 * width), submit, wait, None, True
    )


def _batch_size(campaign: Campaign, width: int) -> int:
    """Runs per task: up to :data:`BATCH`, and at most a share of the campaign that keeps
    four tasks per worker. Formations whose runs are stepped over the threads one at a time
    (and last long enough that a batch would hold back the progress) go one run per
    task."""
    try:
        # the followers of the first base's formation: no run is made for it
        doc = campaign.bases[0]
        followers = len(doc["formation"].get("positions", ())) - len(doc["formation"]["leaders"])
        if "n" in doc["formation"]:
            followers = int(doc["formation"]["n"]) - len(doc["formation"]["leaders"])
    except Exception:  # a damaged base fails in its runs, recorded as such
        followers = 0
    if followers >= _core.PARALLEL_FOLLOWERS:
        return 1
    return max(1, min(BATCH, len(campaign) // max(1, 4 * width)))
