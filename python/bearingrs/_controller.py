"""The controller's gains: the observer gain ``mu`` and ``Lambda_s`` / ``Lambda_theta``, shared
or one per follower, and how a spelling of them is read as one matrix per follower."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_float, finite_scalar, float_array, positive_scalar
from ._value import Value
from .errors import InvalidInput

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
