"""A campaign through a real Dask cluster: a LocalCluster with a scheduler and two worker
processes on loopback, against the same campaign on this process's threads."""

from __future__ import annotations

import json
import os

import pandas as pd
import pytest

import bearingrs as br
from bearingrs.campaign import Campaign, execute

if os.environ.get("CI"):
    # the test extra installs dask: in CI a missing dask is a failure, not a skip
    import distributed
else:
    distributed = pytest.importorskip("distributed", reason="pip install 'bearingrs[dask]'")


def campaign() -> Campaign:
    """Eight short runs: two step sizes (one diverges), four draws of the followers'
    positions and of the observer gain."""
    return Campaign(
        br.scenarios.seed_example_corrected(),
        grid={"simulation.dt": [1e-3, 0.5]},
        random={
            "initial.follower_positions": {"distribution": "uniform", "low": -4.0, "high": 4.0},
            "controller.observer_gain": {"distribution": "uniform", "low": 1.0, "high": 3.0},
        },
        fixed={"simulation.t_final": 3.0, "simulation.sample_every": 25},
        runs=4,
        seed=2024,
        safety_distance=2.0,
    )


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


def test_dask_gives_the_numbers_of_the_local_threads(client, tmp_path):
    c = campaign()
    local = execute(c, progress=False)
    remote = execute(c, client=client, out=tmp_path, progress=False)
    # both worker processes took part, so the runs really left this process
    workers = client.run(lambda: __import__("os").getpid())
    assert len(workers) == 2
    assert list(remote["status"]) == ["ok"] * 4 + ["diverged"] * 4
    pd.testing.assert_frame_equal(
        local.drop(columns=["wall_time"]), remote.drop(columns=["wall_time"]), check_exact=True
    )
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["fingerprint"] == c.fingerprint and len(lines) == 1 + len(c)


def test_a_rerun_on_dask_skips_the_runs_done_locally(client, tmp_path):
    c = campaign()
    first = Campaign(
        br.scenarios.seed_example_corrected(),
        grid=c.grid,
        random=c.random,
        fixed=c.fixed,
        runs=c.runs,
        seed=c.seed,
    )
    assert first.fingerprint == c.fingerprint
    done = execute(c, out=tmp_path, progress=False)
    with distributed.get_task_stream(client=client) as stream:
        again = execute(c, client=client, out=tmp_path, progress=False)
    assert stream.data == []  # nothing was sent to the cluster
    pd.testing.assert_frame_equal(again, done, check_exact=True)


class Stop(Exception):
    pass


def test_a_campaign_stopped_on_dask_keeps_its_finished_runs_and_resumes(client, tmp_path):
    c = campaign()
    seen = []

    def stop_after_three(done, total):
        seen.append((done, total))
        if done == 3:
            raise Stop

    with pytest.raises(Stop):
        execute(c, client=client, out=tmp_path, progress=stop_after_three)
    assert seen == [(1, 8), (2, 8), (3, 8)]
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines[1:]]
    # the three reported and any other the cluster had finished; each once
    assert 3 <= len(records) <= len(c) and len({r["key"] for r in records}) == len(records)
    resumed = execute(c, client=client, out=tmp_path, progress=False)
    local = execute(c, progress=False)
    pd.testing.assert_frame_equal(
        local.drop(columns=["wall_time"]), resumed.drop(columns=["wall_time"]), check_exact=True
    )
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 1 + len(c)
