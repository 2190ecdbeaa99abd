"""Sets of values a search or a sample ranges over: boxes and balls of a scenario field,
each with a map from the unit cube, where an optimiser works, onto the set.

A set is a value (immutable, comparable, picklable). Its ``lo``, ``hi``, ``radius`` are
numbers or arrays; :meth:`Box.shaped` (and :meth:`Ball.shaped`) gives the same set for a
field of a given shape, which is what :func:`bearingrs.falsify` does with the field's shape
in the scenario. ``around="target"`` (for ``initial.follower_positions`` only) makes the
set one of offsets from the followers' target positions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._value import Value, read_only
from .errors import InvalidInput

__all__ = ["AROUND", "Ball", "Box"]

#: What a set may be centred on: ``None`` (the values themselves) or ``"target"`` (offsets
#: from the followers' target positions, for ``initial.follower_positions``).
AROUND = (None, "target")


def _around(value: Any) -> str | None:
    if value is not None and not isinstance(value, str):
        raise InvalidInput(f"around: {value!r}; expected None or 'target'")
    if value not in AROUND:
        raise InvalidInput(f"around: {value!r}; expected None or 'target'")
    return value


def _finite(name: str, value: Any) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: {value!r} is not a number or an array of numbers") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{name}: {value!r}; expected finite numbers")
    return arr


def _shape(value: Any) -> tuple[int, ...]:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = (value,)
    try:
        shape = tuple(int(k) for k in value)
    except (TypeError, ValueError):
        raise InvalidInput(f"shape: {value!r}; expected a tuple of sizes") from None
    if any(k < 0 for k in shape):
        raise InvalidInput(f"shape: {shape}; expected sizes >= 0")
    return shape


def _unit(u: Any, dim: int) -> NDArray[np.float64]:
    arr = np.asarray(u, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInput(f"u: shape {arr.shape}; expected (n, {dim}) points of the unit cube")
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise InvalidInput("u: points outside the unit cube [0, 1]^dim")
    return arr


def _check_count(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InvalidInput(f"n: {n!r}; expected an integer >= 0")
    return int(n)


def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InvalidInput(f"rng: {type(rng).__name__}; expected a numpy.random.Generator")
    return rng


class _Set(Value):
    around: str | None
    shape: tuple[int, ...]

    @property
    def dim(self) -> int:
        """The number of coordinates (the unit cube's dimension)."""
        return math.prod(self.shape)

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` points drawn uniformly from the set, shape ``(n, *shape)``."""
        raise NotImplementedError

    def from_unit(self, u: Any) -> NDArray[np.float64]:
        """The points of the set for points ``u`` ``(n, dim)`` of the unit cube, shape
        ``(n, *shape)``: onto, continuous, and the cube's boundary to the set's."""
        raise NotImplementedError

    def to_unit(self, x: Any) -> NDArray[np.float64]:
        """The inverse of :meth:`from_unit`: points ``(n, *shape)`` of the set to ``(n, dim)``
        points of the unit cube."""
        raise NotImplementedError

    def contains(self, x: Any, tol: float = 1e-12) -> NDArray[np.bool_]:
        """Which of the points ``x`` ``(n, *shape)`` lie in the set (to ``tol``)."""
        raise NotImplementedError

    def _points(self, x: Any) -> NDArray[np.float64]:
        arr = np.asarray(x, dtype=float)
        if arr.shape[1:] != self.shape:
            raise InvalidInput(f"x: shape {arr.shape}; expected (n, *{self.shape})")
        return arr.reshape(len(arr), self.dim)


class Box(_Set):
    """The box ``lo <= x <= hi`` (coordinate-wise; ``lo``, ``hi`` numbers or arrays that
    broadcast to the field's shape).

    Parameters
    ----------
    lo, hi : float or array_like
        The bounds, finite, ``lo <= hi``.
    around : None or "target"
        ``"target"``: the box holds offsets from the followers' target positions.
    """

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    def __init__(self, lo: Any, hi: Any, around: str | None = None) -> None:
        lo_ = _finite("lo", lo)
        hi_ = _finite("hi", hi)
        try:
            shape = np.broadcast_shapes(lo_.shape, hi_.shape)
        except ValueError:
            raise InvalidInput(
                f"hi: shape {hi_.shape} does not broadcast with lo's {lo_.shape}"
            ) from None
        lo_, hi_ = np.broadcast_to(lo_, shape).copy(), np.broadcast_to(hi_, shape).copy()
        if not np.all(lo_ <= hi_):
            raise InvalidInput(f"hi: {hi!r} is below lo = {lo!r} somewhere; expected lo <= hi")
        self._set("lo", read_only(lo_))
        self._set("hi", read_only(hi_))
        self._set("around", _around(around))
        self._set("shape", tuple(shape))

    def _arguments(self) -> dict[str, Any]:
        return {"lo": self.lo, "hi": self.hi, "around": self.around}

    def shaped(self, shape: Any) -> Box:
        """This box for a field of ``shape`` (``lo`` and ``hi`` broadcast to it)."""
        shape = _shape(shape)
        try:
            lo, hi = np.broadcast_to(self.lo, shape), np.broadcast_to(self.hi, shape)
        except ValueError:
            raise InvalidInput(
                f"lo: shape {self.lo.shape} does not broadcast to the field's shape {shape}"
            ) from None
        return Box(lo, hi, self.around)

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        n, rng = _check_count(n), _check_rng(rng)
        return self.from_unit(rng.uniform(0.0, 1.0, (n, self.dim)))

    def from_unit(self, u: Any) -> NDArray[np.float64]:
        u = _unit(u, self.dim)
        lo, hi = self.lo.reshape(-1), self.hi.reshape(-1)
        return (lo + u * (hi - lo)).reshape((len(u), *self.shape))

    def to_unit(self, x: Any) -> NDArray[np.float64]:
        flat = self._points(x)
        lo, hi = self.lo.reshape(-1), self.hi.reshape(-1)
        width = hi - lo
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(width > 0, (flat - lo) / np.where(width > 0, width, 1.0), 0.5)
        return np.clip(u, 0.0, 1.0)

    def contains(self, x: Any, tol: float = 1e-12) -> NDArray[np.bool_]:
        flat = self._points(x)
        lo, hi = self.lo.reshape(-1), self.hi.reshape(-1)
        return np.all((flat >= lo - tol) & (flat <= hi + tol), axis=1)

    def __repr__(self) -> str:
        def text(a: NDArray[np.float64]) -> str:
            return f"{a.flat[0]:g}" if a.size and np.all(a == a.flat[0]) else repr(a.tolist())

        where = "" if self.around is None else f", around={self.around!r}"
        return f"Box({text(self.lo)}, {text(self.hi)}{where}, shape={self.shape})"


class Ball(_Set):
    """The Euclidean ball ``|x| <= radius`` over every coordinate of the field at once (the
    norm the certificate takes of ``q~_f(0)`` and ``eta_tilde(0)``).

    Parameters
    ----------
    radius : float
        Finite, ``>= 0``.
    around : None or "target"
        ``"target"``: the ball holds offsets from the followers' target positions.
    shape : tuple of int
        The field's shape (``()`` until :meth:`shaped` gives it).
    """

    radius: float

    def __init__(self, radius: Any, around: str | None = None, shape: Any = ()) -> None:
        r = _finite("radius", radius)
        if r.ndim != 0 or not r >= 0:
            raise InvalidInput(f"radius: {radius!r}; expected a number >= 0")
        self._set("radius", float(r))
        self._set("around", _around(around))
        self._set("shape", _shape(shape))

    def _arguments(self) -> dict[str, Any]:
        return {"radius": self.radius, "around": self.around, "shape": self.shape}

    def shaped(self, shape: Any) -> Ball:
        """This ball for a field of ``shape``."""
        return Ball(self.radius, self.around, shape)

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        n, rng = _check_count(n), _check_rng(rng)
        if self.dim == 0:
            return np.zeros((n, *self.shape))
        direction = rng.standard_normal((n, self.dim))
        norm = np.linalg.norm(direction, axis=1, keepdims=True)
        direction /= np.where(norm > 0, norm, 1.0)
        r = self.radius * rng.uniform(0.0, 1.0, (n, 1)) ** (1.0 / self.dim)
        return (direction * r).reshape((n, *self.shape))

    def from_unit(self, u: Any) -> NDArray[np.float64]:
        # the cube [-1, 1]^dim onto the ball by radial rescaling: a point of max-norm t goes to
        # the point of Euclidean norm t in its direction
        v = 2.0 * _unit(u, self.dim) - 1.0
        inf = np.max(np.abs(v), axis=1, keepdims=True) if self.dim else np.zeros((len(v), 1))
        two = np.linalg.norm(v, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(two > 0, inf / np.where(two > 0, two, 1.0), 0.0)
        return (self.radius * v * scale).reshape((len(v), *self.shape))

    def to_unit(self, x: Any) -> NDArray[np.float64]:
        y = self._points(x) / (self.radius if self.radius > 0 else 1.0)
        inf = np.max(np.abs(y), axis=1, keepdims=True) if self.dim else np.zeros((len(y), 1))
        two = np.linalg.norm(y, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(inf > 0, two / np.where(inf > 0, inf, 1.0), 0.0)
        return np.clip(0.5 * (y * scale + 1.0), 0.0, 1.0)

    def contains(self, x: Any, tol: float = 1e-12) -> NDArray[np.bool_]:
        return np.linalg.norm(self._points(x), axis=1) <= self.radius * (1 + tol) + tol

    def __repr__(self) -> str:
        where = "" if self.around is None else f", around={self.around!r}"
        return f"Ball({self.radius:g}{where}, shape={self.shape})"


def is_set(value: Any) -> bool:
    """Whether ``value`` is one of the sets of this module."""
    return isinstance(value, _Set)
