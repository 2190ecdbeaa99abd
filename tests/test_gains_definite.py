"""One definition of "positive definite enough" for the gains: the check is the Cholesky
factorisation (every pivot above 10 n eps max |K_ii|), and the factor it accepts is the one
V1 uses, so a gain that passes can never fail later (issue 17, class 3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br

SEED = br.scenarios.seed_example()
EPS = np.finfo(float).eps


def with_gains(k_s, k_theta):
    controller = br.Controller(SEED.controller.observer_gain, k_s=k_s, k_theta=k_theta)
    return br.Scenario(
        formation=SEED.formation,
        leader=SEED.leader,
        models=SEED.models,
        controller=controller,
        initial=SEED.initial,
    )


def pivots(k: np.ndarray) -> np.ndarray:
    """Cholesky pivots in exact rational arithmetic (independent of any float kernel)."""
    from fractions import Fraction

    n = len(k)
    a = [[Fraction(float(x)) for x in row] for row in k]
    out = []
    for j in range(n):
        p = a[j][j]
        out.append(p)
        if p <= 0:
            break
        for i in range(j + 1, n):
            f = a[i][j] / p
            for c in range(j + 1, n):
                a[i][c] -= f * a[j][c]
    return np.array([float(p) for p in out])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    rank=st.integers(1, 7),
    jitter=st.sampled_from([0.0, 1e-17, 1e-15, 1e-13, 1e-11, 1e-8]),
    scale=st.sampled_from([1e-6, 1.0, 1e6]),
    which=st.sampled_from(["k_s", "k_theta"]),
)
def test_nearly_singular_gains_are_refused_cleanly_or_run(seed, rank, jitter, scale, which):
    """A A^T + jitter I with A of low rank: a clean InvalidInput naming the gain, or a run
    with finite V1. Never InternalError (the check and its consumer disagreeing)."""
    rng = np.random.default_rng(seed)
    n = 2 if which == "k_s" else 8
    a = rng.normal(size=(n, min(rank, n))) * np.sqrt(scale)
    k = a @ a.T + jitter * scale * np.eye(n)
    k = 0.5 * (k + k.T)
    gains = {"k_s": 3.0, "k_theta": 1.0, which: k}
    try:
        sc = with_gains(gains["k_s"], gains["k_theta"])
    except br.InvalidInput as exc:
        assert exc.field.startswith(which), exc
        assert "positive definite" in str(exc) or "symmetric" in str(exc)
        return
    # accepted: the consumers (V1's inverse of k_theta, the law) use the accepted factor;
    # a large k_s is stiff for this step, and diverging is an answer too, not a bug
    try:
        result = sc.simulate(0.005, 1e-3)
    except br.SimulationDiverged:
        return
    assert np.all(np.isfinite(result.V1))


def test_the_seed_model_gain_of_the_issue_never_reaches_internal_error():
    """The issue's draw: A A^T + 1e-15 I with A 8 x 4 (rank 4) for k_theta, about 4 % of
    which used to pass the eigenvalue check and then panic in V1's Cholesky."""
    refused = accepted = 0
    for seed in range(200):
        a = np.random.default_rng(seed).normal(size=(8, 4))
        k = a @ a.T + 1e-15 * np.eye(8)
        try:
            sc = with_gains(3.0, 0.5 * (k + k.T))
        except br.InvalidInput as exc:
            assert exc.field.startswith("k_theta")
            refused += 1
            continue
        sc.simulate(0.002, 1e-3)
        accepted += 1
    # rank 4 of 8 with 1e-15 I is singular to working precision: pivots ~1e-15 sit far
    # below 10 * 8 * eps * max K_ii (~1e-13), so every draw is refused
    assert (refused, accepted) == (200, 0)


@pytest.mark.parametrize("n", [2, 8])
@pytest.mark.parametrize("tiny", [1e-3, 1e-9, 1e-12, 1e-14, 1e-16, 0.0, -1e-9])
def test_the_threshold_is_the_relative_pivot_law(n, tiny):
    """diag(1, ..., 1, tiny) rotated by a fixed orthogonal Q: accepted exactly when every
    Cholesky pivot (computed exactly here) exceeds 10 n eps max K_ii, give or take the
    rounding of the float pivots near the threshold."""
    q, _ = np.linalg.qr(np.random.default_rng(n).normal(size=(n, n)))
    k = q @ np.diag([1.0] * (n - 1) + [tiny]) @ q.T
    k = 0.5 * (k + k.T)
    threshold = 10 * n * EPS * np.max(np.abs(np.diag(k)))
    p = pivots(k)
    exact_ok = len(p) == n and p.min() > threshold
    margin = abs(p.min() - threshold) > 100 * n * EPS * np.max(np.diag(k))
    name = "k_s" if n == 2 else "k_theta"
    try:
        with_gains(**{"k_s": 3.0, "k_theta": 1.0, name: k})
        got_ok = True
    except br.InvalidInput as exc:
        assert exc.field.startswith(name)
        assert "pivot" in str(exc) and "least eigenvalue" in str(exc)
        got_ok = False
    if margin:
        assert got_ok == exact_ok, (p, threshold)


def test_well_conditioned_gains_pass_and_indefinite_ones_name_the_least_eigenvalue():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(8, 8))
    with_gains(np.array([[2.0, 0.5], [0.5, 1.0]]), a @ a.T + np.eye(8))
    with pytest.raises(br.InvalidInput, match=r"least eigenvalue -1\.0") as exc:
        with_gains(np.array([[1.0, 2.0], [2.0, 1.0]]), 1.0)
    assert exc.value.field.startswith("k_s")
