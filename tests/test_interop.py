"""networkx graphs and python-control / SciPy systems become formations and leader systems,
and back; checked against the library's own constructors and against python-control's
simulation of the same system."""

from __future__ import annotations

import control
import networkx as nx
import numpy as np
import pytest

import bearingrs as br

POSITIONS = {"a": (0.0, 0.0), "b": (4.0, 0.0), "c": (4.0, 3.0), "d": (0.0, 3.0), "e": (2.0, 5.0)}
EDGES = [("a", "b"), ("b", "c"), ("c", "d"), ("d", "a"), ("a", "c"), ("c", "e"), ("d", "e")]


def labelled_graph() -> nx.Graph:
    g = nx.Graph()
    for label, p in POSITIONS.items():
        g.add_node(label, pos=p)
    g.add_edges_from(EDGES)
    return g


def by_index(leaders=("b", "a")) -> br.Formation:
    labels = list(POSITIONS)
    return br.Formation.from_positions(
        np.array(list(POSITIONS.values())),
        [(labels.index(u), labels.index(v)) for u, v in EDGES],
        [labels.index(x) for x in leaders],
    )


def test_a_graph_with_labels_and_positions_is_the_formation_by_index():
    f = br.Formation.from_networkx(labelled_graph(), leaders=["b", "a"])
    want = by_index()
    assert f.agents == list(POSITIONS) and f.leaders == want.leaders == [1, 0]
    assert np.array_equal(f.bearing_laplacian(), want.bearing_laplacian())
    assert np.array_equal(f.laplacian(), want.laplacian())
    # positions as a mapping or as an array in node order give the same formation
    mapping = br.Formation.from_networkx(nx.Graph(EDGES), ["b", "a"], positions=POSITIONS)
    array = br.Formation.from_networkx(
        labelled_graph(), ["b", "a"], positions=np.array(list(POSITIONS.values()))
    )
    assert mapping == f == array
    assert f.agent_index("c") == 2


def test_to_networkx_and_back_keeps_the_formation():
    f = br.Formation.from_networkx(labelled_graph(), leaders=["b", "a"])
    g = f.to_networkx(positions=np.array(list(POSITIONS.values())))
    assert {n: d["role"] for n, d in g.nodes(data=True)} == {
        "a": "leader",
        "b": "leader",
        "c": "follower",
        "d": "follower",
        "e": "follower",
    }
    for u, v, bearing in g.edges(data="bearing"):
        diff = np.subtract(POSITIONS[u], POSITIONS[v])
        assert np.allclose(bearing, diff / np.linalg.norm(diff), rtol=0, atol=1e-15)
    back = br.Formation.from_networkx(g, ["b", "a"], bearing="bearing")
    assert np.array_equal(back.bearing_laplacian(), f.bearing_laplacian())
    assert back.agents == f.agents and back.leaders == f.leaders
    # from positions stored on the nodes, too
    assert br.Formation.from_networkx(g, ["b", "a"]) == f


def test_a_scenario_from_a_graph_runs_with_its_labels(tmp_path):
    f = br.Formation.from_networkx(labelled_graph(), leaders=["b", "a"])
    system = control.ss(
        [[0.0, 1.0], [-1.0, 0.0]], np.zeros((2, 0)), [[0.3, 0.0], [0.0, 0.2]], np.zeros((2, 0))
    )
    leader = br.LeaderSystem.from_statespace(system, eta0=[1.0, 0.0])
    lp = np.array([POSITIONS["b"], POSITIONS["a"]])
    target = f.target(lp)
    sc = br.Scenario(
        f,
        leader,
        br.models.PointMass(2, 1.0, 0.2),
        br.Controller(3.0, k_s=2.0),
        br.Initial(lp, target[f.followers] + 0.2),
    )
    res = sc.simulate(0.2, 1e-3, 50, progress=False)
    assert res.agents == list(POSITIONS)
    # the same scenario by index runs the same
    by_idx = br.Scenario(
        by_index(),
        br.LeaderSystem(system.A, system.C, [1.0, 0.0]),
        sc.models,
        sc.controller,
        sc.initial,
    )
    assert np.array_equal(by_idx.simulate(0.2, 1e-3, 50, progress=False).q, res.q)
    sc.save(tmp_path / "labelled.toml")
    loaded = br.Scenario.load(tmp_path / "labelled.toml")
    assert loaded == sc and loaded.formation.agents == list(POSITIONS)


def test_graphs_that_are_not_formations_are_refused():
    with pytest.raises(br.InvalidInput, match="graph: a directed graph"):
        br.Formation.from_networkx(nx.DiGraph(EDGES), ["a"], positions=POSITIONS)
    with pytest.raises(br.InvalidInput, match="graph: a multigraph"):
        br.Formation.from_networkx(nx.MultiGraph(EDGES), ["a"], positions=POSITIONS)
    with pytest.raises(br.InvalidInput, match="positions: node 'a' has no attribute 'pos'"):
        br.Formation.from_networkx(nx.Graph(EDGES), ["a"])
    with pytest.raises(br.InvalidInput, match=r"leaders.0.: 'z' is not a node"):
        br.Formation.from_networkx(labelled_graph(), ["z"])
    with pytest.raises(br.InvalidInput, match="bearing: edge"):
        br.Formation.from_networkx(labelled_graph(), ["a"], bearing="g")


def test_a_statespace_system_is_the_leader_system_it_describes():
    S = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.5], [0.0, -1.5, 0.0]])
    F = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    eta0 = np.array([1.0, 2.0, -1.0])
    system = control.ss(S, np.zeros((3, 0)), F, np.zeros((2, 0)))
    leader = br.LeaderSystem.from_statespace(system, eta0)
    assert leader == br.LeaderSystem(S, F, eta0)
    # v_c(t) against python-control's own simulation of the same system
    times = np.linspace(0.0, 4.0, 9)
    response = control.initial_response(system, T=times, X0=eta0)
    v = np.array([leader.velocity(t) for t in times])
    assert np.allclose(v.T, response.outputs, rtol=0, atol=1e-9)
    back = leader.to_statespace()
    assert np.array_equal(back.A, S) and np.array_equal(back.C, F) and back.ninputs == 0
    from scipy import signal

    scipy_system = leader.to_statespace("scipy")
    assert br.LeaderSystem.from_statespace(scipy_system, eta0) == leader
    assert (
        br.LeaderSystem.from_statespace(
            signal.StateSpace(S, np.zeros((3, 1)), F, np.zeros((2, 1))), eta0
        )
        == leader
    )


def test_systems_that_are_not_exosystems_are_refused():
    S, F = [[0.0, 1.0], [-1.0, 0.0]], [[1.0, 0.0], [0.0, 1.0]]
    with pytest.raises(br.InvalidInput, match=r"system.B: the system has 1 input"):
        br.LeaderSystem.from_statespace(control.ss(S, [[0.0], [1.0]], F, [[0.0], [0.0]]), [1, 0])
    with pytest.raises(br.InvalidInput, match=r"system.D: the system has feedthrough"):
        br.LeaderSystem.from_statespace(control.ss(S, [[0.0], [0.0]], F, [[1.0], [0.0]]), [1, 0])
    with pytest.raises(br.InvalidInput, match="discrete-time"):
        br.LeaderSystem.from_statespace(
            control.ss(S, np.zeros((2, 0)), F, np.zeros((2, 0)), 0.1), [1, 0]
        )
    with pytest.raises(br.InvalidInput, match="system: list"):
        br.LeaderSystem.from_statespace([S, F], [1, 0])


def test_a_networkx_edge_view_is_an_edge_list():
    g = nx.convert_node_labels_to_integers(labelled_graph())
    pos = np.array([g.nodes[k]["pos"] for k in g.nodes])
    f = br.Formation.from_positions(pos, g.edges, [1, 0])
    assert np.array_equal(f.bearing_laplacian(), by_index().bearing_laplacian())


def test_tuple_labels_stay_labels_in_tables():
    # networkx's grid graphs label nodes by (row, column) tuples
    g = nx.grid_2d_graph(3, 2)
    g.add_edges_from([((0, 0), (1, 1)), ((1, 0), (2, 1))])
    positions = {node: (3.0 * node[0], 3.0 * node[1]) for node in g.nodes}
    f = br.Formation.from_networkx(g, leaders=[(0, 0), (0, 1)], positions=positions)
    lp = np.array([positions[(0, 0)], positions[(0, 1)]])
    sc = br.Scenario(
        f,
        br.LeaderSystem([[-1.0]], [[0.0], [0.0]], [1.0]),
        br.models.PointMass(2, 1.0, 0.2),
        br.Controller(2.0),
        br.Initial(lp, f.target(lp)[f.followers] + 0.1),
    )
    res = sc.simulate(0.01, 1e-3, 5, progress=False)
    frame = res.to_dataframe()
    assert list(frame["agent"][: f.n]) == list(g.nodes)
    assert list(res.to_xarray()["label"].values) == list(g.nodes)
