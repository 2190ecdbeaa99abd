"""Ensembles: member k is the run of that member alone, bit for bit; the metrics kept
without the samples are those of the samples; draws are a campaign's; bad members are
refused before anything runs, naming them."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import bearingrs as br
from bearingrs import scenario_file
from bearingrs.campaign import run_seed, trajectory_metrics
from bearingrs.errors import InvalidInput
from bearingrs.models import SeedPlanar


@pytest.fixture(scope="module")
def seed():
    return br.scenarios.seed_example()


def offsets(sc, count, spread, seed=0):
    rng = np.random.default_rng(seed)
    q = sc.initial.follower_positions
    return [
        sc.initial.replace(follower_positions=q + rng.uniform(-spread, spread, q.shape))
        for _ in range(count)
    ]


def test_members_equal_their_runs_alone_bit_for_bit(seed):
    initials = offsets(seed, 6, 0.5)
    ens = seed.simulate_ensemble(initials, t_final=0.4, dt=1e-3, sample_every=7)
    assert len(ens) == 6 and ens.ok.all()
    assert ens.q.shape == (6, len(ens.t), seed.formation.n, 2)
    for k, initial in enumerate(initials):
        alone = seed.replace(initial=initial).simulate(0.4, 1e-3, 7, progress=False)
        assert ens.member(k) == alone
    # the members did start apart
    assert not np.array_equal(ens.q[0, 0], ens.q[1, 0])


def test_members_in_3d_with_their_own_models(seed):
    sc = br.scenarios.lattice_3d()
    initials = offsets(sc, 3, 0.1, seed=1)
    heavy = br.models.PointMass(3, 2.5, 0.3)
    models = [None, heavy, None]
    ens = sc.simulate_ensemble(initials, models=models, t_final=0.05, dt=1e-3, sample_every=5)
    for k in range(3):
        changed = {"initial": initials[k]}
        if models[k] is not None:
            changed["models"] = models[k]
        alone = sc.replace(**changed).simulate(0.05, 1e-3, 5, progress=False)
        assert ens.member(k) == alone


def test_the_thread_count_does_not_change_a_bit(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        "import hashlib, numpy as np, bearingrs as br\n"
        "sc = br.scenarios.seed_example()\n"
        "rng = np.random.default_rng(3)\n"
        "q = sc.initial.follower_positions\n"
        "ini = [sc.initial.replace(follower_positions=q + rng.uniform(-1, 1, q.shape))"
        " for _ in range(13)]\n"
        "e = sc.simulate_ensemble(ini, t_final=0.3, dt=1e-3, sample_every=3)\n"
        "print(hashlib.sha256(np.ascontiguousarray(e.q).tobytes()"
        " + np.ascontiguousarray(e.V1).tobytes()).hexdigest())\n"
    )
    digests = set()
    for threads in ("1", "2", "4"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run(
            [sys.executable, str(script)], env=env, capture_output=True, text=True, check=True
        )
        digests.add(out.stdout.strip())
    assert len(digests) == 1


def test_metrics_only_equal_the_metrics_of_the_samples(seed):
    initials = offsets(seed, 5, 1.0, seed=2)
    full = seed.simulate_ensemble(initials, t_final=3.0, dt=1e-3, sample_every=20)
    lean = seed.simulate_ensemble(
        initials, t_final=3.0, dt=1e-3, sample_every=20, metrics_only=True, tolerance=0.3
    )
    assert isinstance(lean, br.ensemble.EnsembleMetrics)
    names = ["final_position_error", "max_position_error", "max_formation_error"]
    names += ["min_distance", "convergence_time"]
    for k in range(5):
        # the campaign's own definitions, from the member's whole Result
        want = trajectory_metrics(full.member(k), names, 0.3)
        for name in names:
            np.testing.assert_allclose(lean.columns[name][k], want[name], rtol=1e-14)
        v1 = full.member(k).V1
        rise = np.max(v1 - np.minimum.accumulate(v1))
        np.testing.assert_allclose(lean.v1_max_rise[k], rise, rtol=1e-14, atol=0)
    assert np.all(lean.t_last == 3.0)
    frame = lean.to_frame()
    assert list(frame.index) == list(range(5))
    assert (frame["status"] == "ok").all()


def test_v1_does_not_rise_along_members_of_the_certified_example():
    # Theorem 1: V1 is non-increasing along the closed loop; RK4 at a small step keeps any
    # rise at rounding level
    sc = br.scenarios.seed_example_certified()
    initials = offsets(sc, 8, 0.2, seed=5)
    lean = sc.simulate_ensemble(initials, t_final=2.0, dt=1e-3, sample_every=10, metrics_only=True)
    v1_0 = sc.simulate_ensemble(initials, t_final=0.0, dt=1e-3).V1[:, 0]
    assert np.all(lean.v1_max_rise <= 1e-9 * np.maximum(1.0, v1_0))


def test_draws_are_a_campaigns_draws(seed):
    table = {"distribution": "uniform", "low": -0.5, "high": 0.5}
    ens = seed.simulate_ensemble(
        draws={"follower_positions": table}, members=4, seed=21, t_final=0.05, dt=1e-3
    )
    doc = scenario_file.to_document(seed)
    for k in range(4):
        doc["initial"]["follower_positions"] = dict(table)
        doc["initial"]["seed"] = run_seed(21, k)
        member, _ = scenario_file.from_document(doc)
        assert ens.member(k).scenario.initial == member.initial
        assert ens.member(k) == member.simulate(0.05, 1e-3, progress=False)


def test_a_drawn_field_replaces_its_partner(seed):
    sc = seed.replace(initial=seed.initial.replace(s=np.ones((seed.formation.n_followers, 2))))
    ens = sc.simulate_ensemble(
        draws={"follower_velocities": {"distribution": "normal", "mean": 0, "std": 1}},
        members=2,
        seed=1,
        t_final=0.0,
        dt=1e-3,
    )
    initial = ens.member(0).scenario.initial
    assert initial.s is None and initial.follower_velocities is not None
    np.testing.assert_array_equal(
        ens.qdot[0, 0][list(seed.formation.followers)], initial.follower_velocities
    )


def test_a_diverging_member_keeps_its_samples_and_the_others_run_on(seed):
    initials = offsets(seed, 3, 0.1, seed=4)
    light = SeedPlanar(np.asarray(seed.model_list()[0].theta) * 1e-6)
    ens = seed.simulate_ensemble(
        initials, models=[None, light, None], t_final=0.5, dt=1e-3, sample_every=1
    )
    assert list(ens.status) == ["ok", "diverged", "ok"]
    assert 0 < ens.diverged_at[1] <= 0.5 and ens.suggested_dt[1] < 1e-3
    kept = int(np.sum(np.isfinite(ens.min_distance[1])))
    assert 1 <= kept < len(ens.t)
    assert np.all(np.isnan(ens.q[1, kept:]))
    assert "diverged" in ens.errors[1].lower() or "non-finite" in ens.errors[1].lower()
    assert len(ens.member(1).t) == kept
    lean = seed.simulate_ensemble(
        initials, models=[None, light, None], t_final=0.5, dt=1e-3, metrics_only=True
    )
    assert list(lean.status) == ["ok", "diverged", "ok"]
    assert lean.t_last[1] < 0.5


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda sc, i: sc.simulate_ensemble(i, draws={}, members=1, t_final=1, dt=0.1), "initials"),
        (lambda sc, i: sc.simulate_ensemble(None, t_final=1, dt=0.1), "initials"),
        (lambda sc, i: sc.simulate_ensemble(i[0], t_final=1, dt=0.1), "initials"),
        (lambda sc, i: sc.simulate_ensemble([i[0], "x"], t_final=1, dt=0.1), "initials[1]"),
        (lambda sc, i: sc.simulate_ensemble(i, members=3, t_final=1, dt=0.1), "members"),
        (lambda sc, i: sc.simulate_ensemble(draws={"s": {}}, t_final=1, dt=0.1), "members"),
        (
            lambda sc, i: sc.simulate_ensemble(draws={"mass": 1}, members=2, t_final=1, dt=0.1),
            "draws",
        ),
        (lambda sc, i: sc.simulate_ensemble(i, models=[None], t_final=1, dt=0.1), "models"),
        (
            lambda sc, i: sc.simulate_ensemble(i, models=[None, 3], t_final=1, dt=0.1),
            "members[1].models",
        ),
        (lambda sc, i: sc.simulate_ensemble(i, t_final=1, dt=0.1, metrics_only=1), "metrics_only"),
        (lambda sc, i: sc.simulate_ensemble(i, t_final=1, dt=0.1, tolerance="a"), "tolerance"),
        (lambda sc, i: sc.simulate_ensemble(i, t_final=1, dt=-0.1), "dt"),
        (lambda sc, i: sc.simulate_ensemble(i, t_final=1, dt=0.1, diagnostics=2), "diagnostics"),
    ],
)
def test_bad_arguments_are_refused_naming_the_field(seed, call, field):
    initials = offsets(seed, 2, 0.1)
    with pytest.raises(InvalidInput) as info:
        call(seed, initials)
    assert str(info.value).startswith(field), str(info.value)


def test_a_member_whose_models_do_not_fit_is_refused_naming_it(seed):
    initials = offsets(seed, 2, 0.1)
    point = br.models.PointMass(2, 1.0, 0.1)  # 2 parameters, gains for 8
    with pytest.raises(InvalidInput) as info:
        seed.simulate_ensemble(initials, models=[None, point], t_final=0.1, dt=1e-3)
    assert "members[1]" in str(info.value)


def test_progress_counts_every_members_steps_and_can_stop_the_ensemble(seed):
    initials = offsets(seed, 4, 0.1)
    calls = []
    seed.simulate_ensemble(
        initials, t_final=0.2, dt=1e-3, progress=lambda s, t: calls.append((s, t))
    )
    assert calls[-1] == (4 * 200, 4 * 200)

    class Stop(Exception):
        pass

    def stop(step, total):
        raise Stop

    with pytest.raises(Stop):
        seed.simulate_ensemble(offsets(seed, 2000, 0.1), t_final=2.0, dt=1e-3, progress=stop)


def test_diagnostics_choose_whether_v2_is_evaluated(seed):
    assert np.isfinite(seed.simulate(0.01, 1e-3, progress=False).V2).all()
    assert np.isnan(seed.simulate(0.01, 1e-3, progress=False, diagnostics=False).V2).all()
    lattice = br.scenarios.planar_lattice(10, 10)  # 98 followers: not cheap by default
    assert np.isnan(lattice.simulate(1e-5, 1e-5, progress=False).V2).all()
    with_v2 = lattice.simulate(1e-5, 1e-5, progress=False, diagnostics=True)
    assert np.isfinite(with_v2.V2).all()
    # V2 left out changes nothing else
    without = lattice.simulate(1e-5, 1e-5, progress=False)
    np.testing.assert_array_equal(with_v2.q, without.q)
    big = br.formations.lattice_scenario(46, 46, observer_gain=1.0)  # 2114 followers
    with pytest.raises(InvalidInput, match=r"^diagnostics"):
        big.simulate(1e-5, 1e-5, progress=False, diagnostics=True)


def test_later_runs_of_one_scenario_reuse_its_set_up_and_agree(seed):
    first = seed.simulate(0.1, 1e-3, progress=False)
    again = seed.simulate(0.1, 1e-3, progress=False)
    fresh = br.scenarios.seed_example().simulate(0.1, 1e-3, progress=False)
    assert first == again == fresh


def test_a_sweep_over_initial_draws_runs_its_grid_points_as_ensembles(monkeypatch):
    from bearingrs import _sweep_metrics

    sizes = []
    real = _sweep_metrics._simulate

    def counting(scenarios, settings, tolerance, **kw):
        sizes.append(len(scenarios))
        return real(scenarios, settings, tolerance, **kw)

    monkeypatch.setattr(_sweep_metrics, "_simulate", counting)
    frame = br.sweep(
        br.scenarios.seed_example_corrected(),
        grid={"controller.observer_gain": [40.0, 60.0]},
        random={"initial.follower_positions": {"distribution": "uniform", "low": -1, "high": 1}},
        runs=40,
        fixed={"simulation.t_final": 0.2, "simulation.dt": 1e-3, "simulation.sample_every": 10},
        workers=2,
        progress=False,
    )
    assert (frame["status"] == "ok").all() and len(frame) == 80
    # batches never mix grid points, and hold more than one run
    assert sum(sizes) == 80 and max(sizes) > 1
    # each run's numbers are those of its scenario alone
    c = br.campaign.Campaign(
        br.scenarios.seed_example_corrected(),
        grid={"controller.observer_gain": [40.0, 60.0]},
        random={"initial.follower_positions": {"distribution": "uniform", "low": -1, "high": 1}},
        runs=40,
        fixed={"simulation.t_final": 0.2, "simulation.dt": 1e-3, "simulation.sample_every": 10},
    )
    for index in (0, 39, 41, 79):
        sc = c.scenario(index)
        res = sc.simulate(progress=False)
        assert frame.loc[index, "min_distance"] == res.min_distance.min()
        assert frame.loc[index, "final_position_error"] == res.position_error[-1].max()


def test_the_metrics_of_stacked_samples_are_the_metrics_kept_without_them(seed):
    initials = offsets(seed, 4, 1.0, seed=6)
    full = seed.simulate_ensemble(initials, t_final=2.0, dt=1e-3, sample_every=25)
    lean = seed.simulate_ensemble(
        initials, t_final=2.0, dt=1e-3, sample_every=25, metrics_only=True, tolerance=0.4
    )
    from_samples = full.metrics(tolerance=0.4)
    for name in br.ensemble.ENSEMBLE_METRICS:
        np.testing.assert_allclose(from_samples[name], lean.columns[name], rtol=1e-14)
