"""No hang (issue 17, class 2): the leader state is accurate at any time it accepts (and
prompt), and check() with a huge number of samples honours Ctrl-C."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import mpmath
import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br

EPS = np.finfo(float).eps


def orthogonal(n: int, seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return q


def rotations(freqs: list[float], fixed: int) -> np.ndarray:
    """Block diagonal: a 2 x 2 rotation generator per frequency, then ``fixed`` zeros."""
    w = 2 * len(freqs) + fixed
    r = np.zeros((w, w))
    for k, f in enumerate(freqs):
        r[2 * k, 2 * k + 1], r[2 * k + 1, 2 * k] = f, -f
    return r


def closed_form(q: np.ndarray, freqs: list[float], fixed: int, t: float, eta0) -> np.ndarray:
    """``Q exp(R t) Q^T eta0`` with each rotation's angle ``f t`` reduced exactly (mpmath,
    80 digits), independent of the core."""
    mpmath.mp.dps = 80
    w = 2 * len(freqs) + fixed
    e = np.eye(w)
    for k, f in enumerate(freqs):
        angle = mpmath.mpf(f) * mpmath.mpf(t)
        c, s = float(mpmath.cos(angle)), float(mpmath.sin(angle))
        e[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[c, s], [-s, c]]
    return q @ e @ q.T @ eta0


def leader(s: np.ndarray, eta0: np.ndarray) -> br.LeaderSystem:
    return br.LeaderSystem(s, np.eye(2, len(s)), eta0)


def test_the_seed_rotation_keeps_its_norm_at_huge_times_and_returns_promptly():
    ls = br.scenarios.seed_example().leader
    eta0 = ls.state(0.0)
    for t in [1e20, 1e40, 1e300, -1e100]:
        start = time.monotonic()
        eta = ls.state(t)
        assert time.monotonic() - start < 1.0
        rel = abs(np.linalg.norm(eta) - np.linalg.norm(eta0)) / np.linalg.norm(eta0)
        assert rel < 1e-12, (t, rel)
        # the constant mode (eigenvalue 0) stays exactly where it was
        assert eta[0] == pytest.approx(eta0[0], rel=1e-14)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    freqs=st.lists(st.floats(1e-3, 1e3), min_size=1, max_size=4),
    fixed=st.integers(0, 2),
    log_t=st.floats(-3, 300),
    negative=st.booleans(),
)
def test_mixed_rotations_are_rotations_at_every_time(seed, freqs, fixed, log_t, negative):
    """S = Q R Q^T (rotations in a random orthonormal frame): |eta(t)| = |eta0| to 1e-12
    at every t, and the state equals the closed form wherever the phase is resolvable
    (the error allowed grows as eps |S| |t|, the conditioning of exp(S t))."""
    w = 2 * len(freqs) + fixed
    q = orthogonal(w, seed)
    s = q @ rotations(freqs, fixed) @ q.T
    # exactly skew in floating point (fl(a - b) = -fl(b - a)), so exp(S t) is exactly
    # orthogonal for the matrix the core is given
    s = 0.5 * (s - s.T)
    eta0 = np.random.default_rng(seed + 1).normal(size=w)
    t = (-1.0 if negative else 1.0) * 10.0**log_t
    start = time.monotonic()
    eta = leader(s, eta0).state(t)
    assert time.monotonic() - start < 1.0
    rel = abs(np.linalg.norm(eta) - np.linalg.norm(eta0)) / np.linalg.norm(eta0)
    assert rel < 1e-12, rel
    reach = np.linalg.norm(s, 2) * abs(t)
    if reach < 1e8:
        expect = closed_form(q, freqs, fixed, t, eta0)
        tol = 1e3 * w * EPS * (1.0 + reach) * np.linalg.norm(eta0)
        assert np.linalg.norm(eta - expect) <= tol


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), w=st.integers(1, 6), t=st.floats(-3.0, 3.0))
def test_general_leader_systems_match_scipy_expm_at_moderate_times(seed, w, t):
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(w, w))
    eta0 = rng.normal(size=w)
    expect = scipy.linalg.expm(s * t) @ eta0
    try:
        eta = leader(s, eta0).state(t)
    except br.InvalidInput as exc:
        # only a non-normal S with clustered eigenvalues has a range, far beyond |t| <= 3
        pytest.fail(f"refused at t = {t}: {exc}")
    scale = np.linalg.norm(scipy.linalg.expm(s * abs(t)), 2) * np.linalg.norm(eta0)
    assert np.linalg.norm(eta - expect) <= 1e-9 * max(scale, 1.0)


def test_a_jordan_block_is_exact_in_range_and_t_is_refused_beyond_it():
    # eta = (eta1 + t eta2, eta2): a constant-acceleration leader
    ls = leader(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([1.0, 2.0]))
    for t in [0.5, 10.0, 1e5]:
        assert np.allclose(ls.state(t), [1.0 + 2.0 * t, 2.0], rtol=1e-12)
    with pytest.raises(br.InvalidInput) as exc:
        ls.state(1e40)
    assert exc.value.field == "t"


def test_a_state_that_overflows_is_refused_naming_t():
    ls = leader(np.array([[1.0, 0.0], [0.0, -1.0]]), np.array([1.0, 1.0]))
    assert ls.state(3.0)[0] == pytest.approx(np.exp(3.0), rel=1e-13)
    with pytest.raises(br.InvalidInput) as exc:
        ls.state(1e3)
    assert exc.value.field == "t"
    # velocity goes through the same state
    with pytest.raises(br.InvalidInput):
        ls.velocity(1e3)


# A suite started as a background job inherits SIGINT ignored: the child restores Python's.
CHECK_SCRIPT = r"""
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import bearingrs as br
sc = br.scenarios.seed_example()
print("ready", flush=True)
try:
    sc.check(samples=10**8)
except KeyboardInterrupt as exc:
    print("interrupted", type(exc).__name__, flush=True)
    sys.exit(0)
sys.exit(1)
"""


def test_sigint_stops_check_with_many_samples_promptly():
    p = subprocess.Popen([sys.executable, "-c", CHECK_SCRIPT], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.5)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
    finally:
        # a check that ignored the signal would draw for minutes
        if p.poll() is None:
            p.kill()
        p.communicate()
    latency = time.monotonic() - sent
    assert p.returncode == 0, out
    assert out.split()[0] == "interrupted"
    assert latency < 3.0, latency
