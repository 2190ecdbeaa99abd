"""The formation generators through the Python API, checked against closed-form counts and
NumPy's own eigenvalues of the bearing Laplacian; lattice scenarios that simulate."""

from __future__ import annotations

import re

import numpy as np
import pytest

import bearingrs as br
from bearingrs import formations as fm
from bearingrs import reference


def edge_set(f: br.Formation) -> set[tuple[int, int]]:
    e = f.edges
    pairs = {(int(i), int(j)) for i, j in e}
    assert len(pairs) == len(e), "an edge is repeated"
    assert all(i < j < f.n for i, j in pairs), "self-loop, orientation or index out of range"
    return pairs


def null_space_dim(f: br.Formation) -> int:
    """Dimension of {q : B q = 0} from NumPy's eigenvalues of the reference's B."""
    B = reference.bearing_laplacian(f.n, f.dim, f.edges, f.bearings)
    ev = np.linalg.eigvalsh(B)
    return int(np.sum(ev <= 1e-9 * ev[-1]))


def lambda_min_bff(f: br.Formation) -> float:
    B = reference.bearing_laplacian(f.n, f.dim, f.edges, f.bearings)
    idx = np.concatenate([np.arange(a * f.dim, (a + 1) * f.dim) for a in f.followers])
    return float(np.linalg.eigvalsh(B[np.ix_(idx, idx)])[0])


def assert_target_is_nominal(f: br.Formation, positions: np.ndarray):
    t = f.target(positions[f.leaders])
    np.testing.assert_allclose(t, positions, rtol=0, atol=1e-9 * max(1.0, np.abs(positions).max()))


def assert_bearings_from(f: br.Formation, positions: np.ndarray):
    e = f.edges
    diff = positions[e[:, 0]] - positions[e[:, 1]]
    np.testing.assert_allclose(f.bearings, diff / np.linalg.norm(diff, axis=1)[:, None], atol=1e-15)


@pytest.mark.parametrize("nx, ny", [(2, 2), (3, 2), (4, 5), (9, 3)])
def test_lattice_2d(nx, ny):
    f, p = fm.lattice_2d(nx, ny, spacing=1.5)
    assert (f.n, f.dim) == (nx * ny, 2) and p.shape == (nx * ny, 2)
    assert len(edge_set(f)) == (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1)
    assert f.leaders == [0, nx * ny - 1]
    y, x = np.divmod(np.arange(nx * ny), nx)
    np.testing.assert_array_equal(p, 1.5 * np.column_stack([x, y]))
    assert_bearings_from(f, p)
    assert null_space_dim(f) == 3  # translations and scaling: bearing rigid
    assert lambda_min_bff(f) > 1e-6
    assert_target_is_nominal(f, p)


@pytest.mark.parametrize("nx, ny, nz", [(2, 2, 2), (3, 2, 2), (3, 3, 3), (2, 4, 3)])
def test_lattice_3d(nx, ny, nz):
    f, p = fm.lattice_3d(nx, ny, nz)
    n = nx * ny * nz
    assert (f.n, f.dim) == (n, 3)
    axes = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    faces = (nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1)
    assert len(edge_set(f)) == axes + faces
    assert f.leaders == [0, n - 1]  # two opposite corners suffice in 3-D
    assert_bearings_from(f, p)
    assert null_space_dim(f) == 4
    assert lambda_min_bff(f) > 1e-6
    assert_target_is_nominal(f, p)


@pytest.mark.parametrize("n, chords", [(4, 2), (7, 2), (8, 4), (11, 3), (30, 2)])
def test_ring(n, chords):
    f, p = fm.ring(n, radius=2.0, chords=chords)
    expected = n * (chords - 1) + n // 2 if 2 * chords == n else n * chords
    assert len(edge_set(f)) == expected
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 2.0)
    angles = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
    np.testing.assert_allclose(angles, 2 * np.pi * np.arange(n) / n, atol=1e-12)
    assert f.leaders == [0, n // 2]
    assert null_space_dim(f) == 3
    assert lambda_min_bff(f) > 1e-9
    assert_target_is_nominal(f, p)


def test_a_cycle_gets_alternate_leaders():
    f, p = fm.ring(9, chords=1)
    assert f.leaders == [0, 2, 4, 6, 8]
    assert null_space_dim(f) > 3  # flexible
    assert lambda_min_bff(f) > 1e-6
    assert_target_is_nominal(f, p)


def components(n: int, pairs) -> int:
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a

    for i, j in pairs:
        parent[find(i)] = find(j)
    return len({find(a) for a in range(n)})


@pytest.mark.parametrize(
    "n, dim, radius, seed",
    [(150, 2, 0.12, 0), (200, 2, 0.04, 1), (80, 3, 0.3, 2), (40, 2, None, 3), (60, 3, None, 4)],
)
def test_random_geometric(n, dim, radius, seed):
    f, p = fm.random_geometric(n, dim=dim, radius=radius, seed=seed)
    assert (f.n, f.dim) == (n, dim) and np.all((p >= 0) & (p < 1))
    pairs = edge_set(f)
    ball = np.pi if dim == 2 else 4 * np.pi / 3
    r = radius if radius is not None else (10 / ((n - 1) * ball)) ** (1 / dim)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    close = {(i, j) for i, j in zip(*np.nonzero(np.triu(d < r, 1)))}
    assert close <= pairs, "a pair closer than the radius is not an edge"
    degree = np.bincount(f.edges.ravel(), minlength=n)
    assert degree.min() >= 3
    assert components(n, pairs) == 1
    assert_bearings_from(f, p)
    assert lambda_min_bff(f) > 1e-9
    assert_target_is_nominal(f, p)


def test_random_geometric_is_deterministic():
    f1, p1 = fm.random_geometric(300, seed=5)
    f2, p2 = fm.random_geometric(300, seed=5)
    _, p3 = fm.random_geometric(300, seed=6)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(f1.edges, f2.edges)
    assert f1.leaders == f2.leaders
    assert not np.array_equal(p1, p3)


def test_random_geometric_adds_leaders_where_flexible():
    f, _ = fm.random_geometric(120, radius=0.06, seed=9)
    assert len(f.leaders) > 2
    assert lambda_min_bff(f) > 1e-9


def test_hundred_thousand_agents():
    f, _ = fm.lattice_2d(400, 250)
    assert f.n == 100_000 and len(f.edges) == 399 * 250 + 400 * 249 + 399 * 249
    f, _ = fm.random_geometric(100_000, seed=1)
    assert f.n == 100_000 and f.leaders == [0, 99_999]
    gaps = f.edges[:, 1] - f.edges[:, 0]
    assert gaps.mean() < 100_000 / 100  # cell order: neighbours close in numbering


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: fm.lattice_2d(1, 3), "nx"),
        (lambda: fm.lattice_2d(3, 2.5), "ny"),
        (lambda: fm.lattice_2d(True, 3), "nx"),
        (lambda: fm.lattice_2d(3, 3, spacing=-1), "spacing"),
        (lambda: fm.lattice_3d(3, 3, 1), "nz"),
        (lambda: fm.lattice_3d(10**4, 10**4, 10**4), "(nx, ny, nz)"),
        (lambda: fm.ring(2), "n"),
        (lambda: fm.ring(5, chords=3), "chords"),
        (lambda: fm.ring(5, radius=float("nan")), "radius"),
        (lambda: fm.random_geometric(10, dim=1), "dim"),
        (lambda: fm.random_geometric(10, dim=7), "dim"),
        (lambda: fm.random_geometric(10, radius=0), "radius"),
        (lambda: fm.random_geometric(10, seed=-1), "seed"),
        (lambda: fm.random_geometric(10**6, radius=0.5), "radius"),
        (lambda: fm.lattice_scenario(3, model="rigid_body"), "model"),
        (lambda: fm.lattice_scenario(3, 3, 3, model="seed_planar"), "model"),
        (lambda: fm.lattice_scenario(3, position_spread=-1.0), "position_spread"),
    ],
)
def test_bad_arguments_name_the_argument(call, field):
    with pytest.raises(br.InvalidInput, match=f"^{re.escape(field)}"):
        call()


def test_lattice_scenario_2d_meets_the_gain_condition_and_simulates():
    sc = fm.lattice_scenario(4, 3, seed=1)
    f = sc.formation
    assert (f.n, f.dim) == (12, 2)
    assert isinstance(sc.model_list()[0], br.models.SeedPlanar)
    _, nominal = fm.lattice_2d(4, 3)
    np.testing.assert_array_equal(sc.initial.leader_positions, nominal[f.leaders])
    offsets = sc.initial.follower_positions - nominal[f.followers]
    assert 0 < np.abs(offsets).max() <= 0.1
    lam = np.linalg.eigvalsh(f.laplacian(part="ff"))[0]
    assert 2 * lam * sc.controller.observer_gain == pytest.approx(fm.GAIN_MARGIN)
    np.testing.assert_array_equal(sc.leader.S, br.scenarios.seed_example().leader.S)
    res = sc.simulate(t_final=0.05, dt=1e-3, sample_every=10, progress=False)
    assert res.q.shape == (6, 12, 2) and np.all(np.isfinite(res.q))
    np.testing.assert_allclose(res.target[0], nominal, atol=1e-9)
    # the target moves rigidly with the leaders' common velocity
    np.testing.assert_allclose(
        res.target[-1] - res.target[0],
        np.broadcast_to(res.q[-1, 0] - res.q[0, 0], nominal.shape),
        atol=1e-9,
    )


def test_lattice_scenario_3d_and_other_models():
    sc = fm.lattice_scenario(3, 2, 2, seed=2)
    assert sc.formation.dim == 3 and isinstance(sc.model_list()[0], br.models.PointMass)
    assert sc.leader.F.shape == (3, 3) and sc.leader.detectability()[0]
    res = sc.simulate(t_final=0.02, dt=1e-3, sample_every=5, progress=False)
    assert np.all(np.isfinite(res.q)) and res.q.shape[1:] == (12, 3)
    sc = fm.lattice_scenario(3, model="consistent_planar", observer_gain=5.0)
    assert isinstance(sc.model_list()[0], br.models.ConsistentPlanar)
    assert sc.controller.observer_gain == 5.0
    sc = fm.lattice_scenario(3, model=br.models.PointMass(2, 2.0, 0.1), position_spread=0.0)
    np.testing.assert_array_equal(
        sc.initial.follower_positions, fm.lattice_2d(3, 3)[1][sc.formation.followers]
    )
    assert fm.lattice_scenario(3, seed=7).initial.follower_positions.tolist() == (
        fm.lattice_scenario(3, seed=7).initial.follower_positions.tolist()
    )


def test_lattice_scenario_large_uses_the_fixed_gain():
    sc = fm.lattice_scenario(32)
    assert sc.formation.n_followers > fm.EXACT_GAIN_LIMIT
    assert sc.controller.observer_gain == fm.LARGE_OBSERVER_GAIN
