"""Extreme magnitudes: what float64 holds is computed right (scaled norms), and what it
cannot hold is refused or stops the run; a completed run never reports inf or NaN."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bearingrs as br

TRIANGLE = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 2.0], [2.0, 3.0]])
EDGES = [(0, 1), (1, 2), (2, 0), (2, 3), (1, 3), (0, 3)]


@given(st.integers(-1000, 1000))
@settings(max_examples=60, deadline=None)
def test_a_formation_at_any_scale_has_the_bearings_of_scale_one(k):
    want = br.Formation.from_positions(TRIANGLE, EDGES, [0, 1])
    got = br.Formation.from_positions(TRIANGLE * 2.0**k, EDGES, [0, 1])
    assert np.array_equal(got.bearings, want.bearings)


def test_coordinates_near_1e154_and_1e_300_are_not_coincident():
    for scale in (1e154, 1e-300, 1e300):
        f = br.Formation.from_positions(TRIANGLE * scale, EDGES, [0, 1])
        diff = TRIANGLE[0] - TRIANGLE[1]
        assert np.allclose(f.bearings[0], diff / np.linalg.norm(diff), rtol=0, atol=1e-15)
    target = br.Formation.from_positions(TRIANGLE, EDGES, [0, 1]).target(TRIANGLE[:2] * 1e154)
    assert np.all(np.isfinite(target))


def _scenario(scale: float, velocity: float = 0.0) -> br.Scenario:
    f = br.Formation.from_positions(TRIANGLE, EDGES, [0, 1])
    lp = TRIANGLE[:2] * scale
    fp = f.target(lp)[f.followers] + 0.1 * scale
    return br.Scenario(
        f,
        br.LeaderSystem([[-1.0]], [[0.0], [0.0]], [1.0]),  # leaders at rest (stable S)
        br.models.PointMass(2, 1.0, 0.1),
        br.Controller(2.0, k_s=1.0),
        br.Initial(lp, fp, follower_velocities=np.full((2, 2), velocity)),
    )


@given(st.sampled_from([1e-300, 1e-160, 1e-10, 1.0, 1e10, 1e100, 1e150, 1e160, 1e200, 1e300]))
@settings(max_examples=20, deadline=None)
def test_a_run_reports_finite_numbers_or_stops_with_a_reason(scale):
    sc = _scenario(scale)
    try:
        res = sc.simulate(0.05, 1e-3, 10, progress=False)
    except br.InvalidInput as exc:
        assert str(exc).startswith("initial")
        return
    except br.SimulationDiverged as exc:
        assert exc.result is not None
        for name in ("tau", "position_error", "V1", "min_distance", "s", "target"):
            assert np.all(np.isfinite(getattr(exc.result, name))), name
        return
    for name in ("q", "qdot", "tau", "position_error", "V1", "min_distance", "s", "target"):
        assert np.all(np.isfinite(getattr(res, name))), (scale, name)
    # the least distance of the formation scaled by `scale` is that of scale 1, scaled
    base = _scenario(1.0).simulate(0.0, 1e-3, progress=False)
    assert res.min_distance[0] == pytest.approx(base.min_distance[0] * scale, rel=1e-12)


def test_a_state_whose_energy_overflows_is_refused_before_a_step():
    # positions are fine at 1e160, but V1 = s^T M s / 2 with velocities of 1e160 is not
    with pytest.raises(br.InvalidInput, match=r"^initial: the outputs at t = 0"):
        _scenario(1.0, velocity=1e160).simulate(0.01, 1e-3, progress=False)


def test_a_diverged_time_prints_six_significant_digits():
    sc = _scenario(1.0).replace(controller=br.Controller(2.0, k_s=1e6))
    with pytest.raises(br.SimulationDiverged) as info:
        sc.simulate(1.0, 0.1, progress=False)
    time = str(info.value).split("t = ")[1].split(":")[0]
    assert len(time.replace(".", "").lstrip("0")) <= 6, time
