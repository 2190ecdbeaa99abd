"""Scenario files written: a scenario as a document of plain values and that document as
TOML text that reads back as the same scenario."""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from ._initial import Initial
from ._settings import DEFAULT_ATOL, DEFAULT_RTOL
from .errors import InvalidInput
from .models import Model


def to_document(scenario, settings: Any = None) -> dict:
    """The scenario as a document of plain values (explicit arrays, no draws)."""
    f, ld, ini, ct = scenario.formation, scenario.leader, scenario.initial, scenario.controller
    doc: dict[str, Any] = {
        "formation": {
            "n": f.n,
            "leaders": list(f.leaders),
            "edges": f.edges.tolist(),
            "bearings": f.bearings.tolist(),
            **({} if f._agents is None else {"agents": _labels(f.agents)}),
        },
        "leader": {"S": ld.S.tolist(), "F": ld.F.tolist(), "eta0": ld.eta0.tolist()},
    }
    groups: list[tuple[Model, list[int]]] = []
    for a, m in zip(f.followers, scenario.model_list()):
        for gm, members in groups:
            if gm == m:
                members.append(a)
                break
        else:
            groups.append((m, [a]))
    doc["models"] = []
    for m, members in groups:
        entry: dict[str, Any] = {"kind": m.kind, "theta": m.theta.tolist()}
        if type(m)._dim is None:  # a kind of any dimension records its own
            entry["dim"] = m.dim
        entry["followers"] = members
        doc["models"].append(entry)
    k_s, k_theta = scenario._gains
    doc["controller"] = {
        "observer_gain": ct.observer_gain,
        "k_s": _compact_gains(k_s),
        "k_theta": _compact_gains(k_theta),
    }
    initial: dict[str, Any] = {
        "leader_positions": ini.leader_positions.tolist(),
        "follower_positions": ini.follower_positions.tolist(),
    }
    for name in Initial._FIELDS[2:]:  # the optional fields, after the two positions
        v = getattr(ini, name)
        if v is not None:
            initial[name] = [np.asarray(x).tolist() for x in v]
    doc["initial"] = initial
    s = settings if settings is not None else getattr(scenario, "settings", None)
    if s is not None:
        doc["simulation"] = {"t_final": s.t_final, "dt": s.dt, "sample_every": s.sample_every}
        # the method and its tolerances only where they differ from the defaults, so that
        # a file of an RK4 run reads as it always has
        for key, default in (("method", "rk4"), ("rtol", DEFAULT_RTOL), ("atol", DEFAULT_ATOL)):
            if getattr(s, key) != default:
                doc["simulation"][key] = getattr(s, key)
        if s.t_eval is not None:
            doc["simulation"]["t_eval"] = list(s.t_eval)
        if s.estimate_error:
            doc["simulation"]["estimate_error"] = True
        if s.safety_distance is not None:
            doc["certificate"] = {"safety_distance": s.safety_distance}
        if s.events:
            doc["events"] = [_event(e) for e in s.events]
    link = _communication(scenario.communication)
    if link:
        doc["communication"] = link
    return doc


def _communication(c: Any) -> dict[str, Any]:
    """The ``[communication]`` table: the fields that differ from the ideal case's."""
    table: dict[str, Any] = {}
    if c.period is not None:
        table["period"] = c.period
    if c.offsets is not None:
        table["offsets"] = c.offsets if isinstance(c.offsets, str) else c.offsets.tolist()
    if isinstance(c.delay, dict):
        table["delay"] = [[i, j, tau] for (i, j), tau in c.delay.items()]
    elif c.delay != 0.0:
        table["delay"] = c.delay
    for key in ("loss", "position_noise", "velocity_noise"):
        if getattr(c, key) != 0.0:
            table[key] = getattr(c, key)
    if c.noise != "gaussian":
        table["noise"] = c.noise
    if c.schedule:
        table["schedule"] = [
            {"time": s.time, "remove": [list(e) for e in s.remove], "add": [list(e) for e in s.add]}
            for s in c.schedule
        ]
    if c.seed != 0:
        table["seed"] = c.seed
    return table


def _event(e: Any) -> dict[str, Any]:
    """One ``[[events]]`` table."""
    table: dict[str, Any] = {"kind": e.kind, "threshold": e.threshold}
    if e.agents is not None:
        table["agents"] = list(e.agents)
    if e.terminal:
        table["terminal"] = True
    return table


def _labels(agents: list[Any]) -> list[Any]:
    """Agent labels as a file can hold them: strings or integers, all of one kind."""
    kinds = {type(a) for a in agents}
    if kinds <= {str} or kinds <= {int, np.integer}:
        return [a if isinstance(a, str) else int(a) for a in agents]
    raise InvalidInput(
        "agents: a scenario file holds agent labels that are all strings or all integers; "
        f"these are {sorted(k.__name__ for k in kinds)}"
    )


def _compact_gains(gains: list[np.ndarray]) -> Any:
    """The shortest exact spelling of per-follower gains: a scalar for a common ``c I``, one
    matrix when all are equal, else one matrix per follower."""
    first = gains[0]
    if all(g.shape == first.shape and np.array_equal(g, first) for g in gains):
        c = first[0, 0]
        if np.array_equal(first, c * np.eye(len(first))):
            return float(c)
        return first.tolist()
    return [g.tolist() for g in gains]


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(doc: dict, header: str = "") -> str:
    """TOML text of a scenario document (tables and arrays of tables of plain values)."""
    lines = [f"# {line}".rstrip() for line in header.strip().splitlines()] if header else []
    for section, body in doc.items():
        tables = body if isinstance(body, list) else [body]
        for table in tables:
            if lines:
                lines.append("")
            lines.append(f"[[{section}]]" if isinstance(body, list) else f"[{section}]")
            for k, v in table.items():
                lines.append(f"{k} = {_value(v)}")
    return "\n".join(lines) + "\n"


def save(
    scenario, path: str | pathlib.Path, settings: Any = None, header: str = ""
) -> pathlib.Path:
    """Writes ``scenario`` (with its run settings, if any) to ``path``."""
    p = pathlib.Path(path)
    p.write_text(dumps(to_document(scenario, settings), header))
    return p
