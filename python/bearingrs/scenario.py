"""Controller gains, initial conditions and the complete scenario."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core, _progress
from ._arrays import as_float, finite_scalar, float_array, integer, positive_scalar
from ._value import Value, read_only, same
from .errors import InvalidInput, SimulationDiverged, SimulationInterrupted
from .formation import Formation
from .leader import LeaderSystem
from .models import Model
from .report import Certificate, CheckItem, CheckReport
from .result import Result

_GAIN_KINDS = "a number, a (k,) diagonal, a (k, k) matrix"


def _spelled_gain(name: str, value: Any) -> Any:
    """A gain as stored: a float, a read-only array, or (for a Python list or tuple) a tuple
    of entries, each a float or a read-only array, whose reading is settled by the
    scenario."""
    if isinstance(value, (list, tuple)):
        if len(value) == 0:
            raise InvalidInput(f"{name}: is empty; expected {_GAIN_KINDS}")
        entries = []
        for i, v in enumerate(value):
            # an entry is a number (a diagonal entry, or one follower's c I) or an array
            # (a matrix row, or one follower's gain); its sign is checked once it is read
            arr = as_float(f"{name}[{i}]", v)
            entries.append(
                finite_scalar(f"{name}[{i}]", arr)
                if arr.ndim == 0
                else float_array(f"{name}[{i}]", arr, arr.ndim, frozen=True)
            )
        return tuple(entries)
    arr = as_float(name, value)
    if arr.ndim == 0:
        return positive_scalar(name, arr)
    if arr.ndim > 3:
        raise InvalidInput(
            f"{name}: has {arr.ndim} dimensions; expected {_GAIN_KINDS} or an (n_f, k, k) "
            "array of one matrix per follower"
        )
    return float_array(name, arr, arr.ndim, frozen=True)


def _stack(entries: tuple[Any, ...]) -> np.ndarray | None:
    """The entries of a list gain as one array, or None when they do not stack."""
    if any(isinstance(e, tuple) for e in entries):
        return None
    shapes = {np.shape(e) for e in entries}
    if len(shapes) != 1:
        return None
    return np.array(entries, dtype=np.float64)


def _one_gain(name: str, value: Any, size: int) -> np.ndarray:
    """One follower's (or a shared) gain as a ``(size, size)`` matrix."""
    if isinstance(value, tuple):
        stacked = _stack(value)
        if stacked is None:
            raise InvalidInput(f"{name}: a ragged list; expected {_GAIN_KINDS} with k = {size}")
        value = stacked
    if isinstance(value, float):
        return np.eye(size) * positive_scalar(name, value)
    arr = np.asarray(value)
    if arr.ndim == 1:
        return np.diag(float_array(name, arr, 1, (size,)))
    return float_array(name, arr, 2, (size, size))


def _fits(value: Any, size: int) -> bool:
    """Whether ``value`` reads as one ``size``-dimensional gain."""
    if isinstance(value, float):
        return True
    if isinstance(value, tuple):
        value = _stack(value)
        if value is None:
            return False
    return np.shape(value) in ((size,), (size, size))


def _resolve(name: str, value: Any, sizes: list[int]) -> list[np.ndarray]:
    """``Lambda`` matrices as the core takes them: one shared matrix (a one-element list),
    or one per follower. A Python list that reads both as one shared gain and as one gain
    per follower is refused with both readings named."""
    count = len(sizes)
    if isinstance(value, np.ndarray) and value.ndim == 3:
        if value.shape[0] != count:
            raise InvalidInput(
                f"{name}: shape {value.shape}; a 3-D array holds one matrix per follower, "
                f"expected (n_f={count}, k, k)"
            )
        return [_one_gain(f"{name}[{i}]", v, s) for i, (v, s) in enumerate(zip(value, sizes))]
    if isinstance(value, tuple):
        shared = len(set(sizes)) == 1 and _fits(value, sizes[0])
        each = len(value) == count and all(_fits(v, s) for v, s in zip(value, sizes))
        if each:
            per = [_one_gain(f"{name}[{i}]", v, s) for i, (v, s) in enumerate(zip(value, sizes))]
        if shared and each and count > 1:
            one = _one_gain(name, value, sizes[0])
            if all(np.array_equal(one, m) for m in per):
                return [one]  # both readings give every follower the same gain
            k = sizes[0]
            as_shared = "one diagonal" if np.ndim(_stack(value)) == 1 else "one matrix"
            raise InvalidInput(
                f"{name}: a list of {count} entries is ambiguous here ({count} followers, "
                f"k = {k}): it reads as {as_shared} shared by every follower and as one gain "
                f"per follower; give np.array({name}) for the shared gain, or "
                f"Controller(..., per_follower=[{{'{name}': ...}}, ...]) for one per follower"
            )
        if each and (count > 1 or not shared):
            return per
        if not shared:
            if len(value) == 1 and _fits(value[0], sizes[0]):
                value = value[0]  # a list holding one shared gain
            elif len(value) == count and count > 1:
                # one gain per follower, one of which does not fit: its own message
                bad = next(i for i, (v, s) in enumerate(zip(value, sizes)) if not _fits(v, s))
                _one_gain(f"{name}[{bad}]", value[bad], sizes[bad])
                raise AssertionError("an entry that does not fit is refused by _one_gain")
            else:
                raise InvalidInput(
                    f"{name}: a list of {len(value)} entries; expected {_GAIN_KINDS} with "
                    f"k = {sizes[0]}, or one gain for each of the {count} followers"
                )
    if len(set(sizes)) == 1:
        return [_one_gain(name, value, sizes[0])]
    if isinstance(value, float):
        return [_one_gain(name, value, s) for s in sizes]
    raise InvalidInput(
        f"{name}: one matrix given for followers with {sorted(set(sizes))} parameters; "
        "give a number or one gain per follower"
    )


class Controller(Value):
    """Gains of the distributed control law.

    Parameters
    ----------
    observer_gain : float
        ``mu`` of the observer (the paper's gamma there); Lemma 3 and Theorem 1 need
        ``2 lambda_min(L_ff) mu > 1``.
    k_s : float, (d,) diagonal, (d, d) matrix, or (n_f, d, d) array
        ``Lambda_s``, symmetric positive definite, shared by every follower (a 3-D numpy
        array holds one matrix per follower).
    k_theta : float, (r,) diagonal, (r, r) matrix, or (n_f, r, r) array
        ``Lambda_theta``, symmetric positive definite, read like ``k_s``. A shared gain is
        stored once in the core, whatever the number of followers.
    per_follower : sequence of mappings, optional
        One entry per follower (ascending), each with ``k_s`` and/or ``k_theta`` for that
        follower; a gain an entry leaves out is the shared one. This is the unambiguous
        spelling of per-follower gains.

    A nested Python list is read as one shared gain or as one gain per follower, whichever
    fits the scenario; when both fit (two followers in the plane and ``[[3, 1], [1, 3]]``),
    it is refused with both readings named. A controller is an immutable value:
    :meth:`replace` gives a changed, validated copy.
    """

    observer_gain: float
    #: As spelled: a float, a read-only array, or a tuple (a Python list's entries).
    k_s: Any
    k_theta: Any
    per_follower: tuple[dict[str, Any], ...] | None

    def __init__(
        self,
        observer_gain: float,
        k_s: ArrayLike = 1.0,
        k_theta: ArrayLike = 1.0,
        per_follower: Sequence[Mapping[str, ArrayLike]] | None = None,
    ) -> None:
        self._set("observer_gain", positive_scalar("observer_gain", observer_gain))
        self._set("k_s", _spelled_gain("k_s", k_s))
        self._set("k_theta", _spelled_gain("k_theta", k_theta))
        entries = None
        if per_follower is not None:
            if isinstance(per_follower, (str, bytes, Mapping)) or not isinstance(
                per_follower, Sequence
            ):
                raise InvalidInput(
                    f"per_follower: {type(per_follower).__name__}; expected a list with one "
                    "mapping {'k_s': ..., 'k_theta': ...} per follower"
                )
            entries = []
            for i, entry in enumerate(per_follower):
                if not isinstance(entry, Mapping):
                    raise InvalidInput(
                        f"per_follower[{i}]: {type(entry).__name__}; expected a mapping with "
                        "k_s and/or k_theta"
                    )
                extra = sorted(set(entry) - {"k_s", "k_theta"})
                if extra:
                    raise InvalidInput(
                        f"per_follower[{i}].{extra[0]}: unknown key; expected k_s or k_theta"
                    )
                one = {}
                for key in ("k_s", "k_theta"):
                    if key in entry:
                        gain = entry[key]
                        if isinstance(gain, (list, tuple)):
                            # one follower's gain: a list is just an array here
                            gain = as_float(f"per_follower[{i}].{key}", gain)
                        one[key] = _spelled_gain(f"per_follower[{i}].{key}", gain)
                        if isinstance(one[key], np.ndarray) and one[key].ndim > 2:
                            raise InvalidInput(
                                f"per_follower[{i}].{key}: has {one[key].ndim} dimensions; "
                                f"expected {_GAIN_KINDS}"
                            )
                entries.append(one)
            entries = tuple(entries)
        self._set("per_follower", entries)

    def _arguments(self) -> dict[str, Any]:
        return {
            "observer_gain": self.observer_gain,
            "k_s": self.k_s,
            "k_theta": self.k_theta,
            "per_follower": self.per_follower,
        }

    def resolve(self, dim: int, n_params: list[int]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``Lambda_s`` and ``Lambda_theta`` as the core takes them: a one-element list when
        a gain is shared by every follower (stored once, whatever the formation's size), else
        one matrix per follower."""
        count = len(n_params)
        if self.per_follower is not None and len(self.per_follower) != count:
            raise InvalidInput(
                f"per_follower: {len(self.per_follower)} entries for {count} followers"
            )
        out = []
        for name, sizes in (("k_s", [dim] * count), ("k_theta", list(n_params))):
            shared = getattr(self, name)
            if self.per_follower is None or not any(name in e for e in self.per_follower):
                out.append(_resolve(name, shared, sizes))
                continue
            base = None
            matrices = []
            for i, (entry, size) in enumerate(zip(self.per_follower, sizes)):
                if name in entry:
                    matrices.append(_one_gain(f"per_follower[{i}].{name}", entry[name], size))
                    continue
                if base is None:
                    base = _resolve(name, shared, sizes)
                matrices.append(base[0] if len(base) == 1 else base[i])
            out.append(matrices)
        return out[0], out[1]

    def __repr__(self) -> str:
        extra = "" if self.per_follower is None else f", per_follower=[{len(self.per_follower)}]"
        return (
            f"Controller(observer_gain={self.observer_gain:.6g}, k_s={gain_text(self.k_s)}, "
            f"k_theta={gain_text(self.k_theta)}{extra})"
        )


def gain_text(value: Any) -> str:
    """A gain as stored, in a few characters: ``2 I``, ``diag(1, 3)``, ``array(4, 2, 2)``,
    ``list[2]``."""
    if isinstance(value, tuple) and len(value) == 1:
        value = value[0]  # a list holding one shared gain
    if isinstance(value, float):
        return f"{value:.6g} I"
    if not isinstance(value, np.ndarray):
        return f"list[{len(value)}]"
    if value.ndim == 2 and value.shape[0] == value.shape[1]:
        if np.array_equal(value, np.diag(np.diag(value))):
            return "diag(" + ", ".join(f"{x:.6g}" for x in np.diag(value)) + ")"
    return "array(" + ", ".join(map(str, value.shape)) + ")"


def _positions(name: str, value: Any, names: tuple[str, str]) -> np.ndarray:
    return float_array(name, value, 2, names=names, frozen=True)


def _vectors(name: str, value: Any, count: int) -> Any:
    """Parameter vectors, one per follower: one read-only ``(n_f, r)`` array when they all
    have the same length, else a tuple of read-only vectors."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise InvalidInput(f"{name}: {type(value).__name__}; expected one vector per follower")
    if len(value) != count:
        raise InvalidInput(f"{name}: {len(value)} vectors for {count} followers")
    if isinstance(value, np.ndarray) and value.ndim == 2:
        # one (n_f, r) array: checked as a whole, not row by row (10^6 followers)
        return float_array(name, value, 2, names=("n_followers", "r"), frozen=True)
    rows = [
        float_array(f"{name}[{i}]", x, 1, at_least_1d=True, frozen=True)
        for i, x in enumerate(value)
    ]
    if rows and len({len(r) for r in rows}) == 1:
        return read_only(np.array(rows, dtype=np.float64).reshape(count, len(rows[0])))
    return tuple(rows)


class Initial(Value):
    """The initial condition of the closed loop.

    ``leader_positions`` ``(n_l, d)``, row ``k`` the position of ``formation.leaders[k]``
    (the order the formation's leaders were given in), and ``follower_positions``
    ``(n_f, d)``, followers ascending. At most one of ``follower_velocities`` / ``s``
    (default ``s = 0``, i.e. ``qdot(0) = zeta(0)``), of ``eta_hat`` / ``eta_tilde`` (default
    ``eta_hat = eta0``), and of ``theta_hat`` / ``theta_tilde`` (one vector per follower;
    default ``theta_hat = 0``).

    An immutable value: every array is a read-only copy, so refilling the buffer it was
    built from changes nothing; :meth:`replace` gives a changed, validated copy.
    """

    _FIELDS = (
        "leader_positions",
        "follower_positions",
        "follower_velocities",
        "s",
        "eta_hat",
        "eta_tilde",
        "theta_hat",
        "theta_tilde",
    )

    leader_positions: NDArray[np.float64]
    follower_positions: NDArray[np.float64]
    follower_velocities: NDArray[np.float64] | None
    s: NDArray[np.float64] | None
    eta_hat: NDArray[np.float64] | None
    eta_tilde: NDArray[np.float64] | None
    #: One ``(n_f, r)`` array when every follower has ``r`` parameters, else a tuple.
    theta_hat: Any
    theta_tilde: Any

    def __init__(
        self,
        leader_positions: ArrayLike,
        follower_positions: ArrayLike,
        follower_velocities: ArrayLike | None = None,
        s: ArrayLike | None = None,
        eta_hat: ArrayLike | None = None,
        eta_tilde: ArrayLike | None = None,
        theta_hat: Sequence[ArrayLike] | ArrayLike | None = None,
        theta_tilde: Sequence[ArrayLike] | ArrayLike | None = None,
    ) -> None:
        given = locals()
        for a, b in (
            ("follower_velocities", "s"),
            ("eta_hat", "eta_tilde"),
            ("theta_hat", "theta_tilde"),
        ):
            if given[a] is not None and given[b] is not None:
                raise InvalidInput(f"initial: both {a} and {b} were given; give at most one")
        self._set(
            "leader_positions",
            _positions("leader_positions", leader_positions, ("n_leaders", "d")),
        )
        fp = _positions("follower_positions", follower_positions, ("n_followers", "d"))
        self._set("follower_positions", fp)
        nf, d = fp.shape

        def opt2(name, v, cols=None, what="d"):
            if v is None:
                return None
            shape = (nf, cols)
            return float_array(name, v, 2, shape, names=("n_followers", what), frozen=True)

        self._set("follower_velocities", opt2("follower_velocities", follower_velocities, d))
        self._set("s", opt2("s", s, d))
        self._set("eta_hat", opt2("eta_hat", eta_hat, None, "w"))
        self._set("eta_tilde", opt2("eta_tilde", eta_tilde, None, "w"))
        self._set("theta_hat", _vectors("theta_hat", theta_hat, nf))
        self._set("theta_tilde", _vectors("theta_tilde", theta_tilde, nf))

    @classmethod
    def _trusted(cls, parts: dict[str, Any]) -> Initial:
        """The initial state of a scenario the core has already built and checked."""
        return cls(**{name: parts.get(name) for name in cls._FIELDS})

    def _arguments(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self._FIELDS}

    def __repr__(self) -> str:
        return (
            f"Initial(leaders={self.leader_positions.shape[0]}, "
            f"followers={self.follower_positions.shape[0]})"
        )


class Settings(Value):
    """How a scenario asks to be run: ``t_final``, ``dt``, ``sample_every`` and the safety
    distance of Proposition 1 (``None``: none given). ``Scenario.simulate()`` and
    ``Scenario.certificate()`` use them where no argument is given; scenario files carry
    them in ``[simulation]`` and ``[certificate]``."""

    t_final: float
    dt: float
    sample_every: int
    safety_distance: float | None

    def __init__(
        self,
        t_final: float,
        dt: float,
        sample_every: int = 1,
        safety_distance: float | None = None,
    ) -> None:
        t_final, dt, sample_every = _run_arguments(t_final, dt, sample_every)
        self._set("t_final", t_final)
        self._set("dt", dt)
        self._set("sample_every", sample_every)
        if safety_distance is not None:
            safety_distance = finite_scalar("safety_distance", safety_distance)
            if safety_distance < 0:
                raise InvalidInput(
                    f"safety_distance: {safety_distance:.6g}; expected a number >= 0"
                )
        self._set("safety_distance", safety_distance)

    def _arguments(self) -> dict[str, Any]:
        return {
            "t_final": self.t_final,
            "dt": self.dt,
            "sample_every": self.sample_every,
            "safety_distance": self.safety_distance,
        }

    def __repr__(self) -> str:
        return (
            f"Settings(t_final={self.t_final:.6g}, dt={self.dt:.6g}, "
            f"sample_every={self.sample_every}, safety_distance={self.safety_distance})"
        )


#: The core refuses more than this many steps.
MAX_STEPS = 10**12


def _run_arguments(t_final: Any, dt: Any, sample_every: Any) -> tuple[float, float, int]:
    """``t_final``, ``dt`` and ``sample_every`` checked: finite, ``t_final >= 0`` (0 gives
    the initial state alone), ``0 < dt <= t_final``, an integral ``sample_every >= 1``."""
    t = finite_scalar("t_final", t_final)
    if t < 0:
        raise InvalidInput(f"t_final: {t:.6g}; expected t_final >= 0")
    h = finite_scalar("dt", dt)
    if h <= 0:
        raise InvalidInput(f"dt: {h:.6g}; expected dt > 0")
    if h > t > 0:
        raise InvalidInput(
            f"dt: {h:.6g} exceeds t_final = {t:.6g}; the run would end at t = {h:.6g}, past t_final"
        )
    steps = math.ceil(t / h - 1e-9)
    if steps > MAX_STEPS:
        raise InvalidInput(
            f"dt: t_final / dt = {t / h:.6g} steps; expected at most {MAX_STEPS:.0e}"
        )
    # an integer, not a float that happens to be integral: a run's sampling is not rounded
    if isinstance(sample_every, (float, np.floating)):
        raise InvalidInput(f"sample_every: {sample_every!r}; expected an integer >= 1")
    # any sample_every beyond the step count samples the same steps (the first and last)
    every = integer("sample_every", sample_every, 1)
    return t, h, min(every, 2**62)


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

    def __init__(
        self,
        formation: Formation,
        leader: LeaderSystem,
        models: Model | Sequence[Model],
        controller: Controller,
        initial: Initial,
        settings: Settings | None = None,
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
        i = self.initial
        k_s, k_theta = self._gains
        f = self.formation
        if i.leader_positions.shape != (len(f.leaders), f.dim):
            raise InvalidInput(
                f"initial.leader_positions: shape {i.leader_positions.shape}; expected shape "
                f"({len(f.leaders)}, {f.dim}) (n_leaders, d)"
            )

        def vectors(v):
            return None if v is None else list(v)

        return dict(
            formation=f._core,
            leader=self.leader._core,
            # a shared model crosses once; the core gives it to every follower
            models=(
                [self.models._core]
                if isinstance(self.models, Model)
                else [m._core for m in self.models]
            ),
            observer_gain=self.controller.observer_gain,
            k_s=k_s,
            k_theta=k_theta,
            # row k of the user's leader positions is leaders[k]; the core's are ascending
            leader_positions=f._leader_rows_to_core(i.leader_positions),
            follower_positions=i.follower_positions,
            follower_velocities=i.follower_velocities,
            s=i.s,
            eta_hat=i.eta_hat,
            eta_tilde=i.eta_tilde,
            theta_hat=vectors(i.theta_hat),
            theta_tilde=vectors(i.theta_tilde),
        )

    def simulate(
        self,
        t_final: float | None = None,
        dt: float | None = None,
        sample_every: int | None = None,
        progress: bool | Callable[[int, int], None] | None = None,
        max_output_bytes: int | None = None,
    ) -> Result:
        """Simulates the closed loop with fixed-step RK4; see :func:`bearingrs.simulate`.
        Arguments left out come from the scenario's :class:`Settings`."""
        return simulate(self, t_final, dt, sample_every, progress, max_output_bytes)

    def save(self, path, header: str = ""):
        """Writes the scenario (and its settings, if any) as a TOML scenario file;
        ``header`` becomes a comment at the top. ``Scenario.load`` reads back an equal
        scenario."""
        from . import scenario_file

        return scenario_file.save(self, path, header=header)

    @classmethod
    def load(cls, path) -> Scenario:
        """Reads a TOML scenario file; its run settings are in ``.settings``."""
        from . import scenario_file

        return scenario_file.load(path)[0]

    def check(self, samples: int = 1000) -> CheckReport:
        """Checks every assumption of the paper (Assumptions 1 to 5, realisability of the
        bearings, the target, the observer gain condition of Lemma 3, Properties 2.1 to 2.3
        of every distinct follower model at ``samples`` random states). Print the report
        for a table."""
        items = self._core.check(integer("samples", samples, 1))
        return CheckReport([CheckItem(**i) for i in items])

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
        return Certificate(
            self._core.certificate(finite_scalar("safety_distance", safety_distance))
        )

    def __repr__(self) -> str:
        return (
            f"Scenario({self.formation!r}, {self.leader!r}, followers={self.formation.n_followers})"
        )

    def _repr_html_(self) -> str:
        from ._html import scenario_html

        return scenario_html(self)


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
) -> Result:
    """Simulates the closed loop of ``scenario`` with fixed-step RK4.

    ``ceil(t_final / dt)`` steps of exactly ``dt`` (``dt <= t_final``); every
    ``sample_every``-th step and the last are recorded. Arguments left out (``None``) come
    from ``scenario.settings``; ``sample_every`` defaults to 1 without settings.
    ``progress``: ``None`` shows a bar on a terminal for runs longer than a second,
    ``False`` none, or a callable ``progress(step, total)``. The GIL is released while the
    core runs; Ctrl-C stops the run with :class:`SimulationInterrupted`. A run whose state
    becomes non-finite raises :class:`SimulationDiverged` with ``time``, ``follower``,
    ``suggested_dt`` and the partial ``result``.
    """
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"scenario: {type(scenario).__name__}; expected a Scenario")
    settings = scenario.settings
    for name, value in (("t_final", t_final), ("dt", dt)):
        if value is None and settings is None:
            raise InvalidInput(
                f"{name}: not given, and the scenario has no settings; give "
                f"simulate(t_final, dt) or Scenario(..., settings=br.Settings(t_final, dt))"
            )
    if settings is not None:
        t_final = settings.t_final if t_final is None else t_final
        dt = settings.dt if dt is None else dt
        sample_every = settings.sample_every if sample_every is None else sample_every
    t_final, dt, sample_every = _run_arguments(
        t_final, dt, 1 if sample_every is None else sample_every
    )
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
