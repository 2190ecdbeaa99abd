"""Lattices with a leader per block (``leader_spacing``): where the leaders are, Assumption 1,
and the spectra of ``B_ff`` and ``L_ff`` against NumPy and SciPy built from the positions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import bearingrs as br
from bearingrs import formations as fm


def bearing_ff(positions: np.ndarray, edges: np.ndarray, followers: list[int]) -> sp.csr_matrix:
    """``B_ff`` from the nominal positions: ``sum_edges`` of ``P(g) = I - g g^T`` blocks."""
    n, d = positions.shape
    rows, cols, vals = [], [], []
    for i, j in edges:
        g = positions[j] - positions[i]
        g = g / np.linalg.norm(g)
        p = np.eye(d) - np.outer(g, g)
        for a, b, s in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
            for r in range(d):
                for c in range(d):
                    rows.append(a * d + r)
                    cols.append(b * d + c)
                    vals.append(s * p[r, c])
    B = sp.csr_matrix((vals, (rows, cols)), shape=(n * d, n * d))
    idx = np.concatenate([np.arange(a * d, (a + 1) * d) for a in followers])
    return B[idx][:, idx]


def laplacian_ff(n: int, edges: np.ndarray, followers: list[int]) -> sp.csr_matrix:
    i, j = edges[:, 0], edges[:, 1]
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A = A + A.T
    L = sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A
    return L.tocsr()[followers][:, followers]


def lambda_min(m: sp.csr_matrix) -> float:
    if m.shape[0] <= 1000:
        return float(np.linalg.eigvalsh(m.toarray())[0])
    return float(spla.eigsh(m.tocsc(), k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0])


def coordinates(positions: np.ndarray, spacing: float) -> np.ndarray:
    return np.rint(positions / spacing).astype(int)


@pytest.mark.parametrize(
    ("sides", "k"),
    [((16, 16), 8), ((17, 9), 8), ((20, 13), 3), ((5, 4), 2), ((9, 8, 5), 4), ((7, 7, 7), 3)],
)
def test_one_leader_at_the_centre_of_each_block(sides, k):
    spacing = 2.5
    if len(sides) == 2:
        f, pos = fm.lattice_2d(*sides, spacing=spacing, leader_spacing=k)
    else:
        f, pos = fm.lattice_3d(*sides, spacing=spacing, leader_spacing=k)
    assert len(f.leaders) == math.prod(math.ceil(m / k) for m in sides)
    blocks = set()
    for c in coordinates(pos[f.leaders], spacing):
        block = tuple(int(x) // k for x in c)
        assert block not in blocks, f"two leaders in block {block}"
        blocks.add(block)
        for x, b, m in zip(c, block, sides):
            start, end = b * k, min((b + 1) * k, m)
            # the middle of agents start .. end - 1, rounded down
            assert 2 * x - (start + end - 1) in (0, -1)


def test_one_block_adds_the_far_corner():
    f, pos = fm.lattice_2d(5, 4, leader_spacing=8)
    assert [tuple(c) for c in coordinates(pos[f.leaders], 1.0)] == [(2, 1), (4, 3)]


def test_the_default_is_two_corners():
    for f in (fm.lattice_2d(5, 4)[0], fm.lattice_2d(5, 4, leader_spacing=None)[0]):
        assert f.leaders == [0, 19]
    assert fm.lattice_3d(3, 3, 2)[0].leaders == [0, 17]


@pytest.mark.parametrize("bad", [0, 1, -3, 2.5, True, "8"])
def test_leader_spacing_is_validated(bad):
    with pytest.raises(br.errors.InvalidInput, match="leader_spacing"):
        fm.lattice_2d(8, 8, leader_spacing=bad)
    with pytest.raises(br.errors.InvalidInput, match="leader_spacing"):
        fm.lattice_3d(4, 4, 4, leader_spacing=bad)
    with pytest.raises(br.errors.InvalidInput, match="leader_spacing"):
        fm.lattice_scenario(8, leader_spacing=bad)


@pytest.mark.parametrize(
    "scenario",
    [
        lambda: fm.lattice_scenario(20, 13, leader_spacing=4, model="consistent_planar"),
        lambda: fm.lattice_scenario(6, 5, 4, leader_spacing=3),
    ],
)
def test_assumption_1_holds(scenario):
    report = scenario().check(samples=20)
    (item,) = report["Assumption 1"]
    assert item.passed, str(report)


def test_lambda_min_bff_matches_numpy_and_does_not_fall_with_the_lattice():
    values = []
    for side in (16, 32, 48):
        f, pos = fm.lattice_2d(side, side, leader_spacing=8)
        reference = lambda_min(bearing_ff(pos, f.edges, f.followers))
        assert f.lambda_min_bearing_ff() == pytest.approx(reference, rel=1e-8)
        values.append(reference)
    assert values[0] <= values[1] * (1 + 1e-9) <= values[2] * (1 + 1e-9), values
    corners, pos = fm.lattice_2d(48, 48)
    assert values[2] > 100 * lambda_min(bearing_ff(pos, corners.edges, corners.followers))


@pytest.mark.parametrize(("side", "k"), [(12, 4), (17, 8), (40, 8), (33, 16)])
def test_cell_bound_is_below_lambda_min_lff(side, k):
    f, _ = fm.lattice_2d(side, side - 3, leader_spacing=k)
    exact = lambda_min(laplacian_ff(f.n, f.edges, f.followers))
    bound = f.laplacian_ff_cell_bound()
    assert bound is not None and 0 < bound <= exact


def test_cell_bound_declines_sparse_leaders():
    # two corner leaders of a 40 x 40 lattice: cells of about 800 followers are allowed, and
    # of 1250 (50 x 50) not
    assert fm.lattice_2d(40, 40)[0].laplacian_ff_cell_bound() is not None
    assert fm.lattice_2d(50, 50)[0].laplacian_ff_cell_bound() is None


def test_check_passes_with_a_modest_gain_on_64_by_64():
    sc = fm.lattice_scenario(64, leader_spacing=8, model="consistent_planar")
    f = sc.formation
    assert f.n_followers > fm.EXACT_GAIN_LIMIT  # the gain comes from the cell bound
    mu = sc.controller.observer_gain
    assert mu <= 50
    exact = lambda_min(laplacian_ff(f.n, f.edges, f.followers))
    assert 2 * exact * mu > 1
    report = sc.check(samples=20)
    assert report.passed, str(report)


def test_corner_lattices_above_the_limit_keep_the_fixed_gain():
    sc = fm.lattice_scenario(40)
    assert sc.controller.observer_gain == fm.LARGE_OBSERVER_GAIN
