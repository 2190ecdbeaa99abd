"""Ensembles: many runs of one formation, leader system and controller (Monte Carlo over
initial conditions, parameter draws), with the set-up (Riccati, target, ``V2``'s
eigenbasis) paid once and the members run side by side in the core.

Member ``k`` is bit for bit the run :func:`bearingrs.simulate` gives for that member
alone, whatever the number of threads. See :meth:`bearingrs.Scenario.simulate_ensemble`.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from . import _progress, _scenario_reader
from ._arrays import integer
from ._convergence import convergence_time
from ._initial import Initial
from ._seeds import run_seed
from ._settings import _check_diagnostics, _resolve_run
from .errors import InvalidInput, SimulationInterrupted
from .models import Model
from .result import Result

# The scenario module calls this one (``Scenario.simulate_ensemble``); this one only reads
# what every scenario has, so it does not import that module back.
Scenario = Any

__all__ = ["ENSEMBLE_METRICS", "EnsembleMetrics", "EnsembleResult", "simulate_ensemble"]

#: The metrics ``metrics_only=True`` keeps of every member (arrays over members), each
#: over the member's samples: ``min_distance`` (least distance between any two agents),
#: ``final_position_error`` (worst follower at the last sample), ``max_position_error``
#: (worst follower over the run), ``max_formation_error`` (``max_t |q~_f(t)|``, all
#: followers stacked), ``v1_max_rise`` (the largest rise of ``V1`` above its least earlier
#: value, 0 when ``V1`` never increases, as Theorem 1 says), ``convergence_time`` (the
#: first sample time after which the worst position error stays below ``tolerance``, NaN
#: if it is not below at the end; :func:`bearingrs.campaign.convergence_time`) and
#: ``t_last`` (the time of the last sample: ``t_final``, or earlier for a member that
#: diverged).
ENSEMBLE_METRICS = (
    "min_distance",
    "final_position_error",
    "max_position_error",
    "max_formation_error",
    "v1_max_rise",
    "convergence_time",
    "t_last",
)

_PAIRS = {
    "follower_velocities": "s",
    "s": "follower_velocities",
    "eta_hat": "eta_tilde",
    "eta_tilde": "eta_hat",
    "theta_hat": "theta_tilde",
    "theta_tilde": "theta_hat",
}


class _Members:
    """What every kind of ensemble answer shares: the members' outcomes."""

    status: NDArray[np.str_]
    errors: list[str]

    def _outcomes(self, outcomes: list[dict[str, Any]]) -> None:
        self.status = np.array([o["status"] for o in outcomes], dtype=str)
        self.errors = [o["error"] for o in outcomes]
        self.diverged_at = np.array([o["time"] for o in outcomes], dtype=float)
        self.suggested_dt = np.array([o["suggested_dt"] for o in outcomes], dtype=float)
        self._samples = [int(o["samples"]) for o in outcomes]

    def __len__(self) -> int:
        return len(self.status)

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Which members ran to ``t_final``."""
        return self.status == "ok"


class EnsembleResult(_Members):
    """Every sample of every member, stacked along a leading member axis ``M``.

    The arrays are those of :class:`~bearingrs.Result` with the member axis first: ``q``
    ``(M, K, n, d)``, ``position_error`` ``(M, K, n_f)``, ``min_distance`` and ``V1``,
    ``V2`` ``(M, K)``, ``theta_hat_stacked`` ``(M, K, sum r_i)``; ``t`` is ``(K,)``, the
    same for every member. A member that diverged is NaN after its last sample;
    ``status[k]`` is ``"ok"``, ``"diverged"`` (``diverged_at[k]``, ``suggested_dt[k]``) or
    ``"error"``, with the message in ``errors[k]``. ``member(k)`` is member ``k``'s
    :class:`~bearingrs.Result`, equal to what :func:`bearingrs.simulate` gives for it.
    """

    # Result's arrays but the shared time grid, and the parameter estimates stacked
    _ARRAYS = (*(a for a in Result._ARRAYS if a != "t"), "theta_hat_stacked")

    def __init__(
        self,
        data: dict[str, Any],
        scenario: Any,
        initials: list[Initial],
        models: Sequence[Any] | None,
        samples: int,
    ):
        self._outcomes(data["members"])
        arrays = data["samples"]
        self.scenario = scenario
        self._initials = initials
        self._models = models
        self._n_params = arrays.get("n_params")
        times = arrays.get("t")
        for name in self._ARRAYS:
            value = arrays.get(name)
            if value is not None:
                value.setflags(write=False)
            setattr(self, name, value)
        # every member's times are the same grid; a member stopped early has NaN after
        full = [k for k, n in enumerate(self._samples) if n == samples]
        if times is not None and full:
            self.t = np.array(times[full[0]])
        elif times is not None:
            self.t = np.array(times[int(np.argmax(self._samples))])
        else:
            self.t = np.zeros(0)
        self.t.setflags(write=False)

    def member(self, k: int) -> Result:
        """Member ``k`` as a :class:`~bearingrs.Result` (its samples only)."""
        k = integer("k", k, -len(self), len(self) - 1) % len(self)
        n = self._samples[k]
        data: dict[str, Any] = {"t": self.t[:n], "n_params": self._n_params}
        for name in self._ARRAYS:
            data[name] = np.array(getattr(self, name)[k, :n])
        changes: dict[str, Any] = {"initial": self._initials[k]}
        if self._models is not None and self._models[k] is not None:
            changes["models"] = self._models[k]
        return Result(data, self.scenario.replace(**changes))

    def metrics(self, tolerance: float = 1.0) -> dict[str, NDArray[np.float64]]:
        """The :data:`ENSEMBLE_METRICS` of every member, from its samples (the numbers
        ``metrics_only=True`` gives without keeping them)."""
        err = self.position_error
        out: dict[str, NDArray[np.float64]] = {}
        with np.errstate(invalid="ignore"):
            out["min_distance"] = np.array(
                [np.min(d[:n]) for d, n in zip(self.min_distance, self._samples)]
            )
            out["final_position_error"] = np.array(
                [e[n - 1].max() for e, n in zip(err, self._samples)]
            )
            out["max_position_error"] = np.array([e[:n].max() for e, n in zip(err, self._samples)])
            out["max_formation_error"] = np.array(
                [np.sqrt((e[:n] ** 2).sum(axis=1)).max() for e, n in zip(err, self._samples)]
            )
            rise = []
            for v, n in zip(self.V1, self._samples):
                v = v[:n]
                rise.append(float(np.max(v - np.minimum.accumulate(v))))
            out["v1_max_rise"] = np.array(rise)
            out["convergence_time"] = np.array(
                [convergence_time(self.t[:n], e[:n], tolerance) for e, n in zip(err, self._samples)]
            )
            out["t_last"] = np.array([self.t[n - 1] for n in self._samples])
        return out

    def __repr__(self) -> str:
        return (
            f"EnsembleResult({len(self)} members, {len(self.t)} samples, "
            f"{int(self.ok.sum())} ran to the end)"
        )


class EnsembleMetrics(_Members):
    """The :data:`ENSEMBLE_METRICS` of every member (``metrics_only=True``): one array of
    length ``M`` per metric, as attributes and in :meth:`to_frame`. A member that diverged
    has the metrics of the samples it reached (``t_last`` says how far) and ``status``
    ``"diverged"``."""

    def __init__(self, data: dict[str, Any]):
        self._outcomes(data["members"])
        self.columns = {name: np.asarray(data["metrics"][name]) for name in ENSEMBLE_METRICS}
        for name, value in self.columns.items():
            value.setflags(write=False)
            setattr(self, name, value)

    def to_frame(self):
        """A pandas DataFrame with one row per member: ``status``, ``error`` and the
        metrics."""
        import pandas as pd

        frame = pd.DataFrame({"status": self.status, "error": self.errors, **self.columns})
        frame.index.name = "member"
        return frame

    def __repr__(self) -> str:
        return f"EnsembleMetrics({len(self)} members, {int(self.ok.sum())} ran to the end)"


def _drawn_initials(
    scenario: Scenario, draws: Mapping[str, Any], members: int, seed: int
) -> list[Initial]:
    """``members`` initial states: the scenario's with the fields of ``draws`` (values or
    distribution tables of a scenario file's ``[initial]``) drawn for member ``k`` from
    ``run_seed(seed, k)``, as a campaign's run ``k`` draws them."""
    unknown = sorted(set(draws) - set(_PAIRS) - {"follower_positions"})
    if unknown:
        raise InvalidInput(
            f"draws: {unknown[0]!r} is not a drawn field of [initial]; expected any of "
            f"follower_positions, {', '.join(_PAIRS)}"
        )
    for name, other in _PAIRS.items():
        if name in draws and other in draws:
            raise InvalidInput(f"draws: both {name!r} and {other!r}; give at most one")
    base = scenario.initial
    models = scenario.model_list()
    out = []
    for k in range(members):
        values = _scenario_reader.draw_initial(
            dict(draws),
            run_seed(seed, k),
            scenario.formation,
            scenario.leader,
            models,
            base.leader_positions,
            "draws",
        )
        # a drawn field replaces its partner (at most one of each pair is held)
        cleared = {_PAIRS[name]: None for name in values if name in _PAIRS}
        out.append(base.replace(**cleared, **values))
    return out


def simulate_ensemble(
    scenario: Scenario,
    initials: Sequence[Initial] | None = None,
    *,
    draws: Mapping[str, Any] | None = None,
    members: int | None = None,
    seed: int | None = None,
    models: Sequence[Any] | None = None,
    t_final: float | None = None,
    dt: float | None = None,
    sample_every: int | None = None,
    metrics_only: bool = False,
    tolerance: float = 1.0,
    diagnostics: bool | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
    max_output_bytes: int | None = None,
) -> EnsembleResult | EnsembleMetrics:
    """Simulates many members of one formation, leader system and controller.

    Parameters
    ----------
    initials : list of Initial, optional
        One initial state per member.
    draws, members, seed : optional
        Instead of ``initials``: ``members`` initial states, the scenario's with the fields
        of ``draws`` (a scenario file's ``[initial]`` fields, values or distribution tables
        ``{"distribution": "uniform", "low": a, "high": b}``; ``follower_positions`` drawn
        ``around = "target"`` by default) drawn for member ``k`` from ``run_seed(seed, k)``:
        member ``k`` is run ``k`` of a campaign with master seed ``seed``.
    models : list, optional
        Per member, the followers' models (a :class:`~bearingrs.models.Model` shared by
        every follower, or one per follower), or ``None`` for the scenario's. They must
        have the scenario's parameter counts (the gains are shared).
    t_final, dt, sample_every : optional
        As for :func:`bearingrs.simulate`; left out, from the scenario's settings.
    metrics_only : bool
        Keep only the :data:`ENSEMBLE_METRICS` of each member, at constant memory per
        member (an :class:`EnsembleMetrics`), instead of every sample (an
        :class:`EnsembleResult`).
    tolerance : float
        Position error below which a member counts as converged (``convergence_time``).
    diagnostics : bool, optional
        Evaluate ``V2`` at every sample (``True``), never (``False``), or only for small
        formations (``None``); see :func:`bearingrs.simulate`.
    progress, max_output_bytes : optional
        As for :func:`bearingrs.simulate`; the bar counts steps over all members and
        ``max_output_bytes`` bounds every member's samples together.

    A member that diverges keeps its samples up to there and does not stop the others
    (``status``); an input that a member gets wrong is refused before any member runs, as
    :class:`~bearingrs.errors.InvalidInput` naming ``members[k]``. Ctrl-C stops the whole
    ensemble with :class:`~bearingrs.SimulationInterrupted`.
    """
    if not (hasattr(scenario, "_initial_parts") and hasattr(scenario, "_core")):
        raise InvalidInput(f"scenario: {type(scenario).__name__}; expected a Scenario")
    communication = getattr(scenario, "communication", None)
    if communication is not None and not communication.ideal:
        raise InvalidInput(
            f"communication: {communication!r}; an ensemble runs the paper's ideal "
            "communication; simulate runs with communication one by one with "
            "Scenario.simulate, or with br.sweep"
        )
    if (initials is None) == (draws is None):
        raise InvalidInput(
            "initials: give either initials (a list of Initial) or draws= with members="
        )
    if initials is not None:
        if members is not None or seed is not None:
            raise InvalidInput("members: given with initials; members and seed go with draws=")
        if isinstance(initials, Initial) or not isinstance(initials, Sequence):
            raise InvalidInput(f"initials: {type(initials).__name__}; expected a list of Initial")
        initials = list(initials)
        for k, i in enumerate(initials):
            if not isinstance(i, Initial):
                raise InvalidInput(f"initials[{k}]: {type(i).__name__}; expected an Initial")
    else:
        if not isinstance(draws, Mapping):
            raise InvalidInput(f"draws: {type(draws).__name__}; expected a dict of fields")
        if members is None:
            raise InvalidInput("members: not given; draws= needs the number of members")
        initials = _drawn_initials(
            scenario,
            draws,
            integer("members", members, 0),
            integer("seed", 0 if seed is None else seed, 0, 2**63 - 1),
        )
    if models is not None:
        if isinstance(models, Model) or not isinstance(models, Sequence):
            raise InvalidInput(
                f"models: {type(models).__name__}; expected one entry per member "
                "(a Model, a list of Models, or None)"
            )
        if len(models) != len(initials):
            raise InvalidInput(f"models: {len(models)} entries for {len(initials)} members")
    t_final, dt, every = _resolve_run(
        scenario.settings,
        t_final,
        dt,
        sample_every,
        "simulate_ensemble(..., t_final=, dt=) or a scenario with settings",
    )
    if not isinstance(metrics_only, (bool, np.bool_)):
        raise InvalidInput(f"metrics_only: {metrics_only!r}; expected True or False")
    _check_diagnostics(diagnostics)
    from ._arrays import finite_scalar

    tolerance = finite_scalar("tolerance", tolerance)
    if max_output_bytes is not None:
        max_output_bytes = min(integer("max_output_bytes", max_output_bytes, 1), 2**63 - 1)
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidInput(
            f"progress: {type(progress).__name__}; expected None, True, False or a callable "
            "progress(step, total)"
        )
    args = []
    for k, initial in enumerate(initials):
        core_models = None if models is None else _member_models(scenario, models[k], k)
        args.append((*scenario._initial_parts(initial), core_models))
    callback = _progress.resolve(progress, "ensemble")
    try:
        data = scenario._core.simulate_ensemble(
            args,
            t_final,
            dt,
            int(every),
            metrics_only=bool(metrics_only),
            tolerance=tolerance,
            diagnostics=None if diagnostics is None else bool(diagnostics),
            max_output_bytes=max_output_bytes,
            progress=callback,
        )
    except SimulationInterrupted:
        raise
    if metrics_only:
        return EnsembleMetrics(data)
    samples = _core_samples(t_final, dt, int(every))
    return EnsembleResult(data, scenario, initials, models, samples)


def _member_models(scenario: Scenario, models: Any, k: int) -> list[Any] | None:
    """A member's models as the core takes them (``None``: the scenario's)."""
    if models is None:
        return None
    listed = [models] if isinstance(models, Model) else models
    if not isinstance(listed, Sequence) or not all(isinstance(m, Model) for m in listed):
        raise InvalidInput(
            f"members[{k}].models: {type(models).__name__}; expected a Model or one Model "
            "per follower"
        )
    return [m._core for m in listed]


def _core_samples(t_final: float, dt: float, every: int) -> int:
    from . import _core

    n = _core.step_count(t_final, dt)
    return n // every + 1 + int(n % every != 0)
