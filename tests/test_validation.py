"""Validation at the boundary: every refusal the library promises, one case at a time.

Each case asserts the exact exception class and that the message starts with the field
(and index) and names the problem. Bad input is refused before any work starts: no
progress report, no step. Other dtypes, Fortran order, strided and read-only views give
bit for bit what a C-contiguous float64 copy gives.
"""

from __future__ import annotations

import contextlib
import re
import subprocess
import sys

import numpy as np
import pytest

import bearingrs as br

SQ = np.sqrt(0.5)


@contextlib.contextmanager
def refused(cls, field, *problem):
    """Expects exactly ``cls`` whose message starts with ``field:`` (``None``: any start)
    and matches every regex in ``problem``."""
    with pytest.raises(cls) as info:
        yield info
    exc = info.value
    assert type(exc) is cls, f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    if field is not None:
        assert msg.startswith(f"{field}: "), msg
        if cls is br.InvalidInput:
            assert exc.field == field
    for p in problem:
        assert re.search(p, msg), f"{p!r} not in {msg!r}"


@pytest.fixture(scope="module")
def sc():
    return br.scenarios.seed_example()


def scenario(sc, **parts):
    """The seed example with some parts replaced."""
    kw = dict(
        formation=sc.formation,
        leader=sc.leader,
        models=sc.models,
        controller=sc.controller,
        initial=sc.initial,
    )
    kw.update(parts)
    return br.Scenario(**kw)


def initial(sc, **kw):
    ini = sc.initial
    return br.Initial(ini.leader_positions, ini.follower_positions, **kw)


# A triangle plus one: edges (0, 1), (1, 2), (2, 0), (2, 3), leader 0.
EDGES = [(0, 1), (1, 2), (2, 0), (2, 3)]
BEARINGS = [[-1.0, 0.0], [SQ, -SQ], [SQ, SQ], [0.0, 1.0]]


class Calls:
    """A progress callback that records whether the run ever started stepping."""

    def __init__(self):
        self.calls = []

    def __call__(self, step, total):
        self.calls.append((step, total))


# ---------------------------------------------------------------------------------------
# wrong shapes and dimensions


@pytest.mark.parametrize(
    ("make", "field", "problem"),
    [
        (lambda sc: br.Formation(EDGES, BEARINGS[:3], [0]), "bearings", r"shape \(3, 2\)"),
        (lambda sc: br.Formation(EDGES, [BEARINGS], [0]), "bearings", "3 dimensions"),
        (lambda sc: br.Formation(EDGES, [[1.0], [1.0], [1.0], [1.0]], [0]), "bearings", "d >= 2"),
        (lambda sc: br.Formation([(0, 1, 2)] * 4, BEARINGS, [0]), "edges", r"\(n_edges, 2\)"),
        (lambda sc: br.Formation.from_positions([0.0, 1.0, 2.0], EDGES, [0]), "positions", "1 dim"),
        (
            lambda sc: br.LeaderSystem(np.zeros((3, 2)), np.zeros((2, 3)), np.zeros(3)),
            "S",
            "square",
        ),
        (
            lambda sc: br.LeaderSystem(np.zeros((3, 3)), np.zeros((2, 2)), np.zeros(3)),
            "F",
            r"\(d, 3\)",
        ),
        (lambda sc: br.LeaderSystem(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros(2)), "eta0", "3"),
        (lambda sc: sc.formation.target(np.zeros((3, 2))), "leader_positions", r"shape \(3, 2\)"),
        (
            lambda sc: scenario(sc, initial=br.Initial(np.zeros((1, 2)), np.zeros((4, 2)))),
            "initial.leader_positions",
            r"expected shape \(2, 2\)",
        ),
        (
            lambda sc: scenario(sc, initial=br.Initial(np.zeros((2, 2)), np.zeros((3, 2)))),
            "initial.follower_positions",
            r"expected shape \(4, 2\)",
        ),
        (
            lambda sc: scenario(sc, initial=initial(sc, eta_hat=np.zeros((4, 2)))),
            "initial.eta_hat",
            r"expected shape \(4, 3\)",
        ),
        (
            lambda sc: scenario(sc, initial=initial(sc, theta_hat=[np.zeros(7)] * 4)),
            "initial.theta_hat[0]",
            r"7 values; expected shape \(1, 8\)",
        ),
        (
            lambda sc: scenario(sc, controller=br.Controller(1.0, np.eye(3))),
            "k_s",
            r"shape \(3, 3\); expected \(2, 2\)",
        ),
        (
            lambda sc: scenario(sc, controller=br.Controller(1.0, 2.0, np.eye(5))),
            "k_theta",
            r"expected \(8, 8\)",
        ),
        (
            lambda sc: scenario(
                sc,
                leader=br.LeaderSystem(np.zeros((3, 3)), np.ones((3, 3)), np.ones(3)),
            ),
            "leader.F",
            "3 rows; the formation is in dimension 2",
        ),
        (
            lambda sc: scenario(sc, models=[br.models.SeedPlanar()] * 3),
            "models",
            "3 models for 4 followers",
        ),
        (lambda sc: br.models.SeedPlanar().inertia([0.0, 1.0, 2.0]), "q", r"shape \(3,\)"),
    ],
)
def test_wrong_shapes_and_dimensions(sc, make, field, problem):
    with refused(br.InvalidInput, field, problem):
        make(sc)


# ---------------------------------------------------------------------------------------
# NaN / inf anywhere


def _spoil(a, index, value):
    a = np.array(a, dtype=float)
    a[index] = value
    return a


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda sc, v: br.Formation(EDGES, _spoil(BEARINGS, (2, 1), v), [0]), "bearings[2, 1]"),
        (
            lambda sc, v: br.Formation.from_positions(
                _spoil([[1, 0], [0, 1], [0, 0], [3, 3]], (3, 0), v), EDGES, [0]
            ),
            "positions[3, 0]",
        ),
        (
            lambda sc, v: br.LeaderSystem(_spoil(sc.leader.S, (1, 2), v), sc.leader.F, [1, 1, 0]),
            "S[1, 2]",
        ),
        (
            lambda sc, v: br.LeaderSystem(sc.leader.S, _spoil(sc.leader.F, (0, 1), v), [1, 1, 0]),
            "F[0, 1]",
        ),
        (lambda sc, v: br.LeaderSystem(sc.leader.S, sc.leader.F, [1, v, 0]), "eta0[1]"),
        (lambda sc, v: br.models.ConsistentPlanar([2.35, v, 0.3, 0.1, 0.5]), "theta[1]"),
        (lambda sc, v: br.models.PointMass(2, v), "theta[0]"),
        (
            lambda sc, v: br.Initial(
                _spoil(sc.initial.leader_positions, (1, 1), v), np.zeros((4, 2))
            ),
            "leader_positions[1, 1]",
        ),
        (
            lambda sc, v: br.Initial(
                sc.initial.leader_positions, _spoil(np.zeros((4, 2)), (3, 0), v)
            ),
            "follower_positions[3, 0]",
        ),
        (
            lambda sc, v: initial(sc, follower_velocities=_spoil(np.zeros((4, 2)), (2, 1), v)),
            "follower_velocities[2, 1]",
        ),
        (lambda sc, v: initial(sc, s=_spoil(np.zeros((4, 2)), (0, 0), v)), "s[0, 0]"),
        (lambda sc, v: initial(sc, eta_hat=_spoil(np.zeros((4, 3)), (1, 2), v)), "eta_hat[1, 2]"),
        (
            lambda sc, v: initial(sc, eta_tilde=_spoil(np.zeros((4, 3)), (3, 1), v)),
            "eta_tilde[3, 1]",
        ),
        (
            lambda sc, v: initial(
                sc, theta_hat=[np.zeros(8)] * 2 + [_spoil(np.zeros(8), 5, v)] + [np.zeros(8)]
            ),
            "theta_hat[2][5]",
        ),
        (
            lambda sc, v: initial(sc, theta_tilde=[_spoil(np.zeros(8), 0, v)] + [np.zeros(8)] * 3),
            "theta_tilde[0][0]",
        ),
        (
            lambda sc, v: scenario(sc, controller=br.Controller(1.0, _spoil(np.eye(2), (0, 1), v))),
            "k_s[0, 1]",
        ),
        (
            lambda sc, v: scenario(
                sc, controller=br.Controller(1.0, 2.0, [_spoil(np.eye(8), (4, 4), v)] * 4)
            ),
            "k_theta[0][4, 4]",
        ),
        (lambda sc, v: br.Controller(v), "observer_gain"),
        (lambda sc, v: sc.simulate(1.0, v, progress=False), "dt"),
        (lambda sc, v: sc.simulate(v, 1e-3, progress=False), "t_final"),
        (lambda sc, v: sc.certificate(v), "safety_distance"),
        (
            lambda sc, v: sc.formation.target(_spoil(sc.initial.leader_positions, (0, 1), v)),
            "leader_positions[0, 1]",
        ),
        (lambda sc, v: sc.leader.state(v), "t"),
        (lambda sc, v: br.models.SeedPlanar().coriolis([0.0, 1.0], [v, 0.0]), "qdot[0]"),
    ],
)
def test_nan_and_inf_anywhere_are_refused_with_their_index(sc, make, field, bad):
    with refused(br.InvalidInput, field, "finite"):
        make(sc, bad)


# ---------------------------------------------------------------------------------------
# bearings: zero or non-unit, normalisation within the tolerance


def test_zero_bearing_is_refused_naming_edge_and_length():
    g = _spoil(BEARINGS, 1, 0.0)
    with refused(
        br.InvalidInput, "bearings[1]", r"edge \(1, 2\)", "norm 0.000000", r"unit vector \(norm 1"
    ):
        br.Formation(EDGES, g, [0])


@pytest.mark.parametrize("length", [0.5, 0.9, 1.1, 1 + 2 * br.formation.BEARING_UNIT_TOLERANCE])
def test_non_unit_bearing_beyond_the_tolerance_is_refused(length):
    g = np.array(BEARINGS)
    g[3] *= length
    with refused(br.InvalidInput, "bearings[3]", r"edge \(2, 3\)", f"norm {length:.6f}"):
        br.Formation(EDGES, g, [0])


@pytest.mark.parametrize("rel", [-0.9, -0.3, 0.4, 0.9])
def test_bearing_within_the_tolerance_is_normalised(rel):
    tol = br.formation.BEARING_UNIT_TOLERANCE
    assert tol == 1e-6
    g = np.array(BEARINGS)
    g[1] *= 1 + rel * tol
    f = br.Formation(EDGES, g, [0])
    # divided by its own length, the others untouched
    assert np.array_equal(f.bearings[1], g[1] / np.sqrt(np.sum(g[1] ** 2)))
    assert np.array_equal(f.bearings[[0, 2, 3]], np.array(BEARINGS)[[0, 2, 3]])
    assert abs(np.linalg.norm(f.bearings[1]) - 1) <= 2e-16


def test_single_precision_unit_bearings_are_accepted():
    # float32 rounding moves a unit vector's length by ~1e-7, inside the tolerance
    g32 = np.array(BEARINGS, dtype=np.float32)
    f = br.Formation(EDGES, g32, [0])
    assert np.allclose(f.bearings, BEARINGS, atol=1e-7)


# ---------------------------------------------------------------------------------------
# g*_ji against g*_ij, self-loops, duplicates, indices, leaders, isolated agents


def test_reversed_edge_with_inconsistent_bearing_is_named_inconsistent():
    edges = [*EDGES, (1, 0)]
    # g*_10 must be -g*_01 = (1, 0); giving g*_01 again contradicts it
    with refused(
        br.InvalidInput, "bearings[4]", "inconsistent", r"edges\[0\]", r"g\*_ji = -g\*_ij"
    ):
        br.Formation(edges, [*BEARINGS, [-1.0, 0.0]], [0])


def test_reversed_edge_with_consistent_bearing_is_refused_as_a_repeat():
    with refused(br.InvalidInput, "edges[4]", r"repeats edges\[0\]", "once"):
        br.Formation([*EDGES, (1, 0)], [*BEARINGS, [1.0, 0.0]], [0])


def test_duplicate_edge_same_orientation():
    with refused(br.InvalidInput, "edges[4]", r"edge \(1, 2\) repeats edges\[1\]"):
        br.Formation([*EDGES, (1, 2)], [*BEARINGS, BEARINGS[1]], [0])
    # a second, different g*_12 is a contradiction, not a mere repeat
    with refused(br.InvalidInput, "bearings[4]", "inconsistent", "the same bearing"):
        br.Formation([*EDGES, (1, 2)], [*BEARINGS, [0.0, 1.0]], [0])


def test_self_loop():
    with refused(br.InvalidInput, "edges[2]", r"edge \(2, 2\) is a self-loop"):
        br.Formation([(0, 1), (1, 2), (2, 2), (2, 3)], BEARINGS, [0])


@pytest.mark.parametrize(
    ("edges", "leaders", "n", "field", "problem"),
    [
        ([(0, 1), (1, 2), (2, 0), (2, 7)], [0], 4, "edges[3]", r"agent outside 0\.\.4"),
        ([(0, 1), (1, 2), (2, 0), (2, -1)], [0], None, "edges[3]", "negative"),
        (EDGES, [0, 4], None, "leaders[1]", r"leader 4 is outside 0\.\.4"),
        (EDGES, [-2], None, "leaders[0]", "negative"),
        (EDGES, [1, 1], None, "leaders", "listed twice"),
        (EDGES, [0], -1, "n", "integer >= 0"),
        (EDGES, [0], 4.5, "n", "integer"),
        # a stray huge index: refused without sizing anything by it
        ([(0, 1), (1, 2), (2, 0), (2, 2**62)], [0], None, "edges", "agent 3 lies on no edge"),
    ],
)
def test_agent_indices_out_of_range(edges, leaders, n, field, problem):
    with refused(br.InvalidInput, field, problem):
        br.Formation(edges, BEARINGS, leaders, n=n)


@pytest.mark.parametrize(
    ("leaders", "problem"), [([], "no leaders"), ([0, 1, 2, 3], "every agent is a leader")]
)
def test_leaders_empty_or_all_agents(leaders, problem):
    with refused(br.InvalidInput, "leaders", problem):
        br.Formation(EDGES, BEARINGS, leaders)


def test_isolated_agent_is_named():
    with refused(br.InvalidInput, "edges", "agent 4 lies on no edge"):
        br.Formation(EDGES, BEARINGS, [0], n=5)
    # one in the middle of the numbering too
    edges = [(0, 1), (1, 3), (3, 0), (3, 4)]
    with refused(br.InvalidInput, "edges", "agent 2 lies on no edge"):
        br.Formation(edges, BEARINGS, [0])


# ---------------------------------------------------------------------------------------
# assumptions: B_ff singular, (S, F) not detectable -- refused before any step


def _sliding_pair():
    # follower 2 sees leader 0 along x only, follower 3 sees follower 2 along x only:
    # both can slide along x without changing a bearing
    pos = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [2.0, 0.0]])
    return pos, br.Formation.from_positions(pos, [(0, 1), (2, 0), (3, 2)], [0, 1])


def test_singular_bff_names_the_unconstrained_motion(sc):
    pos, f = _sliding_pair()
    with refused(br.AssumptionViolated, None, "Assumption 1", "singular") as info:
        f.target(pos[[0, 1]])
    m = re.search(r"follower (\d+) can move along \(([-\d.]+), ([-\d.]+)\)", str(info.value))
    assert m, str(info.value)
    follower, direction = int(m.group(1)), np.array([float(m.group(2)), float(m.group(3))])
    # independently: B_ff from the bearings, its null space contains a motion in which the
    # named follower moves along the named direction
    B = np.zeros((8, 8))
    for (i, j), g in zip(f.edges, f.bearings):
        P = np.eye(2) - np.outer(g, g)
        for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            B[2 * a : 2 * a + 2, 2 * b : 2 * b + 2] += s * P
    idx = [2 * a + k for a in f.followers for k in range(2)]
    w, V = np.linalg.eigh(B[np.ix_(idx, idx)])
    null = V[:, np.abs(w) < 1e-10]
    assert null.shape[1] >= 1
    slot = f.followers.index(follower)
    motion = null @ np.linalg.lstsq(null[2 * slot : 2 * slot + 2], direction, rcond=None)[0]
    # (solvable only if the named direction lies in the follower's block of the null space)
    assert np.allclose(motion[2 * slot : 2 * slot + 2], direction, atol=1e-3)
    assert np.linalg.norm(B[np.ix_(idx, idx)] @ motion) < 1e-9
    # and a simulation is refused before it takes a step
    ini = br.Initial(pos[[0, 1]], pos[[2, 3]] + 0.1)
    s = br.Scenario(f, sc.leader, br.models.PointMass(2, 1.0), br.Controller(2.0), ini)
    calls = Calls()
    with refused(br.AssumptionViolated, None, "Assumption 1"):
        s.simulate(10.0, 1e-3, progress=calls)
    assert calls.calls == []


def test_undetectable_leader_is_refused_before_any_step(sc):
    # a rotation that F does not see at all
    leader = br.LeaderSystem([[0, 0, 0], [0, 0, 1], [0, -1, 0]], [[1, 0, 0], [0, 0, 0]], [1, 1, 0])
    assert leader.detectability() == (False, pytest.approx((0.0, 1.0), abs=1e-9))
    with refused(br.RiccatiError, "Riccati equation", "not detectable", r"0\.000\+1\.000i"):
        leader.riccati()
    s = scenario(sc, leader=leader)
    calls = Calls()
    with refused(br.RiccatiError, "Riccati equation", "not detectable"):
        s.simulate(10.0, 1e-3, progress=calls)
    assert calls.calls == []


# ---------------------------------------------------------------------------------------
# gains


@pytest.mark.parametrize(
    ("make", "field", "problem"),
    [
        (lambda: br.Controller(0.0), "observer_gain", "positive"),
        (lambda: br.Controller(-2.0), "observer_gain", "positive"),
        (lambda: br.Controller(1.0, k_s=-1.0), "k_s", "positive"),
        (lambda: br.Controller(1.0, k_s=0.0), "k_s", "positive"),
        (lambda: br.Controller(1.0, k_theta=-3.0), "k_theta", "positive"),
        (lambda: br.Controller(1.0, k_s=[[1.0, 0.5], [0.0, 1.0]]), "k_s[0]", "not symmetric"),
        (
            lambda: br.Controller(1.0, k_s=np.array([[1.0, 2.0], [2.0, 1.0]])),
            "k_s[0]",
            "least eigenvalue -1",
        ),
        (lambda: br.Controller(1.0, k_s=[1.0, -1.0]), "k_s[0]", "least eigenvalue -1"),
        (lambda: br.Controller(1.0, k_s=[2.0, 2.0, -1.0, 2.0]), "k_s[2]", "positive"),
        (
            lambda: br.Controller(1.0, k_theta=[np.eye(8)] * 3 + [-np.eye(8)]),
            "k_theta[3]",
            "least eigenvalue",
        ),
    ],
)
def test_non_positive_or_non_symmetric_gains(sc, make, field, problem):
    with refused(br.InvalidInput, field, problem):
        scenario(sc, controller=make())


# ---------------------------------------------------------------------------------------
# run options


@pytest.mark.parametrize(
    ("t_final", "dt", "sample_every", "field", "problem"),
    [
        (1.0, 0.0, 1, "dt", "dt > 0"),
        (1.0, -1e-3, 1, "dt", "dt > 0"),
        (1.0, "x", 1, "dt", "not a number"),
        (-1.0, 1e-3, 1, "t_final", "t_final >= 0"),
        (-1e-300, 1e-3, 1, "t_final", "t_final >= 0"),
        (1.0, 1e-3, 0, "sample_every", ">= 1"),
        (1.0, 1e-3, -5, "sample_every", ">= 1"),
        (1.0, 1e-3, 2.0, "sample_every", "integer"),
        (1.0, 1e-3, True, "sample_every", "integer"),
    ],
)
def test_run_options(sc, t_final, dt, sample_every, field, problem):
    calls = Calls()
    with refused(br.InvalidInput, field, problem):
        sc.simulate(t_final, dt, sample_every, progress=calls)
    assert calls.calls == []


def test_zero_t_final_is_a_valid_run_of_one_sample(sc):
    res = sc.simulate(0.0, 1e-3, progress=False)
    assert len(res) == 1 and res.t[0] == 0.0


# ---------------------------------------------------------------------------------------
# models: dimension, theta length, non-physical parameters


def test_model_dimension_differs_from_the_formation(sc):
    with refused(br.InvalidInput, "models[0]", "dimension 3", "formation is in dimension 2"):
        scenario(sc, models=br.models.PointMass(3, 1.0), controller=br.Controller(1.0))
    mixed = [br.models.SeedPlanar()] * 3 + [br.models.PointMass(3, 1.0)]
    with refused(br.InvalidInput, "models[3]", "follower 5", "dimension 3"):
        scenario(sc, models=mixed, controller=br.Controller(1.0))


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda: br.models.SeedPlanar([2.35, 0.16, -0.16]), "3 values; SeedPlanar has 8"),
        (lambda: br.models.ConsistentPlanar([1.0] * 8), "8 values; ConsistentPlanar has 5"),
        (lambda: br.models.SeedPlanar(np.ones((2, 4))), "2 dimensions"),
    ],
)
def test_theta_of_the_wrong_length(make, problem):
    with refused(br.InvalidInput, "theta", problem):
        make()


@pytest.mark.parametrize(
    ("make", "field", "problem", "inertia_11_min"),
    [
        # M_11 = a + b cos q2 reaches a - |b| at q2 = 0 or pi
        (
            lambda: br.models.ConsistentPlanar([0.1, 0.16, 0.3, 0.1, 0.5]),
            "theta[0]",
            "a > |b|",
            0.1 - 0.16,
        ),
        (
            lambda: br.models.SeedPlanar([0.16, -0.16, -0.16, -0.08, 0.3, 0.1, 0.08, 0.5]),
            "theta[0]",
            "a > |b|",
            0.0,
        ),
        (
            lambda: br.models.SeedPlanar([2.35, 0.16, -0.16, -0.08, 0.3, 0.0, 0.08, 0.5]),
            "theta[5]",
            "M_22 must be positive",
            None,
        ),
        (
            lambda: br.models.ConsistentPlanar([2.35, 0.16, 0.3, -0.1, 0.5]),
            "theta[3]",
            "M_22 must be positive",
            None,
        ),
        (lambda: br.models.PointMass(2, 0.0), "mass", "positive", None),
        (lambda: br.models.PointMass(3, -1.0), "mass", "positive", None),
        (lambda: br.models.PointMass(2, 1.0, -0.5), "damping", "negative", None),
        (
            lambda: br.models.ConsistentPlanar([2.35, 0.16, -0.3, 0.1, 0.5]),
            "theta[2]",
            "negative",
            None,
        ),
        (lambda: br.models.PointMass(0, 1.0), "dim", ">= 1", None),
        (lambda: br.models.PointMass(2.5, 1.0), "dim", "integer", None),
    ],
)
def test_non_physical_parameters(make, field, problem, inertia_11_min):
    if inertia_11_min is not None:
        # the refusal is right: somewhere M(q) has a non-positive eigenvalue
        assert inertia_11_min <= 0
    with refused(br.InvalidInput, field, re.escape(problem) if "|" in problem else problem):
        make()


# ---------------------------------------------------------------------------------------
# outputs that would not fit in memory


def _bytes_per_sample(sc):
    # independently of the core: every array a sample stores, in float64
    f, w = sc.formation, sc.leader.w
    n, d, nf = f.n, f.dim, f.n_followers
    r = sum(m.n_params for m in sc.model_list())
    return 8 * (1 + 3 * n * d + w + nf * w + 2 * nf * d + r + nf + 3)


def test_output_budget_is_exact_and_refused_beyond(sc):
    per = _bytes_per_sample(sc)
    k = 11  # 10 steps and the initial state
    res = sc.simulate(0.01, 1e-3, 1, progress=False, max_output_bytes=k * per)
    arrays = [res.t, res.q, res.qdot, res.target, res.eta, res.eta_hat, res.s, res.tau]
    arrays += [*list(res.theta_hat), res.position_error, res.min_distance, res.V1, res.V2]
    assert len(res) == k and sum(a.nbytes for a in arrays) == k * per
    calls = Calls()
    with refused(br.InvalidInput, "sample_every", f"{k} samples of {per} bytes", "budget"):
        sc.simulate(0.01, 1e-3, 1, progress=calls, max_output_bytes=k * per - 1)
    assert calls.calls == []
    with refused(br.InvalidInput, "max_output_bytes", "integer >= 1"):
        sc.simulate(0.01, 1e-3, 1, progress=False, max_output_bytes=-1)


def test_a_run_too_large_for_memory_is_refused_at_once():
    # 10^12 samples at the default budget: refused before anything is allocated or stepped,
    # so the child finishes well within the (generous) timeout instead of running for ever
    code = (
        "import bearingrs as br\n"
        "sc = br.scenarios.seed_example()\n"
        "try:\n"
        "    sc.simulate(1e6, 1e-6, 1, progress=lambda s, t: print('stepped', flush=True))\n"
        "except br.InvalidInput as e:\n"
        "    print(type(e).__name__, e.field)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert out.stdout.split() == ["InvalidInput", "sample_every"], out.stdout + out.stderr


# ---------------------------------------------------------------------------------------
# other dtypes, Fortran order, strided and read-only views: same bits as a float64 copy


def _read_only(a):
    a = np.array(a)
    a.flags.writeable = False
    return a


def _strided(a):
    # the same values as a view with gaps: every other row and column of a larger array
    a = np.asarray(a)
    big = np.zeros(tuple(2 * s for s in a.shape), dtype=a.dtype)
    big[tuple(slice(None, None, 2) for _ in a.shape)] = a
    view = big[tuple(slice(None, None, 2) for _ in a.shape)]
    assert not view.flags.c_contiguous or a.size <= 1
    return view


LAYOUTS = {
    "float32": lambda a: np.asarray(a, dtype=np.float32),
    "int": lambda a: np.asarray(a, dtype=np.int64),
    "fortran": np.asfortranarray,
    "strided": _strided,
    "read_only": _read_only,
    "list": lambda a: np.asarray(a).tolist(),
}


def _build(transform, pos, edges, leaders, S, F, eta0, k_s, theta):
    f = br.Formation.from_positions(transform(pos), edges, leaders)
    leader = br.LeaderSystem(transform(S), transform(F), transform(eta0))
    model = br.models.ConsistentPlanar(transform(theta))
    ini = br.Initial(
        transform(pos[leaders]),
        transform(pos[[a for a in range(len(pos)) if a not in leaders]] + 1),
        s=transform(np.ones((len(pos) - len(leaders), 2))),
        eta_tilde=transform(np.ones((len(pos) - len(leaders), 3))),
        theta_hat=[transform(theta)] * (len(pos) - len(leaders)),
    )
    return br.Scenario(f, leader, model, br.Controller(2.0, transform(k_s), 1.0), ini)


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_other_layouts_give_the_bits_of_a_float64_copy(layout):
    transform = LAYOUTS[layout]
    # integer-valued data, so that every dtype holds it exactly and the copy is the same
    pos = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [2, 6]])
    edges = np.array([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (2, 4), (3, 4)])
    leaders = [0, 1]
    S = np.array([[0, 0, 0], [0, 0, 1], [0, -1, 0]])
    F = np.array([[1, 0, 0], [0, 1, 0]])
    eta0 = np.array([1, 1, 0])
    k_s = np.array([[3, 1], [1, 2]])
    theta = np.array([3, 1, 1, 1, 1])
    as_f64 = lambda a: np.array(transform(a), dtype=np.float64, order="C")  # noqa: E731
    got = _build(transform, pos, edges, leaders, S, F, eta0, k_s, theta)
    want = _build(as_f64, pos, edges, leaders, S, F, eta0, k_s, theta)
    a = got.simulate(0.2, 1e-3, 20, progress=False)
    b = want.simulate(0.2, 1e-3, 20, progress=False)
    assert np.array_equal(got.formation.bearings, want.formation.bearings)
    for name in ("q", "qdot", "eta_hat", "s", "tau", "V1", "V2", "min_distance"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert all(np.array_equal(x, y) for x, y in zip(a.theta_hat, b.theta_hat))


def test_inputs_are_not_modified_and_edges_accept_integer_like_arrays():
    g = _read_only(BEARINGS)
    e = np.array(EDGES, dtype=np.uint8)
    f = br.Formation(e, g, np.array([0], dtype=np.int16))
    assert f.edges.tolist() == [list(x) for x in EDGES] and f.leaders == [0]
    # floats that are integral are agent indices too; others are not
    assert br.Formation(np.array(EDGES, dtype=float), BEARINGS, [0.0]).leaders == [0]
    with refused(br.InvalidInput, "edges", "non-integral"):
        br.Formation(np.array(EDGES) + 0.5, BEARINGS, [0])
    with refused(br.InvalidInput, "leaders", "dtype"):
        br.Formation(EDGES, BEARINGS, ["a"])


# ---------------------------------------------------------------------------------------
# things that are not numbers at all never escape as anything but InvalidInput


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda sc: br.Formation(EDGES, "abc", [0]), "bearings"),
        (lambda sc: br.Formation(EDGES, [[1, 0]] * 3 + [[1]], [0]), "bearings"),
        (lambda sc: br.models.PointMass(2, "heavy"), "theta"),
        (lambda sc: br.LeaderSystem(sc.leader.S, sc.leader.F, ["a", 1, 2]), "eta0"),
        (lambda sc: br.Controller("fast"), "observer_gain"),
        (lambda sc: scenario(sc, controller=br.Controller(1.0, k_s="stiff")), "k_s"),
        (lambda sc: initial(sc, theta_hat=5), "theta_hat"),
        (lambda sc: sc.certificate("far"), "safety_distance"),
        (lambda sc: sc.check(samples=2.5), "samples"),
        (lambda sc: sc.check(samples=0), "samples"),
        (lambda sc: sc.leader.state("later"), "t"),
        (lambda sc: sc.simulate(1.0, 1e-3, progress=5), "progress"),
        (lambda sc: sc.simulate(1j, 1e-3, progress=False), "t_final"),
    ],
)
def test_non_numbers_are_invalid_input(sc, make, field):
    with refused(br.InvalidInput, field):
        make(sc)


def test_invalid_input_is_a_value_error_with_the_field_attribute():
    try:
        br.Formation(EDGES, _spoil(BEARINGS, (0, 0), np.nan), [0])
    except ValueError as exc:
        assert isinstance(exc, br.BearingError) and exc.field == "bearings[0, 0]"
    else:  # pragma: no cover - the call above must raise
        raise AssertionError("no error")
