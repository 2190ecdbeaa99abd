"""Events located inside a step: the first time the least inter-agent distance, a pair's
distance or the largest position error falls below a threshold.

>>> import bearingrs as br
>>> sc = br.scenarios.seed_example()
>>> res = sc.simulate(10.0, 1e-3, 100, events=[br.events.min_distance_below(1.0)], progress=False)
>>> [(e.kind, round(e.time, 3), e.agents) for e in res.events]
[('min_distance_below', 1.435, (0, 4))]

An event fires when its quantity falls from at or above the threshold to below it, and may
fire again after the quantity has come back up. The time is located on the method's dense
output over the step (RK4: the cubic Hermite interpolant of the positions and velocities;
dopri5: Dormand-Prince's continuous extension) to ``1e-10`` of the step: no crossing of
the dense output is missed, a dip that begins and ends inside one step included. A
``terminal`` event ends the run at its first occurrence; the run's last sample is then the
state at that time.
"""

from __future__ import annotations

from typing import Any

from ._arrays import finite_scalar, integer
from ._value import Value
from .errors import InvalidInput

__all__ = [
    "Event",
    "Occurrence",
    "distance_below",
    "min_distance_below",
    "position_error_below",
]

_KINDS = ("min_distance_below", "position_error_below", "distance_below")


class Event(Value):
    """An event to locate: ``kind`` (one of ``min_distance_below``,
    ``position_error_below``, ``distance_below``), its ``threshold``, the pair of agents
    ``agents`` of ``distance_below`` (agent indices), and whether it is ``terminal``.
    Made by :func:`min_distance_below`, :func:`position_error_below` and
    :func:`distance_below`."""

    kind: str
    threshold: float
    agents: tuple[int, int] | None
    terminal: bool

    def __init__(
        self,
        kind: str,
        threshold: float,
        agents: tuple[int, int] | None = None,
        terminal: bool = False,
    ) -> None:
        if kind not in _KINDS:
            raise InvalidInput(f"kind: {kind!r}; expected one of {', '.join(_KINDS)}")
        threshold = finite_scalar("threshold", threshold)
        if threshold <= 0:
            raise InvalidInput(f"threshold: {threshold:.6g}; expected a number > 0")
        if kind == "distance_below":
            if agents is None or len(agents) != 2:
                raise InvalidInput(f"agents: {agents!r}; expected a pair (i, j)")
            i, j = (integer("agents", a, 0) for a in agents)
            if i == j:
                raise InvalidInput(f"agents: ({i}, {j}); expected two different agents")
            agents = (i, j)
        elif agents is not None:
            raise InvalidInput(f"agents: {agents!r}; only distance_below names agents")
        if not isinstance(terminal, bool):
            raise InvalidInput(f"terminal: {terminal!r}; expected True or False")
        self._set("kind", kind)
        self._set("threshold", threshold)
        self._set("agents", agents)
        self._set("terminal", terminal)

    def _arguments(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "threshold": self.threshold,
            "agents": self.agents,
            "terminal": self.terminal,
        }

    def _core(self) -> tuple[str, float, tuple[int, int] | None, bool]:
        return (self.kind, self.threshold, self.agents, self.terminal)

    def __repr__(self) -> str:
        pair = "" if self.agents is None else f"{self.agents[0]}, {self.agents[1]}, "
        end = ", terminal=True" if self.terminal else ""
        return f"{self.kind}({pair}{self.threshold:.6g}{end})"


def min_distance_below(distance: float, terminal: bool = False) -> Event:
    """The least distance over all pairs of agents falls below ``distance`` (a loss of the
    safety distance when ``distance`` is gamma); ``agents`` of an occurrence is the pair."""
    return Event("min_distance_below", distance, None, terminal)


def position_error_below(error: float, terminal: bool = False) -> Event:
    """The largest position error ``max_i |q_i - q*_i|`` falls below ``error`` (every
    follower within ``error`` of its target); ``agents`` of an occurrence is the follower
    that came in last."""
    return Event("position_error_below", error, None, terminal)


def distance_below(i: int, j: int, distance: float, terminal: bool = False) -> Event:
    """The distance between agents ``i`` and ``j`` falls below ``distance``."""
    return Event("distance_below", distance, (i, j), terminal)


class Occurrence:
    """One occurrence of an event: the ``event``, its position ``index`` in the run's list,
    the ``time`` and the ``agents`` involved."""

    __slots__ = ("agents", "event", "index", "time")

    def __init__(self, event: Event, index: int, time: float, agents: tuple[int, ...]):
        self.event = event
        self.index = index
        self.time = time
        self.agents = agents

    @property
    def kind(self) -> str:
        return self.event.kind

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Occurrence):
            return NotImplemented
        return (self.event, self.index, self.time, self.agents) == (
            other.event,
            other.index,
            other.time,
            other.agents,
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Occurrence({self.event!r}, time={self.time:.10g}, agents={self.agents})"


def check_events(events: Any, n_agents: int) -> list[Event]:
    """A run's ``events``: ``None`` or a sequence of :class:`Event` whose agents exist."""
    if events is None:
        return []
    if isinstance(events, Event):
        events = [events]
    try:
        listed = list(events)
    except TypeError:
        raise InvalidInput(
            f"events: {type(events).__name__}; expected a list of br.events.Event"
        ) from None
    for k, e in enumerate(listed):
        if not isinstance(e, Event):
            raise InvalidInput(
                f"events[{k}]: {type(e).__name__}; expected a br.events.Event "
                "(br.events.min_distance_below(gamma), ...)"
            )
        if e.agents is not None and max(e.agents) >= n_agents:
            raise InvalidInput(
                f"events[{k}].agents: {e.agents}; the formation has {n_agents} agents"
            )
    return listed


def occurrences(raw: list[dict[str, Any]], events: list[Event]) -> list[Occurrence]:
    """The core's occurrences as :class:`Occurrence` objects."""
    return [
        Occurrence(events[o["event"]], o["event"], float(o["time"]), tuple(o["agents"]))
        for o in raw
    ]
