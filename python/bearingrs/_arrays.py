"""Conversion of array-like arguments with errors that name the argument."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InvalidInput


def as_float(name: str, value: Any) -> np.ndarray:
    """``value`` as a C-contiguous float64 array (copying only when needed: other dtypes,
    Fortran order and strided views are copied, a C-contiguous float64 array is not)."""
    try:
        # asarray with order="C", not ascontiguousarray, which turns a scalar into shape (1,)
        return np.asarray(value, dtype=np.float64, order="C")
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInput(f"{name}: cannot be read as an array of numbers ({exc})") from None


def float_array(
    name: str,
    value: Any,
    ndim: int,
    shape: tuple[int | None, ...] | None = None,
    at_least_1d: bool = False,
):
    """``value`` as a C-contiguous float64 array of ``ndim`` dimensions (copying only when
    needed), checked for finiteness and, where given, for ``shape`` (``None`` = any).
    ``at_least_1d`` reads a scalar as a vector of one."""
    arr = as_float(name, value)
    if at_least_1d and arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != ndim:
        raise InvalidInput(f"{name}: has {arr.ndim} dimensions, shape {arr.shape}; expected {ndim}")
    if shape is not None:
        for axis, (got, want) in enumerate(zip(arr.shape, shape)):
            if want is not None and got != want:
                expected = tuple("any" if s is None else s for s in shape)
                raise InvalidInput(
                    f"{name}: shape {arr.shape}; expected {expected} (axis {axis} differs)"
                )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = ", ".join(str(int(i)) for i in bad)
        raise InvalidInput(f"{name}[{where}]: is not finite ({arr[tuple(bad)]})")
    return arr


def index_array(name: str, value: Any, ndim: int):
    """``value`` as an int64 array; floats are accepted only when integral."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name}: cannot be read as an array of indices ({exc})") from None
    if raw.dtype.kind == "b" or raw.dtype.kind not in "iuf":
        if raw.size > 0 or raw.dtype.kind not in "iufb":
            raise InvalidInput(f"{name}: has dtype {raw.dtype}; expected integer agent indices")
    if raw.dtype.kind == "f":
        if not np.all(np.isfinite(raw)) or not np.all(raw == np.round(raw)):
            raise InvalidInput(f"{name}: contains non-integral values; expected agent indices")
    arr = np.ascontiguousarray(raw.astype(np.int64))
    if arr.ndim != ndim:
        raise InvalidInput(f"{name}: has {arr.ndim} dimensions, shape {arr.shape}; expected {ndim}")
    return arr


def finite_scalar(name: str, value: Any) -> float:
    """A finite float (a bool is not a number here)."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name}: {value!r}; expected a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: {value!r} is not a number") from None
    if not np.isfinite(v):
        raise InvalidInput(f"{name}: {v}; expected a finite number")
    return v


def positive_scalar(name: str, value: Any) -> float:
    """A finite positive float."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name}: {value!r}; expected a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: {value!r} is not a number") from None
    if not np.isfinite(v) or v <= 0:
        raise InvalidInput(f"{name}: {v}; expected a finite positive number")
    return v


def integer(name: str, value: Any, minimum: int) -> int:
    """An integer ``>= minimum``: Python or NumPy integers, or floats that are integral
    (``2.0``); not bools, not ``2.5``."""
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
    return v
