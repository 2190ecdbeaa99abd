"""The NumPy reference of communication as it is (docs/communication.md): sampled,
delayed, lossy and noisy links and switching graphs on the reference's closed loop."""

from __future__ import annotations

import math

import numpy as np

from ._reference_draws import (
    LOSS,
    OFFSET,
    POSITION,
    VELOCITY,
    counter_uniform,
    random_offsets,
    standard_draw,
)
from ._reference_loop import ClosedLoopRef, Outputs, sample_steps

__all__ = [
    "LOSS",
    "OFFSET",
    "POSITION",
    "VELOCITY",
    "counter_uniform",
    "random_offsets",
    "simulate_communicating",
    "standard_draw",
]

#: How far from a whole number of steps a time may be and still count as one (in steps).
WHOLE_STEP_TOLERANCE = 1e-9


def _number(name, value, minimum=0.0):
    """``value`` as a finite float at least ``minimum``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x) or x < minimum:
        raise ValueError(f"{name}: expected a finite number >= {minimum}, got {value!r}")
    return x


def _whole_steps(name, seconds, dt, minimum=0):
    """``seconds`` as a whole number of steps of ``dt`` (within 1e-9 of a step), at least
    ``minimum``; anything else is refused naming ``name``."""
    x = _number(name, seconds)
    steps = x / dt
    whole = round(steps)
    if abs(steps - whole) > WHOLE_STEP_TOLERANCE:
        raise ValueError(
            f"{name}: {x!r} s is {steps!r} steps of dt = {dt!r}; expected a whole number of steps"
        )
    if whole < minimum:
        raise ValueError(f"{name}: {x!r} s is {whole} steps of dt = {dt!r}; expected >= {minimum}")
    return int(whole)


class _Links:
    """The directed links into followers, in the closed loop's edge order: receiver ``i`` and
    sender ``j`` in user numbering, and the lookups of a link by its agents."""

    def __init__(self, loop: ClosedLoopRef, edges):
        self.receiver = loop._perm[loop._e_src]
        self.sender = loop._perm[loop._e_dst]
        self.count = self.receiver.size
        self.index = {
            (int(i), int(j)): e for e, (i, j) in enumerate(zip(self.receiver, self.sender))
        }
        pairs = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        self.formation = {frozenset((int(a), int(b))) for a, b in pairs}

    def directed(self, name, link):
        """The directed edges (0, 1 or 2 of them) of undirected formation link ``(a, b)``."""
        try:
            a, b = (int(x) for x in link)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a pair of agents (a, b), got {link!r}") from None
        if frozenset((a, b)) not in self.formation or a == b:
            raise ValueError(f"{name}: ({a}, {b}) is not a link of the formation's graph")
        return [self.index[p] for p in ((a, b), (b, a)) if p in self.index]


def _edge_delays(delay, links: _Links):
    """The delay in seconds of every directed link: one value for all, or ``{(i, j): tau}``
    with ``i`` the receiving follower (links not listed have none)."""
    tau = np.zeros(links.count)
    if isinstance(delay, dict):
        for key, value in delay.items():
            try:
                i, j = (int(x) for x in key)
            except (TypeError, ValueError):
                raise ValueError(f"delay: keys are links (i, j), got {key!r}") from None
            if (i, j) not in links.index:
                raise ValueError(
                    f"delay[({i}, {j})]: not a link of the formation from agent {j} into "
                    f"follower {i}"
                )
            tau[links.index[(i, j)]] = _number(f"delay[({i}, {j})]", value)
    else:
        tau[:] = _number("delay", delay)
    return tau


def _offset_steps(offsets, loop: ClosedLoopRef, P, seed, dt):
    """Every follower's offset in steps, in the loop's internal order (followers first)."""
    n, foll = loop.n, loop.followers
    if offsets is None:
        return np.zeros(foll.size, dtype=np.int64)
    if isinstance(offsets, str):
        if offsets != "random":
            raise ValueError(f'offsets: expected None, "random" or {n} values, got {offsets!r}')
        return random_offsets(seed, n, P)[foll]
    seconds = np.asarray(offsets, dtype=float)
    if seconds.shape != (n,):
        raise ValueError(
            f"offsets: expected one value per agent, shape ({n},), got {seconds.shape}"
        )
    # the leaders' entries are not used, so they are not checked either
    out = np.array([_whole_steps(f"offsets[{i}]", seconds[i], dt) for i in foll], dtype=np.int64)
    for i, o in zip(foll, out):
        if o >= P:
            raise ValueError(f"offsets[{i}]: {o} steps; expected fewer than the period's {P}")
    return out


def _switch_steps(schedule, links: _Links, dt):
    """``{step: [(removed edges, added edges), ...]}`` in the schedule's order."""
    out: dict[int, list] = {}
    for s, switch in enumerate(schedule):
        if hasattr(switch, "time"):
            time, remove, add = switch.time, switch.remove, switch.add
        else:
            try:
                time, remove, add = switch
            except (TypeError, ValueError):
                raise ValueError(f"schedule[{s}]: expected (time, remove, add)") from None
        step = _whole_steps(f"schedule[{s}].time", time, dt)
        down = [
            e
            for r, link in enumerate(remove)
            for e in links.directed(f"schedule[{s}].remove[{r}]", link)
        ]
        up = [
            e for a, link in enumerate(add) for e in links.directed(f"schedule[{s}].add[{a}]", link)
        ]
        out.setdefault(step, []).append((down, up))
    return out


def _exact_values(loop: ClosedLoopRef, y):
    """``(r, v, e)`` per directed link at state ``y``: ``q_i - q_j`` and ``qdot_i - qdot_j``
    (d, E) and the sender's ``eta_hat_j``, or ``eta`` for a leader (w, E)."""
    Q, qd, eh, eta = loop._unpack(y)
    nf, deg, dst = loop.n_followers, loop._deg, loop._e_dst
    V = np.empty_like(Q)
    V[:, :nf], V[:, nf:] = qd, (loop._F @ eta)[:, None]
    E = np.empty((eta.size, loop.n))
    E[:, :nf], E[:, nf:] = eh, eta[:, None]
    r = np.repeat(Q[:, :nf], deg, axis=1) - np.take(Q, dst, axis=1)
    v = np.repeat(qd, deg, axis=1) - np.take(V, dst, axis=1)
    return r, v, np.take(E, dst, axis=1)


def _apply_switches(active, switches, n):
    for down, up in switches.get(n, ()):
        active[down] = False
        active[up] = True


def _rk4(rhs, y, h, stage, on_first=None):
    """One RK4 step from ``y``; ``stage(c, y_c)`` gives ``rhs``'s keyword arguments (the
    values the followers use, the links up) at fraction ``c`` of the step and state ``y_c``;
    ``on_first(k1)`` sees the first stage before the others are evaluated."""
    k1 = rhs(y, **stage(0.0, y))
    if on_first is not None:
        on_first(k1)
    y2 = y + (0.5 * h) * k1
    k2 = rhs(y2, **stage(0.5, y2))
    y3 = y + (0.5 * h) * k2
    k3 = rhs(y3, **stage(0.5, y3))
    y4 = y + h * k3
    k4 = rhs(y4, **stage(1.0, y4))
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _run_sampled(loop, outputs, ks_list, n_steps, h, links, switches, *, P, offs, D, loss,
                 sigma_q, sigma_v, noise, seed):  # fmt: skip
    """Sampled data: zero-order hold of what each follower measured and received at its
    instants ``o_i + k P``, arriving ``D_ij`` steps later, with loss and noise."""
    rhs, y, d = loop._rhs, loop._y0, loop.dim
    held = [a.copy() for a in _exact_values(loop, y)]  # before any arrival: the values at t = 0
    active = np.ones(links.count, dtype=bool)
    o_edge = offs[loop._e_src]  # the receiver's offset, per directed link
    coords = np.arange(d, dtype=np.uint64)[:, None]
    pending: dict[int, list] = {}  # arrival step -> [(links, r, v, e, e_kept), ...]

    def step_end(n, y):
        _apply_switches(active, switches, n)
        # the samples of step n are taken over the links up after the switches; with D = 0
        # they are among the samples due now
        due = np.flatnonzero((n >= o_edge) & ((n - o_edge) % P == 0) & active)
        if due.size:
            k = (n - o_edge[due]) // P
            i, j = links.receiver[due], links.sender[due]
            r, v, e = (a[:, due] for a in _exact_values(loop, y))
            if sigma_q > 0.0:
                r = r + sigma_q * standard_draw(seed, POSITION, i, j, k, coords, noise)
            if sigma_v > 0.0:
                v = v + sigma_v * standard_draw(seed, VELOCITY, i, j, k, coords, noise)
            kept = ~(counter_uniform(seed, LOSS, i, j, k, 0) < loss)
            arrival = n + D[due]
            for a in np.unique(arrival):
                sel = arrival == a
                pending.setdefault(int(a), []).append(
                    (due[sel], r[:, sel], v[:, sel], e[:, sel], kept[sel])
                )
        for idx, r, v, e, kept in pending.pop(n, ()):
            up = active[idx]  # a sample arriving over a link that is down is dropped
            held[0][:, idx[up]] = r[:, up]
            held[1][:, idx[up]] = v[:, up]
            held[2][:, idx[up & kept]] = e[:, up & kept]

    def stage(c, y_c):
        return {"received": held, "active": active}

    step_end(0, y)
    outputs.record(0, y, *rhs(y, True, **stage(0.0, y))[1:])
    j = 1
    for n in range(1, n_steps + 1):
        y = _rk4(rhs, y, h, stage)
        step_end(n, y)
        if j < len(ks_list) and ks_list[j] == n:
            outputs.record(j, y, *rhs(y, True, **stage(0.0, y))[1:])
            j += 1


def _hermite(y_m, f_m, y_m1, f_m1, theta, h):
    """The cubic Hermite interpolant of a step at fraction ``theta`` from its two ends."""
    h00 = (1.0 + 2.0 * theta) * (1.0 - theta) ** 2
    h10 = theta * (1.0 - theta) ** 2
    h01 = theta**2 * (3.0 - 2.0 * theta)
    h11 = theta**2 * (theta - 1.0)
    return h00 * y_m + (h10 * h) * f_m + h01 * y_m1 + (h11 * h) * f_m1


def _run_continuous(loop, outputs, ks_list, n_steps, h, links, switches, *, tau_steps):
    """No sampling: the neighbour values at each RK4 stage read off the history of step-end
    states and rates at the stage's delayed time (exact and current where the delay is 0)."""
    rhs, y = loop._rhs, loop._y0
    active = np.ones(links.count, dtype=bool)
    delays = {float(t): np.flatnonzero(tau_steps == t) for t in np.unique(tau_steps)}
    keep = math.ceil(tau_steps.max()) + 2  # the history docs/communication.md sizes
    states, rates = {0: y}, {}  # step m -> y_m, and f_m (RK4's k1 of step m + 1)
    clock = {"n": 0}  # the step the current step starts from

    def history(x):
        if x <= 0.0:
            return states[0]
        m = math.floor(x)
        theta = x - m
        if theta == 0.0:  # H = y_m exactly; y_{m+1} may not exist yet
            return states[m]
        return _hermite(states[m], rates[m], states[m + 1], rates[m + 1], theta, h)

    def stage(c, y_c):
        if len(delays) == 1 and 0.0 in delays:
            # no delay anywhere: the exact values, through the ideal loop's own arithmetic,
            # so that the ideal case is the ideal run bit for bit
            return {"active": active}
        r, v, e = (np.empty_like(a) for a in _exact_values(loop, y_c))
        for t, idx in delays.items():
            source = y_c if t == 0.0 else history(clock["n"] + c - t)
            for out, a in zip((r, v, e), _exact_values(loop, source)):
                out[:, idx] = a[:, idx]
        return {"received": (r, v, e), "active": active}

    def on_first(k1):
        rates[clock["n"]] = k1

    _apply_switches(active, switches, 0)
    outputs.record(0, y, *rhs(y, True, **stage(0.0, y))[1:])
    j = 1
    for n in range(1, n_steps + 1):
        y = _rk4(rhs, y, h, stage, on_first)
        clock["n"] = n
        states[n] = y
        for old in [m for m in states if m < n - keep]:
            del states[old]
            rates.pop(old, None)
        _apply_switches(active, switches, n)
        if j < len(ks_list) and ks_list[j] == n:
            outputs.record(j, y, *rhs(y, True, **stage(0.0, y))[1:])
            j += 1


def simulate_communicating(
    *,
    t_final,
    dt,
    sample_every=1,
    period=None,
    offsets=None,
    delay=0.0,
    loss=0.0,
    position_noise=0.0,
    velocity_noise=0.0,
    noise="gaussian",
    schedule=(),
    seed=0,
    **scenario,
):
    """Simulate the closed loop by fixed-step RK4 with the followers' communication as
    docs/communication.md defines it; with every default it is the ideal run of
    :func:`bearingrs.reference.simulate`.

    ``scenario`` is :func:`bearingrs.reference.scenario_arguments`'s dict; ``t_final``,
    ``dt``, ``sample_every`` and the returned arrays are those of
    :func:`bearingrs.reference.simulate`, with ``s`` and ``tau`` evaluated with the values
    the followers use at each recorded time (after that step end's switches and arrivals).

    Times are in seconds and converted to steps of ``dt``; a time that must be whole steps
    (``period``, ``offsets``, a delay with sampling, a switch's time) and is more than 1e-9
    steps from one raises ``ValueError``, as does every other invalid argument:

    - ``period``: ``None`` (continuous) or the sampling period, at least ``dt``;
    - ``offsets``: ``None``, ``"random"`` or one value per agent (leaders' unused), each
      follower's in ``[0, period)``; only with a period;
    - ``delay``: one value for every link, or ``{(i, j): tau}`` with ``i`` the receiving
      follower and ``j`` a neighbour (user numbering; links not listed have none). With a
      period, whole steps; without, every positive delay at least ``dt``;
    - ``loss``: the probability ``p`` in ``[0, 1]`` that a transmission of ``eta_hat_j`` is
      lost (1 loses every one); ``position_noise``, ``velocity_noise``: standard deviations;
      ``noise``: ``"gaussian"`` or ``"uniform"``; these three need a period;
    - ``schedule``: ``(time, remove, add)`` triples (or objects with those attributes), with
      ``remove``, ``add`` lists of undirected formation links ``(a, b)``; at the same step
      they apply in the schedule's order, each removing before adding;
    - ``seed``: the draws' seed, a whole number in ``[0, 2^64)``.

    Where docs/communication.md is silent, this reference reads it so:

    - ``t = 0`` is a step end: its switches apply, and an agent with offset 0 takes its
      instant ``k = 0`` there (noise and loss included) before the first step;
    - at a step end the samples are taken after the switches and before the arrivals (a
      sample with ``D = 0`` arrives at once), and outputs are recorded last;
    - a sample is taken only over a link up at its step and dropped if the link is down at
      its arrival, whatever the link did in between;
    - a delay delays the whole relative measurement, ``q_i - q_j`` at ``t - tau``;
    - without sampling, a link's delayed values are read off the state's history whatever
      the link's state was at the delayed time; the sums take the links up at the stage.
    """
    h = _number("dt", dt)
    if h <= 0.0:
        raise ValueError(f"dt: expected a positive step, got {dt!r}")
    if noise not in ("gaussian", "uniform"):
        raise ValueError(f'noise: expected "gaussian" or "uniform", got {noise!r}')
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise ValueError(f"seed: expected a whole number, got {seed!r}") from None
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed: expected a whole number in [0, 2^64), got {seed}")
    p = _number("loss", loss)
    if p > 1.0:
        raise ValueError(f"loss: expected a probability in [0, 1], got {loss!r}")
    sigma_q = _number("position_noise", position_noise)
    sigma_v = _number("velocity_noise", velocity_noise)
    if period is None:
        for name, value in (
            ("offsets", offsets is not None),
            ("loss", p > 0.0),
            ("position_noise", sigma_q > 0.0),
            ("velocity_noise", sigma_v > 0.0),
        ):
            if value:
                raise ValueError(f"{name}: only defined with sampling; give a period")

    loop = ClosedLoopRef(**scenario)
    links = _Links(loop, scenario["edges"])
    tau = _edge_delays(delay, links)
    switches = _switch_steps(schedule, links, h)
    n_steps, ks_list = sample_steps(t_final, h, sample_every)
    outputs = Outputs(loop, ks_list, h)
    if period is not None:
        P = _whole_steps("period", period, h, minimum=1)
        pairs = zip(links.receiver, links.sender)
        D = np.array(
            [_whole_steps(f"delay of link ({i}, {j})", t, h) for (i, j), t in zip(pairs, tau)],
            dtype=np.int64,
        )
        _run_sampled(
            loop, outputs, ks_list, n_steps, h, links, switches,
            P=P, offs=_offset_steps(offsets, loop, P, seed, h), D=D, loss=p,
            sigma_q=sigma_q, sigma_v=sigma_v, noise=noise, seed=seed,
        )  # fmt: skip
    else:
        steps = tau / h
        whole = np.round(steps)
        # a delay within 1e-9 steps of a whole number is that number: its stages then read
        # step-end states exactly, and one of dt reads no unfinished step
        steps = np.where(np.abs(steps - whole) <= WHOLE_STEP_TOLERANCE, whole, steps)
        for (i, j), e in links.index.items():
            if 0.0 < steps[e] < 1.0:
                raise ValueError(
                    f"delay of link ({i}, {j}): {tau[e]!r} s is less than dt = {h!r}; without "
                    f"sampling every positive delay must be at least one step"
                )
        _run_continuous(loop, outputs, ks_list, n_steps, h, links, switches, tau_steps=steps)
    return outputs.result()
