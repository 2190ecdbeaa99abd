"""Scenario files read: a parsed TOML document checked section by section, its drawn
fields drawn from its seed, and every problem named by file, section and key."""

from __future__ import annotations

import pathlib
import sys
from typing import Any, Callable

import numpy as np

from ._arrays import finite_scalar, integer
from ._controller import Controller
from ._initial import Initial
from ._settings import Settings
from .errors import BearingError, InvalidInput
from .formation import Formation
from .leader import LeaderSystem
from .models import Model, from_spec, kinds, model_class

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib


# every initial field but the leaders' positions may be drawn; the order fixes each field's
# random stream (its index), so it is the constructor's and must not change
_DRAWN = Initial._FIELDS[1:]


#: Run settings of a file whose [simulation] table leaves some out.
DEFAULT_SETTINGS = {"t_final": 60.0, "dt": 1e-3, "sample_every": 50}


def _file_settings(**fields: Any):
    """:class:`bearingrs.Settings` with the file defaults for what is not given."""
    return Settings(**{**DEFAULT_SETTINGS, **fields})


class ScenarioFileError(InvalidInput):
    """A scenario file is malformed; the message names the file and the key."""


#: The top-level sections of a scenario file, in the order a file writes them.
TOP_LEVEL = (
    "formation",
    "leader",
    "models",
    "controller",
    "initial",
    "simulation",
    "certificate",
    "events",
    "communication",
)


def _fail(path: str, key: str, message: str) -> ScenarioFileError:
    return ScenarioFileError(f"{path}: {key}: {message}")


def _get(table: dict, key: str, path: str, section: str, required: bool = True):
    if key not in table:
        if required:
            raise _fail(path, f"[{section}].{key}", "missing; expected a value")
        return None
    return table[key]


def _draw(spec: dict, shape: tuple[int, ...], rng: np.random.Generator, path: str, key: str):
    kind = spec.get("distribution")
    parameters = {"uniform": ("low", "high"), "normal": ("mean", "std")}
    if not isinstance(kind, str) or kind not in parameters:
        raise _fail(path, key, f"unknown distribution {kind!r}; expected 'uniform' or 'normal'")
    allowed = {"distribution", *parameters[kind]}
    if key.endswith("follower_positions"):
        allowed.add("around")
    extra = sorted(set(spec) - allowed)
    if extra:
        raise _fail(path, f"{key}.{extra[0]}", f"unknown key; expected one of {sorted(allowed)}")
    values = []
    for name in parameters[kind]:
        if name not in spec:
            raise _fail(path, key, f"distribution {kind!r} needs the parameter {name!r}")
        try:
            values.append(finite_scalar(f"{key}.{name}", spec[name]))
        except InvalidInput as exc:
            raise _fail(path, f"{key}.{name}", str(exc).split(": ", 1)[-1]) from None
    if kind == "uniform":
        if not values[0] <= values[1]:
            raise _fail(path, key, f"low = {values[0]:.6g} exceeds high = {values[1]:.6g}")
        return rng.uniform(values[0], values[1], shape)
    if values[1] < 0:
        raise _fail(path, f"{key}.std", f"{values[1]:.6g}; expected a number >= 0")
    return rng.normal(values[0], values[1], shape)


def _check_keys(table: dict, allowed: set[str], path: str, section: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise _fail(
            path, f"[{section}].{extra[0]}", f"unknown key; expected one of {sorted(allowed)}"
        )


def from_document(doc: dict, path: str, build: Callable[..., Any]):
    """Builds ``(build(...), Settings)`` from a parsed scenario document, ``build`` being the
    scenario class (this module sits below it, so it is handed in).

    Every problem is a :class:`ScenarioFileError` naming the file and the section or key:
    the checks below name what they can, and whatever a damaged document trips further in
    (a table where a list belongs, a string where a number does) is reported with the
    section being read, never as a raw ``TypeError``."""
    where = {"section": "top level"}
    try:
        return _from_document(doc, path, where, build)
    except BearingError:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as exc:
        raise _fail(
            path, f"[{where['section']}]", f"malformed ({type(exc).__name__}: {exc})"
        ) from None


def _tables(doc: dict, path: str) -> None:
    """Each section a table (``[[models]]`` a table or an array of tables)."""
    if not isinstance(doc, dict):
        raise _fail(path, "top level", f"a {type(doc).__name__}; expected a table")
    for section in (
        "formation",
        "leader",
        "controller",
        "initial",
        "simulation",
        "certificate",
        "communication",
    ):
        if section in doc and not isinstance(doc[section], dict):
            raise _fail(path, f"[{section}]", f"a {type(doc[section]).__name__}; expected a table")
    models = doc.get("models")
    if models is not None and not (
        isinstance(models, dict)
        or (isinstance(models, list) and all(isinstance(m, dict) for m in models))
    ):
        raise _fail(path, "[[models]]", "expected an array of tables [[models]]")


def _from_document(doc: dict, path: str, where: dict[str, str], build: Callable[..., Any]):
    _tables(doc, path)
    for section in ("formation", "leader", "models", "controller", "initial"):
        if section not in doc:
            raise _fail(path, f"[{section}]", "missing section")
    _check_keys(doc, set(TOP_LEVEL), path, "top level")
    where["section"] = "formation"
    fm = doc["formation"]
    _check_keys(fm, {"n", "leaders", "edges", "bearings", "positions", "agents"}, path, "formation")
    try:
        leaders = _get(fm, "leaders", path, "formation")
        edges = _get(fm, "edges", path, "formation")
        if "positions" in fm and "bearings" in fm:
            raise _fail(path, "[formation]", "give bearings or positions, not both")
        agents = fm.get("agents")
        if "positions" in fm:
            formation = Formation.from_positions(fm["positions"], edges, leaders, agents=agents)
        else:
            formation = Formation(
                edges,
                _get(fm, "bearings", path, "formation"),
                leaders,
                n=fm.get("n"),
                agents=agents,
            )
    except ScenarioFileError:
        raise
    except BearingError as exc:
        raise _fail(path, "[formation]", str(exc)) from None
    where["section"] = "leader"
    ld = doc["leader"]
    _check_keys(ld, {"S", "F", "eta0"}, path, "leader")
    try:
        leader = LeaderSystem(
            _get(ld, "S", path, "leader"),
            _get(ld, "F", path, "leader"),
            _get(ld, "eta0", path, "leader"),
        )
    except ScenarioFileError:
        raise
    except BearingError as exc:
        raise _fail(path, "[leader]", str(exc)) from None
    followers = formation.followers
    assigned: dict[int, Model] = {}
    where["section"] = "[models]"
    entries = doc["models"]
    if isinstance(entries, dict):
        entries = [entries]
    for k, entry in enumerate(entries):
        key = f"[[models]][{k}]"
        if not isinstance(entry, dict):
            raise _fail(path, key, "expected a table with kind and theta")
        _check_keys(entry, {"kind", "theta", "dim", "followers"}, path, f"models][{k}")
        kind = entry.get("kind")
        if kind is None:
            raise _fail(
                path,
                f"{key}.kind",
                f"missing; expected one of {', '.join(kinds())}",
            )
        try:
            model = from_spec(
                kind, entry.get("theta", _default_theta(kind)), entry.get("dim", formation.dim)
            )
        except (BearingError, ValueError, TypeError) as exc:
            raise _fail(path, key, str(exc)) from None
        members = entry.get("followers", followers)
        for a in members:
            if a not in followers:
                raise _fail(
                    path,
                    f"{key}.followers",
                    f"agent {a} is not a follower; the followers are {followers}",
                )
            if a in assigned:
                raise _fail(path, f"{key}.followers", f"follower {a} already has a model")
            assigned[a] = model
    missing = [a for a in followers if a not in assigned]
    if missing:
        raise _fail(path, "[[models]]", f"followers {missing} have no model")
    models = [assigned[a] for a in followers]
    where["section"] = "controller"
    ct = doc["controller"]
    _check_keys(ct, {"observer_gain", "k_s", "k_theta"}, path, "controller")
    try:
        controller = Controller(
            _get(ct, "observer_gain", path, "controller"),
            _gain_value(ct.get("k_s", 1.0)),
            _gain_value(ct.get("k_theta", 1.0)),
            per_follower=_ragged(ct),
        )
    except ScenarioFileError:
        raise
    except BearingError as exc:
        raise _fail(path, "[controller]", str(exc)) from None
    where["section"] = "initial"
    ini = dict(doc["initial"])
    _check_keys(ini, {"leader_positions", "seed", *_DRAWN}, path, "initial")
    try:
        seed = integer("seed", ini.pop("seed", 0), 0, 2**63 - 1)
    except InvalidInput as exc:
        raise _fail(path, "[initial].seed", str(exc).split(": ", 1)[-1]) from None
    lp = _get(ini, "leader_positions", path, "initial")
    values = draw_initial(ini, seed, formation, leader, models, lp, path)
    if "follower_positions" not in values:
        raise _fail(path, "[initial].follower_positions", "missing; expected a value")
    try:
        initial = Initial(lp, values.pop("follower_positions"), **values)
    except BearingError as exc:
        raise _fail(path, "[initial]", str(exc)) from None
    where["section"] = "simulation"
    sim = doc.get("simulation", {})
    cert = doc.get("certificate", {})
    for table, section in ((sim, "simulation"), (cert, "certificate")):
        if not isinstance(table, dict):
            raise _fail(path, f"[{section}]", "expected a table")
    run_keys = (
        "t_final",
        "dt",
        "sample_every",
        "method",
        "rtol",
        "atol",
        "t_eval",
        "estimate_error",
    )
    _check_keys(sim, set(run_keys), path, "simulation")
    _check_keys(cert, {"safety_distance"}, path, "certificate")
    fields = {k: sim[k] for k in run_keys if k in sim}
    if "events" in doc:
        fields["events"] = _events(doc["events"], path)
    if "safety_distance" in cert:
        fields["safety_distance"] = cert["safety_distance"]
    try:
        settings = _file_settings(**fields)
    except InvalidInput as exc:
        field = str(exc).split(":", 1)[0]
        section = "certificate" if field == "safety_distance" else "simulation"
        raise _fail(path, f"[{section}].{field}", str(exc).split(": ", 1)[-1]) from None
    given = "simulation" in doc or "certificate" in doc or "events" in doc
    where["section"] = "communication"
    communication = _communication(doc.get("communication", {}), path)
    try:
        scenario = build(
            formation,
            leader,
            models,
            controller,
            initial,
            settings=settings if given else None,
            communication=communication,
        )
    except BearingError as exc:
        raise _fail(path, _section_of(str(exc)), str(exc)) from None
    return scenario, settings


def _events(tables: Any, path: str) -> list:
    """The ``[[events]]`` of a file: each a table of ``kind``, ``threshold`` and, as the
    kind needs, ``agents`` and ``terminal``."""
    from .events import Event

    if not (isinstance(tables, list) and all(isinstance(t, dict) for t in tables)):
        raise _fail(path, "[[events]]", "expected an array of tables [[events]]")
    out = []
    for k, table in enumerate(tables):
        _check_keys(table, {"kind", "threshold", "agents", "terminal"}, path, f"events.{k}")
        agents = table.get("agents")
        try:
            out.append(
                Event(
                    table.get("kind"),
                    table.get("threshold"),
                    None if agents is None else tuple(agents),
                    table.get("terminal", False),
                )
            )
        except (InvalidInput, TypeError) as exc:
            raise _fail(path, f"[[events]] {k}", str(exc)) from None
    return out


_COMMUNICATION_KEYS = {
    "period",
    "offsets",
    "delay",
    "loss",
    "position_noise",
    "velocity_noise",
    "noise",
    "schedule",
    "seed",
}


def _communication(table: dict, path: str) -> Any:
    """The ``[communication]`` table: ``br.Communication``'s fields, ``delay`` one value or
    ``[[i, j, tau], ...]``, ``schedule`` tables of ``time``, ``remove`` and ``add``."""
    from .communication import Communication, Switch

    _check_keys(table, _COMMUNICATION_KEYS, path, "communication")
    fields = dict(table)
    delay = fields.get("delay")
    if isinstance(delay, list):
        if not all(isinstance(x, list) and len(x) == 3 for x in delay):
            raise _fail(path, "[communication].delay", "expected a delay or [[i, j, tau], ...]")
        fields["delay"] = {(x[0], x[1]): x[2] for x in delay}
    schedule = fields.get("schedule", [])
    if not (isinstance(schedule, list) and all(isinstance(t, dict) for t in schedule)):
        raise _fail(path, "[communication].schedule", "expected tables of time, remove and add")
    switches = []
    for k, t in enumerate(schedule):
        _check_keys(t, {"time", "remove", "add"}, path, f"communication.schedule.{k}")
        try:
            switches.append(Switch(t.get("time"), t.get("remove", []), t.get("add", [])))
        except InvalidInput as exc:
            raise _fail(path, f"[communication].schedule[{k}]", str(exc)) from None
    fields["schedule"] = switches
    try:
        return Communication(**fields)
    except InvalidInput as exc:
        field = str(exc).split(":", 1)[0].split("[", 1)[0]
        raise _fail(path, f"[communication].{field}", str(exc).split(": ", 1)[-1]) from None


def _gain_value(value: Any) -> Any:
    """A gain from a file, read as an array (a file is never ambiguous): a number; a 1-D or
    2-D array, shared; a 3-D array, one matrix per follower. Ragged per-follower lists
    (different parameter counts) are spelled per follower by :func:`_ragged`."""
    if isinstance(value, list):
        try:
            return np.asarray(value, dtype=float)
        except (ValueError, TypeError):
            return 1.0  # ragged: _ragged gives every follower its own
    return value


def _ragged(table: dict) -> Any:
    """``per_follower`` entries for the gains of a file that differ in size by follower."""
    entries: list[dict[str, Any]] | None = None
    for key in ("k_s", "k_theta"):
        value = table.get(key)
        if not isinstance(value, list):
            continue
        try:
            np.asarray(value, dtype=float)
            continue
        except (ValueError, TypeError):
            pass
        if entries is None:
            entries = [{} for _ in value]
        if len(entries) != len(value):
            raise InvalidInput(
                f"{key}: {len(value)} per-follower gains; another gain lists {len(entries)}"
            )
        for entry, gain in zip(entries, value):
            entry[key] = gain
    return entries


def _section_of(message: str) -> str:
    """The file section a cross-check error belongs to, from the field it names."""
    field = message.split(":", 1)[0]
    for prefix, section in (
        ("controller", "[controller]"),
        ("k_s", "[controller]"),
        ("k_theta", "[controller]"),
        ("observer_gain", "[controller]"),
        ("models", "[[models]]"),
        ("leader.", "[leader]"),
        ("formation", "[formation]"),
        ("communication", "[communication]"),
    ):
        if field.startswith(prefix):
            return section
    return "[initial]"


def _default_theta(kind: str):
    try:
        return model_class(kind)._default_theta
    except BearingError:
        return (1.0, 0.0)  # an unknown kind: from_spec names it


def load(path: str | pathlib.Path, build: Callable[..., Any]):
    """Reads a scenario file: ``(build(...), Settings)``."""
    p = pathlib.Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioFileError(f"{p}: cannot be read ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioFileError(f"{p}: not valid TOML ({exc})") from None
    return from_document(doc, str(p), build)


def draw_initial(
    table: dict, seed: int, formation: Any, leader: Any, models: list, lp: Any, path: str
) -> dict[str, Any]:
    """The fields of an ``[initial]`` table other than ``leader_positions``, every
    distribution table drawn from ``seed`` (field ``k`` of :data:`_DRAWN` from
    ``numpy.random.default_rng([seed, k])``, so that each field's draw depends on the seed
    alone); ``follower_positions`` drawn ``around = "target"`` are offsets from the target
    of the leaders at ``lp``. ``models`` has one entry per follower."""
    followers = list(formation.followers)
    nf, d, w = len(followers), formation.dim, leader.w
    shapes = {
        "follower_positions": (nf, d),
        "follower_velocities": (nf, d),
        "s": (nf, d),
        "eta_hat": (nf, w),
        "eta_tilde": (nf, w),
    }
    values: dict[str, Any] = {}
    for idx, name in enumerate(_DRAWN):
        if name not in table:
            continue
        spec = table[name]
        key = f"[initial].{name}"
        if isinstance(spec, dict):
            rng = np.random.default_rng([seed, idx])
            if name in ("theta_hat", "theta_tilde"):
                values[name] = [_draw(spec, (m.n_params,), rng, path, key) for m in models]
            else:
                draw = _draw(spec, shapes[name], rng, path, key)
                around = spec.get("around", "target")
                if name == "follower_positions" and around not in ("target", "origin"):
                    raise _fail(path, f"{key}.around", f"{around!r}; expected 'target' or 'origin'")
                if name == "follower_positions" and around == "target":
                    try:
                        draw = draw + np.asarray(formation.target(lp))[followers]
                    except BearingError as exc:
                        raise _fail(path, key, f"around = 'target': {exc}") from None
                values[name] = draw
        else:
            values[name] = spec
    return values
