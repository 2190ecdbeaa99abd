"""The engine's communicating runs against the independent NumPy reference
(``bearingrs.reference.simulate_communicating``): every mode of docs/communication.md on its
own and combined, on a planar and a 3-D scenario, over 1000 RK4 steps, to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference

STEPS, DT, EVERY = 1000, 1e-3, 100
FIELDS = ("q", "qdot", "eta_hat", "s", "tau", "min_distance", "position_error")


@pytest.fixture(scope="module")
def planar():
    return br.scenarios.seed_example_certified()


@pytest.fixture(scope="module")
def spatial():
    return br.scenarios.lattice_3d()


def _links_of(sc, agent):
    return [tuple(e) for e in sc.formation.edges.tolist() if agent in e]


def modes(sc):
    """Each mode on its own and combined, as Communication keyword arguments."""
    f = sc.formation
    follower, other = int(f.followers[0]), int(f.followers[-1])
    neighbour = next(b if a == follower else a for a, b in _links_of(sc, follower))
    cut = _links_of(sc, other)[:2]
    return {
        "sampled": dict(period=3e-3),
        "sampled, offsets": dict(period=4e-3, offsets="random", seed=11),
        "sampled, delayed": dict(period=2e-3, delay=3e-3),
        "delayed per link": dict(delay={(follower, neighbour): 2.5e-3}),
        "continuous delay": dict(delay=1.7e-3),
        "lossy": dict(period=2e-3, loss=0.4, seed=5),
        "noisy": dict(period=2e-3, position_noise=0.02, velocity_noise=0.05, seed=6),
        "uniform noise": dict(period=2e-3, position_noise=0.02, noise="uniform", seed=6),
        "switching": dict(schedule=[br.Switch(0.3, remove=cut), br.Switch(0.8, add=cut[:1])]),
        "combined": dict(
            period=3e-3,
            offsets="random",
            delay=6e-3,
            loss=0.25,
            position_noise=0.01,
            velocity_noise=0.02,
            schedule=[br.Switch(0.2, remove=cut), br.Switch(0.6, add=cut)],
            seed=9,
        ),
    }


def _reference(sc, kwargs):
    args = dict(kwargs)
    if "schedule" in args:
        args["schedule"] = [(s.time, list(s.remove), list(s.add)) for s in args["schedule"]]
    return reference.simulate_communicating(
        **reference.scenario_arguments(sc),
        t_final=STEPS * DT,
        dt=DT,
        sample_every=EVERY,
        **args,
    )


@pytest.mark.parametrize("kind", ["planar", "spatial"])
@pytest.mark.parametrize(
    "mode",
    [
        "sampled",
        "sampled, offsets",
        "sampled, delayed",
        "delayed per link",
        "continuous delay",
        "lossy",
        "noisy",
        "uniform noise",
        "switching",
        "combined",
    ],
)
def test_the_engine_agrees_with_the_reference(kind, mode, request):
    sc = request.getfixturevalue(kind)
    kwargs = modes(sc)[mode]
    got = sc.replace(communication=br.Communication(**kwargs)).simulate(
        STEPS * DT, DT, EVERY, progress=False
    )
    want = _reference(sc, kwargs)
    ideal = sc.simulate(STEPS * DT, DT, EVERY, progress=False)
    assert np.array_equal(got.t, want["t"])
    for name in FIELDS:
        a, b = np.asarray(getattr(got, name)), np.asarray(want[name])
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 1e-9 * scale, (name, np.abs(a - b).max() / scale)
    # and the mode changes the run: the agreement is not the ideal run's twice
    assert np.abs(got.q - ideal.q).max() > 1e-7


def test_held_for_one_step_is_a_period_of_one_step(planar):
    # period = dt with zero offsets: every neighbour value is held over each step; the
    # reference's loop of that is the engine's run
    got = planar.replace(communication=br.Communication(period=DT)).simulate(
        STEPS * DT, DT, EVERY, progress=False
    )
    want = _reference(planar, dict(period=DT))
    scale = np.abs(want["q"]).max()
    assert np.abs(got.q - want["q"]).max() <= 1e-9 * scale
