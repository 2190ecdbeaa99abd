"""Euler-Lagrange follower models, evaluated by the Rust core.

Every model has ``theta`` (true parameters), ``dim``, ``n_params`` and the matrices of
``M(q) qdd + C(q, qd) qd + D(q, qd) qd + g(q) = tau`` with the regressor of Property 2.2,
``Y(q, qd, zeta, zeta_dot) theta = M zeta_dot + C zeta + D qd + g``.

A subclass with a ``kind`` registers itself: scenario files (:func:`from_spec`), sweeps and
the NumPy reference (:mod:`bearingrs.reference`, through the class's ``_reference_*``
methods) find it by that name.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _core
from ._arrays import finite_scalar, float_array, integer
from ._value import Value, read_only
from .errors import InvalidInput

# the core's defaults (their one home), as tuples of floats
SEED_THETA: tuple[float, ...] = tuple(_core.SEED_THETA)
CONSISTENT_THETA: tuple[float, ...] = tuple(_core.CONSISTENT_THETA)


#: Every model class with a kind, by kind name (filled as the classes are defined).
_REGISTRY: dict[str, type[Model]] = {}


class Model(Value):
    """Base of the follower models; use a subclass. A model is an immutable value:
    ``==`` by kind, dimension and ``theta``, picklable, :meth:`replace` for a changed copy."""

    kind: str = ""
    #: How many parameters the kind has (``None``: any).
    _n_params: int | None = None
    #: The configuration dimension of every model of the kind (``None``: any).
    _dim: int | None = None
    #: The parameters a scenario file's entry without ``theta`` gets.
    _default_theta: tuple[float, ...] = (1.0, 0.0)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            if cls.kind in _REGISTRY:
                raise TypeError(f"model kind {cls.kind!r} is already registered")
            _REGISTRY[cls.kind] = cls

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

    @property
    def inertia_upper_bound(self) -> float | None:
        """``sup_q lambda_max(M(q))``, or ``None`` for a kind that does not state it (the
        sets a design or a sandwich certifies over positions need it when ``s(0) != 0``)."""
        bound = self._inertia_upper_bound(self.theta)
        return None if bound is None else float(bound)

    @staticmethod
    def _inertia_upper_bound(theta: np.ndarray) -> float | None:
        return None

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

    def damping(self, q: Any, qdot: Any = None) -> np.ndarray:
        """``D(q, qdot)`` (``qdot`` defaults to 0; only velocity-dependent damping reads it)."""
        qd = np.zeros(self.dim) if qdot is None else qdot
        return self._core.damping(self._v("q", q), self._v("qdot", qd))

    def restoring(self, q: Any) -> np.ndarray:
        """The restoring force ``g(q)`` (weight, buoyancy), shape ``(d,)``."""
        return self._core.restoring(self._v("q", q))[:, 0]

    def regressor(self, q: Any, qdot: Any, zeta: Any, zeta_dot: Any) -> np.ndarray:
        """``Y(q, qdot, zeta, zeta_dot)``, shape ``(d, r)``."""
        return self._core.regressor(
            self._v("q", q),
            self._v("qdot", qdot),
            self._v("zeta", zeta),
            self._v("zeta_dot", zeta_dot),
        )

    def acceleration(self, q: Any, qdot: Any, tau: Any) -> np.ndarray:
        """``qdd = M^{-1} (tau - C qdot - D qdot - g)``."""
        return self._core.acceleration(self._v("q", q), self._v("qdot", qdot), self._v("tau", tau))[
            :, 0
        ]

    @classmethod
    def _from_theta(cls, theta: Sequence[float], dim: int | None) -> Model:
        """The model of this kind with parameters ``theta`` (a scenario file's entry)."""
        return cls(theta)  # type: ignore[call-arg]

    # The NumPy reference of the model, independent of the Rust core, batched over g agents
    # sharing the kind: q, qd, z, zd are (d, g), theta is (r, g); matrices are (d, d, g).
    @staticmethod
    def _reference_matrices(theta: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple:
        """``(M, C, D, g)``: three ``(d, d, g)`` matrices and the ``(d, g)`` restoring force."""
        raise NotImplementedError

    @staticmethod
    def _reference_regressor(
        q: np.ndarray, qd: np.ndarray, z: np.ndarray, zd: np.ndarray
    ) -> np.ndarray:
        """``Y`` ``(d, r, g)`` with ``Y theta = M zd + C z + D qd + g``."""
        raise NotImplementedError

    @classmethod
    def _reference_dynamics(cls, theta: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple:
        """``diag(M)`` and ``C qd + D qd + g``, both ``(d, g)`` (the reference's acceleration
        solve needs a diagonal ``M``); models write it out where the generic product is slow."""
        M, C, D, g = cls._reference_matrices(theta, q, qd)
        return np.einsum("aag->ag", M), np.einsum("abg,bg->ag", C + D, qd) + g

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
    _dim = 2
    _default_theta = SEED_THETA

    def __init__(self, theta: Sequence[float] | None = None) -> None:
        super().__init__(2, SEED_THETA if theta is None else theta)

    @staticmethod
    def _coefficients(theta: np.ndarray) -> tuple:
        """``(a, b, k1, k2, k3, d1, m2, d2)``: ``C = [[k1 s qd2, k2 s qd1], [k3 s qd1, 0]]``."""
        a, b, k1, k2, d1, m2, k3, d2 = theta
        return a, b, k1, k2, k3, d1, m2, d2

    @classmethod
    def _inertia_upper_bound(cls, theta: np.ndarray) -> float:  # type: ignore[override]
        # M = diag(a + b cos q2, m2)
        a, b, *_, m2, _ = cls._coefficients(theta)
        return max(a + abs(b), m2)

    @classmethod
    def _reference_matrices(cls, theta, q, qd):  # type: ignore[override]
        a, b, k1, k2, k3, d1, m2, d2 = cls._coefficients(theta)
        g = q.shape[1]
        s2, c2 = np.sin(q[1]), np.cos(q[1])
        M, C, D = np.zeros((2, 2, g)), np.zeros((2, 2, g)), np.zeros((2, 2, g))
        M[0, 0] = a + b * c2
        M[1, 1] = m2
        C[0, 0] = k1 * s2 * qd[1]
        C[0, 1] = k2 * s2 * qd[0]
        C[1, 0] = k3 * s2 * qd[0]
        D[0, 0] = d1
        D[1, 1] = d2
        return M, C, D, np.zeros((2, g))

    @classmethod
    def _reference_dynamics(cls, theta, q, qd):
        a, b, k1, k2, k3, d1, m2, d2 = cls._coefficients(theta)
        s2 = np.sin(q[1])
        mdiag = np.empty_like(q)
        mdiag[0] = a + b * np.cos(q[1])
        mdiag[1] = m2
        h = np.empty_like(q)
        h[0] = (k1 + k2) * s2 * qd[0] * qd[1] + d1 * qd[0]
        h[1] = k3 * s2 * qd[0] * qd[0] + d2 * qd[1]
        return mdiag, h

    @staticmethod
    def _reference_regressor(q, qd, z, zd):
        s2, c2 = np.sin(q[1]), np.cos(q[1])
        Y = np.zeros((2, 8, q.shape[1]))
        Y[0, 0] = zd[0]
        Y[0, 1] = c2 * zd[0]
        Y[0, 2] = s2 * qd[1] * z[0]
        Y[0, 3] = s2 * qd[0] * z[1]
        Y[0, 4] = qd[0]
        Y[1, 5] = zd[1]
        Y[1, 6] = s2 * qd[0] * z[0]
        Y[1, 7] = qd[1]
        return Y


class ConsistentPlanar(Model):
    """The seed's planar inertia with the Christoffel Coriolis matrix (d = 2):
    ``C = (b/2) sin q2 [[-qd2, -qd1], [qd1, 0]]``, so every EL property holds.
    ``theta = (a, b, d1, m2, d2)``, default ``(2.35, 0.16, 0.3, 0.1, 0.5)``."""

    kind = "consistent_planar"
    _n_params = 5
    _dim = 2
    _default_theta = CONSISTENT_THETA

    def __init__(self, theta: Sequence[float] | None = None) -> None:
        super().__init__(2, CONSISTENT_THETA if theta is None else theta)

    # The reference is the printed model's with the Christoffel Coriolis coefficients
    # (k1, k2, k3) = (-b/2, -b/2, b/2).
    @staticmethod
    def _coefficients(theta: np.ndarray) -> tuple:
        a, b, d1, m2, d2 = theta
        return a, b, -0.5 * b, -0.5 * b, 0.5 * b, d1, m2, d2

    _inertia_upper_bound = classmethod(SeedPlanar._inertia_upper_bound.__func__)  # type: ignore[attr-defined]
    _reference_matrices = classmethod(SeedPlanar._reference_matrices.__func__)  # type: ignore[attr-defined]
    _reference_dynamics = classmethod(SeedPlanar._reference_dynamics.__func__)  # type: ignore[attr-defined]

    @staticmethod
    def _reference_regressor(q, qd, z, zd):
        s2, c2 = np.sin(q[1]), np.cos(q[1])
        Y = np.zeros((2, 5, q.shape[1]))
        Y[0, 0] = zd[0]
        Y[0, 1] = c2 * zd[0] - 0.5 * s2 * (qd[1] * z[0] + qd[0] * z[1])
        Y[0, 2] = qd[0]
        Y[1, 1] = 0.5 * s2 * qd[0] * z[0]
        Y[1, 3] = zd[1]
        Y[1, 4] = qd[1]
        return Y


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

    @classmethod
    def _from_theta(cls, theta: Sequence[float], dim: int | None) -> Model:
        if dim is None:
            raise InvalidInput("dim: a point-mass model needs its dimension")
        t = float_array("theta", theta, 1, at_least_1d=True, names=("r",))
        if t.size != 2:
            raise InvalidInput(f"theta: {t.size} values; a point mass has exactly 2 (m, c)")
        return cls(dim, t[0], t[1])

    @staticmethod
    def _inertia_upper_bound(theta: np.ndarray) -> float:
        return float(theta[0])

    @staticmethod
    def _reference_matrices(theta, q, qd):
        d, g = q.shape
        eye = np.eye(d)[:, :, None]
        return eye * theta[0], np.zeros((d, d, g)), eye * theta[1], np.zeros((d, g))

    @staticmethod
    def _reference_dynamics(theta, q, qd):
        return np.broadcast_to(theta[0], q.shape), theta[1] * qd

    @staticmethod
    def _reference_regressor(q, qd, z, zd):
        return np.stack([zd, qd], axis=1)


class MarineVehicle(Model):
    """The translational dynamics of a marine vehicle in 3-D (Fossen's form, third axis up):
    ``M = diag(m_i + a_i)`` (rigid-body plus added mass), ``C = 0``,
    ``D(qdot) = diag(d_l,i + d_q,i |qdot_i|)`` (linear plus quadratic damping) and
    ``g = (0, 0, W - B)`` (weight minus buoyancy).

    ``theta = (m_1 + a_1, m_2 + a_2, m_3 + a_3, d_l,1..3, d_q,1..3, W - B)`` (10 values) and
    ``Y theta = M zeta_dot + D(qdot) qdot + g``: row ``i`` of ``Y`` holds ``zeta_dot_i``,
    ``qdot_i`` and ``|qdot_i| qdot_i`` in columns ``i``, ``3 + i``, ``6 + i``, row 3 a 1 in
    column 9. ``mass`` is one number or one per axis, the others one per axis or one for all.
    Mass and added mass enter the dynamics only as their sum, so the value holds the sums:
    ``MarineVehicle(25, 5) == MarineVehicle(30)``.
    """

    kind = "marine_vehicle"
    _n_params = 10
    _dim = 3
    _default_theta = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __init__(
        self,
        mass: Any,
        added_mass: Any = 0.0,
        linear_damping: Any = 0.0,
        quadratic_damping: Any = 0.0,
        weight_minus_buoyancy: float = 0.0,
    ) -> None:
        def axes(name: str, value: Any) -> np.ndarray:
            # real numbers only (no booleans or strings), finite, one or one per axis
            v = float_array(name, value, 1, at_least_1d=True, names=("axes",))
            if v.shape == (1,):
                v = np.full(3, v[0])
            if v.shape != (3,):
                raise InvalidInput(f"{name}: shape {v.shape}; expected a number or 3 values")
            return v

        m, a = axes("mass", mass), axes("added_mass", added_mass)
        dl, dq = (
            axes("linear_damping", linear_damping),
            axes("quadratic_damping", quadratic_damping),
        )
        for name, v, least in (
            ("mass", m, "> 0"),
            ("added_mass", a, ">= 0"),
            ("linear_damping", dl, ">= 0"),
            ("quadratic_damping", dq, ">= 0"),
        ):
            bad = v <= 0 if least == "> 0" else v < 0
            if np.any(bad):
                k = int(np.argmax(bad))
                raise InvalidInput(f"{name}[{k}]: {v[k]}; expected {least}")
        wb = finite_scalar("weight_minus_buoyancy", weight_minus_buoyancy)
        super().__init__(3, [*(m + a), *dl, *dq, wb])

    @classmethod
    def _from_theta(cls, theta: Sequence[float], dim: int | None) -> Model:
        t = float_array("theta", theta, 1, at_least_1d=True, names=("r",))
        if t.size != 10:
            raise InvalidInput(f"theta: {t.size} values; MarineVehicle has 10 parameters")
        return cls(t[:3], 0.0, t[3:6], t[6:9], t[9])

    def _arguments(self) -> dict[str, Any]:
        t = [float(x) for x in self._core.theta]
        return {
            "mass": tuple(t[:3]),
            "linear_damping": tuple(t[3:6]),
            "quadratic_damping": tuple(t[6:9]),
            "weight_minus_buoyancy": t[9],
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._arguments().items())
        return f"MarineVehicle({args})"

    @staticmethod
    def _inertia_upper_bound(theta: np.ndarray) -> float:
        return float(np.max(theta[:3]))

    @staticmethod
    def _reference_matrices(theta, q, qd):
        g = q.shape[1]
        M, C, D = np.zeros((3, 3, g)), np.zeros((3, 3, g)), np.zeros((3, 3, g))
        for i in range(3):
            M[i, i] = theta[i]
            D[i, i] = theta[3 + i] + theta[6 + i] * np.abs(qd[i])
        gv = np.zeros((3, g))
        gv[2] = theta[9]
        return M, C, D, gv

    @staticmethod
    def _reference_regressor(q, qd, z, zd):
        Y = np.zeros((3, 10, q.shape[1]))
        for i in range(3):
            Y[i, i] = zd[i]
            Y[i, 3 + i] = qd[i]
            Y[i, 6 + i] = np.abs(qd[i]) * qd[i]
        Y[2, 9] = 1.0
        return Y


def model_class(kind: str) -> type[Model]:
    """The registered model class of kind ``kind``."""
    try:
        return _REGISTRY[kind]
    except KeyError:
        raise InvalidInput(
            f"kind: unknown model kind {kind!r}; expected one of {', '.join(_REGISTRY)}"
        ) from None


def kinds() -> tuple[str, ...]:
    """The registered model kinds, in the order their classes were defined."""
    return tuple(_REGISTRY)


def from_spec(kind: str, theta: Sequence[float], dim: int | None = None) -> Model:
    """A model from its kind name and parameters (used by scenario files)."""
    if not isinstance(kind, str):
        raise InvalidInput(f"kind: {kind!r}; expected one of {', '.join(_REGISTRY)}")
    return model_class(kind)._from_theta(theta, dim)


__all__ = [
    "ConsistentPlanar",
    "MarineVehicle",
    "Model",
    "PointMass",
    "SeedPlanar",
    "from_spec",
    "kinds",
    "model_class",
]
