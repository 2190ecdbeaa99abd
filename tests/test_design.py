"""The design helpers against independent computations: leaders against exhaustive search
over every subset with a bearing Laplacian assembled here, the interlacing bound, the
generators' default leaders; gains and certified balls against the certificate itself, at
and just beyond their boundary."""

from __future__ import annotations

import itertools
import math
import pathlib

import numpy as np
import pytest

import bearingrs as br
from bearingrs._observer_blocks import lyapunov_block

ROOT = pathlib.Path(__file__).resolve().parent.parent


def bearing_laplacian(positions: np.ndarray, edges) -> np.ndarray:
    """``B`` from the projectors of the nominal bearings, assembled here."""
    n, d = positions.shape
    B = np.zeros((n * d, n * d))
    for i, j in edges:
        g = positions[j] - positions[i]
        g /= np.linalg.norm(g)
        P = np.eye(d) - np.outer(g, g)
        for a, b, sign in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            B[a * d : (a + 1) * d, b * d : (b + 1) * d] += sign * P
    return B


def lambda_min_ff(B: np.ndarray, leaders, n: int, d: int) -> float:
    keep = [a for a in range(n) if a not in leaders]
    rows = [a * d + c for a in keep for c in range(d)]
    return float(np.linalg.eigvalsh(B[np.ix_(rows, rows)])[0])


def exhaustive(positions, edges, k) -> float:
    n, d = positions.shape
    B = bearing_laplacian(positions, edges)
    return max(lambda_min_ff(B, s, n, d) for s in itertools.combinations(range(n), k))


def small_formations():
    rng = np.random.default_rng(7)
    out = []
    for n, d, k in ((6, 2, 2), (8, 2, 3), (9, 2, 2), (7, 3, 2), (10, 2, 3)):
        positions = rng.uniform(-5, 5, (n, d))
        edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.uniform() < 0.5]
        edges += [(i, i + 1) for i in range(n - 1) if (i, i + 1) not in edges]
        out.append((positions, edges, k))
    f, p = br.formations.lattice_2d(4, 3)
    out.append((p, f.edges.tolist(), 2))
    return out


@pytest.mark.parametrize(("positions", "edges", "k"), small_formations())
def test_select_leaders_is_the_exhaustive_optimum_on_small_formations(positions, edges, k):
    best = exhaustive(positions, edges, k)
    choice = br.design.select_leaders(positions, edges, k)
    assert choice.method == "exhaustive" and len(choice.leaders) == k
    assert choice.lambda_min == pytest.approx(best, rel=1e-9, abs=1e-12)
    B = bearing_laplacian(positions, edges)
    n, d = positions.shape
    assert lambda_min_ff(B, choice.leaders, n, d) == pytest.approx(choice.lambda_min, abs=1e-12)
    # Cauchy interlacing: no k leaders exceed lambda_{dk+1}(B)
    assert choice.upper_bound == pytest.approx(np.linalg.eigvalsh(B)[d * k], abs=1e-12)
    assert best <= choice.upper_bound + 1e-12
    # the greedy path's value is reachable and below the optimum
    greedy = br.design.select_leaders(positions, edges, k, exhaustive_limit=0)
    assert greedy.method == "greedy"
    assert lambda_min_ff(B, greedy.leaders, n, d) == pytest.approx(greedy.lambda_min, abs=1e-12)
    assert greedy.lambda_min <= best + 1e-12


@pytest.mark.parametrize(("nx", "ny", "k"), [(6, 5, 2), (8, 6, 2), (5, 5, 3)])
def test_greedy_leaders_are_at_least_as_good_as_the_lattice_defaults(nx, ny, k):
    f, positions = br.formations.lattice_2d(nx, ny)
    default = f.leaders[:k] if k <= len(f.leaders) else None
    choice = br.design.select_leaders(positions, f.edges, k, exhaustive_limit=0)
    n, d = positions.shape
    B = bearing_laplacian(positions, f.edges)
    if default is not None and len(default) == k:
        assert choice.lambda_min >= lambda_min_ff(B, default, n, d) - 1e-12
    assert 0 < choice.lambda_min <= choice.upper_bound
    leaders, lam = choice  # unpacks as in the SPEC
    assert lam == choice.lambda_min and leaders == choice.leaders


def test_select_leaders_names_bad_input_first():
    f, positions = br.formations.lattice_2d(3, 3)
    for args, field in (
        ((positions, f.edges, 0), "k"),
        ((positions, f.edges, 9), "k"),
        ((positions[:, :1], f.edges, 1), "positions"),
        (("abc", f.edges, 1), "positions"),
        ((np.full((9, 2), np.nan), f.edges, 1), "positions"),
    ):
        with pytest.raises(br.InvalidInput) as info:
            br.design.select_leaders(*args)
        assert str(info.value).startswith(field + ":"), str(info.value)
    with pytest.raises(br.InvalidInput):
        br.design.select_leaders(positions, [(0, 99)], 1)


@pytest.fixture(scope="module")
def certified():
    return br.Scenario.load(ROOT / "scenarios" / "seed_example_certified.toml")


def laplacian_ff(sc) -> np.ndarray:
    n = sc.formation.n
    L = np.zeros((n, n))
    for i, j in sc.formation.edges:
        L[i, j] = L[j, i] = -1.0
    L[np.diag_indices(n)] = -L.sum(axis=1)
    f = sc.formation.followers
    return L[np.ix_(f, f)]


def test_the_least_observer_gain_meets_the_condition_and_a_smaller_one_does_not(certified):
    lam = np.linalg.eigvalsh(laplacian_ff(certified))[0]
    design = br.design.gains(certified, 2.0, margin=0.2)
    mu = design.observer_gain
    assert 2 * lam * mu >= 1.2 - 1e-12
    assert 2 * lam * mu * (1 - 1e-6) < 1.2

    # the core's check of Lemma 3 agrees, at the margin-free least gain and just under it
    def lemma3(gain):
        ctrl = br.Controller(gain, 2.0, 1.0)
        report = certified.replace(controller=ctrl).check(samples=10)
        return [i.passed for i in report.items if "Lemma 3" in i.name or "observer" in i.name]

    least = 1 / (2 * lam)
    assert all(lemma3(least * (1 + 1e-6))) and not all(lemma3(least * (1 - 1e-6)))


def test_p_f_is_the_certificates(certified):
    design = br.design.gains(certified, 2.0)
    assert design.lambda_min_pf == pytest.approx(certified.certificate(2.0).lambda_min_pf, rel=1e-9)
    # the blockwise P_f against the dense Lyapunov equation of S_f
    S, F = certified.leader.S, certified.leader.F
    G = certified.leader.riccati() @ F.T @ F
    S_f = np.kron(np.eye(4), S) - certified.controller.observer_gain * np.kron(
        laplacian_ff(certified), G
    )
    ev = np.linalg.eigvalsh(lyapunov_block(S_f))
    assert design.lambda_min_pf == pytest.approx(ev[0], rel=1e-9)
    assert design.lambda_max_pf == pytest.approx(ev[-1], rel=1e-9)


def top_direction(sc) -> np.ndarray:
    S, F = sc.leader.S, sc.leader.F
    G = sc.leader.riccati() @ F.T @ F
    n_f, w = sc.formation.n_followers, len(S)
    S_f = np.kron(np.eye(n_f), S) - sc.controller.observer_gain * np.kron(laplacian_ff(sc), G)
    _, vec = np.linalg.eigh(lyapunov_block(S_f))
    return vec[:, -1].reshape(n_f, w)


def test_the_certified_balls_hold_at_their_boundary_and_fail_just_beyond(certified):
    gamma = 2.0
    design = br.design.gains(certified, gamma)
    r, rho = design.q_tilde_radius, design.eta_tilde_radius
    assert r > 0 and rho > 0
    f = certified.formation
    target = f.target(certified.initial.leader_positions)[f.followers]
    rng = np.random.default_rng(0)
    direction = rng.standard_normal(target.shape)
    direction /= np.linalg.norm(direction)
    for scale, holds in ((1 - 1e-9, True), (1 + 1e-6, False)):
        q = target + scale * r * direction
        sc = certified.replace(initial=certified.initial.replace(follower_positions=q))
        assert sc.certificate(gamma).sharp_holds is holds, scale
    # inside the ball the condition holds wherever the positions are (D_s moves with M(q))
    for _ in range(20):
        d = rng.standard_normal(target.shape)
        q = target + r * (1 - 1e-9) * rng.uniform() ** 0.1 * d / np.linalg.norm(d)
        sc = certified.replace(initial=certified.initial.replace(follower_positions=q))
        assert sc.certificate(gamma).sharp_holds
    eta = top_direction(certified)
    for scale, holds in ((1 - 1e-7, True), (1 + 1e-6, False)):
        sc = certified.replace(initial=certified.initial.replace(eta_tilde=scale * rho * eta))
        assert sc.certificate(gamma).sharp_holds is holds, scale


def test_gains_names_bad_input_first(certified):
    for kwargs, field in (
        ({"safety_distance": -1.0}, "safety_distance"),
        ({"safety_distance": 2.0, "margin": 0.0}, "margin"),
        ({"safety_distance": "x"}, "safety_distance"),
    ):
        with pytest.raises(br.InvalidInput) as info:
            br.design.gains(certified, **kwargs)
        assert str(info.value).startswith(field + ":"), str(info.value)
    with pytest.raises(br.InvalidInput) as info:
        br.design.gains("scenario.toml", 2.0)
    assert str(info.value).startswith("sc:")


@pytest.mark.parametrize(
    "model",
    [
        br.models.SeedPlanar(),
        br.models.ConsistentPlanar((2.0, -0.4, 0.3, 3.0, 0.5)),
        br.models.PointMass(3, 2.5, 1.0),
        br.models.MarineVehicle([30.0, 20.0, 25.0], 5.0),
    ],
)
def test_an_inertia_upper_bound_bounds_every_inertia(model):
    rng = np.random.default_rng(1)
    values = [
        np.linalg.eigvalsh(model.inertia(q))[-1] for q in rng.uniform(-7, 7, (400, model.dim))
    ]
    assert max(values) <= model.inertia_upper_bound + 1e-12
    assert max(values) >= model.inertia_upper_bound * (1 - 1e-3) or math.isclose(
        max(values), model.inertia_upper_bound
    )
