"""Formations: Laplacians against independent assembly, the target against the bearings."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference


def random_formation(seed, n=9, d=2):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-5, 5, (n, d))
    edges = [(i, (i + 1) % n) for i in range(n)] + [(i, (i + 2) % n) for i in range(n)]
    leaders = sorted(rng.choice(n, size=d, replace=False).tolist())
    return pos, edges, leaders


@pytest.mark.parametrize("d", [2, 3])
def test_bearing_laplacian_blocks(d):
    pos, edges, leaders = random_formation(d, d=d)
    f = br.Formation.from_positions(pos, edges, leaders)
    B = f.bearing_laplacian()
    # independent: sum over edges of (e_i - e_j)(e_i - e_j)^T kron P(g_ij)
    n = len(pos)
    ref = np.zeros((n * d, n * d))
    for i, j in edges:
        g = (pos[i] - pos[j]) / np.linalg.norm(pos[i] - pos[j])
        e = np.zeros(n)
        e[i], e[j] = 1, -1
        ref += np.kron(np.outer(e, e), np.eye(d) - np.outer(g, g))
    assert np.allclose(B, ref, atol=1e-14)
    assert np.allclose(B, reference.bearing_laplacian(n, d, f.edges, f.bearings), atol=1e-14)
    # PSD, and the nominal configuration and translations lie in its kernel
    assert np.linalg.eigvalsh(B).min() > -1e-12
    assert np.abs(B @ pos.reshape(-1)).max() < 1e-12
    fl = [a * d + k for a in f.followers for k in range(d)]
    ll = [a * d + k for a in f.leaders for k in range(d)]
    assert np.array_equal(f.bearing_laplacian(part="ff"), B[np.ix_(fl, fl)])
    assert np.array_equal(f.bearing_laplacian(part="fl"), B[np.ix_(fl, ll)])
    sp = f.bearing_laplacian(sparse=True, part="fl").toarray()
    assert np.array_equal(sp, B[np.ix_(fl, ll)])
    L = f.laplacian()
    assert np.array_equal(L, reference.laplacian(n, f.edges))
    assert np.array_equal(f.laplacian(sparse=True).toarray(), L)
    assert f.lambda_min_bearing_ff() == pytest.approx(
        np.linalg.eigvalsh(B[np.ix_(fl, fl)]).min(), rel=1e-10
    )
    lff = L[np.ix_(f.followers, f.followers)]
    assert f.lambda_min_laplacian_ff() == pytest.approx(np.linalg.eigvalsh(lff).min(), rel=1e-10)


def test_target_meets_every_bearing_and_moves_rigidly():
    pos, edges, leaders = random_formation(7, n=10, d=3)
    f = br.Formation.from_positions(pos, edges, leaders)
    # leaders translated and scaled: bearings are invariant under both
    lp = 2.5 * pos[leaders] + np.array([1.0, -2.0, 0.5])
    t = f.target(lp)
    assert np.allclose(t, 2.5 * pos + np.array([1.0, -2.0, 0.5]), atol=1e-10)
    for k, (i, j) in enumerate(f.edges):
        g = (t[i] - t[j]) / np.linalg.norm(t[i] - t[j])
        assert np.allclose(g, f.bearings[k], atol=1e-10)


def test_explicit_bearings_equal_from_positions():
    pos, edges, leaders = random_formation(11)
    f1 = br.Formation.from_positions(pos, edges, leaders)
    f2 = br.Formation(edges, f1.bearings, leaders)
    assert np.array_equal(f1.bearing_laplacian(), f2.bearing_laplacian())
    assert f2.n == len(pos) and f2.followers == [a for a in range(len(pos)) if a not in leaders]


def test_seed_formation_as_printed():
    f = br.scenarios.seed_example().formation
    assert f.leaders == [0, 1] and f.followers == [2, 3, 4, 5]
    assert f.lambda_min_bearing_ff() == pytest.approx(0.09635039758, rel=1e-9)
    # the paper prints 0.1457; see docs/seed-errata.md


@pytest.mark.parametrize(
    ("edges", "bearings", "leaders", "match"),
    [
        ([(0, 1), (1, 1), (1, 2)], [[1, 0], [0, 1], [1, 0]], [0], "edges\\[1\\].*self-loop"),
        ([(0, 1)], [[1, 0]], [0], "n: .*n >= 3"),
        (
            [(0, 1), (1, 2), (2, 0), (1, 0)],
            [[1, 0], [0, 1], [1, 0], [1, 0]],
            [0],
            "bearings\\[3\\].*inconsistent",
        ),
        ([(0, 1), (1, 2), (2, 0), (1, 0)], [[1, 0], [0, 1], [1, 0], [-1, 0]], [0], "edges\\[3\\]"),
        ([(0, 1), (1, 2), (2, 0)], [[1, 0], [0, 1], [0, 0]], [0], "bearings\\[2\\]"),
        ([(0, 1), (1, 2), (2, 0)], [[1, 0], [0, 1], [0.5, 0.5]], [0], "bearings\\[2\\]"),
        ([(0, 1), (1, 2), (2, 0)], [[1, 0], [0, 1], [1, 0]], [], "leaders"),
        ([(0, 1), (1, 2), (2, 0)], [[1, 0], [0, 1], [1, 0]], [0, 1, 2], "leaders"),
        ([(0, 1), (1, 2), (2, 0)], [[1, 0], [0, 1], [1, 0]], [3], "leaders\\[0\\]"),
        ([(0, 1), (1, 2), (2, -1)], [[1, 0], [0, 1], [1, 0]], [0], "edges\\[2\\]"),
        ([(0, 1), (1, 2)], [[1, 0], [0, 1], [1, 0]], [0], "bearings"),
    ],
)
def test_bad_formations_are_refused(edges, bearings, leaders, match):
    with pytest.raises(br.InvalidInput, match=match):
        br.Formation(edges, bearings, leaders)


def test_singular_bff_names_the_free_follower():
    pos = np.array([[0, 0], [0, 1], [1, 0], [2, 0.0]])
    f = br.Formation.from_positions(pos, [(0, 1), (2, 0), (3, 2)], [0, 1])
    assert abs(f.lambda_min_bearing_ff()) < 1e-12
    with pytest.raises(br.AssumptionViolated, match="follower"):
        f.target(pos[[0, 1]])
