"""Property tests: any input either gives finite results or raises a BearingError."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br

finite = st.floats(-10, 10, allow_nan=False)
anything = st.one_of(finite, st.just(float("nan")), st.just(float("inf")), st.just(0.0))


@st.composite
def inputs(draw):
    d = draw(st.integers(2, 3))
    n = draw(st.integers(3, 6))
    pos = np.array(draw(st.lists(st.lists(finite, min_size=d, max_size=d), min_size=n, max_size=n)))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = draw(st.lists(st.sampled_from(pairs), min_size=1, max_size=len(pairs), unique=True))
    leaders = draw(st.lists(st.integers(0, n - 1), min_size=0, max_size=n, unique=True))
    w = draw(st.integers(1, 3))
    S = np.array(draw(st.lists(st.lists(finite, min_size=w, max_size=w), min_size=w, max_size=w)))
    F = np.array(draw(st.lists(st.lists(finite, min_size=w, max_size=w), min_size=d, max_size=d)))
    kinds = ["point_mass", "consistent_planar", "seed_planar", "marine_vehicle"]
    kind = draw(st.sampled_from(kinds))
    mass = draw(anything)
    gain = draw(anything)
    k_s = draw(anything)
    spread = draw(anything)
    dt = draw(st.sampled_from([1e-3, 1e-2, 0.1, 0.0, -1.0]))
    return d, pos, edges, leaders, S, F, kind, mass, gain, k_s, spread, dt


# Bounded: 80 examples, each a formation of at most 6 agents run for at most 50 steps; the
# deadline is generous (runs take milliseconds) and only stops an example that hangs.
@settings(max_examples=80, deadline=20_000, suppress_health_check=[HealthCheck.too_slow])
@given(inputs())
def test_every_call_succeeds_finitely_or_raises_a_bearing_error(data):
    d, pos, edges, leaders, S, F, kind, mass, gain, k_s, spread, dt = data
    try:
        f = br.Formation.from_positions(pos, edges, leaders)
        leader = br.LeaderSystem(S, F, np.ones(len(S)))
        if kind == "point_mass":
            model = br.models.PointMass(d, mass, 0.1)
        elif kind == "consistent_planar":
            model = br.models.ConsistentPlanar([2.0, 0.1, 0.1, mass, 0.1])
        elif kind == "marine_vehicle":
            model = br.models.MarineVehicle(mass, 0.5, 0.2, 0.1, mass)
        else:
            model = br.models.SeedPlanar()
        nf = f.n_followers
        ini = br.Initial(pos[f.leaders], pos[f.followers] + spread)
        sc = br.Scenario(f, leader, model, br.Controller(gain, k_s, 1.0), ini)
        res = sc.simulate(0.05, dt, 5, progress=False)
    except br.InternalError:
        raise  # a caught Rust panic is a bug, not a refusal
    except br.BearingError:
        return
    for name in (
        "q",
        "qdot",
        "target",
        "s",
        "tau",
        "eta",
        "eta_hat",
        "position_error",
        "min_distance",
        "V1",
    ):
        assert np.all(np.isfinite(getattr(res, name))), name
    assert res.q.shape == (len(res.t), f.n, d) and nf >= 1


def test_mostly_valid_random_inputs_mostly_run():
    # Near-valid draws (complete graphs, two or three leaders, positive gains, some broken
    # entries): every call succeeds with finite results or raises a BearingError, and most
    # succeed, so the property above is not only exercised on refusals.
    rng = np.random.default_rng(11)
    outcomes = {"ok": 0, "refused": 0}
    for _ in range(100):
        d = int(rng.integers(2, 4))
        n = int(rng.integers(4, 7))
        pos = rng.uniform(-5, 5, (n, d)) + 3 * np.eye(n, d)
        edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.uniform() < 0.8]
        leaders = sorted(rng.choice(n, size=int(rng.integers(2, 4)), replace=False).tolist())
        w = int(rng.integers(1, 4))
        S = rng.normal(size=(w, w)) * rng.choice([0.0, 1.0])
        F = rng.normal(size=(d, w))
        gain = float(rng.choice([0.5, 2.0, 10.0, -1.0]))
        dt = float(rng.choice([1e-3, 5e-3, 0.5]))
        try:
            f = br.Formation.from_positions(pos, edges, leaders)
            leader = br.LeaderSystem(S - np.eye(w) * rng.uniform(0, 1), F, np.ones(w))
            model = br.models.PointMass(d, float(rng.uniform(0.2, 2)), 0.1)
            nf = f.n_followers
            ini = br.Initial(pos[f.leaders], pos[f.followers] + rng.uniform(-0.5, 0.5, (nf, d)))
            sc = br.Scenario(f, leader, model, br.Controller(gain, 2.0, 1.0), ini)
            res = sc.simulate(0.2, dt, 10, progress=False)
        except br.InternalError:
            raise
        except br.BearingError:
            outcomes["refused"] += 1
            continue
        outcomes["ok"] += 1
        for name in ("q", "qdot", "s", "tau", "eta_hat", "V1", "min_distance"):
            assert np.all(np.isfinite(getattr(res, name))), name
    assert outcomes["ok"] >= 40, outcomes


def test_many_threads_simulating_different_scenarios_neither_deadlock_nor_interfere():
    # Eight threads, three different scenarios (the 48 x 48 lattice has more followers than
    # the core's PARALLEL_FOLLOWERS, 2048, so its runs use the thread pool from many Python
    # threads at once), some runs refused and some diverging: each thread's outcome equals
    # the serial one bit for bit, and every thread finishes (a generous join bound, not a
    # timing).
    import threading

    scenarios = [
        br.scenarios.seed_example(),
        br.scenarios.heterogeneous_planar(),
        br.scenarios.planar_lattice(48, 48),
    ]
    jobs = [(k % 3, (0.05, 1e-3, 10)) for k in range(6)] + [
        (0, (50.0, 0.05, 1)),
        (1, (1.0, 0.0, 1)),
    ]

    def run(job):
        k, (t_final, dt, every) = job
        try:
            res = scenarios[k].simulate(t_final, dt, every, progress=False)
            return ("ok", res.q, res.V1)
        except br.BearingError as exc:
            partial = getattr(exc, "result", None)
            return (type(exc).__name__, None if partial is None else partial.q, str(exc))

    serial = [run(job) for job in jobs]
    threaded = [None] * len(jobs)

    def work(i):
        threaded[i] = run(jobs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
        assert not t.is_alive(), "a simulating thread did not finish"
    kinds = {s[0] for s in serial}
    assert {"ok", "SimulationDiverged", "InvalidInput"} <= kinds, kinds
    for a, b in zip(serial, threaded):
        assert a[0] == b[0]
        for x, y in zip(a[1:], b[1:]):
            assert (x is None and y is None) or np.array_equal(x, y) or x == y
