"""The public API: shapes of SPEC.md, initial-condition options, errors, threads."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import bearingrs as br
from bearingrs.reference import initial_state


def test_result_arrays_have_the_documented_shapes(seed):
    res = br.simulate(seed, 0.1, 1e-3, sample_every=10, progress=False)
    K, n, d, nf, w = 11, 6, 2, 4, 3
    assert res.t.shape == (K,)
    for name in ("q", "qdot", "target"):
        assert getattr(res, name).shape == (K, n, d)
    assert res.eta.shape == (K, w)
    assert res.eta_hat.shape == (K, nf, w)
    assert res.s.shape == res.tau.shape == (K, nf, d)
    assert [th.shape for th in res.theta_hat] == [(K, 8)] * nf
    assert res.position_error.shape == (K, nf)
    assert res.min_distance.shape == res.V1.shape == res.V2.shape == (K,)
    assert np.allclose(res.t, np.arange(K) * 0.01, atol=1e-15)
    # leaders keep the user's numbering and move with v_c = F eta
    assert np.allclose(res.qdot[:, [0, 1], :], (res.eta @ seed.leader.F.T)[:, None, :])
    # the leader state follows exp(S t) eta0
    assert np.allclose(res.eta[-1], seed.leader.state(0.1), atol=1e-12)


def test_parameter_estimates_are_views_of_one_stacked_array(seed, tmp_path):
    res = br.simulate(seed, 0.05, 1e-3, sample_every=10, progress=False)
    th = res.theta_hat
    assert len(th) == 4 and th.stacked.shape == (6, 32)
    for i in range(4):
        assert np.shares_memory(th[i], th.stacked)
        np.testing.assert_array_equal(th[i], th.stacked[:, 8 * i : 8 * i + 8])
    np.testing.assert_array_equal(th[-1], th[3])
    assert [a.shape for a in th[1:3]] == [(6, 8), (6, 8)]
    with pytest.raises(IndexError, match="follower index 4"):
        th[4]
    # a file in the earlier layout (one array per follower) still loads
    path = res.save(tmp_path / "r.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in ("theta_hat_stacked", "n_params")}
    for i in range(4):
        arrays[f"theta_hat_{i}"] = th[i]
    np.savez(tmp_path / "old.npz", **arrays)
    old = br.Result.load(tmp_path / "old.npz")
    np.testing.assert_array_equal(old.theta_hat.stacked, th.stacked)


def test_initial_conditions_are_honoured(seed):
    res = seed.simulate(0.0, 1e-3, progress=False)
    q0, qdot0, eta_hat0, theta_hat0 = initial_state(seed)
    assert np.allclose(res.q[0], q0) and np.allclose(res.qdot[0][seed.formation.followers], qdot0)
    assert np.allclose(res.eta_hat[0], eta_hat0)
    assert np.allclose(res.s[0], seed.initial.s, atol=1e-12)
    for th, th0 in zip(res.theta_hat, theta_hat0):
        assert np.allclose(th[0], th0)


def test_defaults_s_zero_eta_hat_eta0_theta_hat_zero(seed):
    ini = br.Initial(seed.initial.leader_positions, seed.initial.follower_positions)
    sc = br.Scenario(seed.formation, seed.leader, seed.models, seed.controller, ini)
    res = sc.simulate(0.0, 1e-3, progress=False)
    assert np.abs(res.s[0]).max() < 1e-12
    assert np.allclose(res.eta_hat[0], seed.leader.eta0)
    assert all(np.all(th[0] == 0) for th in res.theta_hat)
    assert res.V2[0] == pytest.approx(0.0, abs=1e-20)


def test_at_most_one_of_each_pair(seed):
    lp, fp = seed.initial.leader_positions, seed.initial.follower_positions
    with pytest.raises(br.InvalidInput, match="follower_velocities and s"):
        br.Initial(lp, fp, follower_velocities=np.zeros((4, 2)), s=np.zeros((4, 2)))
    with pytest.raises(br.InvalidInput, match="theta_hat and theta_tilde"):
        br.Initial(lp, fp, theta_hat=[np.zeros(8)] * 4, theta_tilde=[np.zeros(8)] * 4)


def test_array_likes_give_the_same_result(seed):
    base = seed.simulate(0.05, 1e-3, 10, progress=False)
    ini = seed.initial
    fortran = br.Initial(
        np.asfortranarray(ini.leader_positions).tolist(),
        np.asfortranarray(ini.follower_positions)[:, ::1],
        s=ini.s.tolist(),
        eta_tilde=np.asfortranarray(ini.eta_tilde),
        theta_tilde=[list(t) for t in ini.theta_tilde],
    )
    sc = br.Scenario(seed.formation, seed.leader, seed.models, seed.controller, fortran)
    other = sc.simulate(0.05, 1e-3, 10, progress=False)
    assert np.array_equal(base.q, other.q) and np.array_equal(base.V1, other.V1)


def test_simulation_options_are_checked(seed):
    for kwargs, field in [
        ({"dt": 0.0}, "dt"),
        ({"dt": -1.0}, "dt"),
        ({"t_final": -1.0}, "t_final"),
        ({"sample_every": 0}, "sample_every"),
        ({"t_final": float("nan")}, "t_final"),
    ]:
        args = {"t_final": 1.0, "dt": 1e-3, "sample_every": 1, **kwargs}
        with pytest.raises(br.InvalidInput, match=field):
            seed.simulate(args["t_final"], args["dt"], args["sample_every"], progress=False)
    with pytest.raises(br.InvalidInput, match="sample_every"):
        seed.simulate(1e3, 1e-6, 1, progress=False, max_output_bytes=10**6)


def test_mismatched_parts_name_the_field(seed):
    with pytest.raises(br.InvalidInput, match="models\\[0\\]"):
        br.Scenario(
            seed.formation,
            seed.leader,
            br.models.PointMass(3, 1.0),
            br.Controller(1.0, 2.0, 1.0),
            seed.initial,
        ).simulate(0.1, 1e-3, progress=False)
    with pytest.raises(br.InvalidInput, match="models"):
        br.Scenario(
            seed.formation, seed.leader, [br.models.SeedPlanar()] * 3, seed.controller, seed.initial
        )
    with pytest.raises(br.InvalidInput, match="k_s"):
        br.Scenario(
            seed.formation, seed.leader, seed.models, br.Controller(1.0, -1.0), seed.initial
        ).simulate(0.1, 1e-3, progress=False)
    with pytest.raises(br.InvalidInput, match="k_theta\\[0\\]"):
        bad = br.Controller(1.0, 1.0, [np.array([[1.0, 2.0], [0.0, 1.0]])] * 4)
        br.Scenario(
            seed.formation,
            seed.leader,
            br.models.PointMass(2, 1.0),
            bad,
            br.Initial(seed.initial.leader_positions, seed.initial.follower_positions),
        ).simulate(0.1, 1e-3, progress=False)
    with pytest.raises(br.InvalidInput, match="observer_gain"):
        br.Controller(0.0)


def test_divergence_keeps_the_partial_result_and_suggests_a_step(seed):
    with pytest.raises(br.SimulationDiverged) as info:
        seed.simulate(50.0, 0.05, 1, progress=False)
    exc = info.value
    assert 0 < exc.time <= 50.0
    assert exc.follower in seed.formation.followers
    assert 0 < exc.suggested_dt < 0.05
    assert isinstance(exc.result, br.Result) and len(exc.result) >= 1
    assert exc.result.t[-1] < exc.time
    assert np.all(np.isfinite(exc.result.q))
    assert isinstance(exc, ArithmeticError)
    # and the suggested step is stable over the horizon where the large one failed
    seed.simulate(exc.time + 1.0, exc.suggested_dt, 1000, progress=False)


def test_progress_callback_is_called(seed):
    calls = []
    seed.simulate(2.0, 1e-4, 100, progress=lambda step, total: calls.append((step, total)))
    assert calls and calls[-1] == (20000, 20000)


def test_gil_is_released_during_a_run(seed):
    # A Python thread keeps counting while the core simulates in another.
    counter = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            counter[0] += 1

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.01)
    before = counter[0]
    seed.simulate(20.0, 1e-4, 10000, progress=False)
    during = counter[0] - before
    stop.set()
    t.join()
    assert during > 1000


def test_threads_simulating_at_once_get_identical_results(seed):
    expect = seed.simulate(0.5, 1e-3, 50, progress=False)
    out = [None] * 4

    def work(k):
        out[k] = seed.simulate(0.5, 1e-3, 50, progress=False)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in out:
        assert np.array_equal(r.q, expect.q) and np.array_equal(r.V1, expect.V1)


def test_errors_subclass_builtins():
    assert issubclass(br.InvalidInput, ValueError) and issubclass(br.InvalidInput, br.BearingError)
    assert issubclass(br.SimulationDiverged, br.BearingError)
    assert issubclass(br.SimulationInterrupted, KeyboardInterrupt)
    assert issubclass(br.InternalError, RuntimeError)


def test_an_initial_choice_crosses_the_boundary_as_one_named_value():
    # Initial keeps at most one of each pair; the core is handed the one given, by name,
    # and a name outside the pair is refused rather than guessed
    sc = br.scenarios.seed_example()
    args = sc._core_args()
    nf, d = sc.formation.n_followers, sc.formation.dim
    for name in ("follower_velocities", "s"):
        given = dict(args, velocity=(name, np.full((nf, d), 0.5)))
        core = br._core.Scenario(**given)
        qdot0 = core.simulate(0.0, 1e-3)["qdot"][0]
        if name == "follower_velocities":
            assert np.array_equal(qdot0[sc.formation.followers], np.full((nf, d), 0.5))
    with pytest.raises(br.errors.InvalidInput, match=r"initial.*follower_velocities"):
        br._core.Scenario(**dict(args, velocity=("velocities", np.zeros((nf, d)))))
