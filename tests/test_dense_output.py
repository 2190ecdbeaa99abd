"""Dormand-Prince, output times, events and RK4's error estimate from Python: against the
NumPy reference, a tight reference run, and the laws the methods obey."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs.errors import InvalidInput

from conftest import reference_run


@pytest.fixture(scope="module")
def seed():
    return br.scenarios.seed_example()


def test_an_event_time_matches_the_reference_s_crossing_on_fine_steps(seed):
    # the first time agents come closer than 1: located by the engine inside a step of
    # 1e-3, and from the NumPy reference's samples every 2e-4 by interpolating the distance
    # of the pair between the two samples around the crossing
    r = 1.0
    res = seed.simulate(1.6, 1e-3, 100, events=[br.events.min_distance_below(r)], progress=False)
    assert len(res.events) >= 1
    first = res.events[0]
    i, j = first.agents
    ref = reference_run(seed, 1.6, 2e-4, 1)
    dist = np.linalg.norm(ref["q"][:, i] - ref["q"][:, j], axis=-1)
    below = np.flatnonzero(ref["min_distance"] < r)[0]
    # the pair the engine names is the one that crosses first in the reference
    assert dist[below] < r <= dist[below - 1]
    t0, t1 = ref["t"][below - 1], ref["t"][below]
    d0, d1 = dist[below - 1], dist[below]
    crossing = t0 + (d0 - r) / (d0 - d1) * (t1 - t0)
    assert abs(first.time - crossing) < 1e-6, (first.time, crossing)


def test_a_terminal_event_ends_the_run_at_its_time(seed):
    event = br.events.distance_below(0, 4, 1.0, terminal=True)
    res = seed.simulate(5.0, 1e-3, 50, events=[event], progress=False)
    assert res.terminated_by == event
    assert res.t[-1] == res.events[0].time < 5.0
    assert np.linalg.norm(res.q[-1, 0] - res.q[-1, 4]) == pytest.approx(1.0, rel=1e-7)


def test_dopri5_reaches_the_tight_reference_and_counts_its_work(seed):
    tight = seed.simulate(
        10.0, 0.05, 10_000, method="dopri5", rtol=1e-12, atol=1e-14, progress=False
    )
    errors = []
    for rtol in (1e-4, 1e-6, 1e-8):
        res = seed.simulate(
            10.0, 0.05, 10_000, method="dopri5", rtol=rtol, atol=rtol * 1e-3, progress=False
        )
        np.testing.assert_array_equal(res.t, tight.t)
        errors.append(np.abs(res.q[-1] - tight.q[-1]).max())
        s = res.stats
        assert s["method"] == "dopri5" and s["accepted"] > 0
        assert s["rhs_evaluations"] == 2 + 6 * (s["accepted"] + s["rejected"])
    # tighter tolerances, smaller errors: each two decades of rtol buy at least one
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors
    # and RK4 at a small step agrees with the tight run too (two methods, one answer)
    rk4 = seed.simulate(10.0, 5e-4, 20_000, progress=False)
    assert np.abs(rk4.q[-1] - tight.q[-1]).max() < 1e-7


def test_output_times_are_read_off_the_dense_output(seed):
    times = np.array([0.0, 0.01234, 0.5, 0.77777, 1.0])
    for method in ("rk4", "dopri5"):
        res = seed.simulate(1.0, 1e-3, method=method, t_eval=times, progress=False)
        np.testing.assert_array_equal(res.t, times)
        fine = seed.simulate(
            1.0, 1e-4, method=method, t_eval=times, rtol=1e-11, atol=1e-13, progress=False
        )
        assert np.abs(res.q - fine.q).max() < 1e-6
    # at the step ends the fixed-step run samples, the output is the plain run's bit for bit
    plain = seed.simulate(1.0, 1e-3, 100, progress=False)
    at_grid = seed.simulate(1.0, 1e-3, 100, t_eval=plain.t, progress=False)
    assert at_grid == plain


def test_rk4_s_error_estimate_tracks_the_true_error(seed):
    res = seed.simulate(5.0, 2e-3, 50, estimate_error=True, progress=False)
    truth = seed.simulate(
        5.0, 1e-3, method="dopri5", rtol=1e-12, atol=1e-14, t_eval=res.t, progress=False
    )
    true = np.linalg.norm(res.q - truth.q, axis=-1).max(axis=1)[1:]
    estimate = res.error_estimate.max(axis=1)[1:]
    assert res.error_estimate.shape == res.q.shape[:2]
    # the estimate is asymptotic: within a factor of two of the truth at every sample
    assert np.all(estimate < 2 * true) and np.all(estimate > 0.5 * true)
    verdict = res.safety_verdict(0.01)
    assert verdict["verdict"] == "kept"
    assert verdict["least_distance_less_error"] <= verdict["least_distance"]
    assert res.safety_verdict(1.0)["verdict"] == "lost"


def test_bad_options_are_refused_naming_them(seed):
    def message(**options):
        with pytest.raises(InvalidInput) as exc:
            seed.simulate(1.0, 1e-3, progress=False, **options)
        return str(exc.value)

    assert message(method="euler").startswith("method:")
    assert message(method="dopri5", rtol=-1.0).startswith("rtol:")
    assert message(method="dopri5", rtol=0.0, atol=0.0).startswith("atol:")
    assert message(t_eval=[0.5, 0.2]).startswith("t_eval[1]:")
    assert message(t_eval=[2.0]).startswith("t_eval[0]:")
    assert message(t_eval="soon").startswith("t_eval:")
    assert message(events=["min_distance"]).startswith("events[0]:")
    assert message(events=[br.events.distance_below(0, 40, 1.0)]).startswith("events[0].agents:")
    assert message(method="dopri5", estimate_error=True).startswith("estimate_error:")
    with pytest.raises(InvalidInput, match="threshold"):
        br.events.min_distance_below(-1.0)
    res = seed.simulate(0.1, 1e-3, progress=False)
    with pytest.raises(InvalidInput, match="estimate_error"):
        res.safety_verdict(1.0)


def test_the_method_travels_with_the_settings_and_the_file(seed, tmp_path):
    settings = br.Settings(2.0, 0.05, 10, method="dopri5", rtol=1e-8)
    sc = seed.replace(settings=settings)
    path = tmp_path / "dopri5.toml"
    sc.save(path)
    assert 'method = "dopri5"' in path.read_text()
    back = br.Scenario.load(path)
    assert back == sc and back.settings.method == "dopri5"
    assert back.simulate(progress=False).stats["method"] == "dopri5"
    # an RK4 file reads and writes as it always has
    plain = tmp_path / "rk4.toml"
    seed.replace(settings=br.Settings(2.0, 0.05, 10)).save(plain)
    assert "method" not in plain.read_text()


def test_a_dopri5_run_reports_progress_and_stops_when_the_callback_raises(seed):
    calls = []
    seed.simulate(20.0, 0.05, 100, method="dopri5", progress=lambda s, t: calls.append((s, t)))
    assert calls and calls[-1][0] == calls[-1][1]
    assert all(0 <= s <= t for s, t in calls)
    assert [s for s, _ in calls] == sorted(s for s, _ in calls)

    def stop(step, total):
        raise RuntimeError("enough")

    with pytest.raises(RuntimeError, match="enough"):
        seed.simulate(200.0, 0.05, 100, method="dopri5", progress=stop)


def test_a_campaign_refuses_a_dopri5_setting_instead_of_running_rk4():
    pytest.importorskip("pandas")
    settings = br.Settings(1.0, 1e-3, 100, method="dopri5")
    sc = br.scenarios.seed_example_certified().replace(settings=settings)
    frame = br.sweep(sc, grid={"controller.observer_gain": [1.0, 2.0]}, progress=False)
    assert list(frame["status"]) == ["error", "error"]
    assert frame["error"].str.contains("simulation.method").all()


def test_output_times_events_and_the_error_estimate_travel_in_a_file(seed, tmp_path):
    settings = br.Settings(
        3.0,
        1e-3,
        10,
        t_eval=[0.0, 1.5, 3.0],
        events=[
            br.events.min_distance_below(2.0, terminal=True),
            br.events.distance_below(0, 4, 1.0),
        ],
        estimate_error=True,
    )
    sc = seed.replace(settings=settings)
    path = tmp_path / "watched.toml"
    sc.save(path)
    text = path.read_text()
    assert "[[events]]" in text and "t_eval = [0.0, 1.5, 3.0]" in text
    back = br.Scenario.load(path)
    assert back == sc
    res = back.simulate(progress=False)
    # the terminal event cuts the output times short: t = 0, then the event's time
    assert res.terminated_by == settings.events[0]
    assert list(res.t) == [0.0, res.events[0].time]
    assert res.error_estimate.shape == res.q.shape[:2]
    # an event the file gets wrong is named with its table
    bad = text.replace('kind = "distance_below"', 'kind = "distance_above"')
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(InvalidInput, match=r"\[\[events\]\] 1"):
        br.Scenario.load(tmp_path / "bad.toml")
