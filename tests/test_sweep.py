"""Campaigns on this machine: metrics against direct computations, seeds and order
independence, failures recorded, streaming and resume, bad specifications, the CLI."""

from __future__ import annotations

import json
import multiprocessing
import pathlib
import subprocess
import sys
import threading
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

import bearingrs as br
from bearingrs import _sweep_metrics, scenario_file
from bearingrs.campaign import Campaign, convergence_time, execute, load_runs, run_seed, run_task

ROOT = pathlib.Path(__file__).resolve().parent.parent

SHORT = {"simulation.t_final": 1.5, "simulation.dt": 1e-3, "simulation.sample_every": 20}
AROUND = {"distribution": "uniform", "low": -3.0, "high": 3.0, "around": "target"}


def small_campaign(**kw) -> Campaign:
    """Six short runs of the corrected seed example: two observer gains, three draws of
    the followers' positions and of the adaptive gain."""
    args = dict(
        grid={"controller.observer_gain": [1.0, 2.0]},
        random={
            "initial.follower_positions": AROUND,
            "controller.k_theta": {"distribution": "uniform", "low": 0.5, "high": 2.0},
        },
        fixed=dict(SHORT),
        runs=3,
        seed=11,
        safety_distance=2.0,
    )
    args.update(kw)
    return Campaign(br.scenarios.seed_example_corrected(), **args)


def reproducible(frame: pd.DataFrame) -> pd.DataFrame:
    """Every column but the wall time, which is the one thing allowed to differ."""
    return frame.drop(columns=["wall_time"]).reset_index(drop=True)


def test_convergence_time_against_a_direct_search():
    rng = np.random.default_rng(3)
    for _ in range(200):
        k, nf = rng.integers(1, 40), rng.integers(1, 4)
        t = np.cumsum(rng.uniform(0.1, 1.0, k))
        err = rng.uniform(0.0, 2.0, (k, nf))
        tol = rng.uniform(0.2, 1.8)
        worst = err.max(axis=1)
        expected = np.nan
        for j in range(k):  # the first sample from which every later one is below
            if all(worst[j:] < tol):
                expected = t[j]
                break
        got = convergence_time(t, err, tol)
        assert (np.isnan(got) and np.isnan(expected)) or got == expected


def test_convergence_time_edge_cases():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert convergence_time(t, [0.1, 0.1, 0.1, 0.1], 1.0) == 0.0
    assert np.isnan(convergence_time(t, [0.1, 0.1, 0.1, 2.0], 1.0))
    assert convergence_time(t, [5.0, 0.1, 3.0, 0.5], 1.0) == 3.0
    assert np.isnan(convergence_time(t, [1.0, 1.0, 1.0, 1.0], 1.0))  # strictly below


def test_run_seeds_are_the_children_of_the_master_seed():
    children = np.random.SeedSequence(123).spawn(5)
    for k, child in enumerate(children):
        assert run_seed(123, k) == int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))
    assert len({run_seed(123, k) for k in range(1000)}) == 1000


def test_metrics_against_direct_computations_on_the_samples():
    c = small_campaign()
    frame = execute(c, progress=False)
    assert list(frame["index"]) == list(range(len(c))) and (frame["status"] == "ok").all()
    for i in (0, 4):
        sc = c.scenario(i)
        s = sc.settings
        res = sc.simulate(s.t_final, s.dt, s.sample_every, progress=False)
        row = frame.loc[i]
        q, target = res.q, res.target
        pair = np.linalg.norm(q[:, :, None, :] - q[:, None, :, :], axis=-1)
        n = q.shape[1]
        pair[:, np.arange(n), np.arange(n)] = np.inf
        assert row["min_distance"] == pair.min()
        followers = sc.formation.followers
        err = np.linalg.norm(q[:, followers] - target[:, followers], axis=-1)
        assert np.isclose(row["final_position_error"], err[-1].max(), rtol=1e-12, atol=0)
        assert np.isclose(row["max_position_error"], err.max(), rtol=1e-12, atol=0)
        assert np.isclose(
            row["max_formation_error"], np.sqrt((err**2).sum(axis=1)).max(), rtol=1e-12
        )
        cert = sc.certificate(2.0)
        assert row["sharp_bound"] == pytest.approx(100.0 - cert.sharp_rhs + 2.0, rel=1e-12)
        assert row["q_tilde0"] == cert.q_tilde0 and row["sharp_holds"] == cert.sharp_holds


def test_random_draws_come_from_the_scenario_file_with_the_run_seed(tmp_path):
    c = small_campaign()
    base = scenario_file.to_document(br.scenarios.seed_example_corrected())
    for i in range(len(c)):
        # the scenario file's own drawing, from the spawned seed of the run's draw
        doc = json.loads(json.dumps(base))
        doc["initial"]["follower_positions"] = AROUND
        doc["initial"]["seed"] = run_seed(11, i % 3)
        expected = scenario_file.from_document(doc)[0].initial.follower_positions
        sc = c.scenario(i)
        assert c.run(i).seed == run_seed(11, i % 3)
        assert np.array_equal(sc.initial.follower_positions, expected)
        followers = sc.formation.followers
        offsets = expected - sc.formation.target(sc.initial.leader_positions)[followers]
        assert np.all(np.abs(offsets) <= 3.0)
        # the run as a scenario file: loading it gives the same scenario
        path = tmp_path / f"run{i}.toml"
        path.write_text(scenario_file.dumps(c.document(i)))
        loaded = br.Scenario.load(path)
        assert np.array_equal(loaded.initial.follower_positions, expected)
        assert loaded.settings.t_final == 1.5 and loaded.settings.safety_distance == 2.0
    # the grid's two points see the same draws (common random numbers)
    assert np.array_equal(
        c.scenario(1).initial.follower_positions, c.scenario(4).initial.follower_positions
    )
    frame = execute(c, progress=False)
    assert frame.loc[1, "controller.k_theta"] == frame.loc[4, "controller.k_theta"]
    assert frame.loc[1, "controller.k_theta"] != frame.loc[2, "controller.k_theta"]


def test_results_do_not_depend_on_order_or_workers():
    c = small_campaign()
    one = reproducible(execute(c, workers=1, progress=False))
    three = reproducible(execute(c, workers=3, progress=False))
    pd.testing.assert_frame_equal(one, three, check_exact=True)
    runs = list(c)
    order = np.random.default_rng(0).permutation(len(runs))
    shuffled = {}
    for i in order:
        shuffled[runs[i].index] = run_task(*c.task(runs[i]))
    assert [shuffled[i]["metrics"]["min_distance"] for i in range(len(runs))] == list(
        one["min_distance"]
    )
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        procs = reproducible(execute(c, client=pool, progress=False))
    pd.testing.assert_frame_equal(one, procs, check_exact=True)


def test_a_diverging_run_is_a_row_and_the_others_finish():
    c = small_campaign(grid={"simulation.dt": [1e-3, 0.5]}, fixed={"simulation.t_final": 5.0})
    frame = execute(c, progress=False)
    bad = frame[frame["simulation.dt"] == 0.5]
    good = frame[frame["simulation.dt"] == 1e-3]
    assert (bad["status"] == "diverged").all() and (good["status"] == "ok").all()
    assert bad["error"].str.contains("diverged at t =").all()
    assert bad["min_distance"].isna().all() and good["min_distance"].notna().all()
    # the certificate is computed before the simulation and kept
    assert bad["sharp_bound"].notna().all()


def test_a_run_that_raises_is_recorded(monkeypatch, tmp_path):
    c = small_campaign()
    clean = execute(c, progress=False)
    victim = run_seed(11, 1)
    drawn = c.scenario(1).initial.follower_positions
    real = _sweep_metrics._simulate

    def failing(scenarios, settings, tolerance, **kw):
        # a batch holding the draw fails as a whole; its runs are then redone one by one
        if any(np.array_equal(s.initial.follower_positions, drawn) for s in scenarios):
            raise br.NumericalError("injected failure for one draw")
        return real(scenarios, settings, tolerance, **kw)

    monkeypatch.setattr(_sweep_metrics, "_simulate", failing)
    frame = execute(c, out=tmp_path, progress=False)
    hit = frame["seed"] == victim
    assert hit.sum() == 2  # draw 1 at both grid points
    assert (frame.loc[hit, "status"] == "error").all()
    assert frame.loc[hit, "error"].str.startswith("NumericalError: injected failure").all()
    assert (frame.loc[~hit, "status"] == "ok").all()
    pd.testing.assert_frame_equal(
        reproducible(frame[~hit]), reproducible(clean[~hit]), check_exact=True
    )
    assert len(load_runs(tmp_path)) == len(c)


def test_results_stream_to_the_file_and_a_rerun_skips_what_is_done(monkeypatch, tmp_path):
    c = small_campaign()
    out = tmp_path / "runs.jsonl"
    seen = []

    def stop_after_two(done, total):
        seen.append(done)
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        execute(c, workers=1, out=out, progress=stop_after_two)
    lines = out.read_text().splitlines()
    assert json.loads(lines[0])["fingerprint"] == c.fingerprint
    finished = {json.loads(line)["key"] for line in lines[1:]}
    assert len(finished) == 2
    # a crash in the middle of writing leaves half a line: it is dropped and redone
    with out.open("a") as fh:
        fh.write('{"index": 5, "key": "5-')

    calls = []
    lock = threading.Lock()
    real = _sweep_metrics._simulate

    def counting(scenarios, settings, tolerance, **kw):
        with lock:
            calls.extend([1] * len(scenarios))
        return real(scenarios, settings, tolerance, **kw)

    monkeypatch.setattr(_sweep_metrics, "_simulate", counting)
    frame = execute(c, out=out, progress=False)
    assert len(calls) == len(c) - 2
    assert set(frame["key"]) == {r.key for r in c} and finished <= set(frame["key"])
    pd.testing.assert_frame_equal(
        reproducible(frame), reproducible(execute(c, progress=False)), check_exact=True
    )
    calls.clear()
    again = execute(c, out=out, progress=False)
    assert calls == [] and len(out.read_text().splitlines()) == 1 + len(c)
    pd.testing.assert_frame_equal(again, frame, check_exact=True)
    pd.testing.assert_frame_equal(load_runs(out), frame, check_exact=True)


def test_a_changed_campaign_does_not_reuse_the_file(tmp_path):
    execute(small_campaign(runs=1), out=tmp_path, progress=False)
    with pytest.raises(br.InvalidInput, match="another campaign"):
        execute(small_campaign(runs=1, seed=12), out=tmp_path, progress=False)
    with pytest.raises(br.InvalidInput, match="another campaign"):
        execute(
            small_campaign(runs=1, fixed={**SHORT, "simulation.t_final": 1.0}),
            out=tmp_path,
            progress=False,
        )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"grid": {"controler.k_s": [1.0]}}, r"grid\['controler.k_s'\]: unknown field"),
        ({"grid": {"controller.k_z": [1.0]}}, r"controller.k_z.*k_z: unknown key"),
        ({"grid": {"controller.k_s": []}}, r"grid\['controller.k_s'\]: empty"),
        ({"grid": {"controller.k_s": 2.0}}, r"grid\['controller.k_s'\]: 2.0; expected a list"),
        (
            {"grid": {"controller.k_s": [1.0, -1.0]}},
            r"grid\['controller.k_s'\] = -1.0: .*k_s",
        ),
        (
            {"random": {"initial.s": {"distribution": "gauss", "mean": 0, "std": 1}}},
            r"random\['initial.s'\]: unknown distribution 'gauss'",
        ),
        (
            {"random": {"initial.s": {"distribution": "normal", "mean": 0}}},
            r"random\['initial.s'\]: distribution 'normal' needs the parameter 'std'",
        ),
        (
            {"random": {"models.0.kind": {"distribution": "uniform", "low": 0, "high": 1}}},
            r"random\['models.0.kind'\]: .*no number",
        ),
        ({"grid": {"initial.seed": [1, 2]}}, r"initial.seed"),
        ({"runs": 0}, r"runs: 0"),
        ({"metrics": ["min_distance", "speed"]}, r"unknown metric 'speed'"),
        ({"tolerance": -1.0}, r"tolerance"),
    ],
)
def test_bad_specifications_are_refused_before_any_run(monkeypatch, kwargs, message):
    calls = []
    monkeypatch.setattr(_sweep_metrics, "_simulate", lambda *a: calls.append(a))
    with pytest.raises(br.InvalidInput, match=message):
        br.sweep(br.scenarios.seed_example_corrected(), progress=False, **kwargs)
    assert calls == []


def test_an_iterable_of_scenarios_and_a_metric_subset():
    bases = [br.scenarios.seed_example_corrected(), br.scenarios.seed_example()]
    frame = br.sweep(
        iter(bases),
        fixed=SHORT,
        metrics=["min_distance", "convergence_time"],
        tolerance=10.0,
        progress=False,
    )
    assert list(frame["base"]) == [0, 1]
    assert {"min_distance", "convergence_time"} <= set(frame.columns)
    assert "paper_bound" not in frame.columns and "wall_time" not in frame.columns
    for b, sc in enumerate(bases):
        res = sc.simulate(1.5, 1e-3, 20, progress=False)
        assert frame.loc[b, "min_distance"] == res.min_distance.min()
        assert frame.loc[b, "convergence_time"] == convergence_time(res.t, res.position_error, 10.0)


def test_the_study_file_is_a_valid_campaign_of_at_least_1000_runs():
    c = Campaign.from_file(ROOT / "scenarios" / "conservativeness.toml")
    assert len(c) >= 1000
    sc = c.scenario(0)
    assert sc.model_list()[0].kind == "consistent_planar"
    assert sc.certificate(2.0).valid  # the premises hold: the bounds are guarantees


def test_cli_sweep_writes_streams_and_resumes(tmp_path):
    base = tmp_path / "base.toml"
    br.scenarios.seed_example_corrected().save(base)
    (tmp_path / "sweep.toml").write_text(
        "[sweep]\n"
        'base = "base.toml"\n'
        "seed = 5\nruns = 2\nt_final = 1.0\nsample_every = 50\nsafety_distance = 2.0\n"
        '[grid]\n"controller.observer_gain" = [1.0, 3.0]\n'
        "[random.initial]\n"
        'follower_positions = {distribution = "uniform", low = -2.0, high = 2.0}\n'
    )
    args = [sys.executable, "-m", "bearingrs.cli", "sweep", str(tmp_path / "sweep.toml")]
    args += ["--out", str(tmp_path / "out"), "--workers", "2"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "out"
    assert len((out / "runs.jsonl").read_text().splitlines()) == 1 + 4
    table = pd.read_csv(out / "runs.csv")
    assert len(table) == 4 and (table["status"] == "ok").all()
    for name in ("summary.md", "summary.json", "certificate.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert sum(r["runs"] for r in summary) == 4
    again = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert len((out / "runs.jsonl").read_text().splitlines()) == 1 + 4
    pd.testing.assert_frame_equal(pd.read_csv(out / "runs.csv"), table)
    bad = subprocess.run(
        [*args[:4], str(tmp_path / "missing.toml"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "missing.toml" in bad.stderr
