"""What the followers receive and measure of their neighbours: sampled, delayed, lossy and
noisy links, and graphs that switch (``docs/communication.md`` has the equations).

>>> import bearingrs as br
>>> sc = br.scenarios.seed_example()
>>> link = br.Communication(period=0.01, delay=0.02, loss=0.1, seed=3)
>>> res = sc.replace(communication=link).simulate(2.0, 1e-3, 100, progress=False)
>>> bool(res.position_error[-1].max() < res.position_error[0].max())
True

``Communication()`` is the paper's ideal case: continuous, exact and instant over a fixed
graph. A scenario with it runs exactly as one without it, bit for bit and at the same cost.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ._arrays import finite_scalar, integer
from ._value import Value, read_only
from .errors import InvalidInput

__all__ = ["Communication", "Switch"]

_NOISES = ("gaussian", "uniform")


def _link(field: str, value: Any) -> tuple[int, int]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise InvalidInput(f"{field}: {value!r}; expected a pair of agents (i, j)")
    return (integer(f"{field}[0]", value[0], 0), integer(f"{field}[1]", value[1], 0))


def _links(field: str, value: Any) -> tuple[tuple[int, int], ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidInput(f"{field}: {value!r}; expected a list of pairs of agents")
    return tuple(_link(f"{field}[{k}]", v) for k, v in enumerate(value))


def _non_negative(field: str, value: Any) -> float:
    v = finite_scalar(field, value)
    if v < 0:
        raise InvalidInput(f"{field}: {v}; expected a value >= 0")
    return v


class Switch(Value):
    """Links of the formation's graph going down (``remove``) and coming back (``add``) at
    ``time`` (seconds; a whole number of steps of the run). Links are undirected pairs of
    agents ``(a, b)``; only edges of the formation can switch (a link outside it has no
    desired bearing)."""

    time: float
    remove: tuple[tuple[int, int], ...]
    add: tuple[tuple[int, int], ...]

    def __init__(self, time: float, remove: Any = (), add: Any = ()) -> None:
        self._set("time", _non_negative("time", time))
        self._set("remove", _links("remove", remove))
        self._set("add", _links("add", add))
        both = set(map(frozenset, self.remove)) & set(map(frozenset, self.add))
        if both:
            a, b = sorted(next(iter(both)))
            raise InvalidInput(f"add: link ({a}, {b}) is also in remove")

    def _arguments(self) -> dict[str, Any]:
        return {"time": self.time, "remove": self.remove, "add": self.add}

    def __repr__(self) -> str:
        return f"Switch(time={self.time}, remove={list(self.remove)}, add={list(self.add)})"


class Communication(Value):
    """What a follower receives and measures of its neighbours (``docs/communication.md``).

    Parameters
    ----------
    period : float, optional
        Sampling period ``T`` in seconds: each follower measures and receives at its instants
        ``o_i + k T`` and holds the values in between (zero-order hold). ``None``: continuous.
    offsets : None, "random" or array of one value per agent, optional
        The followers' offsets ``o_i`` in seconds, ``0 <= o_i < T`` (the leaders' entries are
        not read). ``None``: synchronous. ``"random"``: drawn in whole steps from ``seed``.
    delay : float or mapping, optional
        What ``i`` uses at ``t`` was measured or sent at ``t - tau``: one delay for every
        link, or ``{(i, j): tau}`` per directed link (follower ``i`` receiving from ``j``;
        links not listed have none). With sampling a whole number of steps, without it 0 or
        at least one step ``dt`` (the delayed values are then read off RK4's dense output).
    loss : float, optional
        With sampling, the probability that a transmission of ``eta_hat_j`` to ``i`` is lost
        (independently per directed link and instant); ``i`` keeps the last value received.
    position_noise, velocity_noise : float, optional
        With sampling, the standard deviation of the noise on each coordinate of a measured
        relative position and velocity.
    noise : "gaussian" or "uniform", optional
        The noise's distribution (uniform: in a box of that standard deviation).
    schedule : list of Switch, optional
        Link failures and recoveries.
    seed : int, optional
        Every random draw (losses, noise, random offsets) is a function of the seed, the
        link and the instant, so a run is the same on any number of threads.

    Every time must be a whole number of steps of the run's ``dt`` (within ``1e-9``); that,
    and the links named in ``delay`` and ``schedule``, are checked when the scenario is built
    (the links) or run (the step), before any work.
    """

    period: float | None
    offsets: str | np.ndarray | None
    delay: float | dict[tuple[int, int], float]
    loss: float
    position_noise: float
    velocity_noise: float
    noise: str
    schedule: tuple[Switch, ...]
    seed: int

    def __init__(
        self,
        period: float | None = None,
        offsets: Any = None,
        delay: float | Mapping[tuple[int, int], float] = 0.0,
        loss: float = 0.0,
        position_noise: float = 0.0,
        velocity_noise: float = 0.0,
        noise: str = "gaussian",
        schedule: Sequence[Switch] = (),
        seed: int = 0,
    ) -> None:
        if period is not None:
            period = finite_scalar("period", period)
            if period <= 0:
                raise InvalidInput(f"period: {period}; expected a sampling period > 0 s")
        self._set("period", period)
        if offsets is not None:
            if period is None:
                raise InvalidInput("offsets: offsets are of sampling instants; give period")
            if isinstance(offsets, str):
                if offsets != "random":
                    raise InvalidInput(
                        f"offsets: {offsets!r}; expected 'random', None or one value per agent"
                    )
            else:
                arr = np.array(offsets, dtype=float, copy=True)
                if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                    raise InvalidInput(
                        "offsets: expected 'random' or a 1-D array of finite offsets >= 0 s, "
                        "one per agent"
                    )
                if np.any(arr >= period):
                    k = int(np.argmax(arr >= period))
                    raise InvalidInput(
                        f"offsets[{k}]: {arr[k]} s; expected less than the period {period} s"
                    )
                offsets = read_only(arr)
        self._set("offsets", offsets)
        if isinstance(delay, Mapping):
            per: dict[tuple[int, int], float] = {}
            for key, tau in delay.items():
                link = _link("delay key", key)
                per[link] = _non_negative(f"delay[{link}]", tau)
            delay = per
        else:
            delay = _non_negative("delay", delay)
        self._set("delay", delay)
        loss = finite_scalar("loss", loss)
        if not 0.0 <= loss <= 1.0:
            raise InvalidInput(f"loss: {loss}; expected a probability in [0, 1]")
        self._set("loss", loss)
        self._set("position_noise", _non_negative("position_noise", position_noise))
        self._set("velocity_noise", _non_negative("velocity_noise", velocity_noise))
        if period is None:
            for name in ("loss", "position_noise", "velocity_noise"):
                if getattr(self, name) != 0.0:
                    raise InvalidInput(f"{name}: losses and noise act on samples; give period")
        if noise not in _NOISES:
            raise InvalidInput(f"noise: {noise!r}; expected 'gaussian' or 'uniform'")
        self._set("noise", noise)
        if isinstance(schedule, (str, bytes)) or not isinstance(schedule, Sequence):
            raise InvalidInput(f"schedule: {schedule!r}; expected a list of br.Switch")
        for k, s in enumerate(schedule):
            if not isinstance(s, Switch):
                raise InvalidInput(f"schedule[{k}]: {type(s).__name__}; expected a br.Switch")
        self._set("schedule", tuple(schedule))
        self._set("seed", integer("seed", seed, 0, 2**64 - 1))

    def _arguments(self) -> dict[str, Any]:
        return {
            "period": self.period,
            "offsets": self.offsets,
            "delay": self.delay,
            "loss": self.loss,
            "position_noise": self.position_noise,
            "velocity_noise": self.velocity_noise,
            "noise": self.noise,
            "schedule": self.schedule,
            "seed": self.seed,
        }

    @property
    def ideal(self) -> bool:
        """Whether this is the paper's ideal case (continuous, exact, instant, fixed graph)."""
        no_delay = (
            all(t == 0.0 for t in self.delay.values())
            if isinstance(self.delay, dict)
            else self.delay == 0.0
        )
        return (
            self.period is None
            and no_delay
            and self.loss == 0.0
            and self.position_noise == 0.0
            and self.velocity_noise == 0.0
            and not self.schedule
        )

    def _check_links(self, formation: Any) -> None:
        """Refuses links that are not the formation's: a delayed link must lead into a
        follower from one of its neighbours, a switched one must be an edge."""
        edges = {frozenset(map(int, e)) for e in formation.edges}
        followers = set(int(i) for i in formation.followers)
        if isinstance(self.delay, dict):
            for i, j in self.delay:
                if i not in followers or frozenset((i, j)) not in edges:
                    raise InvalidInput(
                        f"communication.delay[({i}, {j})]: not a link into a follower "
                        f"(follower {i} must be a neighbour of agent {j})"
                    )
        if self.offsets is not None and not isinstance(self.offsets, str):
            if self.offsets.shape != (formation.n,):
                raise InvalidInput(
                    f"communication.offsets: {self.offsets.shape[0]} values; expected one per "
                    f"agent ({formation.n})"
                )
        for k, s in enumerate(self.schedule):
            for name in ("remove", "add"):
                for q, (a, b) in enumerate(getattr(s, name)):
                    if frozenset((a, b)) not in edges:
                        raise InvalidInput(
                            f"communication.schedule[{k}].{name}[{q}]: ({a}, {b}) is not an "
                            "edge of the formation; only its links can go down and come back"
                        )

    def _core(self) -> tuple[Any, ...]:
        """The options as the core takes them."""
        delay: Any = (
            [(i, j, tau) for (i, j), tau in self.delay.items()]
            if isinstance(self.delay, dict)
            else self.delay
        )
        offsets = (
            None
            if self.offsets is None
            else (self.offsets if isinstance(self.offsets, str) else self.offsets.tolist())
        )
        return (
            self.period,
            offsets,
            delay,
            self.loss,
            self.position_noise,
            self.velocity_noise,
            self.noise,
            [(s.time, list(s.remove), list(s.add)) for s in self.schedule],
            self.seed,
        )

    def modes(self, formation: Any) -> list[tuple[float, tuple[tuple[int, int], ...]]]:
        """The graph's modes under the schedule: ``(from_time, edges up)`` for the initial
        graph and after every distinct switching time, in time order."""
        up = [tuple(map(int, e)) for e in formation.edges]
        down: set[frozenset[int]] = set()
        out = []
        times = sorted({s.time for s in self.schedule})
        if not times or times[0] > 0:
            out.append((0.0, tuple(up)))
        for t in times:
            for s in self.schedule:
                if s.time == t:
                    down |= set(map(frozenset, s.remove))
                    down -= set(map(frozenset, s.add))
            out.append((t, tuple(e for e in up if frozenset(e) not in down)))
        return out

    def _check_items(self, scenario: Any) -> list[Any]:
        """What :meth:`Scenario.check` adds for this communication: that the paper's
        guarantees are for the ideal case only, and per mode of the schedule Assumption 1,
        Lemma 2 and the observer gain condition of Lemma 3 on that mode's graph."""
        from .errors import BearingError
        from .report import CheckItem

        items = [
            CheckItem(
                name="Communication",
                condition=(
                    "the paper's: continuous, exact and instant over a fixed graph (Theorem 1 "
                    "and Proposition 1 are proved for it alone)"
                ),
                value=0.0,
                relation="==",
                threshold=1.0,
                passed=False,
                detail=(
                    f"{self!r}: no result of the paper covers this run; what the schedule's "
                    "modes meet is reported below, each a condition for that graph held "
                    "forever, not for the switching (docs/communication.md)"
                ),
            )
        ]
        if not self.schedule:
            return items
        f = scenario.formation
        kept = ("Assumption 1", "Lemma 2", "Lemma 3, Theorem 1")
        for t, up in self.modes(f):
            name = f"mode t >= {t:g} s"
            rows = [k for k, e in enumerate(f.edges.tolist()) if tuple(e) in set(up)]
            try:
                mode = type(f)(
                    f.edges[rows],
                    f.bearings[rows],
                    list(f.leaders),
                    n=f.n,
                    agents=None if f._agents is None else f.agents,
                )
                report = scenario.replace(formation=mode, communication=Communication()).check(1)
            except BearingError as exc:
                items.append(
                    CheckItem(
                        name=f"Assumption 1, {name}",
                        condition="the mode's graph gives a scenario (B_ff nonsingular)",
                        value=0.0,
                        relation="==",
                        threshold=1.0,
                        passed=False,
                        detail=f"{len(rows)} of {len(f.edges)} links up: {exc}",
                    )
                )
                continue
            for item in report.items:
                if item.name in kept:
                    detail = f"{len(rows)} of {len(f.edges)} links up; {item.detail}"
                    items.append(replace(item, name=f"{item.name}, {name}", detail=detail))
        return items

    def _certificate_premise(self) -> tuple[str, bool, str]:
        """The premise of Proposition 1 that this communication breaks."""
        return (
            "Communication",
            False,
            f"{self!r}: Proposition 1 rests on Theorem 1, proved for continuous, exact and "
            "instant links over a fixed graph; with this communication it guarantees nothing",
        )

    def __repr__(self) -> str:
        if self.ideal:
            return "Communication()"
        shown = {
            k: v
            for k, v in self._arguments().items()
            if not (
                (k == "noise" and v == "gaussian")
                or (k in ("schedule",) and not v)
                or (k == "seed" and v == 0)
                or v is None
                or (isinstance(v, float) and v == 0.0)
            )
        }
        return "Communication(" + ", ".join(f"{k}={v!r}" for k, v in shown.items()) + ")"
