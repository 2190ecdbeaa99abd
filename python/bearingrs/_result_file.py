"""Reading a result ``.npz`` without trusting it: the archive's declared sizes are checked
against a budget before anything is read, no member is read past its declared size, every
array is parsed from its ``.npy`` header (never unpickled) and checked for dtype and shape
against the others, and every failure is an :class:`~bearingrs.errors.InvalidFile` naming
the file and the member.

``numpy.load`` is not used: it reads a member to its end whatever the archive declares (an
archive of a few kilobytes can expand to any size), and it raises whatever its parser
raises.
"""

from __future__ import annotations

import io
import json
import pathlib
import sys
import zipfile
from typing import Any

import numpy as np

from .errors import BearingError, InvalidFile

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

#: The uncompressed bytes a result file may hold by default: the default output budget of
#: :func:`bearingrs.simulate`, so that whatever a run could write can be read back.
DEFAULT_MAX_BYTES = 8 * 2**30

#: The members a result file holds: name -> axes (``K`` samples, ``n`` agents, ``d``
#: dimension, ``w`` leader state, ``f`` followers, ``r`` parameters in all).
FLOAT_MEMBERS = {
    "t": "K",
    "q": "Knd",
    "qdot": "Knd",
    "target": "Knd",
    "eta": "Kw",
    "eta_hat": "Kfw",
    "s": "Kfd",
    "tau": "Kfd",
    "position_error": "Kf",
    "min_distance": "K",
    "V1": "K",
    "V2": "K",
    "theta_hat_stacked": "Kr",
}
_SCENARIO_SECTIONS = {"formation", "leader", "models", "controller", "initial", "simulation"}
_NPY_HEADER_LIMIT = 10_000


def _fail(path: Any, problem: str, member: str | None = None) -> InvalidFile:
    where = f"{path}" if member is None else f"{path}, member {member!r}"
    return InvalidFile(f"path: {where}: {problem}", path=path, member=member)


def _not_an_archive(path: pathlib.Path, start: bytes) -> InvalidFile:
    """What a file that is not a zip archive is, as far as can be told from its start."""
    if start.startswith(b"\x93NUMPY"):
        return _fail(path, "a single .npy array, not a bearingrs result (.npz) file")
    try:
        doc = tomllib.loads(start.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        doc = None
    if isinstance(doc, dict) and _SCENARIO_SECTIONS & set(doc):
        return _fail(
            path, "this is a scenario file, not a result; load it with bearingrs.Scenario.load"
        )
    if isinstance(doc, dict) and "sweep" in doc:
        return _fail(path, "this is a sweep file, not a result; run it with bearingrs sweep")
    return _fail(path, "not a bearingrs result file (not a .npz archive)")


def _parse_npy(path: Any, member: str, data: bytes) -> np.ndarray:
    """The array of one ``.npy`` member, from its header: never an object array."""
    bio = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(bio)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(
                bio, max_header_size=_NPY_HEADER_LIMIT
            )
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(
                bio, max_header_size=_NPY_HEADER_LIMIT
            )
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, OSError, SyntaxError, TypeError) as exc:
        raise _fail(path, f"not a .npy array ({exc})", member) from None
    if dtype.hasobject:
        raise _fail(path, "an array of Python objects, which is never loaded (no pickle)", member)
    count = 1
    for side in shape:
        count *= side
    offset = bio.tell()
    if count * dtype.itemsize != len(data) - offset:
        raise _fail(
            path,
            f"shape {shape} of {dtype} needs {count * dtype.itemsize} bytes; the member "
            f"holds {len(data) - offset}",
            member,
        )
    try:
        flat = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        return flat.reshape(shape, order="F" if fortran else "C").copy()
    except (ValueError, TypeError) as exc:
        raise _fail(path, f"not a readable array ({exc})", member) from None


def _members(path: pathlib.Path, max_bytes: int) -> dict[str, np.ndarray]:
    """Every member of the archive as an array, within the budget."""
    try:
        with path.open("rb") as fh:
            start = fh.read(4)
            if start not in (b"PK\x03\x04", b"PK\x05\x06"):
                raise _not_an_archive(path, start + fh.read(1 << 16))
    except OSError as exc:
        raise _fail(path, f"cannot be read ({exc.strerror})") from None
    # zipfile raises what its parts raise on damaged input (BadZipFile, zlib.error,
    # struct.error, EOFError, NotImplementedError, ...): all of it is a damaged archive
    try:
        zf = zipfile.ZipFile(path)
    except Exception as exc:
        raise _fail(path, f"a damaged archive ({type(exc).__name__}: {exc})") from None
    with zf:
        infos = zf.infolist()
        total = sum(i.file_size for i in infos)
        if total > max_bytes:
            raise _fail(
                path,
                f"its members expand to {total} bytes, more than max_bytes = {max_bytes}; "
                "pass a larger max_bytes to read it",
            )
        out: dict[str, np.ndarray] = {}
        for info in infos:
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            if name in out:
                raise _fail(path, "given twice in the archive", name)
            try:
                with zf.open(info) as member:
                    # never more than declared, whatever the compressed stream holds
                    data = member.read(info.file_size + 1)
            except Exception as exc:
                raise _fail(path, f"damaged ({type(exc).__name__}: {exc})", name) from None
            if len(data) != info.file_size:
                raise _fail(
                    path,
                    f"expands to {'more' if len(data) > info.file_size else 'less'} than its "
                    f"declared {info.file_size} bytes",
                    name,
                )
            out[name] = _parse_npy(path, name, data)
        return out


def _metadata(path: Any, arrays: dict[str, np.ndarray]) -> dict:
    if "metadata" not in arrays:
        raise _fail(path, "missing; not a bearingrs result file", "metadata")
    meta = arrays.pop("metadata")
    if meta.shape != () or meta.dtype.kind != "U":
        raise _fail(path, f"{meta.dtype} of shape {meta.shape}; expected a string", "metadata")
    try:
        doc = json.loads(str(meta))
    except ValueError as exc:
        raise _fail(path, f"not JSON ({exc})", "metadata") from None
    if not isinstance(doc, dict):
        raise _fail(path, f"a JSON {type(doc).__name__}; expected an object", "metadata")
    return doc


def _check_shapes(path: Any, arrays: dict[str, np.ndarray], sizes: dict[str, int]) -> None:
    """Every float member against the sizes its axes share. A size is the one most members
    agree on (the first member's on a tie), so that the member named is the one that
    differs: a damaged ``t`` is reported as ``t``, not as the ``q`` that follows it."""
    for name, axes in FLOAT_MEMBERS.items():
        arr = arrays[name]
        if arr.dtype.kind != "f" or arr.dtype.itemsize != 8:
            raise _fail(path, f"{arr.dtype}; expected float64", name)
        if arr.ndim != len(axes):
            raise _fail(path, f"shape {arr.shape}; expected axes ({', '.join(axes)})", name)
    votes: dict[str, dict[int, int]] = {}
    for name, axes in FLOAT_MEMBERS.items():
        for axis, side in zip(axes, arrays[name].shape):
            tally = votes.setdefault(axis, {})
            tally[side] = tally.get(side, 0) + 1
    for axis, tally in votes.items():
        if axis not in sizes:
            # dicts keep insertion order, so max() keeps the first of equal counts
            sizes[axis] = max(tally, key=lambda side: tally[side])
    for name, axes in FLOAT_MEMBERS.items():
        arr = arrays[name]
        for axis, side in zip(axes, arr.shape):
            if sizes[axis] != side:
                raise _fail(
                    path,
                    f"shape {arr.shape}; axis {axis} is {side} here and {sizes[axis]} in the "
                    "other members",
                    name,
                )
        arrays[name] = arr.astype(np.float64, copy=False)
    if sizes["K"] < 1:
        raise _fail(path, "no samples; a result has at least one", "t")
    if sizes["f"] > sizes["n"]:
        raise _fail(path, f"{sizes['f']} followers of {sizes['n']} agents", "eta_hat")


def read(path: Any, max_bytes: int | None = None) -> tuple[dict[str, Any], dict, str | None]:
    """``(fields, metadata, scenario_toml)`` of a result file, every array checked: the
    ``fields`` are what :class:`bearingrs.result.Result` is built from."""
    p = pathlib.Path(path)
    if max_bytes is None:
        max_bytes = DEFAULT_MAX_BYTES
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)):
        raise InvalidFile(f"max_bytes: {max_bytes!r}; expected an integer", path=p)
    if max_bytes < 0:
        raise InvalidFile(f"max_bytes: {max_bytes!r}; expected an integer >= 0", path=p)
    if p.is_dir():
        raise _fail(p, "a folder, not a result file")
    if not p.exists():
        raise _fail(p, "does not exist")
    arrays = _members(p, int(max_bytes))
    meta = _metadata(p, arrays)
    legacy = "theta_hat_stacked" not in arrays and "n_params" not in arrays
    if legacy:  # files written before the estimates were stored stacked
        nf = meta.get("n_followers")
        if isinstance(nf, bool) or not isinstance(nf, int) or not 0 <= nf <= len(arrays):
            raise _fail(p, f"n_followers = {nf!r}; expected the follower count", "metadata")
        parts = []
        for i in range(nf):
            name = f"theta_hat_{i}"
            arr = arrays.pop(name, None)
            if arr is None:
                raise _fail(p, "missing", name)
            if arr.dtype.kind != "f" or arr.dtype.itemsize != 8 or arr.ndim != 2:
                raise _fail(p, f"{arr.dtype} of shape {arr.shape}; expected (K, r) float64", name)
            parts.append(arr)
        k = arrays["t"].shape[0] if "t" in arrays and arrays["t"].ndim == 1 else 0
        arrays["theta_hat_stacked"] = np.concatenate(parts, axis=1) if parts else np.zeros((k, 0))
        arrays["n_params"] = np.array([a.shape[1] for a in parts], dtype=np.int64)
    for name in (*FLOAT_MEMBERS, "n_params"):
        if name not in arrays:
            raise _fail(p, "missing; not a complete bearingrs result file", name)
    unknown = sorted(set(arrays) - set(FLOAT_MEMBERS) - {"n_params"})
    if unknown:
        raise _fail(p, "not a member of a bearingrs result file", unknown[0])
    sizes: dict[str, int] = {}
    _check_shapes(p, arrays, sizes)
    n_params = arrays["n_params"]
    if n_params.dtype.kind not in "iu" or n_params.shape != (sizes["f"],):
        raise _fail(
            p,
            f"{n_params.dtype} of shape {n_params.shape}; expected ({sizes['f']},) integers",
            "n_params",
        )
    if (n_params < 0).any() or int(n_params.astype(object).sum()) != sizes["r"]:
        raise _fail(
            p,
            f"parameter counts {n_params.tolist()}; expected counts >= 0 summing to the "
            f"{sizes['r']} columns of theta_hat_stacked",
            "n_params",
        )
    arrays["n_params"] = n_params.astype(np.int64)
    toml = meta.get("scenario_toml")
    if toml is not None and not isinstance(toml, str):
        raise _fail(p, "scenario_toml is not a string", "metadata")
    return arrays, meta, toml


#: The class a result's recorded scenario is rebuilt as, named by :mod:`bearingrs.scenario`
#: when it is imported (``import bearingrs`` imports it before any result can be read). A
#: Scenario makes Results, so the modules that read results cannot import it back.
scenario_class: Any = None


def scenario(path: Any, toml: str, arrays: dict[str, Any]):
    """The scenario recorded with a result, checked against the result's arrays."""
    from . import _scenario_reader

    try:
        doc = tomllib.loads(toml)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(path, f"its scenario is not valid TOML ({exc})", "metadata") from None
    source = f"{path} (its scenario)"
    try:
        sc = _scenario_reader.from_document(doc, source, scenario_class)[0]
    except BearingError:
        raise
    except Exception as exc:  # a crafted document the reader did not expect: still named
        raise _fail(
            path, f"its scenario cannot be read ({type(exc).__name__}: {exc})", "metadata"
        ) from exc
    fm = sc.formation
    n, d = arrays["q"].shape[1:]
    nf, w = arrays["eta_hat"].shape[1:]
    counts = [m.n_params for m in sc.model_list()]
    found = (fm.n, fm.dim, fm.n_followers, int(np.asarray(sc.leader.eta0).size), counts)
    wanted = (n, d, nf, w, arrays["n_params"].tolist())
    if found != wanted:
        raise _fail(
            path,
            f"its scenario has (agents, dimension, followers, leader states, parameter "
            f"counts) = {found}; its arrays have {wanted}",
            "metadata",
        )
    return sc
