"""The leader exosystem ``eta_dot = S eta``, ``v_c = F eta``."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._arrays import finite_scalar, float_array
from ._value import Value, read_only


class LeaderSystem(Value):
    """The leader system shared by every leader: ``eta_dot = S eta``, ``v_c = F eta``.

    An immutable value (``==`` by value, picklable, :meth:`replace` for a changed copy);
    ``S``, ``F`` and ``eta0`` are read-only copies of what was given.

    Parameters
    ----------
    S : (w, w) array-like
    F : (d, w) array-like
    eta0 : (w,) array-like
        ``eta(0)``.
    """

    S: NDArray[np.float64]
    F: NDArray[np.float64]
    eta0: NDArray[np.float64]

    def __init__(self, S: ArrayLike, F: ArrayLike, eta0: ArrayLike) -> None:
        s = float_array("S", S, 2, names=("w", "w"), frozen=True)
        f = float_array("F", F, 2, names=("d", "w"), frozen=True)
        e = float_array("eta0", eta0, 1, at_least_1d=True, names=("w",), frozen=True)
        self._set("_core", _core.LeaderSystem(s, f, e))
        self._set("S", s)
        self._set("F", f)
        self._set("eta0", e)

    def _arguments(self) -> dict[str, Any]:
        return {"S": self.S, "F": self.F, "eta0": self.eta0}

    @property
    def w(self) -> int:
        """State dimension."""
        return self._core.w

    @property
    def dim(self) -> int:
        """Output (velocity) dimension."""
        return self._core.dim

    @classmethod
    def from_statespace(cls, system: Any, eta0: Any) -> LeaderSystem:
        """The leader system of an autonomous continuous-time state-space system
        (``control.StateSpace`` or ``scipy.signal.StateSpace``): ``S = A``, ``F = C``.
        A system whose inputs move its state (``B != 0``), with feedthrough (``D != 0``) or
        in discrete time is refused with the reason."""
        from ._interop import leader_parts

        S, F = leader_parts(system)
        return cls(S, F, eta0)

    def to_statespace(self, library: str = "control") -> Any:
        """The leader system as ``A = S``, ``C = F`` with no inputs: a
        ``control.StateSpace`` (``library="control"``, optional dependency python-control) or
        a ``scipy.signal.StateSpace`` (``"scipy"``, with one zero input, since SciPy needs
        one)."""
        from ._interop import statespace

        return statespace(self, library)

    def riccati(self) -> np.ndarray:
        """``P`` solving ``P S^T + S P - P F^T F P + I = 0`` (symmetric positive definite,
        with ``S^T - F^T F P`` Hurwitz). Raises :class:`~bearingrs.RiccatiError` when none
        exists."""
        return read_only(self._core.riccati()["P"])

    def riccati_report(self) -> dict:
        """``P`` with its relative residual, closed-loop spectral abscissa and iterations."""
        return self._core.riccati()

    def detectability(self) -> tuple[bool, tuple[float, float] | None]:
        """PBH test of ``(S, F)``: ``(True, None)`` or ``(False, (re, im))`` of an unstable,
        unobservable eigenvalue."""
        return self._core.detectability()

    def state(self, t: float) -> np.ndarray:
        """``eta(t) = exp(S t) eta0``."""
        return read_only(self._core.state(finite_scalar("t", t)))

    def velocity(self, t: float) -> np.ndarray:
        """``v_c(t) = F eta(t)``."""
        return read_only(self._core.velocity(finite_scalar("t", t)))

    def __repr__(self) -> str:
        return f"LeaderSystem(w={self.w}, d={self.dim})"
