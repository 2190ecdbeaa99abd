"""Campaigns: parameter sweeps and Monte Carlo over scenarios, on the local cores or on a
Dask cluster, streamed to a file and resumable.

A campaign is a base scenario (or several) plus what varies. Every field is named by its
path in the scenario document of :mod:`bearingrs.scenario_file` (``"controller.k_s"``,
``"initial.follower_positions"``, ``"models.0.theta"``, ``"simulation.dt"``,
``"certificate.safety_distance"``), so a run is fully described by plain data: the base
document, its overrides and its seed. Each run is a pure function of those three, which is
what makes a result independent of where, when and in which order it ran.

Sweep files (TOML) for ``bearingrs sweep``::

    [sweep]    base (a scenario file, relative to this file), seed, runs, metrics, tolerance,
               t_final, dt, sample_every, safety_distance (all but base optional)
    [fixed]    field = value, applied to every run
    [grid]     field = [value, ...], the Cartesian product over all grid fields
    [random]   field = {distribution = "uniform", low, high} or {distribution = "normal",
               mean, std}, drawn for every run from the run's seed

Keys are quoted paths (``"initial.s" = ...``) or tables per section (``[random.initial]``).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import pathlib
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from . import _campaign_stream, _progress, scenario_file
from . import _runs_file as _runs_file_io
from ._sweep_metrics import (
    CERTIFICATE,
    METRICS,
    build_document,
    convergence_time,
    run_task,
    trajectory_metrics,
)
from .errors import BearingError, InvalidFile, InvalidInput, OutputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

_SECTIONS = ("formation", "leader", "models", "controller", "initial", "simulation", "certificate")
_DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
_FORMAT = "bearingrs-sweep/1"
#: The most runs a campaign may have, and the largest master seed (a TOML integer).
MAX_RUNS = 2**63 - 1
MAX_SEED = 2**63 - 1


def _require_pandas():
    try:
        import pandas
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "bearingrs.sweep() returns a pandas DataFrame: pip install 'bearingrs[sweep]' "
            "(or 'bearingrs[dask]' to run on a Dask cluster too)"
        ) from exc
    return pandas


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


def run_seed(master: int, draw: int) -> int:
    """The seed of draw ``draw`` of a campaign with master seed ``master``:
    ``SeedSequence(master, spawn_key=(draw,))`` (what ``SeedSequence(master).spawn`` gives
    the ``draw``-th child) reduced to a non-negative 63-bit integer, so that it fits a TOML
    integer and a user can put it into a scenario file's ``[initial].seed``."""
    ss = np.random.SeedSequence(int(master), spawn_key=(int(draw),))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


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
    return len(parts) == 2 and parts[0] == "initial" and parts[1] in scenario_file._DRAWN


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
                drawn = scenario_file._draw(spec, shape, rng, self.source, k)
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


# ----------------------------------------------------------------------------------------
# Streaming to a file and resuming


def _runs_file(out: str | os.PathLike) -> pathlib.Path:
    p = pathlib.Path(out)
    folder = p.parent if p.suffix == ".jsonl" else p
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"out: the folder {folder} cannot be made ({exc.strerror})", path=folder
        ) from None
    return p if p.suffix == ".jsonl" else p / "runs.jsonl"


def load_runs(path: str | os.PathLike):
    """The runs recorded in a runs file (or a directory holding ``runs.jsonl``) as a
    DataFrame, one row per run, ordered by index. The file is not changed (a campaign may
    be writing it): a last line cut short is left out, and a damaged line raises
    :class:`~bearingrs.errors.InvalidFile` naming the file and the line."""
    p = pathlib.Path(path)
    if p.is_dir():
        p = p / "runs.jsonl"
    if not p.exists():
        raise InvalidInput(f"path: {p} does not exist")
    _, records = _runs_file_io.read(p, _FORMAT)
    return _frame(records)


def _frame(records: Iterable[dict]):
    pd = _require_pandas()
    rows = []
    # a run written twice (an interruption between its write and its bookkeeping) is one row
    unique = {r["key"]: r for r in records}
    for r in sorted(unique.values(), key=lambda r: r["index"]):
        row = {"index": r["index"], "key": r["key"], "seed": r["seed"]}
        row.update(r.get("inputs", {}))
        row["status"] = r["status"]
        row["error"] = r["error"]
        row.update(r.get("metrics", {}))
        rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame):
        frame = frame.set_index("index", drop=False)
        frame.index.name = None
    return frame


class _Writer:
    """Where finished runs go: a runs file, opened and locked for the whole campaign (see
    :mod:`bearingrs._runs_file`), or nowhere."""

    def __init__(self, path: pathlib.Path | None, campaign: Campaign):
        self.file: _runs_file_io.RunsFile | None = None
        self.done: dict[str, dict] = {}
        if path is None:
            return
        self.file = _runs_file_io.RunsFile(path, _FORMAT)
        try:
            header = self.file.header
            if header is not None and header.get("fingerprint") != campaign.fingerprint:
                raise InvalidFile(
                    f"out: {path} holds the runs of another campaign (fingerprint "
                    f"{header.get('fingerprint')}, this one is {campaign.fingerprint}); "
                    "give another output or remove that file",
                    path=path,
                    line=1,
                )
            self.done = {r["key"]: r for r in self.file.records}
            if header is None:
                from ._core import __version__

                self.file.append(
                    {
                        "format": _FORMAT,
                        "fingerprint": campaign.fingerprint,
                        "bearingrs": __version__,
                        "runs": len(campaign),
                        "spec": campaign.spec(),
                    }
                )
        except BaseException:
            self.file.close()
            raise

    def write(self, record: dict) -> None:
        if self.file is not None:
            self.file.append(record)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


def sweep(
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
    client: Any = None,
    workers: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
):
    """Runs a campaign of simulations and returns one row per run.

    Parameters
    ----------
    base : Scenario, scenario file path, scenario document, or an iterable of scenarios
        What every run starts from. With several bases, each is swept alike and the
        ``base`` column says which. Run settings (``t_final``, ``dt``, ``sample_every``,
        ``safety_distance``) come from the scenario's file sections and the arguments below.
    grid : dict of field -> list of values
        The Cartesian product over all fields; a field is a path in the scenario document
        (``"controller.observer_gain"``, ``"models.0.theta"``, ``"simulation.dt"``). A value
        may be a distribution table for a field of ``[initial]``; ``None`` removes a field.
    random : dict of field -> distribution table
        ``{"distribution": "uniform", "low": a, "high": b}`` or ``{"distribution":
        "normal", "mean": m, "std": s}``. Fields of ``[initial]`` that scenario files can
        draw (``follower_positions``, with ``around = "target"`` by default, and
        ``follower_velocities``, ``s``, ``eta_hat``, ``eta_tilde``, ``theta_hat``,
        ``theta_tilde``) are drawn by :mod:`bearingrs.scenario_file` from the run's seed;
        any other numeric field is drawn here, with the shape of its base value, and its
        value becomes a column.
    fixed : dict of field -> value
        Applied to every run.
    runs : int
        Draws per grid point (and base).
    seed : int
        The master seed. Run draw ``k`` gets :func:`run_seed` ``(seed, k)``, so a run's
        numbers depend on its inputs and seed only, never on where or in which order it ran.
    t_final, dt, sample_every, safety_distance : optional
        Shorthands for ``fixed["simulation.t_final"]`` etc.
    metrics : list of str, optional
        Any of :data:`METRICS` (default all): ``final_position_error`` (worst follower at the
        last sample), ``max_position_error`` (worst follower over the run),
        ``max_formation_error`` (``max_t |q~_f(t)|``, all followers stacked),
        ``min_distance`` (least distance between any two agents over the samples),
        ``convergence_time`` (:func:`convergence_time` with ``tolerance``), ``certificate``
        (the columns :data:`CERTIFICATE`, at ``safety_distance``, 0 if unset), ``wall_time``
        (seconds in the simulation; the one column that differs between two executions).
    tolerance : float
        Position error below which a run counts as converged.
    client : None, dask.distributed.Client or concurrent.futures.Executor
        ``None`` runs on a thread pool over ``workers`` threads (default: every core; the
        core releases the GIL while it simulates). A Dask client sends every run to its
        cluster.
    workers : int, optional
        Threads of the local pool.
    out : path, optional
        A ``.jsonl`` file, or a directory for ``runs.jsonl``. One JSON line per finished run
        is appended as it finishes; if the file already holds runs of this same campaign (its
        fingerprint in the first line), those are not run again. The file is locked for the
        whole campaign: a second campaign on it, in any process, raises
        :class:`~bearingrs.errors.CampaignBusy`. A file of another campaign, or with a
        damaged line, raises :class:`~bearingrs.errors.InvalidFile` naming the file and the
        line; a last line cut short (a process killed while writing it) is dropped and its
        run done again.
    progress : None, bool or callable
        A bar over runs on a terminal (``None``), none (``False``), or
        ``progress(done, total)``. An exception it raises stops the campaign as Ctrl-C does
        and propagates as itself.

    Stopping: on Ctrl-C (or an exception from ``progress``) runs not started are
    cancelled, runs in flight on the local threads stop within 0.1 s of simulation and are
    not recorded, every finished run is written, and the exception propagates; a rerun with
    the same ``out`` does the rest and gives the numbers of an uninterrupted campaign.

    Returns
    -------
    pandas.DataFrame
        One row per run, ordered by ``index``: ``index``, ``key``, ``seed``, the varied
        inputs, ``status`` (``ok``, ``diverged``, ``error``, or ``lost`` for a Dask task
        whose worker died, which is not recorded and is run again by a rerun), ``error``,
        then the metrics (NaN where a run failed before computing them).
    """
    _require_pandas()
    campaign = (
        base
        if isinstance(base, Campaign)
        else Campaign(
            base,
            grid=grid,
            random=random,
            fixed=fixed,
            runs=runs,
            seed=seed,
            t_final=t_final,
            dt=dt,
            sample_every=sample_every,
            safety_distance=safety_distance,
            metrics=metrics,
            tolerance=tolerance,
        )
    )
    return execute(campaign, client=client, workers=workers, out=out, progress=progress)


def execute(
    campaign: Campaign,
    client: Any = None,
    workers: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
):
    """Runs a :class:`Campaign` (see :func:`sweep` for the arguments) and returns its
    DataFrame.

    Runs are made as they are submitted, a few per worker ahead, never listed. With ``out``,
    the runs file is locked for the whole campaign (a second campaign on it gets
    :class:`~bearingrs.errors.CampaignBusy`) and each finished run is one line written as
    it finishes. When the campaign is stopped (Ctrl-C, an exception raised by ``progress``,
    a failed write), runs not started are cancelled, runs in flight on the local threads
    are stopped within a progress interval (0.1 s of simulation) and are not recorded (a
    rerun does them), every run that finished is written, and the exception propagates as
    it was raised.
    """
    if not isinstance(campaign, Campaign):
        raise InvalidInput(f"campaign: {type(campaign).__name__}; expected a Campaign")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
    ):
        raise InvalidInput(f"workers: {workers!r}; expected an integer >= 1")
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidInput(
            f"progress: {type(progress).__name__}; expected None, True, False or a callable "
            "progress(done, total)"
        )
    if not (client is None or _campaign_stream.is_dask(client) or hasattr(client, "submit")):
        raise InvalidInput(
            f"client: {type(client).__name__}; expected None, a dask.distributed.Client "
            "or a concurrent.futures.Executor"
        )
    writer = _Writer(_runs_file(out) if out is not None else None, campaign)
    own_pool = None
    try:
        records = dict(writer.done)
        total = max(0, len(campaign) - len(records))
        # under the header's fingerprint a record's index says which run it is: the runs
        # done are skipped without being made again
        done_index = {r["index"] for r in writer.done.values()}
        todo = (campaign.run(i) for i in range(len(campaign)) if i not in done_index)
        bar = _progress.resolve(progress, "sweep")
        if client is None:
            own_pool = ThreadPoolExecutor(max_workers=int(workers or os.cpu_count() or 1))
            stream = _campaign_stream.local_stream(campaign, todo, own_pool)
        elif _campaign_stream.is_dask(client):
            stream = _campaign_stream.dask_stream(campaign, todo, client)
        else:
            stream = _campaign_stream.local_stream(campaign, todo, client)
        unwritten = None
        try:
            for done, record in enumerate(stream, 1):
                records[record["key"]] = record
                if record["status"] != "lost":
                    unwritten = record
                    writer.write(record)
                    unwritten = None
                if bar is not None:
                    bar(done, total)
        except BaseException:
            # the record whose line the interruption cut, and every run that finished
            leftovers = [unwritten] if unwritten is not None else []
            leftovers += stream.stop()
            try:
                for record in leftovers:
                    writer.write(record)
                    records[record["key"]] = record
            except OutputError:
                pass  # the exception that stopped the campaign says more
            raise
    finally:
        if own_pool is not None:
            own_pool.shutdown(wait=True, cancel_futures=True)
        writer.close()
    return _frame(records.values())


__all__ = [
    "CERTIFICATE",
    "METRICS",
    "Campaign",
    "Run",
    "build_document",
    "convergence_time",
    "execute",
    "load_runs",
    "run_seed",
    "run_task",
    "sweep",
    "trajectory_metrics",
]
