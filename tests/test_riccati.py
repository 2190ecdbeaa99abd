"""The Riccati gain against SciPy's CARE solver and against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import bearingrs as br


def residual(P, S, F):
    return P @ S.T + S @ P - P @ F.T @ F @ P + np.eye(len(S))


def scipy_p(S, F):
    # P S^T + S P - P F^T F P + I = 0 is the CARE A^T X + X A - X B B^T X + Q = 0 with
    # A = S^T, B = F^T, Q = R = I.
    w, d = S.shape[0], F.shape[0]
    return scipy.linalg.solve_continuous_are(S.T, F.T, np.eye(w), np.eye(d))


def test_seed_pair_matches_scipy():
    sc = br.scenarios.seed_example()
    S, F = sc.leader.S, sc.leader.F
    P = sc.leader.riccati()
    assert np.allclose(P, scipy_p(S, F), rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(residual(P, S, F))) < 1e-12
    assert np.all(np.linalg.eigvalsh(P) > 0)
    assert np.max(np.linalg.eigvals(S.T - F.T @ F @ P).real) < 0


@pytest.mark.parametrize("seed", range(12))
def test_random_detectable_pairs_match_scipy(seed):
    rng = np.random.default_rng(seed)
    w = int(rng.integers(1, 7))
    d = int(rng.integers(1, 4))
    S = rng.normal(size=(w, w))
    F = rng.normal(size=(d, w))
    P = br.LeaderSystem(S, F, np.zeros(w)).riccati()
    ref = scipy_p(S, F)
    assert np.allclose(P, ref, rtol=1e-9, atol=1e-10 * np.abs(ref).max())


def test_closed_form_scalar_cases():
    for a, b in [(0.0, 1.0), (1.0, 2.0), (-3.0, 0.5), (2.0, 1e-2)]:
        p = br.LeaderSystem([[a]], [[b]], [0.0]).riccati()[0, 0]
        # 2 a p - b^2 p^2 + 1 = 0, positive root
        assert p == pytest.approx((a + np.hypot(a, b)) / b**2, rel=1e-12)


def test_carex_example_with_exact_solution():
    # CAREX (Benner, Laub, Mehrmann) example: A = [[0, 1], [0, 0]], B = [0, 1]^T, Q = I,
    # R = 1 has X = [[sqrt(3), 1], [1, sqrt(3)]]. Our filter form uses S = A^T, F = B^T.
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    P = br.LeaderSystem(A.T, B.T, np.zeros(2)).riccati()
    r3 = np.sqrt(3.0)
    assert np.allclose(P, [[r3, 1.0], [1.0, r3]], rtol=1e-13)


def test_undetectable_pair_is_refused_with_the_mode():
    S = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    F = np.array([[0.0, 0.0, 1.0]])
    ls = br.LeaderSystem(S, F, np.zeros(3))
    ok, mode = ls.detectability()
    assert not ok and abs(mode[0]) < 1e-12 and abs(abs(mode[1]) - 1.0) < 1e-9
    with pytest.raises(br.RiccatiError, match="not detectable"):
        ls.riccati()
    assert issubclass(br.RiccatiError, ValueError)
