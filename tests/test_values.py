"""Value semantics: what a scenario reports is what it runs.

Every object a user holds is immutable, compared by value, rebuilt by pickle and changed
only through ``replace``; leaders keep the user's order; a gain that reads two ways is
refused. The runs compared here are bit for bit: two scenarios that are equal must run the
same, and a replaced field must change the run exactly as a scenario built from scratch
with that field does.
"""

from __future__ import annotations

import copy
import itertools
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br

T_FINAL, DT, EVERY = 0.05, 1e-3, 10
FIELDS = ("q", "qdot", "eta_hat", "s", "tau", "V1", "position_error", "min_distance")


def run(sc: br.Scenario) -> br.Result:
    return sc.simulate(T_FINAL, DT, EVERY, progress=False)


def same_run(a: br.Result, b: br.Result) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in FIELDS) and np.array_equal(
        a.theta_hat.stacked, b.theta_hat.stacked
    )


def spd(rng: np.random.Generator, k: int) -> np.ndarray:
    a = rng.uniform(-1, 1, (k, k))
    return a @ a.T + k * np.eye(k)


@st.composite
def controllers(draw, nf: int, r: list[int], rng: np.random.Generator) -> br.Controller:
    """Every unambiguous spelling of the gains: numbers, diagonals, matrices, 3-D arrays of
    one matrix per follower and the per_follower list."""
    mu = float(rng.uniform(2, 4))
    spelling = draw(st.sampled_from(["scalar", "diagonal", "matrix", "stacked", "per_follower"]))
    if spelling == "scalar":
        return br.Controller(mu, k_s=float(rng.uniform(1, 3)), k_theta=float(rng.uniform(0.5, 2)))
    if spelling == "diagonal":
        return br.Controller(mu, k_s=rng.uniform(1, 3, 2))
    if spelling == "matrix":
        return br.Controller(mu, k_s=spd(rng, 2))
    if spelling == "stacked":
        return br.Controller(mu, k_s=np.array([spd(rng, 2) for _ in range(nf)]))
    return br.Controller(
        mu,
        per_follower=[
            {"k_s": spd(rng, 2).tolist(), "k_theta": rng.uniform(0.5, 2, k).tolist()} for k in r
        ],
    )


@st.composite
def scenarios(draw) -> dict:
    """The parts of a small planar scenario on a complete graph (localizable for generic
    positions), with the leaders in a random order."""
    n = draw(st.integers(4, 6))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-10, 10, (n, 2))
    edges = list(itertools.combinations(range(n), 2))
    leaders = list(rng.permutation(n)[: draw(st.integers(2, n - 2))])
    followers = sorted(set(range(n)) - set(leaders))
    nf = len(followers)
    model = draw(st.sampled_from(["consistent", "point", "mixed"]))
    if model == "consistent":
        models = br.models.ConsistentPlanar()
        r = [5] * nf
    elif model == "point":
        models = br.models.PointMass(2, 1.5, 0.2)
        r = [2] * nf
    else:
        models = [
            br.models.PointMass(2, 1.0 + k, 0.1) if k % 2 else br.models.ConsistentPlanar()
            for k in range(nf)
        ]
        r = [2 if k % 2 else 5 for k in range(nf)]
    return dict(
        positions=positions,
        edges=edges,
        leaders=leaders,
        followers=followers,
        models=models,
        leader_system=br.LeaderSystem(
            [[0, 0, 0], [0, 0, 0.5], [0, -0.5, 0]], [[0.5, 0, 0], [0, 0.3, 0.2]], [1, 1, 0]
        ),
        controller=draw(controllers(nf, r, rng)),
        offsets=rng.uniform(-0.3, 0.3, (nf, 2)),
        theta_hat=[rng.uniform(0, 1, k) for k in r],
    )


def build(p: dict) -> br.Scenario:
    f = br.Formation.from_positions(p["positions"], p["edges"], p["leaders"])
    target = f.target(p["positions"][p["leaders"]])
    initial = br.Initial(
        p["positions"][p["leaders"]],
        target[p["followers"]] + p["offsets"] + p.get("shift", 0.0),
        theta_hat=p["theta_hat"],
    )
    return br.Scenario(f, p["leader_system"], p["models"], p["controller"], initial)


SLOW = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(scenarios())
def test_every_assignment_and_deletion_raises(p):
    sc = build(p)
    objects = [
        sc,
        sc.formation,
        sc.leader,
        sc.controller,
        sc.initial,
        *sc.model_list()[:1],
        br.Settings(1.0, 0.1),
    ]
    for obj in objects:
        names = [n for n in dir(obj) if not n.startswith("__")] + ["brand_new"]
        for name in names:
            with pytest.raises(AttributeError, match="replace"):
                setattr(obj, name, 1.0)
            if name != "brand_new":
                with pytest.raises(AttributeError, match="replace"):
                    delattr(obj, name)


@SLOW
@given(scenarios())
def test_arrays_handed_out_are_read_only_copies(p):
    lp = p["positions"][p["leaders"]].copy()
    f = br.Formation.from_positions(p["positions"], p["edges"], p["leaders"])
    target = f.target(lp)
    follower_positions = target[p["followers"]] + p["offsets"]
    initial = br.Initial(lp, follower_positions, theta_hat=p["theta_hat"])
    sc = br.Scenario(f, p["leader_system"], p["models"], p["controller"], initial)
    before = run(sc)
    # a Monte Carlo loop refilling its buffers changes nothing that was built from them
    lp[:] = 0.0
    follower_positions[:] = 1e3
    p["theta_hat"][0][:] = 9.0
    assert same_run(before, run(sc))
    assert not np.array_equal(sc.initial.follower_positions, follower_positions)
    for arr in (
        f.edges,
        f.bearings,
        target,
        sc.leader.S,
        sc.leader.F,
        sc.leader.eta0,
        sc.initial.leader_positions,
        sc.initial.follower_positions,
        sc.model_list()[0].theta,
        before.q,
        before.theta_hat.stacked,
    ):
        with pytest.raises(ValueError, match="read-only"):
            arr.flat[0] = 1.0


@SLOW
@given(scenarios(), st.sampled_from(["controller", "initial", "models", "settings", "leader"]))
def test_replace_is_a_fresh_build(p, field):
    sc = build(p)
    nf = sc.formation.n_followers
    if field == "controller":
        change = br.Controller(sc.controller.observer_gain + 1.0, k_s=4.0, k_theta=2.0)
        fresh = dict(p, controller=change)
    elif field == "initial":
        change = sc.initial.replace(follower_positions=sc.initial.follower_positions + 0.1)
        fresh = dict(p, shift=0.1)
    elif field == "models":
        # default theta_hat (zero), so that the parameter counts may change with the models
        # and gains that do not depend on the parameter count
        p = dict(p, theta_hat=None, controller=br.Controller(2.0, k_s=2.0))
        sc = build(p)
        change = [br.models.PointMass(2, 3.0 + k, 0.4) for k in range(nf)]
        fresh = dict(p, models=change)
    elif field == "settings":
        change = br.Settings(2 * T_FINAL, DT / 2, 3)
        fresh = p
    else:
        change = br.LeaderSystem(
            [[0, 0, 0], [0, 0, 0.9], [0, -0.9, 0]], [[0.5, 0, 0], [0, 0.3, 0.2]], [1, -1, 0]
        )
        fresh = dict(p, leader_system=change)
    replaced = sc.replace(**{field: change})
    assert replaced.model_list() == list(change) if field == "models" else True
    assert getattr(replaced, field) == (tuple(change) if field == "models" else change)
    if field == "settings":
        built = build(fresh).replace(settings=change)
        assert replaced == built
        explicit = built.simulate(2 * T_FINAL, DT / 2, 3, progress=False)
        assert same_run(replaced.simulate(progress=False), explicit)
        return
    built = build(fresh)
    assert replaced == built
    assert same_run(run(replaced), run(built))
    assert replaced != sc
    assert not same_run(run(replaced), run(sc))


@SLOW
@given(p=scenarios())
def test_pickle_deepcopy_and_files_give_equal_objects_and_runs(p, tmp_path_factory):
    sc = build(p).replace(settings=br.Settings(T_FINAL, DT, EVERY, safety_distance=0.5))
    path = tmp_path_factory.mktemp("values") / "sc.toml"
    sc.save(path)
    loaded = br.Scenario.load(path)
    pickled = pickle.loads(pickle.dumps(sc))
    assert loaded == sc and pickled == sc and copy.deepcopy(sc) == sc
    assert hash(pickled) == hash(sc)
    reference = sc.simulate(progress=False)
    for other in (loaded, pickled):
        assert same_run(other.simulate(progress=False), reference)
    assert pickle.loads(pickle.dumps(reference)) == reference
    assert copy.deepcopy(reference) == reference
    for part in (sc.formation, sc.leader, sc.controller, sc.initial, sc.settings):
        assert pickle.loads(pickle.dumps(part)) == part
    assert reference.scenario is sc


@SLOW
@given(scenarios(), st.integers(0, 2**32 - 1))
def test_leaders_in_any_order_give_the_same_physical_target(p, seed):
    order = np.random.default_rng(seed).permutation(len(p["leaders"]))
    shuffled = dict(p, leaders=[p["leaders"][k] for k in order])
    a, b = build(p), build(shuffled)
    assert b.formation.leaders == shuffled["leaders"]
    lp = p["positions"][p["leaders"]]
    # row k of the leader positions belongs to leaders[k], in both orders
    assert np.array_equal(a.formation.target(lp), b.formation.target(lp[order]))
    ra, rb = run(a), run(b)
    assert np.array_equal(ra.target, rb.target) and np.array_equal(ra.q, rb.q)
    # the same positions in the other order are another target, not silently this one
    if len(order) > 1 and not np.array_equal(order, np.arange(len(order))):
        assert not np.allclose(a.formation.target(lp), b.formation.target(lp))
    # the leader blocks of the bearing Laplacian follow the leaders' order too
    d = 2
    blocks = np.concatenate([np.arange(d * k, d * k + d) for k in order])
    assert np.array_equal(
        b.formation.bearing_laplacian(part="fl"),
        a.formation.bearing_laplacian(part="fl")[:, blocks],
    )
    sparse = b.formation.bearing_laplacian(sparse=True, part="fl").toarray()
    assert np.array_equal(sparse, b.formation.bearing_laplacian(part="fl"))


def two_follower_scenario(controller: br.Controller) -> br.Scenario:
    pos = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    f = br.Formation.from_positions(pos, [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)], [0, 1])
    leader = br.LeaderSystem([[0.0]], [[0.2], [0.1]], [1.0])
    return br.Scenario(
        f, leader, br.models.PointMass(2, 1.0, 0.1), controller, br.Initial(pos[:2], pos[2:] + 0.2)
    )


def test_a_list_gain_that_reads_two_ways_is_refused_with_both_readings():
    for gain in ([[3, 1], [1, 3]], [[1, 2], [2, 1]], [2.0, 3.0]):
        with pytest.raises(br.InvalidInput, match="ambiguous") as info:
            two_follower_scenario(br.Controller(1.0, k_s=gain))
        message = str(info.value)
        assert "shared by every follower" in message and "per follower" in message
        assert "np.array(k_s)" in message and "per_follower=" in message
    # the two unambiguous spellings run what they say
    k = np.array([[3.0, 1.0], [1.0, 3.0]])
    shared = two_follower_scenario(br.Controller(1.0, k_s=k))
    per = two_follower_scenario(br.Controller(1.0, per_follower=[{"k_s": k}, {"k_s": k}]))
    assert same_run(run(shared), run(per)) and shared == per
    diagonal = two_follower_scenario(
        br.Controller(1.0, per_follower=[{"k_s": 3.0}, {"k_s": [1.0, 3.0]}])
    )
    stacked = two_follower_scenario(
        br.Controller(1.0, k_s=np.array([3 * np.eye(2), np.diag([1.0, 3])]))
    )
    assert same_run(run(diagonal), run(stacked))
    assert not same_run(run(diagonal), run(shared))
    # a list whose readings agree (the same gain for every follower) is not ambiguous
    same = two_follower_scenario(br.Controller(1.0, k_s=[2.0, 2.0]))
    assert same == two_follower_scenario(br.Controller(1.0, k_s=2.0))
    # non-positive-definite gains are refused however they are spelled
    for spelled in (
        dict(k_s=np.array([[1.0, 2.0], [2.0, 1.0]])),
        dict(per_follower=[{"k_s": [[1.0, 2.0], [2.0, 1.0]]}, {}]),
        dict(k_s=np.array([np.eye(2), -np.eye(2)])),
        dict(k_s=[1.0, -1.0, 2.0]),
    ):
        with pytest.raises(br.InvalidInput, match="k_s"):
            two_follower_scenario(br.Controller(1.0, **spelled))


def test_the_scenario_settings_are_the_defaults_and_arguments_win():
    sc = two_follower_scenario(br.Controller(1.0)).replace(
        settings=br.Settings(0.2, 1e-3, 20, safety_distance=0.5)
    )
    assert same_run(sc.simulate(progress=False), sc.simulate(0.2, 1e-3, 20, progress=False))
    shorter = sc.simulate(0.1, progress=False)
    assert shorter.t[-1] == pytest.approx(0.1) and shorter.t[1] == pytest.approx(0.02)
    assert sc.certificate().safety_distance == 0.5
    assert sc.certificate(0.25).safety_distance == 0.25
    bare = sc.replace(settings=None)
    with pytest.raises(br.InvalidInput, match="t_final: not given"):
        bare.simulate()
    with pytest.raises(br.InvalidInput, match="safety_distance: not given"):
        bare.certificate()
    with pytest.raises(br.InvalidInput, match=r"dt: 0\.5 exceeds t_final"):
        br.Settings(0.1, 0.5)


def test_edges_from_any_iterable_of_pairs():
    pos = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    pairs = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]
    want = br.Formation.from_positions(pos, pairs, [0, 1])
    for edges in (
        set(pairs),
        (e for e in pairs),
        tuple(pairs),
        iter(pairs),
        dict.fromkeys(pairs).keys(),
    ):
        got = br.Formation.from_positions(pos, edges, [0, 1])
        assert np.array_equal(got.laplacian(), want.laplacian())
        assert np.array_equal(got.bearing_laplacian(), want.bearing_laplacian())
    with pytest.raises(br.InvalidInput, match="leaders: a set has no order"):
        br.Formation.from_positions(pos, pairs, {0, 1})


NUMERIC_FIELDS = {
    "positions": lambda v: br.Formation.from_positions(v, [(0, 1), (1, 2), (2, 0)], [0]),
    "S": lambda v: br.LeaderSystem(v, [[1.0]], [1.0]),
    "eta0": lambda v: br.LeaderSystem([[0.0]], [[1.0], [0.0]], v),
    "theta": lambda v: br.models.ConsistentPlanar(v),
    "observer_gain": lambda v: br.Controller(v),
    "k_s": lambda v: br.Controller(1.0, k_s=v),
    "t_final": lambda v: br.Settings(v, 1e-3),
    "safety_distance": lambda v: br.Settings(1.0, 1e-3, 1, v),
}
GOOD = {
    "positions": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
    "S": [[0.0]],
    "eta0": [1.0],
    "theta": [2.35, 0.16, 0.3, 0.1, 0.5],
    "observer_gain": 1.0,
    "k_s": 2.0,
    "t_final": 1.0,
    "safety_distance": 0.5,
}


def _spoil(value, how):
    """``value`` with its first number replaced by a look-alike that is not a real number."""
    bad = {
        "bool": True,
        "complex": 1.0 + 0.0j,
        "string": "1.0",
        "datetime": np.datetime64("2026-01-01"),
        "none": None,
    }[how]
    if isinstance(value, list):
        out = copy.deepcopy(value)
        inner = out
        while isinstance(inner[0], list):
            inner = inner[0]
        inner[0] = bad
        return out
    return bad


@pytest.mark.parametrize("field", sorted(NUMERIC_FIELDS))
@pytest.mark.parametrize("how", ["bool", "complex", "string", "datetime", "none"])
def test_look_alike_numbers_are_refused_with_the_field_named(field, how):
    NUMERIC_FIELDS[field](GOOD[field])  # the good value is accepted
    spoiled = _spoil(GOOD[field], how)
    if field == "safety_distance" and how == "none":
        assert NUMERIC_FIELDS[field](None).safety_distance is None  # None: no safety distance
        return
    with pytest.raises(br.InvalidInput, match=field):
        NUMERIC_FIELDS[field](spoiled)
    if isinstance(GOOD[field], list) and how in ("complex", "bool", "string"):
        dtype = {"complex": complex, "bool": bool, "string": str}[how]
        with pytest.raises(br.InvalidInput, match=field):
            NUMERIC_FIELDS[field](np.asarray(GOOD[field]).astype(dtype))


def test_reports_and_certificates_pickle_and_copy_to_equal_objects():
    sc = br.scenarios.seed_example_certified()
    report, cert = sc.check(), sc.certificate(2.0)
    assert any(np.isnan(i.value) for i in report.items), "a structural item has no value"
    for obj in (report, cert):
        assert pickle.loads(pickle.dumps(obj)) == obj
        assert copy.deepcopy(obj) == obj
    assert sc.certificate(1.0) != cert
    with pytest.raises(AttributeError):
        report.items[0].passed = False  # type: ignore[misc]
