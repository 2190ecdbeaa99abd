"""The complete scenario and its simulation; its parts (:class:`Controller`, :class:`Initial`,
:class:`Settings`) have rooms of their own and are importable from here."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from . import _core, _progress, _result_file, _scenario_reader, _scenario_writer
from ._arrays import finite_scalar, integer
from ._controller import Controller, gain_text
from ._initial import Initial
from ._settings import (
    MAX_STEPS,
    Settings,
    _check_diagnostics,
    _resolve_method,
    _resolve_run,
    check_times,
)
from ._value import Value, same
from .communication import Communication
from .errors import InvalidInput, SimulationDiverged, SimulationInterrupted
from .events import check_events, occurrences
from .formation import Formation
from .leader import LeaderSystem
from .models import Model
from .report import Certificate, CheckItem, CheckReport
from .result import Result

__all__ = ["MAX_STEPS", "Controller", "Initial", "Scenario", "Settings", "gain_text", "simulate"]


def _given(*choices: tuple[str, Any]) -> tuple[str, Any] | None:
    """The one ``(name, value)`` of ``choices`` whose value is given, or ``None``."""
    return next(((name, v) for name, v in choices if v is not None), None)


class Scenario(Value):
    """A complete problem: formation, leader system, follower models, gains, initial state,
    and optionally how to run it (``settings``).

    ``models`` is one model shared by every follower or a list with one per follower
    (followers ascending). A scenario is an immutable value: every part is checked against
    every other when it is built, ``==`` compares by value, pickling and ``copy.deepcopy``
    give equal scenarios that run bit-identically, and :meth:`replace` gives a changed,
    validated copy (``sc.replace(controller=br.Controller(2.0, k_s=3.0))``). What a scenario
    reports is exactly what it runs.
    """

    formation: Formation
    leader: LeaderSystem
    #: One model shared by every follower, or one per follower (ascending).
    models: Model | tuple[Model, ...]
    controller: Controller
    initial: Initial
    settings: Settings | None
    #: What the followers receive and measure of their neighbours; ideal by default.
    communication: Communication

    def __init__(
        self,
        formation: Formation,
        leader: LeaderSystem,
        models: Model | Sequence[Model],
        controller: Controller,
        initial: Initial,
        settings: Settings | None = None,
        communication: Communication | None = None,
    ) -> None:
        if not isinstance(formation, Formation):
            raise InvalidInput(f"formation: {type(formation).__name__}; expected a Formation")
        if not isinstance(leader, LeaderSystem):
            raise InvalidInput(f"leader: {type(leader).__name__}; expected a LeaderSystem")
        if not isinstance(controller, Controller):
            raise InvalidInput(f"controller: {type(controller).__name__}; expected a Controller")
        if not isinstance(initial, Initial):
            raise InvalidInput(f"initial: {type(initial).__name__}; expected an Initial")
        if settings is not None and not isinstance(settings, Settings):
            raise InvalidInput(f"settings: {type(settings).__name__}; expected a Settings")
        if communication is None:
            communication = Communication()
        if not isinstance(communication, Communication):
            raise InvalidInput(
                f"communication: {type(communication).__name__}; expected a br.Communication"
            )
        communication._check_links(formation)
        shared = isinstance(models, Model)
        if not shared:
            if isinstance(models, (str, bytes)) or not isinstance(models, Sequence):
                raise InvalidInput(
                    f"models: {type(models).__name__}; expected a model or a list of models"
                )
            models = tuple(models)
            if len(models) != formation.n_followers:
                raise InvalidInput(
                    f"models: {len(models)} models for {formation.n_followers} followers"
                )
        self._set("formation", formation)
        self._set("leader", leader)
        self._set("models", models)
        self._set("controller", controller)
        self._set("initial", initial)
        self._set("settings", settings)
        self._set("communication", communication)
        # one model shared by every follower crosses to the core once
        ms = [models] if shared else list(models)
        for i, m in enumerate(ms):
            if not isinstance(m, Model):
                raise InvalidInput(f"models[{i}]: {type(m).__name__}; expected a bearingrs model")
            # before the gains are shaped by the models, so that a model of the wrong
            # dimension is named as such rather than as a gain of the wrong shape
            if m.dim != formation.dim:
                who = "every follower" if shared else f"follower {formation.followers[i]}"
                raise InvalidInput(
                    f"models[{i}]: {type(m).__name__} of {who} has "
                    f"dimension {m.dim}; the formation is in dimension {formation.dim}"
                )
        n_params = [m.n_params for m in ms] * (formation.n_followers if shared else 1)
        self._set("_gains", controller.resolve(formation.dim, n_params))
        # every part checked against every other now, before any work is asked for; the
        # core keeps the checked scenario for simulate, check and certificate
        self._set("_core", _core.Scenario(**self._core_args()))

    def _arguments(self) -> dict[str, Any]:
        return {
            "formation": self.formation,
            "leader": self.leader,
            "models": self.models,
            "controller": self.controller,
            "initial": self.initial,
            "settings": self.settings,
            "communication": self.communication,
        }

    def _meaning(self) -> tuple[Any, ...]:
        """What the scenario runs, whatever the spelling: one model and one pair of gain
        matrices per follower (a shared gain equals the same gain given per follower)."""
        k_s, k_theta = self.gains_per_follower()
        return (
            self.formation,
            self.leader,
            self.model_list(),
            self.controller.observer_gain,
            k_s,
            k_theta,
            self.initial,
            self.settings,
            self.communication,
        )

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return same(self._meaning(), other._meaning())  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((self.formation, self.leader, self.controller.observer_gain, self.initial))

    @classmethod
    def _from_core(cls, core: Any, parts: dict[str, Any]) -> Scenario:
        """Wraps a scenario the core has built and checked (``_core.canonical_scenario``):
        the Python-side parts are built from the core's, and the core's scenario is kept
        rather than built again."""
        from .models import from_spec

        formation = Formation._wrap(parts["formation"])
        dim = formation.dim
        if "model" in parts:
            models: Any = from_spec(*parts["model"], dim)
        else:
            models = tuple(from_spec(kind, theta, dim) for kind, theta in parts["models"])
        k_s, k_theta = parts["k_s"], parts["k_theta"]
        controller = Controller(parts["observer_gain"], _core_gain(k_s), _core_gain(k_theta))
        if len(k_theta) > 1 and len({np.shape(m) for m in k_theta}) > 1:
            # matrices of different sizes do not stack: spelled one per follower
            controller = controller.replace(per_follower=[{"k_theta": m} for m in k_theta])
        self = cls.__new__(cls)
        for name, value in (
            ("formation", formation),
            ("leader", LeaderSystem(parts["S"], parts["F"], parts["eta0"])),
            ("models", models),
            ("controller", controller),
            ("initial", Initial._trusted(parts)),
            ("settings", None),
            ("communication", Communication()),
            ("_gains", (list(k_s), list(k_theta))),
            ("_core", core),
        ):
            self._set(name, value)
        return self

    def model_list(self) -> list[Model]:
        """One model per follower."""
        if isinstance(self.models, Model):
            return [self.models] * self.formation.n_followers
        return list(self.models)

    def gains_per_follower(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """One ``Lambda_s`` and one ``Lambda_theta`` matrix per follower, as the scenario
        reads its controller."""
        k_s, k_theta = self._gains
        nf = self.formation.n_followers
        return (k_s * nf if len(k_s) == 1 else list(k_s)), (
            k_theta * nf if len(k_theta) == 1 else list(k_theta)
        )

    def _core_args(self) -> dict[str, Any]:
        k_s, k_theta = self._gains
        f = self.formation
        leader_positions, follower_positions, velocity, observer, parameters = self._initial_parts(
            self.initial
        )
        return dict(
            formation=f._core,
            leader=self.leader._core,
            # a shared model crosses once; the core gives it to every follower
            models=self._core_models(self.models),
            observer_gain=self.controller.observer_gain,
            k_s=k_s,
            k_theta=k_theta,
            leader_positions=leader_positions,
            follower_positions=follower_positions,
            velocity=velocity,
            observer=observer,
            parameters=parameters,
        )

    @staticmethod
    def _core_models(models: Any) -> list[Any]:
        return [models._core] if isinstance(models, Model) else [m._core for m in models]

    def _initial_parts(self, i: Initial) -> tuple[Any, ...]:
        """An initial state as the core takes it: ``(leader_positions, follower_positions,
        velocity, observer, parameters)``, the last three as ``(name, value)`` or ``None``."""
        f = self.formation
        if i.leader_positions.shape != (len(f.leaders), f.dim):
            raise InvalidInput(
                f"initial.leader_positions: shape {i.leader_positions.shape}; expected shape "
                f"({len(f.leaders)}, {f.dim}) (n_leaders, d)"
            )

        def vectors(v):
            return None if v is None else list(v)

        return (
            # row k of the user's leader positions is leaders[k]; the core's are ascending
            f._leader_rows_to_core(i.leader_positions),
            i.follower_positions,
            # Initial holds at most one of each pair (its rule); it crosses as (name, value)
            _given(("follower_velocities", i.follower_velocities), ("s", i.s)),
            _given(("eta_hat", i.eta_hat), ("eta_tilde", i.eta_tilde)),
            _given(("theta_hat", vectors(i.theta_hat)), ("theta_tilde", vectors(i.theta_tilde))),
        )

    def simulate(
        self,
        t_final: float | None = None,
        dt: float | None = None,
        sample_every: int | None = None,
        progress: bool | Callable[[int, int], None] | None = None,
        max_output_bytes: int | None = None,
        diagnostics: bool | None = None,
        method: str | None = None,
        rtol: float | None = None,
        atol: float | None = None,
        t_eval: Any = None,
        events: Any = None,
        estimate_error: bool | None = None,
    ) -> Result:
        """Simulates the closed loop (fixed-step RK4, or ``method="dopri5"``); see
        :func:`bearingrs.simulate`. Arguments left out come from the scenario's
        :class:`Settings`."""
        return simulate(
            self,
            t_final,
            dt,
            sample_every,
            progress,
            max_output_bytes,
            diagnostics,
            method=method,
            rtol=rtol,
            atol=atol,
            t_eval=t_eval,
            events=events,
            estimate_error=estimate_error,
        )

    def simulate_ensemble(self, initials=None, **options: Any):
        """Simulates many members (initial states, optionally models) of this scenario side
        by side with its set-up paid once; see :func:`bearingrs.ensemble.simulate_ensemble`
        for the arguments. Member ``k`` equals :meth:`simulate` of that member alone, bit
        for bit."""
        from .ensemble import simulate_ensemble

        return simulate_ensemble(self, initials, **options)

    def save(self, path, header: str = ""):
        """Writes the scenario (and its settings, if any) as a TOML scenario file;
        ``header`` becomes a comment at the top. ``Scenario.load`` reads back an equal
        scenario."""
        return _scenario_writer.save(self, path, header=header)

    @classmethod
    def load(cls, path) -> Scenario:
        """Reads a TOML scenario file; its run settings are in ``.settings``."""
        return _scenario_reader.load(path, Scenario)[0]

    def check(self, samples: int = 1000) -> CheckReport:
        """Checks every assumption of the paper (Assumptions 1 to 5, realisability of the
        bearings, the target, the observer gain condition of Lemma 3, Properties 2.1 to 2.3
        of every distinct follower model at ``samples`` random states). Print the report
        for a table."""
        items = [CheckItem(**i) for i in self._core.check(integer("samples", samples, 1))]
        if not self.communication.ideal:
            items += self.communication._check_items(self)
        return CheckReport(items)

    def certificate(self, safety_distance: float | None = None) -> Certificate:
        """Proposition 1 with every term, for the safety distance ``gamma`` (default: the
        scenario's ``settings.safety_distance``)."""
        if safety_distance is None:
            if self.settings is None or self.settings.safety_distance is None:
                raise InvalidInput(
                    "safety_distance: not given, and the scenario's settings name none; "
                    "give certificate(safety_distance) or Settings(..., safety_distance=...)"
                )
            safety_distance = self.settings.safety_distance
        data = self._core.certificate(finite_scalar("safety_distance", safety_distance))
        if not self.communication.ideal:
            # proved for the ideal case only: not a guarantee for this scenario's runs
            premise = self.communication._certificate_premise()
            data = dict(data, valid=False, premises=[*data["premises"], premise])
        return Certificate(data)

    def __repr__(self) -> str:
        return (
            f"Scenario({self.formation!r}, {self.leader!r}, followers={self.formation.n_followers})"
        )

    def _repr_html_(self) -> str:
        from ._html import scenario_html

        return scenario_html(self)


# a result file's scenario is read back as a Scenario (see _result_file.scenario_class)
_result_file.scenario_class = Scenario


def _core_gain(matrices: list[Any]) -> Any:
    """A gain list from the core (one shared matrix, or one per follower) in the spelling
    that reads back as the same: the matrix, or a 3-D array of equal-sized matrices."""
    if len(matrices) == 1:
        return np.asarray(matrices[0])
    if len({np.shape(m) for m in matrices}) == 1:
        return np.asarray(matrices)
    return 1.0  # placeholder; the caller spells these per follower


def simulate(
    scenario: Scenario,
    t_final: float | None = None,
    dt: float | None = None,
    sample_every: int | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
    max_output_bytes: int | None = None,
    diagnostics: bool | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    t_eval: Any = None,
    events: Any = None,
    estimate_error: bool | None = None,
) -> Result:
    """Simulates the closed loop of ``scenario`` with fixed-step RK4 (the default) or
    adaptive Dormand-Prince 5(4).

    ``ceil(t_final / dt)`` steps of exactly ``dt`` (``dt <= t_final``); every
    ``sample_every``-th step and the last are recorded. Arguments left out (``None``) come
    from ``scenario.settings``; ``sample_every`` defaults to 1 without settings.
    ``progress``: ``None`` shows a bar on a terminal for runs longer than a second,
    ``False`` none, or a callable ``progress(step, total)``. The GIL is released while the
    core runs; Ctrl-C stops the run with :class:`SimulationInterrupted`. A run whose state
    becomes non-finite raises :class:`SimulationDiverged` with ``time``, ``follower``,
    ``suggested_dt`` and the partial ``result``.

    ``diagnostics``: evaluate the observer's Lyapunov function ``V2`` at every sample
    (``True``; refused above 2000 followers, whose eigenbasis of ``L_ff`` would take
    ``n_f^2`` memory), never (``False``; ``V2`` is NaN), or only where it is cheap
    (``None``, the default: up to 64 followers). ``V1`` is always evaluated.

    ``method``: ``"rk4"`` (fixed steps of ``dt``) or ``"dopri5"`` (Dormand-Prince 5(4)
    with FSAL and a PI step-size controller; the local error of every step is at most
    ``atol + rtol * max(|y|, |y_new|)`` per component in the RMS norm over the whole closed
    loop, and ``dt`` is the largest step allowed). Both run to ``ceil(t_final / dt) dt``
    and, unless ``t_eval`` is given, sample at the same times. ``t_eval``: increasing
    output times in that span, read off the method's dense output (cubic Hermite for RK4,
    Dormand-Prince's continuous extension for dopri5). ``events``: a list of
    :mod:`bearingrs.events` (``br.events.min_distance_below(gamma)``, ...), located inside
    the steps; ``result.events`` lists their occurrences. ``result.stats`` counts accepted
    and rejected steps and evaluations of the right-hand side. Left out, ``method``,
    ``rtol``, ``atol``, ``t_eval``, ``events`` and ``estimate_error`` come from
    ``scenario.settings`` (``"rk4"``, ``1e-6``, ``1e-9``, none, none, ``False``).

    ``estimate_error`` (RK4 only): also run at ``dt / 2`` and estimate the global error of
    every sampled position by Richardson extrapolation, ``|q(dt) - q(dt/2)| * 16 / 15``
    (``result.error_estimate``, ``(K, n)``; an asymptotic estimate, exact in the limit
    ``dt -> 0``, not a bound). ``result.safety_verdict(gamma)`` then compares the least
    simulated distance less the estimated error with ``gamma``.

    The set-up every run of the scenario shares (the Riccati solution, the target,
    ``V2``'s eigenbasis) is computed by its first run and kept with the scenario, so later
    runs of the same object start at once.
    """
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"scenario: {type(scenario).__name__}; expected a Scenario")
    t_final, dt, sample_every = _resolve_run(
        scenario.settings,
        t_final,
        dt,
        sample_every,
        "simulate(t_final, dt) or Scenario(..., settings=br.Settings(t_final, dt))",
    )
    if max_output_bytes is not None:
        max_output_bytes = min(integer("max_output_bytes", max_output_bytes, 1), 2**63 - 1)
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidInput(
            f"progress: {type(progress).__name__}; expected None, True, False or a callable "
            "progress(step, total)"
        )
    _check_diagnostics(diagnostics)
    method, rtol, atol = _resolve_method(scenario.settings, method, rtol, atol)
    settings = scenario.settings
    if settings is not None:
        t_eval = settings.t_eval if t_eval is None else t_eval
        events = settings.events if events is None else events
        estimate_error = settings.estimate_error if estimate_error is None else estimate_error
    times = check_times(t_eval)
    watched = check_events(events, scenario.formation.n)
    estimate_error = False if estimate_error is None else estimate_error
    if not isinstance(estimate_error, (bool, np.bool_)):
        raise InvalidInput(f"estimate_error: {estimate_error!r}; expected True or False")
    if estimate_error and method != "rk4":
        raise InvalidInput(
            "estimate_error: the global error is estimated for RK4 runs (against a run at "
            "dt / 2); a dopri5 run controls its local error by rtol and atol"
        )
    communication = scenario.communication
    if not communication.ideal:
        asked = (
            ("method", method != "rk4"),
            ("t_eval", times is not None),
            ("events", any(e.terminal for e in watched)),
            ("estimate_error", bool(estimate_error)),
        )
        for name, given in asked:
            if given:
                raise InvalidInput(
                    f"{name}: not available with communication ({communication!r}); a run "
                    "with communication takes RK4 steps, records at its own sample times and "
                    "watches events that are not terminal"
                )
    linked = None if communication.ideal else communication._core()
    callback = _progress.resolve(progress, "simulating")

    def run(t_end: float, h: float, every: int, at: Any, with_events: list) -> Result:
        try:
            data = scenario._core.simulate(
                t_end,
                h,
                int(every),
                max_output_bytes=max_output_bytes,
                progress=callback,
                diagnostics=None if diagnostics is None else bool(diagnostics),
                method=method,
                rtol=rtol,
                atol=atol,
                t_eval=at,
                events=[e._core() for e in with_events],
                communication=linked,
            )
        except (SimulationDiverged, SimulationInterrupted) as exc:
            if exc.partial is not None:
                exc.result = Result(exc.partial, scenario)
            if linked is not None and isinstance(exc, SimulationDiverged) and exc.args:
                # the suggested step is the ideal loop's: with communication the loop itself
                # can be unstable, whatever the step (docs/robustness.md)
                exc.args = (
                    f"{exc.args[0]} with the ideal links; with {communication!r} the closed "
                    "loop itself can be unstable, and a smaller dt need not help "
                    "(docs/robustness.md)",
                    *exc.args[1:],
                )
            raise
        result = Result(data, scenario)
        result.events = occurrences(data["events"], with_events)
        result.stats = dict(data["stats"], method=method)
        terminated = data["terminated_by"]
        result.terminated_by = None if terminated is None else with_events[terminated]
        return result

    result = run(t_final, dt, sample_every, times, watched)
    if estimate_error:
        # the same span and sample times at half the step: every sample of the coarse run
        # is a step end of the fine one but for a terminal event's time, read off the dense
        # output
        end = _core.step_count(t_final, dt) * dt
        fine = run(end, dt / 2, 2 * sample_every, [float(t) for t in result.t], [])
        result.error_estimate = _richardson(result.q, fine.q)
    return result


def _richardson(coarse: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """The global error of RK4's positions at ``dt`` from the same positions at ``dt / 2``:
    ``e(dt) = C dt^4`` gives ``q(dt) - q(dt/2) = (15/16) e(dt)``."""
    estimate = np.linalg.norm(coarse - fine, axis=-1) * (16.0 / 15.0)
    estimate.setflags(write=False)
    return estimate
