"""Spectral estimates that converge on the generators' formations at every size tried, and
the certificate's lambda_min terms proven from below: each checked against SciPy's ARPACK
or NumPy's dense eigvalsh on the same matrices, built here from the reference Laplacians."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import bearingrs as br
from bearingrs import formations as fm
from bearingrs import reference


def follower_blocks(f: br.Formation) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``L_ff`` and ``B_ff`` assembled here from the edges and bearings (no core call)."""
    n, d = f.n, f.dim
    e = np.asarray(f.edges)
    g = np.asarray(f.bearings, dtype=float)
    i, j = e[:, 0], e[:, 1]
    ones = np.ones(len(e))
    adj = sp.coo_matrix((np.r_[ones, ones], (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    lap = sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj
    # B: block (i, j) = -P(g_ij), block (i, i) = sum_j P(g_ij)
    proj = np.eye(d)[None] - g[:, :, None] * g[:, None, :]
    rows, cols, vals = [], [], []
    for a in range(d):
        for b in range(d):
            p = proj[:, a, b]
            rows += [i * d + a, j * d + a, i * d + a, j * d + a]
            cols += [j * d + b, i * d + b, i * d + b, j * d + b]
            vals += [-p, -p, p, p]
    bl = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n * d, n * d)
    ).tocsr()
    fo = np.asarray(f.followers)
    idx = (fo[:, None] * d + np.arange(d)[None]).ravel()
    return lap[fo][:, fo].tocsc(), bl[idx][:, idx].tocsc()


def extremes(a: sp.csc_matrix) -> tuple[float, float]:
    """Least and largest eigenvalue: dense eigvalsh up to 2500 rows, ARPACK above."""
    if a.shape[0] <= 2500:
        ev = np.linalg.eigvalsh(a.toarray())
        return float(ev[0]), float(ev[-1])
    lo = sla.eigsh(a, k=1, sigma=0, which="LM", tol=1e-14)[0][0]
    hi = sla.eigsh(a, k=1, which="LA", tol=1e-14)[0][0]
    return float(lo), float(hi)


def test_the_reference_blocks_are_the_core_ones():
    # the independent assembly above agrees with the NumPy reference of the package
    f, _ = fm.lattice_2d(5, 4)
    lff, bff = follower_blocks(f)
    B = reference.bearing_laplacian(f.n, f.dim, f.edges, f.bearings)
    idx = np.concatenate([np.arange(a * 2, a * 2 + 2) for a in f.followers])
    np.testing.assert_allclose(bff.toarray(), B[np.ix_(idx, idx)], atol=1e-15)
    # L_ff: the followers' degrees on the diagonal, -1 per follower-follower edge
    deg = np.bincount(np.asarray(f.edges).ravel(), minlength=f.n)
    np.testing.assert_array_equal(lff.diagonal(), deg[f.followers])
    fol = set(f.followers)
    inner = sum(1 for i, j in f.edges if i in fol and j in fol)
    assert (lff.toarray() < 0).sum() == 2 * inner


FORMATIONS = [
    *[(f"lattice {s} x {s}", lambda s=s: fm.lattice_2d(s, s)[0]) for s in (10, 20, 30, 40, 50, 60)],
    ("lattice 45 x 25", lambda: fm.lattice_2d(45, 25)[0]),
    ("lattice 10 x 10 x 10", lambda: fm.lattice_3d(10, 10, 10)[0]),
    ("lattice 16 x 14 x 12", lambda: fm.lattice_3d(16, 14, 12)[0]),
    ("ring 2000", lambda: fm.ring(2000, chords=3)[0]),
    *[
        (f"random {n} in {d}-D", lambda n=n, d=d: fm.random_geometric(n, d, seed=3)[0])
        for n, d in ((900, 2), (2000, 2), (6000, 2), (1500, 3), (3000, 3))
    ],
]


@pytest.mark.parametrize("make", [m for _, m in FORMATIONS], ids=[n for n, _ in FORMATIONS])
def test_laplacian_extremes_converge_and_match_scipy(make):
    f = make()
    lff, _ = follower_blocks(f)
    lo = f.lambda_min_laplacian_ff()
    lo_core, hi = f._core.laplacian_ff_extremes()  # the binding of both ends
    assert lo_core == lo
    ref_lo, ref_hi = extremes(lff)
    assert lo == pytest.approx(ref_lo, rel=1e-8)
    assert hi == pytest.approx(ref_hi, rel=1e-9)
    # Gershgorin on L_ff itself
    assert hi <= abs(lff).sum(axis=1).max()


@pytest.mark.parametrize("side", [100, 200])
def test_lambda_min_alone_on_large_lattices_matches_arpack(side):
    # the binding that solves for lambda_min(L_ff) only (lambda_max of a large lattice is
    # the expensive end): against ARPACK's shift-invert on the matrix built here
    f, _ = fm.lattice_2d(side, side)
    lff, _ = follower_blocks(f)
    ref = sla.eigsh(lff, k=1, sigma=0, which="LM", tol=1e-14)[0][0]
    assert f._core.lambda_min_laplacian_ff() == pytest.approx(ref, rel=1e-8)


def test_lattice_scenario_of_900_agents_sets_the_gain_from_lambda_min():
    sc = fm.lattice_scenario(30)
    lff, _ = follower_blocks(sc.formation)
    lo, _ = extremes(lff)
    assert sc.controller.observer_gain == pytest.approx(fm.GAIN_MARGIN / (2 * lo), rel=1e-8)


CERTIFIED = [
    ("seed example", br.scenarios.seed_example),
    ("lattice 12 x 12 (dense path)", lambda: fm.lattice_scenario(12)),
    ("lattice 20 x 20 (sparse factor)", lambda: fm.lattice_scenario(20)),
    ("lattice 30 x 30 (sparse factor)", lambda: fm.lattice_scenario(30)),
    ("lattice 6 x 5 x 4", lambda: fm.lattice_scenario(6, 5, 4)),
]


@pytest.mark.parametrize("make", [m for _, m in CERTIFIED], ids=[n for n, _ in CERTIFIED])
def test_certificate_bounds_lie_under_the_true_values_and_close_to_them(make):
    sc = make()
    lff, bff = follower_blocks(sc.formation)
    cert = sc.certificate(0.1)
    for name, a in (("bff", bff), ("lff", lff)):
        true = np.linalg.eigvalsh(a.toarray())[0]
        bound = getattr(cert, f"lambda_min_{name}_bound")
        estimate = getattr(cert, f"lambda_min_{name}_estimate")
        slack = 1e-13 * (1 + true)
        assert bound <= true + slack <= estimate + 2 * slack, (name, bound, true, estimate)
        assert true - bound <= 1e-6 * true, (name, bound, true)
        # the formulas use the bound: the envelope is recomputed from it
        assert getattr(cert, f"lambda_min_{name}") == bound
    assert cert.envelope == pytest.approx(cert.q_tilde0 + cert.D_bar / cert.lambda_min_bff_bound)
    d = cert.to_dict()
    text = str(cert)
    for key in ("lambda_min_bff_estimate", "lambda_min_bff_bound", "lambda_min_lff_bound"):
        assert key in d
    assert "proven" in text and "estimate" in text


@pytest.mark.parametrize("make", [br.scenarios.seed_example, lambda: fm.lattice_scenario(12)])
def test_the_check_reports_the_proven_bounds(make):
    sc = make()
    lff, bff = follower_blocks(sc.formation)
    report = sc.check(samples=20)
    (a1,) = report["Assumption 1"]
    (lemma2,) = report["Lemma 2"]
    (gain,) = report["Lemma 3, Theorem 1"]
    for item, a in ((a1, bff), (lemma2, lff)):
        true = np.linalg.eigvalsh(a.toarray())[0]
        assert true * (1 - 1e-6) <= item.value <= true and "proven" in item.detail
    assert gain.value == pytest.approx(2 * lemma2.value * sc.controller.observer_gain, rel=1e-15)
