"""How a scenario asks to be run: the time span, the step, the sampling and the safety
distance, and the checks a run's arguments pass."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._arrays import finite_scalar, integer
from ._value import Value
from .errors import InvalidInput

#: The core refuses more than this many steps.
MAX_STEPS = 10**12


def _resolve_run(
    settings: Any, t_final: Any, dt: Any, sample_every: Any, give: str
) -> tuple[float, float, int]:
    """A call's run arguments, those left out (``None``) taken from the scenario's
    ``settings``, checked by :func:`_run_arguments`; ``give`` says how to give them when
    neither has them."""
    for name, value in (("t_final", t_final), ("dt", dt)):
        if value is None and settings is None:
            raise InvalidInput(f"{name}: not given, and the scenario has no settings; give {give}")
    if settings is not None:
        t_final = settings.t_final if t_final is None else t_final
        dt = settings.dt if dt is None else dt
        sample_every = settings.sample_every if sample_every is None else sample_every
    return _run_arguments(t_final, dt, 1 if sample_every is None else sample_every)


#: The integration methods.
METHODS = ("rk4", "dopri5")
#: Tolerances of dopri5 when neither the call nor the settings give them.
DEFAULT_RTOL, DEFAULT_ATOL = 1e-6, 1e-9


def _check_method(method: Any, rtol: Any, atol: Any) -> tuple[str, float, float]:
    """``method`` one of :data:`METHODS`; ``rtol`` 0 or in ``[1e-14, 1)``; ``atol >= 0``;
    not both tolerances 0."""
    if method not in METHODS:
        raise InvalidInput(f"method: {method!r}; expected one of {', '.join(map(repr, METHODS))}")
    rtol = finite_scalar("rtol", rtol)
    if not (rtol == 0 or 1e-14 <= rtol < 1):
        raise InvalidInput(f"rtol: {rtol:.6g}; expected 0 or a value in [1e-14, 1)")
    atol = finite_scalar("atol", atol)
    if atol < 0:
        raise InvalidInput(f"atol: {atol:.6g}; expected a value >= 0")
    if rtol == 0 and atol == 0:
        raise InvalidInput("atol: 0 with rtol = 0; at least one tolerance must be > 0")
    return str(method), rtol, atol


def _resolve_method(settings: Any, method: Any, rtol: Any, atol: Any) -> tuple[str, float, float]:
    """A call's method and tolerances, those left out taken from ``settings``."""
    method = method if method is not None else getattr(settings, "method", "rk4")
    rtol = rtol if rtol is not None else getattr(settings, "rtol", DEFAULT_RTOL)
    atol = atol if atol is not None else getattr(settings, "atol", DEFAULT_ATOL)
    return _check_method(method, rtol, atol)


def check_times(t_eval: Any) -> list[float] | None:
    """``t_eval``: ``None`` or a 1-D sequence of finite times (their order and range are
    checked against a run's span)."""
    if t_eval is None:
        return None
    times = np.asarray(t_eval)
    if times.dtype == object or not np.issubdtype(times.dtype, np.number) or times.ndim != 1:
        raise InvalidInput(f"t_eval: expected a 1-D sequence of times, got {t_eval!r:.80}")
    if np.iscomplexobj(times):
        raise InvalidInput("t_eval: complex times; expected real ones")
    return [finite_scalar(f"t_eval[{k}]", t) for k, t in enumerate(times)]


def _check_diagnostics(diagnostics: Any) -> None:
    """``diagnostics`` of a run: ``None``, ``True`` or ``False``."""
    if not (diagnostics is None or isinstance(diagnostics, (bool, np.bool_))):
        raise InvalidInput(f"diagnostics: {diagnostics!r}; expected None, True or False")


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
    steps = _core.step_count(t, h)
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


class Settings(Value):
    """How a scenario asks to be run: ``t_final``, ``dt``, ``sample_every``, the safety
    distance of Proposition 1 (``None``: none given) and the integration ``method``
    (``"rk4"``, or ``"dopri5"`` with ``rtol`` and ``atol``; ``dt`` is then the largest
    step), the output times ``t_eval``, the ``events`` to locate and whether RK4's error
    is estimated (``estimate_error``). ``Scenario.simulate()`` and
    ``Scenario.certificate()`` use them where no argument is given; scenario files carry
    them in ``[simulation]``, ``[[events]]`` and ``[certificate]``."""

    t_final: float
    dt: float
    sample_every: int
    safety_distance: float | None
    method: str
    rtol: float
    atol: float
    t_eval: tuple[float, ...] | None
    events: tuple[Any, ...]
    estimate_error: bool

    def __init__(
        self,
        t_final: float,
        dt: float,
        sample_every: int = 1,
        safety_distance: float | None = None,
        method: str = "rk4",
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        t_eval: Any = None,
        events: Any = (),
        estimate_error: bool = False,
    ) -> None:
        from .events import check_events

        t_final, dt, sample_every = _run_arguments(t_final, dt, sample_every)
        method, rtol, atol = _check_method(method, rtol, atol)
        times = check_times(t_eval)
        if times is not None:
            end = _core.step_count(t_final, dt) * dt
            for k, t in enumerate(times):
                if not 0 <= t <= end or (k and t <= times[k - 1]):
                    raise InvalidInput(
                        f"t_eval[{k}]: {t:.6g}; expected increasing times in [0, {end:.6g}]"
                    )
        watched = tuple(check_events(events, 2**62))
        if not isinstance(estimate_error, (bool, np.bool_)):
            raise InvalidInput(f"estimate_error: {estimate_error!r}; expected True or False")
        if estimate_error and method != "rk4":
            raise InvalidInput("estimate_error: the global error is estimated for RK4 runs")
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
        self._set("method", method)
        self._set("rtol", rtol)
        self._set("atol", atol)
        self._set("t_eval", None if times is None else tuple(times))
        self._set("events", watched)
        self._set("estimate_error", bool(estimate_error))

    def _arguments(self) -> dict[str, Any]:
        return {
            "t_final": self.t_final,
            "dt": self.dt,
            "sample_every": self.sample_every,
            "safety_distance": self.safety_distance,
            "method": self.method,
            "rtol": self.rtol,
            "atol": self.atol,
            "t_eval": self.t_eval,
            "events": self.events,
            "estimate_error": self.estimate_error,
        }

    def __repr__(self) -> str:
        method = (
            ""
            if self.method == "rk4"
            else f", method={self.method!r}, rtol={self.rtol:.3g}, atol={self.atol:.3g}"
        )
        return (
            f"Settings(t_final={self.t_final:.6g}, dt={self.dt:.6g}, "
            f"sample_every={self.sample_every}, safety_distance={self.safety_distance}"
            f"{method})"
        )
