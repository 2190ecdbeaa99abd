"""What a campaign consists of: its bases, fixed, grid and random fields checked once,
and every run (its inputs, overrides and seed) made on demand from its index."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import pathlib
import sys
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from . import _scenario_reader, scenario_file
from ._seeds import run_seed
from ._sweep_metrics import (
    METRICS,
    build_document,
)
from .errors import BearingError, InvalidInput

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

# a campaign's field paths start with a section of a scenario file holding fields (the
# [[events]] list holds none)
_SECTIONS = tuple(s for s in _scenario_reader.TOP_LEVEL if s != "events")
_DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
_FORMAT = "bearingrs-sweep/1"
#: The most runs a campaign may have, and the largest master seed (a TOML integer).
MAX_RUNS = 2**63 - 1
MAX_SEED = 2**63 - 1


def _plain(value: Any) -> Any:
    """``value`` as JSON/TOML-ready plain data (numpy arrays and scalars converted)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _label(value: Any) -> Any:
    """A column value for an input: scalars as they are, a distribution table as
    ``uniform(-5, 5)``, anything else as compact JSON."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, Mapping) and value.get("distribution") in _DISTRIBUTIONS:
        a, b = _DISTRIBUTIONS[value["distribution"]]
        text = f"{value['distribution']}({value.get(a)!r}, {value.get(b)!r})"
        if "around" in value:
            text += f" around {value['around']}"
        return text
    return json.dumps(value, separators=(",", ":"))


def _split(path: str) -> list[str]:
    return path.split(".")


def _lookup(doc: dict, path: str) -> Any:
    node: Any = doc
    for part in _split(path):
        try:
            node = node[int(part)] if isinstance(node, list) else node[part]
        except (KeyError, ValueError, IndexError, TypeError):
            return None
    return node


def _base_document(base: Any) -> dict:
    from .scenario import Scenario

    if isinstance(base, Scenario):
        return _plain(scenario_file.to_document(base))
    if isinstance(base, (str, os.PathLike)):
        p = pathlib.Path(base)
        try:
            return tomllib.loads(p.read_text())
        except OSError as exc:
            raise InvalidInput(f"base: {p} cannot be read ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInput(f"base: {p} is not valid TOML ({exc})") from None
    if isinstance(base, Mapping):
        return _plain(copy.deepcopy(dict(base)))
    raise InvalidInput(
        f"base: {type(base).__name__}; expected a Scenario, a scenario file, a scenario "
        "document or an iterable of scenarios"
    )


def _check_field(kind: str, path: Any) -> str:
    if not isinstance(path, str) or not path:
        raise InvalidInput(f"{kind}[{path!r}]: expected a field path such as 'controller.k_s'")
    section = _split(path)[0]
    if section not in _SECTIONS:
        raise InvalidInput(
            f"{kind}[{path!r}]: unknown field; a path starts with one of {list(_SECTIONS)}"
        )
    if path == "initial.seed":
        raise InvalidInput(
            f"{kind}['initial.seed']: the campaign sets every run's seed from its master seed; "
            "vary the campaign's seed instead"
        )
    return path


def _check_distribution(kind: str, path: str, spec: Any) -> dict:
    if not isinstance(spec, Mapping) or "distribution" not in spec:
        raise InvalidInput(
            f"{kind}[{path!r}]: {spec!r}; expected a table "
            "{distribution = 'uniform', low, high} or {distribution = 'normal', mean, std}"
        )
    name = spec["distribution"]
    if not isinstance(name, str) or name not in _DISTRIBUTIONS:
        raise InvalidInput(
            f"{kind}[{path!r}]: unknown distribution {name!r}; expected one of "
            f"{sorted(_DISTRIBUTIONS)}"
        )
    for param in _DISTRIBUTIONS[name]:
        try:
            float(spec[param])
        except KeyError:
            raise InvalidInput(
                f"{kind}[{path!r}]: distribution {name!r} needs the parameter {param!r}"
            ) from None
        except (TypeError, ValueError):
            raise InvalidInput(
                f"{kind}[{path!r}]: {param} = {spec[param]!r} is not a number"
            ) from None
    return dict(spec)


def _drawn_by_file(path: str) -> bool:
    """Whether the scenario file draws this field itself from ``[initial].seed``."""
    parts = _split(path)
    return len(parts) == 2 and parts[0] == "initial" and parts[1] in _scenario_reader._DRAWN


@dataclass(frozen=True)
class Run:
    """One run of a campaign: what it is made of, without its results."""

    index: int
    key: str
    seed: int
    base: int
    inputs: dict[str, Any]
    overrides: dict[str, Any]


class Campaign:
    """A validated campaign: the runs it consists of and how each is computed.

    Parameters are those of :func:`sweep` without the ones about where to run. Everything is
    checked here, before any run starts: an unknown field, an empty grid, a bad distribution
    or a grid value that makes an invalid scenario raise :class:`InvalidInput` naming it.

    Runs are numbered base-major, then grid point (in the grid's Cartesian order), then
    draw: ``index = (base * n_grid + grid_point) * runs + draw``. The seed of a run depends
    on the master seed and its draw only (:func:`run_seed`), so every grid point and base
    sees the same random draws (common random numbers: differences between grid points are
    not blurred by different draws).
    """

    def __init__(
        self,
        base: Any,
        *,
        grid: Mapping[str, Sequence[Any]] | None = None,
        random: Mapping[str, Mapping[str, Any]] | None = None,
        fixed: Mapping[str, Any] | None = None,
        runs: int = 1,
        seed: int = 0,
        t_final: float | None = None,
        dt: float | None = None,
        sample_every: int | None = None,
        safety_distance: float | None = None,
        metrics: Sequence[str] | None = None,
        tolerance: float = 1.0,
        source: str = "<campaign>",
    ):
        self.source = source
        if isinstance(base, (str, os.PathLike, Mapping)) or not isinstance(base, Iterable):
            bases = [_base_document(base)]
        else:
            bases = [_base_document(b) for b in base]
            if not bases:
                raise InvalidInput("base: an empty iterable of scenarios; expected at least one")
        if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
            raise InvalidInput(f"runs: {runs!r}; expected an integer >= 1")
        if runs > MAX_RUNS:
            raise InvalidInput(f"runs: {runs!r}; expected at most 2**63 - 1")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidInput(f"seed: {seed!r}; expected a non-negative integer")
        if seed > MAX_SEED:
            # what a TOML integer (and so a sweep file or [initial].seed) can hold
            raise InvalidInput(f"seed: {seed!r}; expected at most 2**63 - 1")
        try:
            tolerance = float(tolerance)
        except (TypeError, ValueError):
            raise InvalidInput(f"tolerance: {tolerance!r} is not a number") from None
        if not tolerance > 0:
            raise InvalidInput(f"tolerance: {tolerance!r}; expected a positive number")
        if metrics is not None and (
            isinstance(metrics, (str, bytes, Mapping)) or not isinstance(metrics, Iterable)
        ):
            raise InvalidInput(f"metrics: {metrics!r}; expected a list of any of {METRICS}")
        metrics = list(METRICS if metrics is None else metrics)
        for m in metrics:
            if m not in METRICS:
                raise InvalidInput(f"metrics: unknown metric {m!r}; expected any of {METRICS}")
        if not metrics:
            raise InvalidInput(f"metrics: empty; expected any of {METRICS}")

        fixed = {_check_field("fixed", k): _plain(v) for k, v in dict(fixed or {}).items()}
        for key, value in (
            ("simulation.t_final", t_final),
            ("simulation.dt", dt),
            ("simulation.sample_every", sample_every),
            ("certificate.safety_distance", safety_distance),
        ):
            if value is not None:
                fixed[key] = _plain(value)
        grid_ = {}
        for k, values in dict(grid or {}).items():
            _check_field("grid", k)
            if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
                raise InvalidInput(f"grid[{k!r}]: {values!r}; expected a list of values")
            values = [_plain(v) for v in values]
            if not values:
                raise InvalidInput(f"grid[{k!r}]: empty; expected at least one value")
            grid_[k] = values
        random_ = {}
        for k, spec in dict(random or {}).items():
            _check_field("random", k)
            random_[k] = _plain(_check_distribution("random", k, spec))
        for k in grid_:
            if k in random_ or k in fixed:
                other = "random" if k in random_ else "fixed"
                raise InvalidInput(f"grid[{k!r}]: also given in {other}")
        for k in random_:
            if k in fixed:
                raise InvalidInput(f"random[{k!r}]: also given in fixed")
        for k, v in grid_.items():
            for value in v:
                if isinstance(value, Mapping) and "distribution" in value:
                    _check_distribution("grid", k, value)

        self.bases = bases
        self.fixed = fixed
        self.grid = grid_
        self.random = random_
        self.runs = int(runs)
        self.seed = int(seed)
        self.metrics = metrics
        self.tolerance = tolerance
        # scalar draws are made here (and recorded as inputs); distribution tables in
        # [initial] are left for the scenario file to draw from the run's seed
        self._scalar_random = {k: v for k, v in random_.items() if not _drawn_by_file(k)}
        for k in self._scalar_random:
            for b, doc in enumerate(bases):
                current = fixed[k] if k in fixed else _lookup(doc, k)
                if current is None or not _is_numeric(current):
                    raise InvalidInput(
                        f"random[{k!r}]: base {b} has no number or array there to draw in "
                        "its place; random draws replace a numeric field of the scenario"
                    )
        # grid points are decoded from their number when a run is made, never listed, so
        # that a campaign of any size starts its first run after the same set-up
        self._grid_sizes = [len(v) for v in grid_.values()]
        self._n_grid = math.prod(self._grid_sizes)
        total = len(bases) * self._n_grid * self.runs
        if total > MAX_RUNS:
            raise InvalidInput(
                f"runs: {len(bases)} bases x {self._n_grid} grid points x {self.runs} draws "
                f"= {total} runs; expected at most 2**63 - 1"
            )
        self._len = total
        #: The campaign's fingerprint: a digest of everything that decides its results.
        self.fingerprint = _digest(self.spec())[:16]
        self._validate()

    def spec(self) -> dict[str, Any]:
        """The campaign as plain data (what its fingerprint is computed from)."""
        return {
            "format": _FORMAT,
            "bases": self.bases,
            "fixed": self.fixed,
            "grid": self.grid,
            "random": self.random,
            "runs": self.runs,
            "seed": self.seed,
            "metrics": self.metrics,
            "tolerance": self.tolerance,
        }

    def __len__(self) -> int:
        return self._len

    def _grid_point(self, g: int) -> tuple:
        """Grid point ``g`` in the order of ``itertools.product`` (the last field fastest)."""
        point = []
        for values, size in zip(reversed(list(self.grid.values())), reversed(self._grid_sizes)):
            g, k = divmod(g, size)
            point.append(values[k])
        return tuple(reversed(point))

    def _validate(self) -> None:
        """Builds the first run's scenario of every base, and the scenario of every grid value
        on its own (the other fields at their first value), so that a bad field or value is
        reported before any run starts, under its field's name."""
        first = {k: v[0] for k, v in self.grid.items()}
        trials: list[tuple[str, dict[str, Any]]] = [("", first)]
        for k, values in self.grid.items():
            for value in values[1:]:
                trials.append((f"grid[{k!r}] = {_label(value)!r}: ", {**first, k: value}))
        for b in range(len(self.bases)):
            for prefix, point in trials:
                overrides = self._overrides(point, 0)
                try:
                    build_document(self.bases[b], overrides, run_seed(self.seed, 0), self.source)
                except BearingError as exc:
                    where = prefix or _blame(str(exc), overrides)
                    raise InvalidInput(f"{where}{exc}") from None
                except Exception as exc:
                    # a spelling the scenario reader did not expect: still named, with cause
                    where = prefix or f"{', '.join(overrides) or 'base'}: "
                    raise InvalidInput(
                        f"{where}the scenario of run 0 cannot be built "
                        f"({type(exc).__name__}: {exc})"
                    ) from exc

    def _overrides(self, point: Sequence[Any] | Mapping[str, Any], draw: int) -> dict[str, Any]:
        values = point if isinstance(point, Mapping) else dict(zip(self.grid, point))
        out = dict(self.fixed)
        out.update(values)
        for k, spec in self.random.items():
            out[k] = spec
        if self._scalar_random:
            seed = run_seed(self.seed, draw)
            for j, (k, spec) in enumerate(sorted(self._scalar_random.items())):
                # a stream of its own per field, apart from the file's ([seed, 0..6])
                rng = np.random.default_rng([seed, 1000 + j])
                shape = np.shape(self.fixed.get(k, _lookup(self.bases[0], k)))
                drawn = _scenario_reader._draw(spec, shape, rng, self.source, k)
                out[k] = drawn.item() if np.ndim(drawn) == 0 else drawn.tolist()
        return out

    def __iter__(self) -> Iterator[Run]:
        """The runs in index order, each made when it is reached (none is listed ahead)."""
        return (self.run(i) for i in range(len(self)))

    def run(self, index: int) -> Run:
        """The run ``index`` (see the class docstring for the numbering)."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise InvalidInput(f"index: {index!r}; expected an integer")
        index = int(index)
        if not 0 <= index < len(self):
            raise InvalidInput(f"index: {index}; the campaign has runs 0 to {len(self) - 1}")
        b, rest = divmod(index, self._n_grid * self.runs)
        g, draw = divmod(rest, self.runs)
        point = self._grid_point(g)
        overrides = self._overrides(point, draw)
        inputs: dict[str, Any] = {}
        if len(self.bases) > 1:
            inputs["base"] = b
        for k, v in zip(self.grid, point):
            inputs[k] = _label(v)
        for k in sorted(self._scalar_random):
            inputs[k] = _label(overrides[k])
        seed = run_seed(self.seed, draw)
        key = f"{index}-{_digest([self.fingerprint, index, seed, overrides])[:12]}"
        return Run(index, key, seed, b, inputs, overrides)

    def document(self, index: int) -> dict:
        """The scenario document of run ``index`` with its draws made (explicit arrays) and
        its run settings: ``scenario_file.dumps`` of it is a scenario file that
        ``bearingrs run`` runs exactly as the campaign did."""
        return scenario_file.to_document(self.scenario(index))

    def scenario(self, index: int):
        """The scenario of run ``index`` (with its run settings in ``.settings``)."""
        r = self.run(index)
        return build_document(self.bases[r.base], r.overrides, r.seed, self.source)[0]

    def task(self, run: Run) -> tuple:
        """The arguments of :func:`run_task` for ``run``: plain, picklable data."""
        return (
            self.bases[run.base],
            run.overrides,
            run.seed,
            tuple(self.metrics),
            self.tolerance,
            run.index,
            run.key,
            run.inputs,
        )

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> Campaign:
        """Reads a sweep file (see the module docstring)."""
        p = pathlib.Path(path)
        try:
            doc = tomllib.loads(p.read_text())
        except OSError as exc:
            raise InvalidInput(f"{p}: cannot be read ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInput(f"{p}: not valid TOML ({exc})") from None
        extra = sorted(set(doc) - {"sweep", "fixed", "grid", "random"})
        if extra:
            raise InvalidInput(
                f"{p}: [{extra[0]}]: unknown table; expected [sweep], [fixed], [grid], [random]"
            )
        head = dict(doc.get("sweep", {}))
        allowed = {
            "base",
            "seed",
            "runs",
            "metrics",
            "tolerance",
            "t_final",
            "dt",
            "sample_every",
            "safety_distance",
        }
        unknown = sorted(set(head) - allowed)
        if unknown:
            raise InvalidInput(
                f"{p}: [sweep].{unknown[0]}: unknown key; expected one of {sorted(allowed)}"
            )
        if "base" not in head:
            raise InvalidInput(f"{p}: [sweep].base: missing; expected a scenario file")
        bases = head.pop("base")
        bases = [bases] if isinstance(bases, str) else bases
        if not isinstance(bases, list) or not all(isinstance(b, str) for b in bases):
            raise InvalidInput(
                f"{p}: [sweep].base: {bases!r}; expected a scenario file name or a list of them"
            )
        bases = [p.parent / b for b in bases]
        return cls(
            bases,
            grid=_flatten(doc.get("grid", {})),
            random=_flatten(doc.get("random", {})),
            fixed=_flatten(doc.get("fixed", {})),
            source=str(p),
            **head,
        )


def _is_numeric(value: Any) -> bool:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return arr.size > 0


def _flatten(table: Mapping[str, Any]) -> dict[str, Any]:
    """Section tables (``[random.initial]``) become dotted paths; quoted keys stay."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if k in _SECTIONS and isinstance(v, Mapping) and "distribution" not in v:
            for k2, v2 in v.items():
                out[f"{k}.{k2}"] = v2
        else:
            out[k] = v
    return out


def _blame(message: str, overrides: Mapping[str, Any]) -> str:
    """The override a scenario-file error is about, as a prefix for the message."""
    for k in overrides:
        section, _, key = k.partition(".")
        if f"[{section}].{key.split('.')[0]}" in message or f"[{section}]" in message:
            return f"{k}: "
    return ""
