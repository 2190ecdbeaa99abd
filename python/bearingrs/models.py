"""Euler-Lagrange follower models, evaluated by the Rust core.

Every model has ``theta`` (true parameters), ``dim``, ``n_params`` and the matrices of
``M(q) qdd + C(q, qd) qd + D qd = tau`` with the regressor of Property 2.2,
``Y(q, qd, zeta, zeta_dot) theta = M zeta_dot + C zeta + D qd``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _core
from ._arrays import float_array, integer
from ._value import Value, read_only
from .errors import InvalidInput

SEED_THETA = (2.35, 0.16, -0.16, -0.08, 0.3, 0.1, 0.08, 0.5)
CONSISTENT_THETA = (2.35, 0.16, 0.3, 0.1, 0.5)


class Model(Value):
    """Base of the follower models; use a subclass. A model is an immutable value:
    ``==`` by kind, dimension and ``theta``, picklable, :meth:`replace` for a changed copy."""

    kind: str = ""
    #: How many parameters the kind has (``None``: any).
    _n_params: int | None = None

    def __init__(self, dim: int, theta: Sequence[float]) -> None:
        d = integer("dim", dim, 1)
        t = float_array("theta", theta, 1, at_least_1d=True, names=("r",))
        if self._n_params is not None and t.size != self._n_params:
            raise InvalidInput(
                f"theta: {t.size} values; {type(self).__name__} has {self._n_params} parameters"
            )
        self._set("_core", _core.Model(self.kind, d, [float(x) for x in t]))

    @property
    def theta(self) -> np.ndarray:
        """True parameters (read-only)."""
        return read_only(np.array(self._core.theta))

    @property
    def dim(self) -> int:
        """Configuration dimension ``d``."""
        return self._core.dim

    @property
    def n_params(self) -> int:
        """Number of parameters ``r``."""
        return self._core.n_params

    @property
    def inertia_lower_bound(self) -> float:
        """``inf_q lambda_min(M(q))`` (the paper's ``m_i``)."""
        return self._core.inertia_lower_bound

    def _v(self, name: str, x: Any) -> np.ndarray:
        return float_array(name, x, 1, (self.dim,))

    def inertia(self, q: Any) -> np.ndarray:
        """``M(q)``."""
        return self._core.inertia(self._v("q", q))

    def inertia_rate(self, q: Any, qdot: Any) -> np.ndarray:
        """``dM/dt`` along ``qdot``."""
        return self._core.inertia_rate(self._v("q", q), self._v("qdot", qdot))

    def coriolis(self, q: Any, qdot: Any) -> np.ndarray:
        """``C(q, qdot)``."""
        return self._core.coriolis(self._v("q", q), self._v("qdot", qdot))

    def damping(self, q: Any) -> np.ndarray:
        """``D(q)``."""
        return self._core.damping(self._v("q", q))

    def regressor(self, q: Any, qdot: Any, zeta: Any, zeta_dot: Any) -> np.ndarray:
        """``Y(q, qdot, zeta, zeta_dot)``, shape ``(d, r)``."""
        return self._core.regressor(
            self._v("q", q),
            self._v("qdot", qdot),
            self._v("zeta", zeta),
            self._v("zeta_dot", zeta_dot),
        )

    def acceleration(self, q: Any, qdot: Any, tau: Any) -> np.ndarray:
        """``qdd = M^{-1} (tau - C qdot - D qdot)``."""
        return self._core.acceleration(self._v("q", q), self._v("qdot", qdot), self._v("tau", tau))[
            :, 0
        ]

    def _spec(self) -> tuple[str, list[float]]:
        return self.kind, list(self._core.theta)

    def _arguments(self) -> dict[str, Any]:
        return {"theta": tuple(float(x) for x in self._core.theta)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(theta={[float(x) for x in np.round(self.theta, 6)]})"


class SeedPlanar(Model):
    """The seed paper's planar model (d = 2) with ``M``, ``C``, ``D`` exactly as printed:

    ``M = [[a + b cos q2, 0], [0, m2]]``, ``C = [[c11 sin q2 qd2, c12 sin q2 qd1],
    [c21 sin q2 qd1, 0]]``, ``D = diag(d1, d2)``, with
    ``theta = (a, b, c11, c12, d1, m2, c21, d2)`` in the seed's order, default
    ``(2.35, 0.16, -0.16, -0.08, 0.3, 0.1, 0.08, 0.5)``.

    The printed ``C_11`` is twice the Christoffel value, so ``dM/dt - 2C`` is not
    skew-symmetric (Property 2.3 fails); the regressor uses ``zeta`` where the seed prints
    ``zeta_dot`` in its Coriolis columns (see docs/seed-errata.md).
    """

    kind = "seed_planar"
    _n_params = 8

    def __init__(self, theta: Sequence[float] | None = None) -> None:
        super().__init__(2, SEED_THETA if theta is None else theta)


class ConsistentPlanar(Model):
    """The seed's planar inertia with the Christoffel Coriolis matrix (d = 2):
    ``C = (b/2) sin q2 [[-qd2, -qd1], [qd1, 0]]``, so every EL property holds.
    ``theta = (a, b, d1, m2, d2)``, default ``(2.35, 0.16, 0.3, 0.1, 0.5)``."""

    kind = "consistent_planar"
    _n_params = 5

    def __init__(self, theta: Sequence[float] | None = None) -> None:
        super().__init__(2, CONSISTENT_THETA if theta is None else theta)


class PointMass(Model):
    """A point mass in any dimension: ``M = m I``, ``C = 0``, ``D = c I``,
    ``theta = (m, c)``, ``Y = [zeta_dot, qdot]``."""

    kind = "point_mass"
    _n_params = 2

    def __init__(self, dim: int, mass: float, damping: float = 0.0) -> None:
        super().__init__(dim, (mass, damping))

    def _arguments(self) -> dict[str, Any]:
        mass, damping = self._core.theta
        return {"dim": self.dim, "mass": float(mass), "damping": float(damping)}

    def __repr__(self) -> str:
        mass, damping = self._core.theta
        return f"PointMass(dim={self.dim}, mass={mass:.6g}, damping={damping:.6g})"


def from_spec(kind: str, theta: Sequence[float], dim: int | None = None) -> Model:
    """A model from its kind name and parameters (used by scenario files)."""
    if kind == "seed_planar":
        return SeedPlanar(theta)
    if kind == "consistent_planar":
        return ConsistentPlanar(theta)
    if kind == "point_mass":
        if dim is None:
            raise InvalidInput("dim: a point-mass model needs its dimension")
        t = float_array("theta", theta, 1, at_least_1d=True, names=("r",))
        if t.size != 2:
            raise InvalidInput(f"theta: {t.size} values; a point mass has exactly 2 (m, c)")
        return PointMass(dim, t[0], t[1])
    raise InvalidInput(
        f"kind: unknown model kind {kind!r}; expected seed_planar, consistent_planar or point_mass"
    )


__all__ = ["ConsistentPlanar", "Model", "PointMass", "SeedPlanar", "from_spec"]
