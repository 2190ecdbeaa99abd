"""Controller gains, initial conditions and the complete scenario."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from . import _core, _progress
from ._arrays import as_float, finite_scalar, float_array, integer, positive_scalar
from .errors import InvalidInput, SimulationDiverged, SimulationInterrupted
from .formation import Formation
from .leader import LeaderSystem
from .models import Model
from .report import Certificate, CheckItem, CheckReport
from .result import Result


def _gain(name: str, value: Any, size: int) -> np.ndarray:
    arr = as_float(name, value)
    if np.ndim(arr) == 0:
        return np.eye(size) * positive_scalar(name, arr)
    if np.ndim(arr) == 1:
        vec = float_array(name, arr, 1, (size,))
        return np.diag(vec)
    return float_array(name, arr, 2, (size, size))


class Controller:
    """Gains of the distributed control law.

    Parameters
    ----------
    observer_gain : float
        ``mu`` of the observer (the paper's gamma there); the paper needs
        ``2 lambda_min(L_ff) mu > 1``.
    k_s : float, (d,) diagonal, (d, d) matrix, or a list with one per follower
        ``Lambda_s``, symmetric positive definite. A list (or tuple) of ``n_f`` entries is
        read as one gain per follower; give a shared matrix as a numpy array.
    k_theta : float, (r,) diagonal, (r, r) matrix, or a list with one per follower
        ``Lambda_theta``, symmetric positive definite, read like ``k_s``. A shared gain is
        stored once in the core, whatever the number of followers.
    """

    def __init__(self, observer_gain: float, k_s: Any = 1.0, k_theta: Any = 1.0):
        self.observer_gain = positive_scalar("observer_gain", observer_gain)
        self.k_s = k_s
        self.k_theta = k_theta

    @staticmethod
    def _is_per_follower(value: Any, count: int) -> bool:
        """One gain per follower: a list or tuple of ``n_f`` gains, or an ``(n_f, k, k)``
        array. A single shared matrix is best given as a 2-D numpy array."""
        if isinstance(value, np.ndarray):
            return value.ndim == 3 and len(value) == count
        return isinstance(value, (list, tuple)) and len(value) == count

    def _compact(self, name: str, value: Any, sizes: list[int]) -> list[np.ndarray]:
        if self._is_per_follower(value, len(sizes)) and len(sizes) > 1:
            return [_gain(f"{name}[{i}]", v, s) for i, (v, s) in enumerate(zip(value, sizes))]
        if isinstance(value, (list, tuple)) and len(value) == 1 and np.ndim(value[0]) == 2:
            value = value[0]
        if all(s == sizes[0] for s in sizes):
            return [_gain(name, value, sizes[0])]
        if np.ndim(value) == 0:
            return [_gain(name, value, s) for s in sizes]
        raise InvalidInput(
            f"{name}: one matrix given for followers with {sorted(set(sizes))} parameters; "
            "give a scalar or one gain per follower"
        )

    def expand(self, dim: int, n_params: list[int]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``Lambda_s`` and ``Lambda_theta`` as the core takes them: a one-element list when
        a gain is shared by every follower (stored once, whatever the formation's size), else
        one matrix per follower."""
        k_s = self._compact("k_s", self.k_s, [dim] * len(n_params))
        k_theta = self._compact("k_theta", self.k_theta, n_params)
        return k_s, k_theta

    def per_follower(
        self, dim: int, n_params: list[int]
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """One ``Lambda_s`` and one ``Lambda_theta`` matrix per follower."""
        k_s, k_theta = self.expand(dim, n_params)
        nf = len(n_params)
        return (k_s * nf if len(k_s) == 1 else k_s), (
            k_theta * nf if len(k_theta) == 1 else k_theta
        )

    def __repr__(self) -> str:
        return (
            f"Controller(observer_gain={self.observer_gain}, k_s={self.k_s!r}, "
            f"k_theta={self.k_theta!r})"
        )


class Initial:
    """The initial condition of the closed loop.

    ``leader_positions`` ``(n_l, d)`` and ``follower_positions`` ``(n_f, d)`` (each
    ascending by agent). At most one of ``follower_velocities`` / ``s`` (default
    ``s = 0``, i.e. ``qdot(0) = zeta(0)``), of ``eta_hat`` / ``eta_tilde`` (default
    ``eta_hat = eta0``), and of ``theta_hat`` / ``theta_tilde`` (lists, one vector per
    follower; default ``theta_hat = 0``).
    """

    def __init__(
        self,
        leader_positions: Any,
        follower_positions: Any,
        follower_velocities: Any = None,
        s: Any = None,
        eta_hat: Any = None,
        eta_tilde: Any = None,
        theta_hat: Sequence[Any] | None = None,
        theta_tilde: Sequence[Any] | None = None,
    ):
        for a, b in (
            ("follower_velocities", "s"),
            ("eta_hat", "eta_tilde"),
            ("theta_hat", "theta_tilde"),
        ):
            if locals()[a] is not None and locals()[b] is not None:
                raise InvalidInput(f"initial: both {a} and {b} were given; give at most one")
        self.leader_positions = float_array("leader_positions", leader_positions, 2)
        self.follower_positions = float_array("follower_positions", follower_positions, 2)
        d = self.follower_positions.shape[1]
        nf = self.follower_positions.shape[0]

        def opt2(name, v, cols=None):
            return None if v is None else float_array(name, v, 2, (nf, cols))

        self.follower_velocities = opt2("follower_velocities", follower_velocities, d)
        self.s = opt2("s", s, d)
        self.eta_hat = opt2("eta_hat", eta_hat)
        self.eta_tilde = opt2("eta_tilde", eta_tilde)

        def opt_list(name, v):
            if v is None:
                return None
            if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
                raise InvalidInput(f"{name}: {type(v).__name__}; expected one vector per follower")
            if len(v) != nf:
                raise InvalidInput(f"{name}: {len(v)} vectors for {nf} followers")
            return [float_array(f"{name}[{i}]", x, 1, at_least_1d=True) for i, x in enumerate(v)]

        self.theta_hat = opt_list("theta_hat", theta_hat)
        self.theta_tilde = opt_list("theta_tilde", theta_tilde)

    @classmethod
    def _trusted(cls, parts: dict[str, Any]) -> Initial:
        """The arrays of a scenario the core has already checked, kept as given (parameter
        vectors may be one ``(n_f, r)`` array instead of a list: row ``i`` is follower
        ``i``'s)."""
        self = cls.__new__(cls)
        for name in (
            "leader_positions",
            "follower_positions",
            "follower_velocities",
            "s",
            "eta_hat",
            "eta_tilde",
            "theta_hat",
            "theta_tilde",
        ):
            value = parts.get(name)
            if isinstance(value, list):
                value = [np.asarray(v, dtype=float) for v in value]
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        return (
            f"Initial(leaders={self.leader_positions.shape[0]}, "
            f"followers={self.follower_positions.shape[0]})"
        )


class Scenario:
    """A complete problem: formation, leader system, follower models, gains, initial state.

    ``models`` is one model shared by every follower or a list with one per follower
    (followers ascending).
    """

    def __init__(
        self,
        formation: Formation,
        leader: LeaderSystem,
        models: Model | Sequence[Model],
        controller: Controller,
        initial: Initial,
    ):
        if not isinstance(formation, Formation):
            raise InvalidInput(f"formation: {type(formation).__name__}; expected a Formation")
        if not isinstance(leader, LeaderSystem):
            raise InvalidInput(f"leader: {type(leader).__name__}; expected a LeaderSystem")
        if not isinstance(controller, Controller):
            raise InvalidInput(f"controller: {type(controller).__name__}; expected a Controller")
        if not isinstance(initial, Initial):
            raise InvalidInput(f"initial: {type(initial).__name__}; expected an Initial")
        self.formation = formation
        self.leader = leader
        self.models = models
        self.controller = controller
        self.initial = initial
        # one model shared by every follower crosses to the core once
        shared = isinstance(models, Model)
        ms = [models] if shared else self.model_list()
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
        self._gains = controller.expand(formation.dim, n_params)
        # every part checked against every other now, before any work is asked for; the
        # core keeps the checked scenario for simulate, check and certificate
        self._core = _core.Scenario(**self._core_args())
        #: How a scenario file asked to be run (t_final, dt, sample_every, safety distance).
        self.settings = None

    @classmethod
    def _from_core(cls, core: Any, parts: dict[str, Any]) -> Scenario:
        """Wraps a scenario the core has built and checked (``_core.canonical_scenario``):
        the Python-side parts are views of it, nothing is rebuilt or validated again."""
        from .models import from_spec

        self = cls.__new__(cls)
        self.formation = Formation._wrap(parts["formation"])
        self.leader = LeaderSystem(parts["S"], parts["F"], parts["eta0"])
        dim = self.formation.dim
        if "model" in parts:
            self.models = from_spec(*parts["model"], dim)
        else:
            self.models = [from_spec(kind, theta, dim) for kind, theta in parts["models"]]
        k_s, k_theta = parts["k_s"], parts["k_theta"]
        self.controller = Controller(
            parts["observer_gain"],
            k_s[0] if len(k_s) == 1 else list(k_s),
            k_theta[0] if len(k_theta) == 1 else list(k_theta),
        )
        self.initial = Initial._trusted(parts)
        self._gains = (list(k_s), list(k_theta))
        self._core = core
        self.settings = None
        return self

    def model_list(self) -> list[Model]:
        """One model per follower."""
        nf = self.formation.n_followers
        if isinstance(self.models, Model):
            return [self.models] * nf
        ms = list(self.models)
        if len(ms) != nf:
            raise InvalidInput(f"models: {len(ms)} models for {nf} followers")
        return ms

    def _core_args(self) -> dict[str, Any]:
        i = self.initial
        k_s, k_theta = self._gains
        return dict(
            formation=self.formation._core,
            leader=self.leader._core,
            # a shared model crosses once; the core gives it to every follower
            models=(
                [self.models._core]
                if isinstance(self.models, Model)
                else [m._core for m in self.model_list()]
            ),
            observer_gain=self.controller.observer_gain,
            k_s=k_s,
            k_theta=k_theta,
            leader_positions=i.leader_positions,
            follower_positions=i.follower_positions,
            follower_velocities=i.follower_velocities,
            s=i.s,
            eta_hat=i.eta_hat,
            eta_tilde=i.eta_tilde,
            theta_hat=i.theta_hat,
            theta_tilde=i.theta_tilde,
        )

    def simulate(
        self,
        t_final: float,
        dt: float,
        sample_every: int = 1,
        progress: bool | Callable[[int, int], None] | None = None,
        max_output_bytes: int | None = None,
    ) -> Result:
        """Simulates the closed loop with fixed-step RK4; see :func:`bearingrs.simulate`."""
        return simulate(self, t_final, dt, sample_every, progress, max_output_bytes)

    def save(self, path, header: str = ""):
        """Writes the scenario (and its run settings, if any) as a TOML scenario file;
        ``header`` becomes a comment at the top. ``Scenario.load`` reads it back exactly."""
        from . import scenario_file

        return scenario_file.save(self, path, header=header)

    @classmethod
    def load(cls, path) -> Scenario:
        """Reads a TOML scenario file; its run settings are in ``.settings``."""
        from . import scenario_file

        return scenario_file.load(path)[0]

    def check(self, samples: int = 1000) -> CheckReport:
        """Checks every assumption of the paper (Assumptions 1 to 4, realisability of the
        bearings, the target, the observer gain condition, Properties 2.1 to 2.3 of every
        distinct follower model at ``samples`` random states). Print the report for a table."""
        items = self._core.check(integer("samples", samples, 1))
        return CheckReport([CheckItem(**i) for i in items])

    def certificate(self, safety_distance: float) -> Certificate:
        """Proposition 1 with every term, for the safety distance ``gamma``."""
        return Certificate(
            self._core.certificate(finite_scalar("safety_distance", safety_distance))
        )

    def __repr__(self) -> str:
        return (
            f"Scenario({self.formation!r}, {self.leader!r}, followers={self.formation.n_followers})"
        )


def simulate(
    scenario: Scenario,
    t_final: float,
    dt: float,
    sample_every: int = 1,
    progress: bool | Callable[[int, int], None] | None = None,
    max_output_bytes: int | None = None,
) -> Result:
    """Simulates the closed loop of ``scenario`` with fixed-step RK4.

    ``ceil(t_final / dt)`` steps of exactly ``dt``; every ``sample_every``-th step and the
    last are recorded. ``progress``: ``None`` shows a bar on a terminal for runs longer
    than a second, ``False`` none, or a callable ``progress(step, total)``. The GIL is
    released while the core runs; Ctrl-C stops the run with
    :class:`SimulationInterrupted`. A run whose state becomes non-finite raises
    :class:`SimulationDiverged` with ``time``, ``follower``, ``suggested_dt`` and the
    partial ``result``.
    """
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"scenario: {type(scenario).__name__}; expected a Scenario")
    if isinstance(sample_every, (bool, np.bool_)) or not isinstance(
        sample_every, (int, np.integer)
    ):
        raise InvalidInput(f"sample_every: {sample_every!r}; expected an integer >= 1")
    # The core refuses more than 1e12 steps, so any larger sample_every samples the same
    # steps (the first and the last); clamping keeps it within the core's 64-bit integer.
    sample_every = min(integer("sample_every", sample_every, 1), 2**62)
    # finiteness and sign are the core's to check (with the same field names); here only
    # what cannot cross the boundary as a float or an integer is refused
    for name, value in (("t_final", t_final), ("dt", dt)):
        if isinstance(value, (bool, np.bool_)):
            raise InvalidInput(f"{name}: {value!r}; expected a number")
        try:
            float(value)
        except (TypeError, ValueError):
            raise InvalidInput(f"{name}: {value!r} is not a number") from None
    t_final, dt = float(t_final), float(dt)
    if max_output_bytes is not None:
        max_output_bytes = min(integer("max_output_bytes", max_output_bytes, 1), 2**63 - 1)
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidInput(
            f"progress: {type(progress).__name__}; expected None, True, False or a callable "
            "progress(step, total)"
        )
    callback = _progress.resolve(progress, "simulating")
    try:
        data = scenario._core.simulate(
            t_final, dt, int(sample_every), max_output_bytes=max_output_bytes, progress=callback
        )
    except (SimulationDiverged, SimulationInterrupted) as exc:
        if exc.partial is not None:
            exc.result = Result(exc.partial, scenario)
        raise
    return Result(data, scenario)
