"""Conversion of array-like arguments with errors that name the argument."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InvalidInput


def _python_kinds(value: Any, found: set[str], budget: list[int]) -> None:
    """The kinds of the Python scalars in nested lists and tuples that NumPy would convert
    silently (``True`` in ``[True, 2.0]`` becomes ``1.0``); looks at no more than the
    budget's elements, since large inputs come as arrays."""
    if budget[0] <= 0:
        return
    for x in value:
        budget[0] -= 1
        if isinstance(x, (list, tuple)):
            _python_kinds(x, found, budget)
        elif isinstance(x, (bool, np.bool_)):
            found.add("a boolean")
        elif isinstance(x, (str, bytes)):
            found.add("a string")
        elif isinstance(x, (complex, np.complexfloating)):
            found.add("a complex number")
        if budget[0] <= 0:
            return


def _refuse_kind(name: str, kind: str, what: str) -> InvalidInput:
    return InvalidInput(f"{name}: contains {what} (dtype kind {kind!r}); expected real numbers")


_KINDS = {
    "b": "booleans",
    "c": "complex numbers",
    "M": "datetimes",
    "m": "time deltas",
    "U": "strings",
    "S": "bytes",
    "O": "objects that are not numbers",
    "V": "structured records",
}


def as_float(name: str, value: Any) -> np.ndarray:
    """``value`` as a C-contiguous float64 array (copying only when needed: other dtypes,
    Fortran order and strided views are copied, a C-contiguous float64 array is not).

    Only real numbers pass: booleans, complex numbers (even with a zero imaginary part),
    strings (even numeric ones), datetimes and other objects are refused with the field
    named, rather than converted."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name}: {value!r} is a boolean; expected a real number")
    if isinstance(value, (str, bytes)):
        raise InvalidInput(f"{name}: {value!r} is a string; expected a real number")
    if isinstance(value, (list, tuple)):
        found: set[str] = set()
        _python_kinds(value, found, [100_000])
        if found:
            raise InvalidInput(f"{name}: contains {sorted(found)[0]}; expected real numbers only")
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInput(f"{name}: cannot be read as an array of numbers ({exc})") from None
    kind = raw.dtype.kind
    if kind in _KINDS:
        if kind == "O":
            # Python integers too large for int64 land here; a float64 holds them only
            # approximately, so they are refused like any other object
            raise InvalidInput(
                f"{name}: cannot be read as an array of real numbers (an element is "
                f"{type(raw.flat[0]).__name__ if raw.size else 'an object'}, or the "
                "nesting is ragged)"
            )
        raise _refuse_kind(name, kind, _KINDS[kind])
    try:
        # asarray with order="C", not ascontiguousarray, which turns a scalar into shape (1,)
        return np.asarray(raw, dtype=np.float64, order="C")
    except (TypeError, ValueError, OverflowError) as exc:  # pragma: no cover - kinds above
        raise InvalidInput(f"{name}: cannot be read as an array of numbers ({exc})") from None


def _shape_text(shape: tuple[int | None, ...], names: tuple[str, ...] | None) -> str:
    parts = []
    for axis, want in enumerate(shape):
        label = names[axis] if names is not None and axis < len(names) else None
        if want is None:
            parts.append(label or "any")
        elif label:
            parts.append(f"{label}={want}")
        else:
            parts.append(str(want))
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def float_array(
    name: str,
    value: Any,
    ndim: int,
    shape: tuple[int | None, ...] | None = None,
    at_least_1d: bool = False,
    names: tuple[str, ...] | None = None,
    frozen: bool = False,
):
    """``value`` as a C-contiguous float64 array of ``ndim`` dimensions (copying only when
    needed), checked for finiteness and, where given, for ``shape`` (``None`` = any).
    ``at_least_1d`` reads a scalar as a vector of one; ``names`` names the axes in
    messages (``(n_edges, d)``). ``frozen``: a read-only array sharing no memory with
    ``value`` (copied once at most: a list's new array is kept as it is)."""
    arr = as_float(name, value)
    if at_least_1d and arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != ndim:
        expected = f" {_shape_text(tuple([None] * ndim), names)}" if names is not None else ""
        raise InvalidInput(
            f"{name}: has {arr.ndim} dimensions, shape {arr.shape}; expected {ndim}{expected}"
        )
    if shape is not None:
        for axis, (got, want) in enumerate(zip(arr.shape, shape)):
            if want is not None and got != want:
                raise InvalidInput(
                    f"{name}: shape {arr.shape}; expected {_shape_text(shape, names)} "
                    f"(axis {axis} differs)"
                )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = ", ".join(str(int(i)) for i in bad)
        raise InvalidInput(f"{name}[{where}]: is not finite ({arr[tuple(bad)]})")
    if frozen:
        # a new array from Python numbers is the caller's no longer; anything else (an
        # array, or an array-like that may lend its buffer) is copied
        fresh = isinstance(value, (list, tuple, int, float)) or (
            isinstance(value, np.ndarray) and not np.may_share_memory(arr, value)
        )
        if not fresh:
            arr = arr.copy()
        arr.setflags(write=False)
    return arr


def index_array(name: str, value: Any, ndim: int):
    """``value`` as an int64 array; floats are accepted only when integral (and below
    ``2**53``, where every integer is a float), booleans and strings never."""
    if isinstance(value, (list, tuple)):
        found: set[str] = set()
        _python_kinds(value, found, [100_000])
        if found:
            raise InvalidInput(f"{name}: contains {sorted(found)[0]}; expected agent indices")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInput(f"{name}: cannot be read as an array of indices ({exc})") from None
    if raw.dtype.kind == "b" or raw.dtype.kind not in "iuf":
        if raw.size > 0 or raw.dtype.kind not in "iufb":
            raise InvalidInput(f"{name}: has dtype {raw.dtype}; expected integer agent indices")
    if raw.dtype.kind == "f":
        if not np.all(np.isfinite(raw)) or not np.all(raw == np.round(raw)):
            raise InvalidInput(f"{name}: contains non-integral values; expected agent indices")
        if raw.size and float(np.max(np.abs(raw))) >= 2.0**53:
            raise InvalidInput(f"{name}: contains values beyond 2**53; expected agent indices")
    if raw.dtype.kind == "u" and raw.size and int(raw.max()) > np.iinfo(np.int64).max:
        raise InvalidInput(f"{name}: contains values beyond 2**63 - 1; expected agent indices")
    arr = np.ascontiguousarray(raw.astype(np.int64))
    if arr.ndim != ndim:
        raise InvalidInput(f"{name}: has {arr.ndim} dimensions, shape {arr.shape}; expected {ndim}")
    return arr


def _real(name: str, value: Any) -> float:
    """A real number as a float: Python and NumPy ints and floats (and 0-d arrays of them);
    not a bool, a string (even a numeric one), a complex number or a datetime."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        what = type(value).__name__
        raise InvalidInput(f"{name}: {value!r} is not a number (a {what}; expected a real number)")
    try:
        return float(value)
    except OverflowError:
        raise InvalidInput(f"{name}: {value!r} is too large for a float") from None


def finite_scalar(name: str, value: Any) -> float:
    """A finite float (a bool is not a number here)."""
    v = _real(name, value)
    if not np.isfinite(v):
        raise InvalidInput(f"{name}: {v}; expected a finite number")
    return v


def positive_scalar(name: str, value: Any) -> float:
    """A finite positive float."""
    v = _real(name, value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInput(f"{name}: {v}; expected a finite positive number")
    return v


def integer(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """An integer in ``[minimum, maximum]``: Python or NumPy integers, or floats that are
    integral (``2.0``); not bools, not ``2.5``, not strings."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name}: {value!r}; expected an integer >= {minimum}")
    if isinstance(value, (int, np.integer)):
        v = int(value)
    elif isinstance(value, (float, np.floating)) and np.isfinite(value) and value == int(value):
        v = int(value)
    else:
        raise InvalidInput(f"{name}: {value!r}; expected an integer >= {minimum}")
    if v < minimum:
        raise InvalidInput(f"{name}: {v}; expected an integer >= {minimum}")
    if maximum is not None and v > maximum:
        raise InvalidInput(f"{name}: {v}; expected an integer <= {maximum}")
    return v
