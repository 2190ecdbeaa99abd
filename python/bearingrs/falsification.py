"""Falsification: a search over sets of initial conditions and model parameters for the run
that comes closest to collision (or errs most, or converges last), handing back the
counterexample as a scenario.

Fields are named by their paths in the scenario document (:mod:`bearingrs.campaign`):
``initial.follower_positions``, ``initial.s``, ``initial.eta_tilde``, ``models.0.theta``
and the other drawn fields of ``[initial]``. Every member of a generation differs from the
scenario only there, so a generation is one ensemble (:mod:`bearingrs.ensemble`), and each
member's numbers are those of the member run alone, wherever it ran. A scenario with
communication (:class:`~bearingrs.Communication`) runs its members one at a time, with the
same metrics read off their samples; its certificate claims nothing, so no member is checked
against it.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from . import _falsify_search, scenario_file
from ._arrays import finite_scalar, integer
from ._campaign_plan import _plain
from ._falsify_eval import FIELDS, evaluate_members, member_scenario
from ._optional import optional
from ._settings import _resolve_run
from .ensemble import ENSEMBLE_METRICS
from .errors import CertificateViolated, InvalidInput
from .result import Result
from .scenario import Scenario, Settings
from .sets import is_set

__all__ = ["OBJECTIVES", "VIOLATION_TOLERANCE", "Falsification", "falsify"]

#: The named objectives: the metric and whether the worst case is its least (``"min"``) or
#: its largest (``"max"``) value. A callable objective takes the dict of
#: :data:`~bearingrs.ensemble.ENSEMBLE_METRICS` (arrays over the generation's members) and
#: returns one number per member; its least value is the worst case.
OBJECTIVES = {
    "min_distance": "min",
    "max_position_error": "max",
    "final_position_error": "max",
    "max_formation_error": "max",
    "convergence_time": "max",
}

#: A found least distance this far below a certified bound (relative to the bound's size,
#: at least 1e-6 absolute) is a violation; closer, it may be the integrator's error.
VIOLATION_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Falsification:
    """What :func:`falsify` found.

    Attributes
    ----------
    scenario : Scenario
        The worst case found, with the run settings of the search (``scenario.save(path)``
        writes it as a scenario file that ``bearingrs run`` reruns).
    value : float
        Its objective (the metric, or the callable's number).
    result : Result
        Its run.
    history : pandas.DataFrame
        Every evaluated point, in evaluation order: ``generation``, ``member``, ``status``,
        ``objective``, the :data:`~bearingrs.ensemble.ENSEMBLE_METRICS`, the certified
        least distance of the member (``certified_bound``, NaN where the certificate's
        premises fail) and one column per coordinate of every searched field, in the set's
        coordinates (offsets from the target for ``around="target"``), named
        ``field[i,j]``.
    generations : pandas.DataFrame
        Per generation: ``evaluations`` (so far), ``best`` (of the generation) and
        ``best_so_far``.
    """

    scenario: Scenario
    value: float
    result: Result
    history: Any
    generations: Any
    objective: str
    method: str
    seed: int
    over: dict[str, Any] = field(default_factory=dict)

    @property
    def evaluations(self) -> int:
        """The number of runs made."""
        return len(self.history)

    def __repr__(self) -> str:
        return (
            f"Falsification({self.objective} = {self.value:.6g} after {self.evaluations} runs, "
            f"method={self.method!r}, seed={self.seed})"
        )


def _pandas():
    return optional("pandas", "falsify returns pandas DataFrames: pip install 'bearingrs[falsify]'")


def _check_over(sc: Scenario, over: Any) -> dict[str, Any]:
    """``over`` with every set shaped for its field, or :class:`InvalidInput` naming it."""
    if not isinstance(over, Mapping) or not over:
        raise InvalidInput(
            f"over: {over!r}; expected a dict of field -> set, e.g. "
            "{'initial.follower_positions': br.sets.Box(-5, 5, around='target')}"
        )
    shapes = _field_shapes(sc)
    out: dict[str, Any] = {}
    for name, region in over.items():
        if not isinstance(name, str) or not (name in FIELDS or name in shapes):
            raise InvalidInput(
                f"over[{name!r}]: not a field that a search can vary; expected "
                f"initial.<{'|'.join(FIELDS_SHORT)}> or models.<k>.theta "
                f"(k < {sum(1 for k in shapes if k.startswith('models.'))})"
            )
        if not is_set(region):
            raise InvalidInput(
                f"over[{name!r}]: {type(region).__name__}; expected a br.sets.Box or br.sets.Ball"
            )
        shape = shapes.get(name)
        if shape is None:
            raise InvalidInput(
                f"over[{name!r}]: the followers' parameter counts differ, so the field is "
                "not an array; search models.<k>.theta instead"
            )
        if region.around == "target" and name != "initial.follower_positions":
            raise InvalidInput(
                f"over[{name!r}].around: 'target' is for initial.follower_positions only"
            )
        if region.shape not in ((), shape):
            try:
                np.broadcast_shapes(region.shape, shape)
            except ValueError:
                raise InvalidInput(
                    f"over[{name!r}]: a set of shape {region.shape}; the field has shape {shape}"
                ) from None
        try:
            out[name] = region.shaped(shape)
        except InvalidInput as exc:
            raise InvalidInput(f"over[{name!r}]: {exc}") from None
    pairs = (
        ("initial.follower_velocities", "initial.s"),
        ("initial.eta_hat", "initial.eta_tilde"),
        ("initial.theta_hat", "initial.theta_tilde"),
    )
    for a, b in pairs:
        if a in out and b in out:
            raise InvalidInput(f"over[{b!r}]: given with {a!r}; search at most one of the two")
    return out


FIELDS_SHORT = tuple(f.split(".", 1)[1] for f in FIELDS)


def _field_shapes(sc: Scenario) -> dict[str, tuple[int, ...] | None]:
    f = sc.formation
    nf, d, w = f.n_followers, f.dim, sc.leader.w
    shapes: dict[str, tuple[int, ...] | None] = {
        "initial.follower_positions": (nf, d),
        "initial.follower_velocities": (nf, d),
        "initial.s": (nf, d),
        "initial.eta_hat": (nf, w),
        "initial.eta_tilde": (nf, w),
    }
    counts = {m.n_params for m in sc.model_list()}
    theta = (nf, counts.pop()) if len(counts) == 1 else None
    shapes["initial.theta_hat"] = theta
    shapes["initial.theta_tilde"] = theta
    doc = scenario_file.to_document(sc)
    for k, entry in enumerate(doc["models"]):
        shapes[f"models.{k}.theta"] = (len(entry["theta"]),)
    return shapes


def _objective(objective: Any) -> tuple[str, Callable[[dict[str, np.ndarray]], np.ndarray], float]:
    """``(name, value of the members, sign)``: the search minimises ``sign * value``."""
    if callable(objective):
        name = getattr(objective, "__name__", "objective")

        def custom(metrics: dict[str, np.ndarray]) -> np.ndarray:
            value = np.asarray(objective(metrics), dtype=float)
            count = len(metrics["min_distance"])
            if value.shape != (count,):
                raise InvalidInput(
                    f"objective: {name} returned shape {value.shape}; expected one number per "
                    f"member, shape ({count},)"
                )
            return value

        return name, custom, 1.0
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InvalidInput(
            f"objective: {objective!r}; expected one of {', '.join(OBJECTIVES)} or a callable "
            "on the ensemble metrics"
        )
    sign = 1.0 if OBJECTIVES[objective] == "min" else -1.0

    def named(metrics: dict[str, np.ndarray]) -> np.ndarray:
        value = np.asarray(metrics[objective], dtype=float)
        if objective == "convergence_time":
            # not converged by the end: at least the horizon
            value = np.where(np.isnan(value), metrics["t_last"], value)
        return value

    return objective, named, sign


def _check_client(client: Any) -> None:
    if client is not None and not hasattr(client, "submit"):
        raise InvalidInput(
            f"client: {type(client).__name__}; expected None, a dask.distributed.Client or a "
            "concurrent.futures.Executor"
        )


def _workers(client: Any) -> int:
    info = getattr(client, "scheduler_info", None)
    if callable(info):
        return max(1, len(info().get("workers", {})))
    return max(1, int(getattr(client, "_max_workers", 1) or 1))


def falsify(
    sc: Scenario,
    over: Mapping[str, Any],
    objective: str | Callable[[dict[str, np.ndarray]], Any] = "min_distance",
    budget: int = 2000,
    method: str = "cma",
    seed: int = 0,
    client: Any = None,
    t_final: float | None = None,
    dt: float | None = None,
    sample_every: int | None = None,
    population: int | None = None,
    tolerance: float = 1.0,
    check_certificate: bool = True,
    out: str | os.PathLike | None = None,
) -> Falsification:
    """Searches sets of initial conditions and parameters for the worst run.

    Parameters
    ----------
    sc : Scenario
        What every run starts from; the searched fields replace the scenario's (a field of a
        pair, ``initial.eta_tilde`` say, replaces its partner ``initial.eta_hat``).
    over : dict of field -> set
        The fields searched, each over a :class:`~bearingrs.sets.Box` or
        :class:`~bearingrs.sets.Ball` (shaped to the field): ``initial.follower_positions``
        (``around="target"`` for offsets from the target), ``initial.follower_velocities``,
        ``initial.s``, ``initial.eta_hat``, ``initial.eta_tilde``, ``initial.theta_hat``,
        ``initial.theta_tilde``, ``models.<k>.theta`` (``k`` the model's entry in the
        scenario file).
    objective : str or callable
        ``"min_distance"`` (least distance between any two agents over the samples; the
        worst case is its least value), ``"max_position_error"``, ``"final_position_error"``,
        ``"max_formation_error"``, ``"convergence_time"`` (a member not converged by the end
        counts as the horizon; the worst case is the largest value of each), or a callable
        on the dict of :data:`~bearingrs.ensemble.ENSEMBLE_METRICS` returning one number per
        member, whose least value is the worst case.
    budget : int
        The number of runs.
    method : {"cma", "random"}
        CMA-ES (the ``cma`` package, ``pip install 'bearingrs[falsify]'``) with restarts,
        or uniform random sampling of the sets; both a population a generation.
    seed : int
        The search's seed: the same seed gives the same points, values and worst case, with
        or without ``client``, on any number of workers.
    client : None, dask.distributed.Client or concurrent.futures.Executor
        ``None`` simulates each generation as one ensemble here (on every core). A client
        splits each generation into one ensemble per worker.
    t_final, dt, sample_every : optional
        The runs' settings; left out, from the scenario's.
    population : int, optional
        Members per generation (default ``max(8, 4 + floor(3 ln N))`` for ``N`` coordinates
        searched, CMA-ES's default population but at least 8).
    tolerance : float
        Position error below which a member counts as converged (``convergence_time``).
    check_certificate : bool
        For every member whose certificate's premises hold (Proposition 1, both forms; see
        :class:`~bearingrs.report.Certificate`), compare its least distance with the least
        distance the certificate guarantees; a member below it by more than
        :data:`VIOLATION_TOLERANCE` raises :class:`~bearingrs.errors.CertificateViolated`
        with the member saved as a scenario file.
    out : path, optional
        The folder a counterexample is written to (default: a new temporary folder).

    Returns
    -------
    Falsification
        The worst scenario, its value and run, every point and the history per generation.
    """
    if not isinstance(sc, Scenario):
        raise InvalidInput(f"sc: {type(sc).__name__}; expected a Scenario")
    over = _check_over(sc, over)
    name, value_of, sign = _objective(objective)
    budget = integer("budget", budget, 1)
    if not isinstance(method, str) or method not in _falsify_search.METHODS:
        raise InvalidInput(f"method: {method!r}; expected one of {_falsify_search.METHODS}")
    seed = integer("seed", seed, 0, 2**63 - 1)
    _check_client(client)
    run = _resolve_run(
        sc.settings,
        t_final,
        dt,
        sample_every,
        "falsify(..., t_final=, dt=) or a scenario with settings",
    )
    dim = sum(region.dim for region in over.values())
    if dim == 0:
        raise InvalidInput("over: the sets have no coordinates to search")
    population = (
        _falsify_search.default_population(dim)
        if population is None
        else integer("population", population, 2)
    )
    tolerance = finite_scalar("tolerance", tolerance)
    if not tolerance > 0:
        raise InvalidInput(f"tolerance: {tolerance!r}; expected a positive number")
    if not isinstance(check_certificate, (bool, np.bool_)):
        raise InvalidInput(f"check_certificate: {check_certificate!r}; expected True or False")
    if method == "cma":
        _falsify_search._require_cma()
    pd = _pandas()

    doc = _plain(scenario_file.to_document(sc))
    target = np.asarray(sc.formation.target(sc.initial.leader_positions))
    target_f = target[sc.formation.followers]
    fields = list(over)
    offsets = np.cumsum([0] + [over[k].dim for k in fields])
    rows: list[dict[str, Any]] = []
    records: list[tuple[int, dict[str, Any], float]] = []  # (row, overrides, loss)
    generations: list[dict[str, Any]] = []
    workers = 1 if client is None else _workers(client)

    def overrides_of(u: np.ndarray) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        ov: dict[str, Any] = {}
        coords: dict[str, np.ndarray] = {}
        for j, k in enumerate(fields):
            region = over[k]
            x = region.from_unit(u[None, offsets[j] : offsets[j + 1]])[0]
            coords[k] = x
            value = x + target_f if region.around == "target" else x
            ov[k] = _plain(np.asarray(value))
            partner = _PARTNER.get(k)
            if partner is not None:
                ov[partner] = None
        return ov, coords

    def evaluate(points: np.ndarray) -> np.ndarray:
        made = [overrides_of(u) for u in points]
        overrides = [m[0] for m in made]
        args = (doc, run, tolerance, check_certificate)
        if client is None:
            parts = [evaluate_members(overrides, *args)]
        else:
            chunks = np.array_split(np.arange(len(overrides)), min(workers, len(overrides)))
            futures = [
                client.submit(evaluate_members, [overrides[i] for i in c], *args)
                for c in chunks
                if len(c)
            ]
            parts = [f.result() for f in futures]
        metrics = {
            key: np.concatenate([np.asarray(p[key]) for p in parts])
            for key in (*ENSEMBLE_METRICS, "certified_bound")
        }
        status = [s for p in parts for s in p["status"]]
        values = value_of(metrics)
        ok = np.array([s == "ok" for s in status])
        losses = np.where(ok & np.isfinite(values), sign * values, np.nan)
        g = len(generations)
        for k, (ov, coords) in enumerate(made):
            row: dict[str, Any] = {"generation": g, "member": k, "status": status[k]}
            row["objective"] = float(values[k])
            for key in (*ENSEMBLE_METRICS, "certified_bound"):
                row[key] = float(metrics[key][k])
            for fk, x in coords.items():
                for index in np.ndindex(*x.shape):
                    row[f"{fk}[{','.join(map(str, index))}]"] = float(x[index])
            rows.append(row)
            records.append((len(rows) - 1, ov, float(losses[k])))
        if check_certificate:
            _check_violations(sc, rows, records, made, metrics, run, out)
        finite = losses[np.isfinite(losses)]
        best = float(sign * finite.min()) if finite.size else float("nan")
        so_far = [r[2] for r in records if np.isfinite(r[2])]
        generations.append(
            {
                "generation": g,
                "evaluations": len(rows),
                "best": best,
                "best_so_far": float(sign * min(so_far)) if so_far else float("nan"),
            }
        )
        return losses

    rng = np.random.default_rng([seed, 0xFA151F])
    search = _falsify_search.cma_search if method == "cma" else _falsify_search.random_search
    search(dim, budget, population, rng, evaluate)

    finite = [r for r in records if np.isfinite(r[2])]
    if not finite:
        raise InvalidInput(
            f"over: no run of the {len(records)} ran to the end; the first failed with: "
            f"{rows[0]['status']}"
        )
    _, best_overrides, best_loss = min(finite, key=lambda r: r[2])
    worst = member_scenario(doc, best_overrides).replace(
        settings=Settings(run[0], run[1], run[2], safety_distance=_gamma_of(sc))
    )
    history = pd.DataFrame(rows)
    frame = pd.DataFrame(generations)
    return Falsification(
        scenario=worst,
        value=float(sign * best_loss),
        result=worst.simulate(progress=False),
        history=history,
        generations=frame,
        objective=name,
        method=method,
        seed=seed,
        over=over,
    )


_PARTNER = {
    "initial.follower_velocities": "initial.s",
    "initial.s": "initial.follower_velocities",
    "initial.eta_hat": "initial.eta_tilde",
    "initial.eta_tilde": "initial.eta_hat",
    "initial.theta_hat": "initial.theta_tilde",
    "initial.theta_tilde": "initial.theta_hat",
}


def _gamma_of(sc: Scenario) -> float | None:
    return None if sc.settings is None else sc.settings.safety_distance


def _check_violations(sc, rows, records, made, metrics, run, out) -> None:
    """Raises :class:`CertificateViolated` for the first member of the generation whose
    least distance is below its certified bound by more than the tolerance."""
    count = len(made)
    first = len(rows) - count
    for k in range(count):
        bound = metrics["certified_bound"][k]
        found = metrics["min_distance"][k]
        if not (np.isfinite(bound) and np.isfinite(found)):
            continue
        if rows[first + k]["status"] != "ok":
            continue
        scale = max(1.0, abs(bound))
        if found < bound - VIOLATION_TOLERANCE * scale:
            folder = (
                pathlib.Path(out)
                if out is not None
                else pathlib.Path(tempfile.mkdtemp(prefix="bearingrs-counterexample-"))
            )
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / "counterexample.toml"
            doc = _plain(scenario_file.to_document(sc))
            bad = member_scenario(doc, made[k][0]).replace(
                settings=Settings(run[0], run[1], run[2], safety_distance=_gamma_of(sc))
            )
            bad.save(
                path,
                header=f"A run whose least distance {found:.12g} is below the least distance "
                f"{bound:.12g} that Proposition 1 certifies for it.",
            )
            raise CertificateViolated(
                f"falsify: generation {rows[first + k]['generation']}, member {k}: least "
                f"distance {found:.9g} is below the certified {bound:.9g}; the counterexample "
                f"is saved to {path}",
                path=path,
                value=float(found),
                bound=float(bound),
            )
