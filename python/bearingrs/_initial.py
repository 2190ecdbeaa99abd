"""The closed loop's initial condition: positions, velocities (or sliding variables),
observer states and parameter estimates at ``t = 0``."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import float_array
from ._value import Value, read_only
from .errors import InvalidInput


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
