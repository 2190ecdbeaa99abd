"""Communication as it is (docs/communication.md): the laws a communicating run must obey,
its value object, files, campaigns, check() and certificate(). The agreement with the
NumPy reference, mode by mode, is in test_communication_reference.py."""

from __future__ import annotations

import pathlib
import pickle
import re

import numpy as np
import pytest

import bearingrs as br

T, DT, EVERY = 3.0, 1e-3, 50
ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def seed():
    return br.scenarios.seed_example_certified()


@pytest.fixture(scope="module")
def ideal(seed):
    return seed.simulate(T, DT, EVERY, progress=False)


def run(sc, comm, t=T, dt=DT, every=EVERY):
    return sc.replace(communication=comm).simulate(t, dt, every, progress=False)


def test_the_ideal_communication_is_the_plain_run_bit_for_bit(seed, ideal):
    res = run(seed, br.Communication())
    for name in ("q", "qdot", "eta_hat", "s", "tau", "V1", "min_distance"):
        assert np.array_equal(getattr(res, name), getattr(ideal, name), equal_nan=True), name
    assert br.Communication().ideal and seed.communication == br.Communication()


def test_the_error_against_the_ideal_run_falls_linearly_with_the_period(seed, ideal):
    # a zero-order hold of period T perturbs the law by O(T): halving T halves the gap
    gaps = [np.abs(run(seed, br.Communication(period=p)).q - ideal.q).max() for p in (8e-3, 4e-3)]
    assert 1.6 < gaps[0] / gaps[1] < 2.5, gaps
    assert gaps[1] < gaps[0]


def test_the_error_against_the_ideal_run_falls_with_the_delay(seed):
    # a delay tau perturbs the law by O(tau); the step must stay below the delay
    dt = 2.5e-4
    ideal = seed.simulate(1.0, dt, 40, progress=False)
    gaps = [
        np.abs(run(seed, br.Communication(delay=tau), 1.0, dt, 40).q - ideal.q).max()
        for tau in (4e-3, 2e-3, 1e-3)
    ]
    assert gaps[0] > gaps[1] > gaps[2] > 0
    assert 1.6 < gaps[0] / gaps[1] < 2.5 and 1.6 < gaps[1] / gaps[2] < 2.5, gaps


def test_loss_zero_with_sampling_is_sampling_alone(seed):
    alone = run(seed, br.Communication(period=5e-3, offsets="random", seed=4))
    lossless = run(seed, br.Communication(period=5e-3, offsets="random", loss=0.0, seed=4))
    assert np.array_equal(alone.q, lossless.q)
    lossy = run(seed, br.Communication(period=5e-3, offsets="random", loss=0.5, seed=4))
    assert not np.array_equal(alone.q, lossy.q)


def test_the_same_seed_gives_the_same_run_another_seed_another(seed):
    def noisy(s):
        link = br.Communication(period=5e-3, loss=0.2, position_noise=0.05, seed=s)
        return run(seed, link)

    a, b, c = noisy(1), noisy(1), noisy(2)
    assert np.array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)


def test_every_transmission_lost_freezes_what_the_followers_know_of_the_leader(seed, ideal):
    # with loss 1 no eta_hat_j ever arrives after t = 0: the observers are driven by the
    # neighbours' initial estimates only, and the observer error stops falling, while with
    # every transmission received it keeps falling
    lost = run(seed, br.Communication(period=DT, loss=1.0), t=10.0)
    received = run(seed, br.Communication(period=DT), t=10.0)

    def observer_error(res):
        err = np.abs(res.eta_hat - res.eta[:, None, :]).max(axis=(1, 2))
        return err[0], err[res.t >= 5.0].max()

    start, late = observer_error(received)
    assert late < 0.1 * start
    start, late = observer_error(lost)
    assert late > start


def test_a_follower_cut_off_by_the_schedule_runs_its_observer_open_loop(seed):
    # no link: eta_hat_i' = S eta_hat_i, the leader's own equation, so eta_hat_i - eta keeps
    # the norm it has when it is cut off under the seed's skew-symmetric S
    S = np.asarray(seed.leader.S)
    assert np.allclose(S, -S.T)
    cut = seed.formation.followers[0]
    links = [tuple(e) for e in seed.formation.edges.tolist() if cut in e]
    res = run(seed, br.Communication(schedule=[br.Switch(1.0, remove=links)]))
    slot = list(seed.formation.followers).index(cut)
    err = np.linalg.norm(res.eta_hat[:, slot, :] - res.eta, axis=1)
    after = res.t >= 1.0
    assert np.ptp(err[after]) < 1e-8 * err[after].max()
    assert np.ptp(err[~after]) > 1e-3  # before, the observer converges


def test_communication_is_a_value_and_its_input_is_checked_naming_the_field(seed):
    c = br.Communication(
        period=0.01,
        offsets="random",
        delay={(2, 0): 0.02},
        loss=0.1,
        schedule=[br.Switch(1.0, remove=[(2, 0)])],
        seed=3,
    )
    assert pickle.loads(pickle.dumps(c)) == c
    assert c.replace(seed=4) != c and c.replace(seed=4).seed == 4
    assert not c.ideal
    bad = [
        (dict(period=0.0), "period"),
        (dict(period=-1.0), "period"),
        (dict(loss=0.1), "loss"),
        (dict(period=0.01, loss=1.5), "loss"),
        (dict(position_noise=0.1), "position_noise"),
        (dict(period=0.01, velocity_noise=-1.0), "velocity_noise"),
        (dict(offsets="random"), "offsets"),
        (dict(period=0.01, offsets="late"), "offsets"),
        (dict(delay=-0.1), "delay"),
        (dict(delay={(1,): 0.1}), "delay"),
        (dict(noise="pink"), "noise"),
        (dict(schedule=[(1.0, [])]), "schedule[0]"),
        (dict(seed=-1), "seed"),
    ]
    for kwargs, field in bad:
        with pytest.raises(br.InvalidInput, match="^" + re.escape(field)):
            br.Communication(**kwargs)
    with pytest.raises(br.InvalidInput, match=r"communication\.delay\[\(0, 1\)\]"):
        seed.replace(communication=br.Communication(delay={(0, 1): 0.1}))
    with pytest.raises(br.InvalidInput, match=r"communication\.schedule\[0\]\.remove\[0\]"):
        seed.replace(communication=br.Communication(schedule=[br.Switch(1.0, remove=[(0, 1)])]))
    with pytest.raises(br.InvalidInput, match=r"communication\.offsets"):
        seed.replace(communication=br.Communication(period=0.01, offsets=[0.0, 0.0]))


def test_times_that_are_not_whole_steps_are_refused_before_the_run(seed):
    for comm, field in (
        (br.Communication(period=1.5e-3), "communication.period"),
        (br.Communication(period=2e-3, delay=1.5e-3), "communication.delay"),
        (br.Communication(delay=5e-4), "communication.delay"),
        (br.Communication(schedule=[br.Switch(0.0105)]), r"communication.schedule\[0\].time"),
    ):
        calls: list[int] = []
        with pytest.raises(br.InvalidInput, match=field):
            seed.replace(communication=comm).simulate(
                0.1, DT, progress=lambda s, n, c=calls: c.append(s)
            )
        assert calls == []


def test_what_a_communicating_run_does_not_take_is_refused_by_name(seed):
    sc = seed.replace(communication=br.Communication(period=0.01))
    for kwargs, field in (
        (dict(method="dopri5"), "method"),
        (dict(events=[br.events.min_distance_below(1.0, terminal=True)]), "events"),
        (dict(t_eval=[0.5]), "t_eval"),
        (dict(estimate_error=True), "estimate_error"),
    ):
        with pytest.raises(br.InvalidInput, match=rf"^{field}"):
            sc.simulate(1.0, DT, **kwargs)
    with pytest.raises(br.InvalidInput, match=r"^communication"):
        sc.simulate_ensemble(draws={"s": 0.0}, members=2, seed=0, t_final=0.1, dt=DT)


def test_scenario_files_keep_the_communication(seed, tmp_path):
    c = br.Communication(
        period=0.01,
        offsets=np.arange(seed.formation.n) * 1e-3,
        delay={(2, 0): 0.02, (3, 1): 0.03},
        loss=0.2,
        position_noise=0.01,
        velocity_noise=0.02,
        noise="uniform",
        schedule=[br.Switch(1.0, remove=[(2, 0)]), br.Switch(2.0, add=[(2, 0)])],
        seed=5,
    )
    sc = seed.replace(communication=c)
    sc.save(tmp_path / "c.toml")
    back = br.Scenario.load(tmp_path / "c.toml")
    assert back == sc and back.communication == c
    # the ideal case writes no table, so files without communication read as before
    seed.save(tmp_path / "ideal.toml")
    assert "[communication]" not in (tmp_path / "ideal.toml").read_text()
    # a hand-written file, schedule as an array of tables
    text = (tmp_path / "ideal.toml").read_text() + (
        "\n[communication]\nperiod = 0.01\ndelay = 0.02\n\n"
        "[[communication.schedule]]\ntime = 1.0\nremove = [[2, 0]]\n"
    )
    (tmp_path / "hand.toml").write_text(text)
    hand = br.Scenario.load(tmp_path / "hand.toml").communication
    assert hand == br.Communication(period=0.01, delay=0.02, schedule=[br.Switch(1.0, [(2, 0)])])
    (tmp_path / "bad.toml").write_text(
        (tmp_path / "ideal.toml").read_text() + "\n[communication]\nlatency = 1\n"
    )
    with pytest.raises(br.scenario_file.ScenarioFileError, match=r"\[communication\]\.latency"):
        br.Scenario.load(tmp_path / "bad.toml")


def test_check_reports_every_mode_of_a_schedule_with_its_time(seed):
    links3 = [tuple(e) for e in seed.formation.edges.tolist() if 3 in e]
    comm = br.Communication(
        schedule=[br.Switch(1.0, remove=links3), br.Switch(2.0, add=links3[:2])]
    )
    report = seed.replace(communication=comm).check()
    names = {i.name: i for i in report.items}
    assert not names["Communication"].passed
    assert names["Assumption 1, mode t >= 0 s"].passed
    assert not names["Assumption 1, mode t >= 1 s"].passed
    assert "Assumption 1, mode t >= 2 s" in names
    # the first mode is the scenario's own graph: the same numbers as its own check
    own = {i.name: i for i in seed.check().items}
    assert names["Lemma 2, mode t >= 0 s"].value == own["Lemma 2"].value
    assert not report.passed
    cert = seed.replace(communication=comm).certificate(2.0)
    assert not cert.valid and cert.premises[-1][0] == "Communication"
    assert seed.certificate(2.0).valid


def test_a_campaign_over_the_communication_runs_each_setting(seed, tmp_path):
    base = tmp_path / "base.toml"
    seed.replace(settings=br.Settings(0.5, DT, 25)).save(base)
    grid = {"communication.period": [0.005, 0.01]}
    frame = br.sweep(str(base), grid=grid, workers=1, progress=False)
    assert list(frame["status"]) == ["ok", "ok"]
    for p, got in zip((0.005, 0.01), frame["min_distance"]):
        res = run(seed, br.Communication(period=p), 0.5, DT, 25)
        assert got == res.min_distance.min()


def test_events_are_located_in_a_communicating_run_as_in_any_other():
    # the printed seed example comes within 1 of a collision: the crossing lies between the
    # samples around it, where the pair found is on either side of the threshold
    link = br.Communication(period=5e-3, delay=1e-2, position_noise=0.01, seed=2)
    sc = br.scenarios.seed_example().replace(communication=link)
    gamma = 1.0
    res = sc.simulate(T, DT, 1, events=[br.events.min_distance_below(gamma)], progress=False)
    assert res.events, "the least distance falls below gamma"
    hit = res.events[0]
    k = int(np.searchsorted(res.t, hit.time))
    assert res.t[k - 1] <= hit.time <= res.t[k]
    # the first occurrence: never below before it, below at the sample after it
    assert res.min_distance[:k].min() >= gamma > res.min_distance[k]
    i, j = hit.agents
    gap = [np.linalg.norm(res.q[m, i] - res.q[m, j]) for m in (k - 1, k)]
    assert gap[0] >= gamma >= gap[1] - 1e-9
    # watching changes nothing in the run
    plain = sc.simulate(T, DT, 1, progress=False)
    assert np.array_equal(plain.q, res.q)


def test_a_communicating_loop_that_goes_unstable_says_a_smaller_step_need_not_help():
    # a hold of 0.5 s destabilises the certified example whatever the step (the divergence
    # comes at about the same time at dt / 2: docs/robustness.md)
    sc = br.Scenario.load(ROOT / "scenarios" / "seed_example_certified.toml")
    linked = sc.replace(communication=br.Communication(period=0.5))
    times = []
    for dt in (1e-3, 5e-4):
        with pytest.raises(br.SimulationDiverged, match="itself can be unstable") as info:
            linked.simulate(20.0, dt, 100, progress=False)
        assert info.value.result is not None and len(info.value.result.t) > 1
        times.append(info.value.time)
    assert abs(times[0] - times[1]) < 2.0, times


def test_a_search_for_the_worst_case_runs_under_communication_too():
    pytest.importorskip("cma")
    from bearingrs._falsify_eval import member_metrics

    sc = br.scenarios.seed_example_certified().replace(settings=br.Settings(10.0, DT, 50))
    # a member's metrics read off its samples are the ensemble's (the same definitions)
    ens = sc.simulate_ensemble(
        [sc.initial], t_final=10.0, dt=DT, sample_every=50, metrics_only=True
    )
    for key, value in member_metrics(sc.simulate(progress=False), 1.0).items():
        assert value == float(ens.columns[key][0]), key
    linked = sc.replace(communication=br.Communication(period=0.05, position_noise=0.01))
    over = {"initial.follower_positions": br.sets.Box(-1, 1, around="target")}
    found = br.falsify(linked, over=over, budget=16, seed=1)
    again = br.falsify(linked, over=over, budget=16, seed=1)
    assert found.value == again.value
    # the worst case is a scenario with the same communication, and rerunning it gives it
    assert found.scenario.communication == linked.communication
    assert found.value == found.scenario.simulate(progress=False).min_distance.min()
    # the certificate claims nothing here, so no member is checked against it
    assert found.history["certified_bound"].isna().all()
