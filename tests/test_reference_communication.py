"""The communicating NumPy reference (docs/communication.md) against facts found without it:
the ideal reference, SplitMix64's published outputs and Python-int arithmetic, the draws'
laws, a brute-force sampled loop written here, orders of convergence and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference
from bearingrs._reference_communication import (
    LOSS,
    OFFSET,
    POSITION,
    VELOCITY,
    counter_uniform,
    random_offsets,
    standard_draw,
)
from bearingrs._reference_draws import _mix

from conftest import require

MASK = 2**64 - 1


def _mix_int(z):
    z = (z + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _uniform_int(seed, *key):
    h = _mix_int(seed)
    for x in key:
        h = _mix_int(h ^ x)
    return (h >> 11) * 2.0**-53


@pytest.fixture(scope="module")
def certified():
    sc = br.scenarios.seed_example_certified()
    return sc, reference.scenario_arguments(sc)


# ----------------------------------------------------------------------------------------------
# The draws
# ----------------------------------------------------------------------------------------------
def test_mix_is_splitmix64():
    # SplitMix64's first two outputs from state 0, as published with the generator
    z = np.array([0, 0x9E3779B97F4A7C15], dtype=np.uint64)
    assert [int(x) for x in _mix(z)] == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4]
    assert _mix_int(0) == 0xE220A8397B1DCDAF


def test_counter_uniform_is_the_chain_in_python_ints():
    keys = [
        (0, LOSS, 0, 0, 0, 0),
        (7, POSITION, 3, 5, 12, 1),
        (2**64 - 1, VELOCITY, 2**40, 2**63, 2**64 - 1, 5),
        (123456789, OFFSET, 9, 0, 0, 0),
    ]
    for key in keys:
        assert counter_uniform(*key) == _uniform_int(*key), key
    # vectorised over broadcast keys, each element its own chain
    i, k = np.arange(4)[:, None], np.arange(3)[None, :]
    u = counter_uniform(11, LOSS, i, 2, k, 0)
    assert u.shape == (4, 3)
    for a in range(4):
        for b in range(3):
            assert u[a, b] == _uniform_int(11, LOSS, a, 2, b, 0)


def test_counter_uniform_refuses_negative_keys():
    with pytest.raises(ValueError, match="negative"):
        counter_uniform(0, LOSS, -1, 0, 0, 0)
    with pytest.raises(ValueError, match="seed"):
        counter_uniform(-1, LOSS, 0, 0, 0, 0)


def test_uniform_draws_have_the_uniform_mean_and_variance():
    N = 100_000
    u = counter_uniform(5, LOSS, np.arange(N) % 7, np.arange(N) // 7, np.arange(N), 0)
    assert u.min() >= 0.0 and u.max() < 1.0
    # five standard errors: sd(mean) = sqrt(1/12 / N), sd(var) = sqrt((1/80 - 1/144) / N)
    assert abs(u.mean() - 0.5) <= 5 * np.sqrt(1 / 12 / N)
    assert abs(u.var() - 1 / 12) <= 5 * np.sqrt((1 / 80 - 1 / 144) / N)


def test_gaussian_draws_have_unit_variance_and_kurtosis_three():
    N = 100_000
    z = standard_draw(9, POSITION, 2, 3, np.arange(N), 1, "gaussian")
    assert abs(z.mean()) <= 5 / np.sqrt(N)
    assert abs(z.var() - 1.0) <= 5 * np.sqrt(2 / N)
    kurtosis = np.mean((z - z.mean()) ** 4) / z.var() ** 2
    assert abs(kurtosis - 3.0) <= 5 * np.sqrt(24 / N)
    # the documented pair of uniforms of coordinate c: indices 2c and 2c + 1
    u1 = counter_uniform(9, POSITION, 2, 3, 17, 2)
    u2 = counter_uniform(9, POSITION, 2, 3, 17, 3)
    assert z[17] == np.sqrt(-2.0 * np.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2)


def test_uniform_noise_is_bounded_by_sqrt3_with_unit_variance():
    N = 100_000
    z = standard_draw(9, VELOCITY, np.arange(N), 4, 0, 1, "uniform")
    assert np.all(np.abs(z) <= np.sqrt(3.0))
    assert abs(z.mean()) <= 5 / np.sqrt(N)
    assert abs(z.var() - 1.0) <= 5 * np.sqrt(0.8 / N)  # var(z^2) = 9/5 - 1
    assert z[3] == np.sqrt(3.0) * (2.0 * counter_uniform(9, VELOCITY, 3, 4, 0, 2) - 1.0)


def test_random_offsets_are_the_documented_floor():
    P = 7
    o = random_offsets(3, 50, P)
    expected = [min(int(_uniform_int(3, OFFSET, i, 0, 0, 0) * P), P - 1) for i in range(50)]
    assert o.tolist() == expected
    assert o.min() >= 0 and o.max() <= P - 1 and len(set(o.tolist())) > 1


# ----------------------------------------------------------------------------------------------
# The ideal case and the argument checks
# ----------------------------------------------------------------------------------------------
def _assert_same_run(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if key == "theta_hat":
            for x, y in zip(a[key], b[key]):
                np.testing.assert_array_equal(x, y)
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_no_communication_is_the_ideal_run_bit_for_bit(certified):
    _, args = certified
    ideal = reference.simulate(**args, t_final=0.1, dt=1e-3, sample_every=7)
    run = reference.simulate_communicating(**args, t_final=0.1, dt=1e-3, sample_every=7)
    _assert_same_run(ideal, run)
    # explicit zero delays and a schedule that changes nothing are the ideal case too
    explicit = reference.simulate_communicating(
        **args, t_final=0.1, dt=1e-3, sample_every=7, delay={(2, 0): 0.0}, schedule=[(0.0, [], [])]
    )
    _assert_same_run(ideal, explicit)


def test_loss_zero_with_sampling_is_sampling_alone(certified):
    _, args = certified
    common = dict(t_final=0.1, dt=1e-3, sample_every=10, period=3e-3, delay=2e-3, seed=4)
    common.update(offsets="random", position_noise=0.05)
    alone = reference.simulate_communicating(**args, **common)
    _assert_same_run(alone, reference.simulate_communicating(**args, **common, loss=0.0))
    lossy = reference.simulate_communicating(**args, **common, loss=0.5)
    assert not np.array_equal(alone["eta_hat"], lossy["eta_hat"])
    # another seed draws other noise
    other = reference.simulate_communicating(**args, **{**common, "seed": 5})
    assert not np.array_equal(alone["q"], other["q"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"period": 2.5e-3}, "period"),
        ({"period": 0.0}, "period"),
        ({"period": 2e-3, "delay": 1.5e-3}, "delay of link"),
        ({"delay": 0.5e-3}, "at least one step"),
        ({"loss": 0.1}, "loss"),
        ({"position_noise": 0.1}, "position_noise"),
        ({"period": 2e-3, "loss": 1.5}, "loss"),
        ({"period": 2e-3, "noise": "laplace"}, "noise"),
        ({"period": 2e-3, "offsets": [0.0] * 5}, "offsets"),
        ({"period": 2e-3, "offsets": [0.0, 0.0, 2e-3, 0, 0, 0]}, r"offsets\[2\]"),
        ({"delay": {(0, 2): 1e-3}}, r"delay\[\(0, 2\)\]"),
        ({"schedule": [(0.1, [(4, 0)], [])]}, "not a link"),
        ({"schedule": [(0.1005, [(2, 0)], [])]}, r"schedule\[0\].time"),
    ],
)
def test_invalid_communication_is_refused_naming_the_field(certified, kwargs, match):
    _, args = certified
    with pytest.raises(ValueError, match=match):
        reference.simulate_communicating(**args, t_final=0.01, dt=1e-3, **kwargs)


def test_times_within_1e_9_steps_of_whole_are_whole(certified):
    _, args = certified
    exact = reference.simulate_communicating(**args, t_final=0.02, dt=1e-3, period=3e-3)
    near = reference.simulate_communicating(
        **args, t_final=0.02, dt=1e-3, period=3e-3 * (1 + 1e-13)
    )
    _assert_same_run(exact, near)


# ----------------------------------------------------------------------------------------------
# Sampled data against a brute-force loop written here
# ----------------------------------------------------------------------------------------------
def _tiny():
    """One leader (0) and two point-mass followers (1, 2) in the plane, all linked."""
    r = np.sqrt(0.5)
    return {
        "n": 3,
        "dim": 2,
        "edges": [(0, 1), (1, 2), (0, 2)],
        "bearings": [(-1.0, 0.0), (r, -r), (0.0, -1.0)],
        "leaders": [0],
        "S": [[0.0, 0.5], [-0.5, 0.0]],
        "F": [[1.0, 0.0], [0.0, 1.0]],
        "eta0": [1.0, 0.0],
        "models": [("point_mass", (1.0, 0.3)), ("point_mass", (2.0, 0.5))],
        "observer_gain": 1.5,
        "k_s": [2.0, 3.0],
        "k_theta": [1.0, 0.5],
        "q0": [(0.0, 0.0), (1.2, 0.1), (0.3, 1.1)],
        "qdot0": [(0.1, 0.0), (0.0, -0.2)],
        "eta_hat0": [(0.8, 0.2), (1.1, -0.1)],
        "theta_hat0": [(0.0, 0.0), (0.5, 0.1)],
    }


class _AgentByAgent:
    """The tiny system's closed loop written out agent by agent on dicts of agent states,
    from what each follower uses of each link: ``values[(i, j)] = (r, v, e, up)``."""

    links = ((1, 0), (1, 2), (2, 0), (2, 1))  # (receiver, sender)

    def __init__(self, a):
        from scipy.linalg import solve_continuous_are

        self.a = a
        self.S, self.F = np.array(a["S"]), np.array(a["F"])
        # P S^T + S P - P F^T F P + I = 0
        self.Pr = solve_continuous_are(self.S.T, self.F.T, np.eye(2), np.eye(2))
        self.mass, self.damping = [1.0, 2.0], [0.3, 0.5]
        bearing = {frozenset(e): np.array(g) for e, g in zip(a["edges"], a["bearings"])}
        self.proj = {
            (i, j): np.eye(2) - np.outer(bearing[frozenset((i, j))], bearing[frozenset((i, j))])
            for i, j in self.links
        }
        self.x0 = {
            "eta": np.array(a["eta0"]),
            "q": {i: np.array(a["q0"][i]) for i in range(3)},
            "qd": {f: np.array(a["qdot0"][f - 1]) for f in (1, 2)},
            "eh": {f: np.array(a["eta_hat0"][f - 1]) for f in (1, 2)},
            "th": {f: np.array(a["theta_hat0"][f - 1]) for f in (1, 2)},
        }

    def exact(self, x, i, j):
        """(q_i - q_j, qdot_i - qdot_j, eta_hat_j) at state x (a leader's: F eta, eta)."""
        vj = self.F @ x["eta"] if j == 0 else x["qd"][j]
        ej = x["eta"] if j == 0 else x["eh"][j]
        return x["q"][i] - x["q"][j], x["qd"][i] - vj, ej

    def rate(self, x, values, extras=False):
        a, S, F = self.a, self.S, self.F
        dx = {"q": {0: F @ x["eta"]}, "qd": {}, "eh": {}, "th": {}, "eta": S @ x["eta"]}
        s_out, tau_out = {}, {}
        for f in (1, 2):
            sum_r, sum_v, sum_e = np.zeros(2), np.zeros(2), np.zeros(2)
            for (i, j), (r, v, e, is_up) in values.items():
                if i == f and is_up:
                    sum_r += self.proj[(i, j)] @ r
                    sum_v += self.proj[(i, j)] @ v
                    sum_e += x["eh"][f] - e
            zeta = F @ x["eh"][f] - sum_r
            eh_dot = S @ x["eh"][f] - a["observer_gain"] * self.Pr @ F.T @ F @ sum_e
            zeta_dot = F @ eh_dot - sum_v
            s = x["qd"][f] - zeta
            Y = np.column_stack([zeta_dot, x["qd"][f]])
            tau = Y @ x["th"][f] - a["k_s"][f - 1] * s
            dx["q"][f], dx["eh"][f] = x["qd"][f], eh_dot
            dx["qd"][f] = (tau - self.damping[f - 1] * x["qd"][f]) / self.mass[f - 1]
            dx["th"][f] = -a["k_theta"][f - 1] * (Y.T @ s)
            s_out[f], tau_out[f] = s, tau
        return (dx, s_out, tau_out) if extras else dx

    @staticmethod
    def combine(*terms):
        """sum of c x over (c, x) pairs, agent by agent."""
        out = {"eta": sum(c * x["eta"] for c, x in terms)}
        for key in ("q", "qd", "eh", "th"):
            out[key] = {f: sum(c * x[key][f] for c, x in terms) for f in terms[0][1][key]}
        return out

    def rk4(self, x, dt, values_at):
        """One RK4 step; ``values_at(c, x_c, k1)`` gives the links' values at each stage."""
        k1 = self.rate(x, values_at(0.0, x, None))
        x2 = self.combine((1.0, x), (dt / 2, k1))
        k2 = self.rate(x2, values_at(0.5, x2, k1))
        x3 = self.combine((1.0, x), (dt / 2, k2))
        k3 = self.rate(x3, values_at(0.5, x3, k1))
        x4 = self.combine((1.0, x), (dt, k3))
        k4 = self.rate(x4, values_at(1.0, x4, k1))
        return self.combine((1.0, x), (dt / 6, k1), (dt / 3, k2), (dt / 3, k3), (dt / 6, k4)), k1


def _brute_force(a, steps, dt, *, P, offsets, D, loss, sigma, noise, seed, schedule):
    """What follower i uses from j at step n, found by searching every earlier step: the
    latest of i's instants m with m + D <= n over which the link was up at m and at m + D
    (for eta_hat, also not lost), else the values at t = 0; held through the step."""
    loop = _AgentByAgent(a)
    up = {link: np.ones(steps + 1, dtype=bool) for link in loop.links}
    for time, remove, add in schedule:
        n0 = round(time / dt)
        for pair, value in [(p, False) for p in remove] + [(p, True) for p in add]:
            for link in (tuple(pair), tuple(pair)[::-1]):
                if link in up:
                    up[link][n0:] = value

    def used(hist, n):
        out = {}
        for i, j in loop.links:
            r, v, e = loop.exact(hist[0], i, j)
            found_rv = found_e = False
            for m in range(n - D, -1, -1):
                if (
                    m < offsets[i]
                    or (m - offsets[i]) % P
                    or not (up[(i, j)][m] and up[(i, j)][m + D])
                ):
                    continue
                k = (m - offsets[i]) // P
                rm, vm, em = loop.exact(hist[m], i, j)
                if not found_rv:
                    c = np.arange(2)
                    r = rm + sigma * standard_draw(seed, POSITION, i, j, k, c, noise)
                    v = vm + sigma * standard_draw(seed, VELOCITY, i, j, k, c, noise)
                    found_rv = True
                if not counter_uniform(seed, LOSS, i, j, k, 0) < loss:
                    e, found_e = em, True
                if found_e:
                    break
            out[(i, j)] = (r, v, e, up[(i, j)][n])
        return out

    x, hist, out = loop.x0, [loop.x0], []
    for n in range(steps + 1):
        values = used(hist, n)
        _, s, tau = loop.rate(x, values, extras=True)
        out.append((x, s, tau))
        if n < steps:
            x, _ = loop.rk4(x, dt, lambda c, x_c, k1, held=values: held)
            hist.append(x)
    return out


def _assert_meets(ref, brute):
    tol = dict(rtol=1e-12, atol=1e-13)
    for n, (x, s, tau) in enumerate(brute):
        np.testing.assert_allclose(ref["q"][n], [x["q"][i] for i in range(3)], **tol)
        np.testing.assert_allclose(ref["qdot"][n][1:], [x["qd"][f] for f in (1, 2)], **tol)
        np.testing.assert_allclose(ref["eta_hat"][n], [x["eh"][f] for f in (1, 2)], **tol)
        np.testing.assert_allclose(ref["theta_hat"][0][n], x["th"][1], **tol)
        np.testing.assert_allclose(ref["s"][n], [s[1], s[2]], **tol)
        np.testing.assert_allclose(ref["tau"][n], [tau[1], tau[2]], **tol)
    # the loop moved: the comparison is not of two resting states
    assert np.max(np.abs(ref["q"][-1] - ref["q"][0])) > 0.1


@pytest.mark.parametrize(
    "P, offsets, D, loss, sigma, noise, schedule",
    [
        (1, (0, 0, 0), 0, 0.0, 0.0, "gaussian", ()),  # every value held for one step
        (3, (0, 2, 1), 2, 0.0, 0.0, "gaussian", ()),  # offsets and delay
        (2, (0, 1, 0), 1, 0.4, 0.05, "gaussian", ()),  # with loss and noise
        (2, (0, 0, 1), 3, 0.3, 0.05, "uniform", [(0.0, [(1, 2)], []), (0.35, [], [(1, 2)]),
                                                (0.6, [(0, 2)], []), (0.75, [], [(0, 2)])]),
    ],
)  # fmt: skip
def test_sampled_runs_meet_a_brute_force_loop(P, offsets, D, loss, sigma, noise, schedule):
    require("scipy", "pip install scipy")
    a, dt, steps, seed = _tiny(), 0.05, 20, 12
    ref = reference.simulate_communicating(
        **a, t_final=steps * dt, dt=dt, period=P * dt, offsets=np.array(offsets) * dt,
        delay=D * dt, loss=loss, position_noise=sigma, velocity_noise=sigma, noise=noise,
        schedule=schedule, seed=seed,
    )  # fmt: skip
    brute = _brute_force(a, steps, dt, P=P, offsets=offsets, D=D, loss=loss, sigma=sigma,
                         noise=noise, seed=seed, schedule=schedule)  # fmt: skip
    _assert_meets(ref, brute)


def _brute_force_delayed(a, steps, dt, delay):
    """Continuous delayed values: at each RK4 stage of the step from t_n, link (i, j) reads
    the state ``H(n + c - tau_ij / dt)``, the cubic Hermite interpolant of the step-end
    states and of the first stages that left them (``y_0`` before the start)."""
    loop = _AgentByAgent(a)
    hist, rates = [loop.x0], {}

    def H(x):
        if x <= 0.0:
            return hist[0]
        m = int(np.floor(x))
        t = x - m
        if t == 0.0:
            return hist[m]
        h00, h10 = (1 + 2 * t) * (1 - t) ** 2, t * (1 - t) ** 2
        h01, h11 = t**2 * (3 - 2 * t), t**2 * (t - 1)
        terms = (h00, hist[m]), (h10 * dt, rates[m]), (h01, hist[m + 1]), (h11 * dt, rates[m + 1])
        return loop.combine(*terms)

    def values_at(n, c, x_c):
        out = {}
        for link in loop.links:
            tau = delay.get(link, 0.0) / dt
            out[link] = (*loop.exact(x_c if tau == 0.0 else H(n + c - tau), *link), True)
        return out

    x, out = loop.x0, []
    for n in range(steps + 1):
        _, s, tau = loop.rate(x, values_at(n, 0.0, x), extras=True)
        out.append((x, s, tau))
        if n < steps:

            def at(c, x_c, k1, n=n):
                if k1 is not None:
                    rates[n] = k1
                return values_at(n, c, x_c)

            x, rates[n] = loop.rk4(x, dt, at)
            hist.append(x)
    return out


@pytest.mark.parametrize(
    "delay",
    [
        {(1, 0): 0.05, (1, 2): 0.05, (2, 0): 0.05, (2, 1): 0.05},  # one step: no interpolation
        {(1, 0): 0.085, (1, 2): 0.085, (2, 0): 0.085, (2, 1): 0.085},
        {(1, 0): 0.05, (1, 2): 0.125, (2, 1): 0.0625},  # per link, one without delay
    ],
)
def test_continuous_delays_meet_a_brute_force_hermite_history(delay):
    require("scipy", "pip install scipy")
    a, dt, steps = _tiny(), 0.05, 20
    uniform = len(set(delay.values())) == 1 and len(delay) == 4
    given = next(iter(delay.values())) if uniform else delay
    ref = reference.simulate_communicating(**a, t_final=steps * dt, dt=dt, delay=given)
    _assert_meets(ref, _brute_force_delayed(a, steps, dt, delay))


# ----------------------------------------------------------------------------------------------
# Laws: orders of convergence and closed forms
# ----------------------------------------------------------------------------------------------
def test_the_error_against_the_ideal_run_is_first_order_in_period_and_delay(certified):
    sc, args = certified
    common = dict(t_final=0.5, dt=1e-3, sample_every=25)
    ideal = reference.simulate(**args, **common)
    f = sc.formation.followers

    def error(**kwargs):
        run = reference.simulate_communicating(**args, **common, **kwargs)
        return np.max(np.abs(run["q"][:, f] - ideal["q"][:, f]))

    held = [error(period=p * 1e-3) for p in (8, 4, 2)]
    delayed = [error(delay=t * 1e-3) for t in (4, 2, 1)]
    for errors in (held, delayed):
        assert errors[-1] > 0.0
        for coarse, fine in zip(errors, errors[1:]):
            assert 1.8 <= coarse / fine <= 2.2, errors
    # to first order a zero-order hold is a delay of half its period
    np.testing.assert_allclose(held, delayed, rtol=0.03)


def _riccati(S, F):
    from scipy.linalg import solve_continuous_are

    w = S.shape[0]
    return solve_continuous_are(S.T, F.T, np.eye(w), np.eye(F.shape[0]))


def test_a_follower_cut_off_by_the_schedule_runs_its_observer_open_loop(certified):
    require("scipy", "pip install scipy")
    from scipy.linalg import expm

    sc, args = certified
    cut, t_cut, dt = 4, 0.1, 1e-3
    links = [tuple(e) for e in sc.formation.edges if cut in e]
    run = reference.simulate_communicating(
        **args, t_final=0.3, dt=dt, sample_every=10, schedule=[(t_cut, links, [])]
    )
    row = list(sc.formation.followers).index(cut)
    at_cut = int(np.flatnonzero(np.isclose(run["t"], t_cut))[0])
    eh_cut = run["eta_hat"][at_cut, row]
    S = np.asarray(sc.leader.S)
    for n in range(at_cut, len(run["t"])):
        expected = expm(S * (run["t"][n] - t_cut)) @ eh_cut
        np.testing.assert_allclose(run["eta_hat"][n, row], expected, rtol=1e-11, atol=1e-12)
    # before the cut the neighbours' injection was at work: it does not run open loop there
    before = expm(S * t_cut) @ run["eta_hat"][0, row]
    assert np.max(np.abs(before - eh_cut)) > 1e-3


@pytest.mark.parametrize("name", ["seed_example_certified", "lattice_3d"])
def test_losing_every_transmission_keeps_the_initial_eta_received(name):
    """loss = 1 loses every transmission (u < 1 always): each follower's observer is then
    eta_hat_dot_i = (S - mu deg_i P F^T F) eta_hat_i + mu P F^T F sum_j eta_hat_j(0)."""
    require("scipy", "pip install scipy")
    from scipy.linalg import expm

    sc = getattr(br.scenarios, name)()
    args = reference.scenario_arguments(sc)
    run = reference.simulate_communicating(
        **args, t_final=0.2, dt=1e-3, sample_every=20, period=5e-3, offsets="random", loss=1.0,
        position_noise=0.01, velocity_noise=0.01, seed=3,
    )  # fmt: skip
    S, F = np.asarray(sc.leader.S), np.asarray(sc.leader.F)
    mu, w = sc.controller.observer_gain, S.shape[0]
    gain = mu * _riccati(S, F) @ F.T @ F
    followers = list(sc.formation.followers)
    initial = {j: np.asarray(sc.leader.eta0, dtype=float) for j in sc.formation.leaders}
    initial.update({j: run["eta_hat"][0, row] for row, j in enumerate(followers)})
    for row, i in enumerate(followers):
        neighbours = [b if a == i else a for a, b in sc.formation.edges if i in (a, b)]
        A = np.zeros((w + 1, w + 1))  # the affine system as a linear one on (eta_hat, 1)
        A[:w, :w] = S - len(neighbours) * gain
        A[:w, w] = gain @ sum(initial[j] for j in neighbours)
        for n, t in enumerate(run["t"]):
            expected = (expm(A * t) @ np.append(run["eta_hat"][0, row], 1.0))[:w]
            # RK4's error on the lattice's stiffer observer (mu = 2, up to 9 neighbours) is 3e-12
            np.testing.assert_allclose(run["eta_hat"][n, row], expected, rtol=1e-9, atol=1e-10)
