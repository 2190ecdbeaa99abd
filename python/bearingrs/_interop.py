"""Conversions from and to the libraries researchers build their problems in: networkx graphs
and python-control / SciPy state-space systems. Each is an optional dependency, imported
only here and only when used."""

from __future__ import annotations

from typing import Any, Hashable, Mapping, Sequence

import numpy as np

from ._arrays import float_array
from .errors import InvalidInput


def _require(module: str, extra: str) -> Any:
    try:
        return __import__(module)
    except ImportError:
        raise ImportError(
            f"this needs {module}, an optional dependency: pip install 'bearingrs[{extra}]'"
        ) from None


def formation_parts(
    graph: Any, leaders: Sequence[Hashable], positions: Any, bearing: str | None
) -> dict[str, Any]:
    """Edges, leaders, labels and positions or bearings of a networkx graph, in agent
    indices (agent ``k`` is the ``k``-th node)."""
    if not (hasattr(graph, "nodes") and hasattr(graph, "edges") and hasattr(graph, "is_directed")):
        raise InvalidInput(f"graph: {type(graph).__name__}; expected a networkx graph")
    if graph.is_directed():
        raise InvalidInput(
            "graph: a directed graph; a bearing formation's graph is undirected "
            "(use graph.to_undirected() if every link is two-way)"
        )
    if graph.is_multigraph():
        raise InvalidInput("graph: a multigraph; expected each edge once (networkx.Graph)")
    labels = list(graph.nodes)
    index = {label: k for k, label in enumerate(labels)}
    if isinstance(leaders, (str, bytes)) or not hasattr(leaders, "__iter__"):
        leaders = [leaders]  # type: ignore[list-item]
    if isinstance(leaders, (set, frozenset)):
        raise InvalidInput("leaders: a set has no order; give a list of node labels")
    lead = []
    for k, label in enumerate(leaders):
        if label not in index:
            raise InvalidInput(f"leaders[{k}]: {label!r} is not a node of the graph")
        lead.append(index[label])
    if bearing is not None:
        rows, edges = [], []
        for k, (u, v, g) in enumerate(graph.edges(data=bearing)):
            if g is None:
                raise InvalidInput(f"bearing: edge ({u!r}, {v!r}) has no attribute {bearing!r}")
            edges.append((index[u], index[v]))
            rows.append(float_array(f"bearing[{k}] of edge ({u!r}, {v!r})", g, 1))
        if not rows:
            raise InvalidInput("graph: has no edges")
        return dict(
            edges=edges, bearings=np.array(rows), leaders=lead, n=len(labels), agents=labels
        )
    edges = [(index[u], index[v]) for u, v in graph.edges]
    if isinstance(positions, str):
        missing = [label for label in labels if positions not in graph.nodes[label]]
        if missing:
            raise InvalidInput(
                f"positions: node {missing[0]!r} has no attribute {positions!r}; give "
                "positions as an attribute name, a mapping or an (n, d) array"
            )
        rows = [
            float_array(f"positions[{label!r}]", graph.nodes[label][positions], 1)
            for label in labels
        ]
        pos = np.array(rows) if len({len(r) for r in rows}) == 1 else None
        if pos is None:
            raise InvalidInput(f"positions: node attribute {positions!r} has mixed dimensions")
    elif isinstance(positions, Mapping):
        missing = [label for label in labels if label not in positions]
        if missing:
            raise InvalidInput(f"positions: no position for node {missing[0]!r}")
        pos = np.array(
            [float_array(f"positions[{label!r}]", positions[label], 1) for label in labels]
        )
    else:
        pos = float_array("positions", positions, 2, (len(labels), None), names=("n", "d"))
    return dict(edges=edges, positions=pos, leaders=lead, agents=labels)


def formation_graph(formation: Any, positions: Any) -> Any:
    """A networkx graph of ``formation`` (see :meth:`Formation.to_networkx`)."""
    nx = _require("networkx", "graph")
    labels = formation.agents
    graph = nx.Graph()
    leaders = set(formation.leaders)
    pos = None
    if positions is not None:
        pos = float_array("positions", positions, 2, (formation.n, formation.dim), names=("n", "d"))
    for k, label in enumerate(labels):
        attrs: dict[str, Any] = {"role": "leader" if k in leaders else "follower"}
        if pos is not None:
            attrs["pos"] = tuple(float(x) for x in pos[k])
        graph.add_node(label, **attrs)
    bearings = {}
    for (i, j), g in zip(formation.edges.tolist(), formation.bearings):
        graph.add_edge(labels[i], labels[j])
        bearings[(labels[i], labels[j])] = g
    # each bearing oriented as graph.edges lists its edge: g*_uv for the reported (u, v)
    for u, v in graph.edges:
        g = bearings.get((u, v))
        g = -bearings[(v, u)] if g is None else g
        graph.edges[u, v]["bearing"] = tuple(float(x) for x in g)
    return graph


def leader_parts(system: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(S, F) = (A, C)`` of an autonomous continuous-time state-space system."""
    if not all(hasattr(system, name) for name in ("A", "B", "C", "D")):
        raise InvalidInput(
            f"system: {type(system).__name__}; expected a state-space system with A, B, C, D "
            "(control.StateSpace or scipy.signal.StateSpace)"
        )
    dt = getattr(system, "dt", None)
    if dt not in (None, 0) and dt is not False:
        raise InvalidInput(
            f"system: a discrete-time system (dt = {dt}); the leader exosystem is "
            "continuous-time, eta_dot = S eta"
        )
    A = float_array("system.A", np.asarray(system.A), 2)
    B = np.asarray(system.B, dtype=float)
    C = float_array("system.C", np.asarray(system.C), 2)
    D = np.asarray(system.D, dtype=float)
    if B.size and np.any(B != 0):
        raise InvalidInput(
            f"system.B: the system has {B.shape[1]} input(s) that move its state; the leader "
            "exosystem eta_dot = S eta is autonomous (B must be empty or zero)"
        )
    if D.size and np.any(D != 0):
        raise InvalidInput(
            "system.D: the system has feedthrough; the leader velocity v_c = F eta has none "
            "(D must be empty or zero)"
        )
    return A, C


def statespace(leader: Any, library: str) -> Any:
    """``leader`` as an autonomous state-space system of ``library``."""
    w, d = leader.S.shape[0], leader.F.shape[0]
    B, D = np.zeros((w, 0)), np.zeros((d, 0))
    if library == "control":
        control = _require("control", "control")
        return control.ss(np.array(leader.S), B, np.array(leader.F), D)
    if library == "scipy":
        from scipy import signal

        # SciPy needs at least one input: a zero one, which moves nothing
        return signal.StateSpace(
            np.array(leader.S), np.zeros((w, 1)), np.array(leader.F), np.zeros((d, 1))
        )
    raise InvalidInput(f"library: {library!r}; expected 'control' or 'scipy'")
