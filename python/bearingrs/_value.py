"""Value objects: immutable once built, compared by value, rebuilt (validated) by pickle and
changed only through ``replace``.

Every object a user holds (formation, leader system, models, gains, initial state, settings,
scenario) derives from :class:`Value`. Its constructor arguments, as stored after
validation, are its identity: ``_arguments()`` returns them, ``==`` compares them,
``replace(**changes)`` calls the constructor again with some of them changed, and pickling
stores them, so that an unpickled object is validated afresh and cannot differ from one built
by hand. Arrays are copied on the way in and handed out read-only, so a buffer the caller
refills afterwards cannot change an object (or a recorded result) behind its back.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .errors import InvalidInput


def read_only(value: np.ndarray) -> np.ndarray:
    """``value`` marked read-only (for arrays made fresh for the caller)."""
    value.setflags(write=False)
    return value


def same(a: Any, b: Any) -> bool:
    """Equality of stored arguments: arrays by shape and value, sequences element-wise,
    everything else with ``==``; ``1.0`` and ``np.float64(1.0)`` are the same, a list and an
    array are not (they are different spellings and may be read differently)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and bool(np.array_equal(a, b))
        )
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return (
            isinstance(a, (list, tuple))
            and isinstance(b, (list, tuple))
            and type(a) is type(b)
            and len(a) == len(b)
            and all(same(x, y) for x, y in zip(a, b))
        )
    if isinstance(a, dict) or isinstance(b, dict):
        return (
            isinstance(a, dict)
            and isinstance(b, dict)
            and a.keys() == b.keys()
            and all(same(a[k], b[k]) for k in a)
        )
    return bool(a == b)


def fingerprint(value: Any) -> Any:
    """A hashable stand-in for a stored argument."""
    if isinstance(value, np.ndarray):
        return ("array", value.shape, value.tobytes())
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, *(fingerprint(v) for v in value))
    if isinstance(value, dict):
        return ("dict", *((k, fingerprint(v)) for k, v in sorted(value.items())))
    return value


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


def _rebuild(cls: type, arguments: dict[str, Any]) -> Any:
    return cls._from_arguments(arguments)


class Value:
    """Base of the immutable value objects (see the module's docstring)."""

    __slots__ = ()

    def _arguments(self) -> dict[str, Any]:
        """The constructor's keyword arguments that rebuild this object."""
        raise NotImplementedError

    @classmethod
    def _from_arguments(cls, arguments: dict[str, Any]) -> Any:
        return cls(**arguments)

    def _set(self, name: str, value: Any) -> None:
        """Assignment for the constructor's own use."""
        object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        kind = type(self).__name__
        raise AttributeError(
            f"{kind}.{name} cannot be assigned: {_article(kind)} {kind} is immutable; "
            f"use obj.replace({name}=...) for a changed, validated copy"
        )

    def __delattr__(self, name: str) -> None:
        kind = type(self).__name__
        raise AttributeError(
            f"{kind}.{name} cannot be deleted: {_article(kind)} {kind} is immutable; "
            "use obj.replace(...) for a changed, validated copy"
        )

    def replace(self, **changes: Any) -> Any:
        """A new object equal to this one except for ``changes`` (constructor arguments by
        name), validated like one built from scratch."""
        arguments = self._arguments()
        unknown = sorted(set(changes) - set(arguments))
        if unknown:
            raise InvalidInput(
                f"{unknown[0]}: {type(self).__name__} has no such field; "
                f"expected one of {sorted(arguments)}"
            )
        return type(self)._from_arguments({**arguments, **changes})

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return same(self._arguments(), other._arguments())  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, fingerprint(self._arguments())))

    def __reduce__(self) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        return (_rebuild, (type(self), self._arguments()))

    def __copy__(self) -> Any:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Any:
        return self
