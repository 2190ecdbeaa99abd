"""Falsification against worst cases known in closed form, its reproducibility (seed,
workers), its counterexamples, the sets it searches and the sandwich of certified, true and
found least distances."""

from __future__ import annotations

import importlib.util
import math
import os
import pathlib

import numpy as np
import pandas as pd
import pytest

import bearingrs as br
from bearingrs import _falsify_eval

ROOT = pathlib.Path(__file__).resolve().parent.parent
pytest.importorskip("cma", reason="pip install 'bearingrs[falsify]'")


def two_pairs() -> br.Scenario:
    """Two followers, each held by two leaders at right angles (no follower-follower edge),
    so ``B_ff = I``; point masses with exact parameters (``theta_tilde = 0``), ``s(0) = 0``
    and stationary leaders (``eta0 = 0``): ``q~_f(t) = exp(-t) q~_f(0)`` exactly, each
    follower moves straight to its target."""
    positions = np.array(
        [[-10.0, 0.0], [0.0, -10.0], [13.0, 3.0], [3.0, 13.0], [0.0, 0.0], [3.0, 3.0]]
    )
    f = br.Formation.from_positions(positions, [(4, 0), (4, 1), (5, 2), (5, 3)], [0, 1, 2, 3])
    leader = br.LeaderSystem([[0.0, 1.0], [-1.0, 0.0]], np.eye(2), [0.0, 0.0])
    initial = br.Initial(positions[:4], positions[4:], theta_tilde=[np.zeros(2)] * 2)
    return br.Scenario(
        f,
        leader,
        br.models.PointMass(2, 1.0, 0.5),
        br.Controller(1.0, 2.0, 1.0),
        initial,
        settings=br.Settings(3.0, 0.01, 10),
    )


LO = np.array([[-1.0, -1.5], [-0.5, -1.0]])
HI = np.array([[1.2, 0.8], [1.0, 1.3]])
BOX = br.sets.Box(LO, HI, around="target")
OVER = {"initial.follower_positions": BOX}


def worst_distance() -> float:
    """By hand: the difference ``q_5 - q_4 = (3, 3) + e_5 - e_4`` ranges over a box ``D``
    (the offsets' Minkowski difference), which is convex and holds the target difference, so
    every trajectory's difference stays in ``D`` (it runs along a segment to the target's)
    and the least distance over the set is the distance from 0 to ``D``, at ``t = 0``. The
    leaders are at least 8.7 from every follower position of the set, farther than the
    largest ``|q_5 - q_4|`` (7.7)."""
    lo = np.array([3.0, 3.0]) + LO[1] - HI[0]
    hi = np.array([3.0, 3.0]) + HI[1] - LO[0]
    nearest = np.clip(np.zeros(2), lo, hi)
    assert lo.min() > 0 and np.linalg.norm(hi) < 8.7
    return float(np.linalg.norm(nearest))


def test_the_search_finds_the_closed_form_worst_case_and_beats_random_sampling():
    exact = worst_distance()
    assert exact == pytest.approx(math.sqrt(1.3**2 + 1.2**2))
    found = br.falsify(two_pairs(), OVER, budget=400, seed=0)
    sampled = br.falsify(two_pairs(), OVER, budget=400, seed=0, method="random")
    assert found.evaluations == sampled.evaluations == 400
    # a found value is an actual run's: never below the true worst case
    assert exact - 1e-9 <= found.value <= exact * (1 + 1e-3)
    assert sampled.value > found.value and sampled.value > exact * (1 + 1e-2)
    # the worst scenario is the one whose run gave the value
    q = found.scenario.initial.follower_positions
    assert np.linalg.norm(q[1] - q[0]) == pytest.approx(found.value, rel=1e-12)
    assert found.result.min_distance.min() == found.value
    assert found.history["min_distance"].min() == found.value
    best = found.generations["best_so_far"].to_numpy()
    assert np.all(np.diff(best) <= 0) and best[-1] == found.value


def test_the_largest_position_error_is_found_at_the_farthest_corner():
    # q~ only shrinks, so the worst follower's error over the run is its initial offset's
    # norm: at most the corner of its box farthest from the target
    exact = np.sqrt((np.maximum(np.abs(LO), np.abs(HI)) ** 2).sum(axis=1)).max()
    out = br.falsify(two_pairs(), OVER, objective="max_position_error", budget=300, seed=1)
    assert exact * (1 - 1e-3) <= out.value <= exact + 1e-9


def test_a_callable_objective_is_minimised():
    named = br.falsify(two_pairs(), OVER, budget=48, seed=2)
    called = br.falsify(two_pairs(), OVER, objective=lambda m: m["min_distance"], budget=48, seed=2)
    assert called.value == named.value
    assert called.scenario == named.scenario


def test_the_same_seed_gives_the_same_search_and_another_seed_another():
    a = br.falsify(two_pairs(), OVER, budget=64, seed=5)
    b = br.falsify(two_pairs(), OVER, budget=64, seed=5)
    c = br.falsify(two_pairs(), OVER, budget=64, seed=6)
    pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)
    assert a.scenario == b.scenario and a.value == b.value
    assert not a.history["objective"].equals(c.history["objective"])


def test_a_dask_cluster_gives_the_numbers_of_this_process():
    if os.environ.get("CI"):
        import distributed
    else:
        distributed = pytest.importorskip("distributed")
    local = br.falsify(two_pairs(), OVER, budget=40, seed=3, population=10)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        remote = br.falsify(two_pairs(), OVER, budget=40, seed=3, population=10, client=client)
    pd.testing.assert_frame_equal(local.history, remote.history, check_exact=True)
    assert local.scenario == remote.scenario and local.result == remote.result


def test_the_worst_scenario_saves_and_reruns_to_its_value(tmp_path):
    out = br.falsify(two_pairs(), OVER, budget=32, seed=4)
    path = tmp_path / "worst.toml"
    out.scenario.save(path)
    again = br.Scenario.load(path)
    assert again == out.scenario
    assert again.simulate(progress=False).min_distance.min() == out.value


def test_a_searched_pair_replaces_its_partner_and_models_can_be_searched():
    sc = two_pairs().replace(initial=two_pairs().initial.replace(eta_hat=np.zeros((2, 2))))
    over = {"initial.eta_tilde": br.sets.Ball(0.5), "models.0.theta": br.sets.Box(0.5, 2.0)}
    out = br.falsify(sc, over, objective="max_position_error", budget=24, seed=0)
    assert out.scenario.initial.eta_hat is None
    assert np.linalg.norm(out.scenario.initial.eta_tilde) <= 0.5 + 1e-12
    theta = out.scenario.model_list()[0].theta
    assert np.all((theta >= 0.5) & (theta <= 2.0))
    columns = [c for c in out.history.columns if c.startswith("models.0.theta[")]
    assert columns == ["models.0.theta[0]", "models.0.theta[1]"]


@pytest.mark.parametrize(
    ("over", "options", "field"),
    [
        ({"controller.k_s": br.sets.Box(1, 2)}, {}, "over['controller.k_s']"),
        ({"initial.s": (0, 1)}, {}, "over['initial.s']"),
        ({"initial.s": br.sets.Box(-1, 1, around="target")}, {}, "over['initial.s'].around"),
        ({"initial.s": br.sets.Box([0, 0, 0], 1)}, {}, "over['initial.s']"),
        ({}, {}, "over"),
        (OVER, {"objective": "closest"}, "objective"),
        (OVER, {"method": "nelder-mead"}, "method"),
        (OVER, {"budget": 0}, "budget"),
        (OVER, {"seed": -1}, "seed"),
        (OVER, {"client": 3}, "client"),
        (OVER, {"population": 1}, "population"),
        (OVER, {"check_certificate": "yes"}, "check_certificate"),
    ],
)
def test_bad_input_is_named_before_any_run(monkeypatch, over, options, field):
    def no_runs(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr("bearingrs.falsification.evaluate_members", no_runs)
    with pytest.raises(br.InvalidInput) as info:
        br.falsify(two_pairs(), over, **options)
    assert str(info.value).startswith(field), str(info.value)


def test_a_run_below_its_certified_bound_raises_with_the_counterexample_saved(
    monkeypatch, tmp_path
):
    # a certificate that claims more than the runs reach: the search must report it
    monkeypatch.setattr(_falsify_eval, "certified_bound", lambda sc: 10.0)
    with pytest.raises(br.CertificateViolated) as info:
        br.falsify(two_pairs(), OVER, budget=16, seed=0, out=tmp_path)
    error = info.value
    assert isinstance(error, AssertionError) and str(tmp_path) in str(error)
    assert error.bound == 10.0 and error.value < 10.0
    bad = br.Scenario.load(error.path)
    assert bad.simulate(progress=False).min_distance.min() == error.value


def shipped_certified() -> list[pathlib.Path]:
    out = []
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        text = path.read_text()
        if "[formation]" not in text:
            continue
        sc = br.Scenario.load(path)
        gamma = sc.settings.safety_distance if sc.settings else None
        if gamma is not None:
            cert = sc.certificate(gamma)
            if cert.valid and (cert.paper_holds or cert.sharp_holds):
                out.append(path)
    return out


def test_no_shipped_certified_scenario_has_a_counterexample():
    paths = shipped_certified()
    assert "seed_example_certified.toml" in [p.name for p in paths]
    for path in paths:
        sc = br.Scenario.load(path)
        offsets = (
            sc.initial.follower_positions
            - sc.formation.target(sc.initial.leader_positions)[sc.formation.followers]
        )
        r = float(np.abs(offsets).max())
        over = {
            "initial.follower_positions": br.sets.Box(-r, r, around="target"),
            "initial.eta_tilde": br.sets.Ball(float(np.linalg.norm(sc.initial.eta_tilde))),
        }
        # every member's certificate is checked against its run (CertificateViolated)
        out = br.falsify(sc, over, budget=64, seed=0, t_final=20.0)
        assert out.history["certified_bound"].notna().all()
        assert (out.history["min_distance"] >= out.history["certified_bound"]).all()


def sandwich_script():
    path = ROOT / "scripts" / "sandwich.py"
    spec = importlib.util.spec_from_file_location("sandwich", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("family", ["seed_family", "lattice_family"])
def test_the_sandwich_holds_on_every_member_of_the_docs_families(family):
    sc, members = getattr(sandwich_script(), family)()
    frame = br.conservativeness(sc, members, budget=24, seed=0, t_final=5.0)
    assert list(frame["member"]) == list(members)
    assert frame["certified"].notna().all()
    # certified <= true worst <= any run's value (found and sampled alike)
    assert (frame["certified"] <= frame[["falsified", "sampled"]].min(axis=1)).all()
    assert (frame["sharp_bound"] >= frame["paper_bound"]).all()
    # the set's supremum of |q~_f(0)|: the corner of the box
    radii = np.array(list(members), dtype=float)
    corner = radii * math.sqrt(sc.formation.dim * sc.formation.n_followers)
    assert np.allclose(frame["q_tilde0_max"], corner)


@pytest.mark.parametrize(
    ("family", "options", "field"),
    [
        ([], {}, "family"),
        ("radius", {}, "family"),
        ([{"initial.x": BOX}], {}, "family[0]: over['initial.x']"),
        ([OVER], {"budget": 0}, "budget"),
        ([OVER], {"seed": 1.5}, "seed"),
        ([OVER], {"client": "local"}, "client"),
    ],
)
def test_conservativeness_names_bad_input_before_any_run(monkeypatch, family, options, field):
    def no_runs(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr("bearingrs._sandwich.falsify", no_runs)
    with pytest.raises(br.InvalidInput) as info:
        br.conservativeness(two_pairs(), family, **options)
    assert str(info.value).startswith(field), str(info.value)


def test_set_bounds_are_at_most_the_bound_of_every_member():
    sc = br.Scenario.load(ROOT / "scenarios" / "seed_example_certified.toml")
    over = {
        "initial.follower_positions": br.sets.Box(-2.0, 2.0, around="target"),
        "initial.eta_tilde": br.sets.Ball(0.8),
    }
    from bearingrs._sandwich import set_bounds

    bounds = set_bounds(sc, over)
    rng = np.random.default_rng(0)
    target = sc.formation.target(sc.initial.leader_positions)[sc.formation.followers]
    shaped = {
        k: v.shaped(np.shape(target) if "positions" in k else (4, 3)) for k, v in over.items()
    }
    for _ in range(200):
        q = target + shaped["initial.follower_positions"].sample(rng, 1)[0]
        eta = shaped["initial.eta_tilde"].sample(rng, 1)[0]
        member = sc.replace(initial=sc.initial.replace(follower_positions=q, eta_tilde=eta))
        cert = member.certificate(0.0)
        assert cert.valid
        assert bounds["paper_bound"] <= cert.target_min_distance - cert.paper_rhs + 1e-9
        assert bounds["sharp_bound"] <= cert.target_min_distance - cert.sharp_rhs + 1e-9
        assert cert.q_tilde0 <= bounds["q_tilde0_max"] + 1e-12
        assert cert.D_bar <= bounds["D_bar_max"] + 1e-12


@pytest.mark.parametrize("region", [br.sets.Box(-1.0, [2.0, 3.0]), br.sets.Ball(1.5)])
def test_a_set_maps_the_unit_cube_onto_itself_and_back(region):
    region = region.shaped((3, 2))
    rng = np.random.default_rng(1)
    u = rng.uniform(size=(50, 6))
    x = region.from_unit(u)
    assert x.shape == (50, 3, 2) and region.contains(x).all()
    assert np.allclose(region.to_unit(x), u)
    # the cube's boundary goes to the set's
    u[:, 0] = 1.0
    edge = region.from_unit(u).reshape(50, -1)
    if isinstance(region, br.sets.Ball):
        assert np.allclose(np.linalg.norm(edge, axis=1), 1.5)
    else:
        assert np.all(edge[:, 0] == 2.0)
    drawn = region.sample(np.random.default_rng(2), 400)
    assert region.contains(drawn).all()


def test_a_ball_samples_uniformly():
    # the fraction inside half the radius is 2^-dim for a uniform draw
    ball = br.sets.Ball(2.0).shaped((2,))
    x = ball.sample(np.random.default_rng(3), 20000)
    inside = np.mean(np.linalg.norm(x, axis=1) <= 1.0)
    assert abs(inside - 0.25) < 0.015


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: br.sets.Box(1.0, 0.0), "hi"),
        (lambda: br.sets.Box([0, 0], [1, 1, 1]), "hi"),
        (lambda: br.sets.Box(np.nan, 1.0), "lo"),
        (lambda: br.sets.Box(0, 1, around="origin"), "around"),
        (lambda: br.sets.Ball(-1.0), "radius"),
        (lambda: br.sets.Ball([1.0, 2.0]), "radius"),
        (lambda: br.sets.Ball(1.0, shape=(-1,)), "shape"),
        (lambda: br.sets.Box(0, 1).shaped((2,)).sample(0, 3), "rng"),
        (lambda: br.sets.Box(0, 1).shaped((2,)).from_unit([[0.5, 2.0]]), "u"),
    ],
)
def test_a_bad_set_is_named(make, field):
    with pytest.raises(br.InvalidInput) as info:
        make()
    assert str(info.value).startswith(field + ":"), str(info.value)


def test_sets_are_values():
    import pickle

    box = br.sets.Box(-1, 1, around="target")
    assert pickle.loads(pickle.dumps(box)) == box
    assert hash(box) == hash(br.sets.Box(-1, 1, "target"))
    assert box.replace(hi=2) == br.sets.Box(-1, 2, around="target")
    with pytest.raises(AttributeError):
        box.lo = 0  # type: ignore[misc]
