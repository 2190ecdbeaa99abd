"""Each erratum of docs/seed-errata.md that is not shown elsewhere, shown here."""

from __future__ import annotations

import numpy as np


def test_printed_laplacian_signs_are_negative(seed):
    f = seed.formation
    # The paper's printed definitions are the negatives of ours: L_ij = +1, L_ii = -deg,
    # B_ij = +P, B_ii = -sum P. Under them lambda_min(B_ff) > 0 (the example's claim) fails.
    printed_bff = -f.bearing_laplacian(part="ff")
    printed_lff = -f.laplacian(part="ff")
    assert np.linalg.eigvalsh(printed_bff).max() < 0
    assert np.linalg.eigvalsh(printed_lff).max() < 0
    assert f.lambda_min_bearing_ff() > 0 and f.lambda_min_laplacian_ff() > 0


def test_printed_zeta_sign_would_be_unstable(seed):
    # With zeta_i = F eta_hat_i + sum P q_ij the follower error obeys
    # d/dt q~_f = +B_ff q~_f + ..., and B_ff is positive definite: every mode grows.
    bff = seed.formation.bearing_laplacian(part="ff")
    assert np.linalg.eigvals(bff).real.min() > 0


def test_seed_bearings_force_agents_1_and_5_together(seed):
    report = seed.check(samples=200)
    (real,) = report["Realisability"]
    assert not real.passed
    assert "[0, 4]" in real.detail
    # with the leaders placed as the bearings require, the target collides
    t = seed.formation.target(seed.initial.leader_positions)
    assert np.linalg.norm(t[0] - t[4]) < 1e-9
    # any other placement meets no configuration: the target misses some bearing
    t2 = seed.formation.target([[0.0, 0.0], [30.0, -100.0]])
    angles = []
    for k, (i, j) in enumerate(seed.formation.edges):
        v = t2[i] - t2[j]
        angles.append(np.arccos(np.clip(v @ seed.formation.bearings[k] / np.linalg.norm(v), -1, 1)))
    assert max(angles) > 1e-3
