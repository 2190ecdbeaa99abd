"""The leader exosystem ``eta_dot = S eta``, ``v_c = F eta``."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._arrays import finite_scalar, float_array


class LeaderSystem:
    """The leader system shared by every leader: ``eta_dot = S eta``, ``v_c = F eta``.

    Parameters
    ----------
    S : (w, w) array-like
    F : (d, w) array-like
    eta0 : (w,) array-like
        ``eta(0)``.
    """

    def __init__(self, S: Any, F: Any, eta0: Any):
        s = float_array("S", S, 2)
        f = float_array("F", F, 2)
        e = float_array("eta0", eta0, 1, at_least_1d=True)
        self._core = _core.LeaderSystem(s, f, e)
        self.S, self.F, self.eta0 = s, f, e

    @property
    def w(self) -> int:
        """State dimension."""
        return self._core.w

    @property
    def dim(self) -> int:
        """Output (velocity) dimension."""
        return self._core.dim

    def riccati(self) -> np.ndarray:
        """``P`` solving ``P S^T + S P - P F^T F P + I = 0`` (symmetric positive definite,
        with ``S^T - F^T F P`` Hurwitz). Raises :class:`RiccatiError` when none exists."""
        return self._core.riccati()["P"]

    def riccati_report(self) -> dict:
        """``P`` with its relative residual, closed-loop spectral abscissa and iterations."""
        return self._core.riccati()

    def detectability(self) -> tuple[bool, tuple[float, float] | None]:
        """PBH test of ``(S, F)``: ``(True, None)`` or ``(False, (re, im))`` of an unstable,
        unobservable eigenvalue."""
        return self._core.detectability()

    def state(self, t: float) -> np.ndarray:
        """``eta(t) = exp(S t) eta0``."""
        return self._core.state(finite_scalar("t", t))

    def velocity(self, t: float) -> np.ndarray:
        """``v_c(t) = F eta(t)``."""
        return self._core.velocity(finite_scalar("t", t))

    def __repr__(self) -> str:
        return f"LeaderSystem(w={self.w}, d={self.dim})"
