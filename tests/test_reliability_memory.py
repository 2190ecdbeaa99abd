"""No abort on allocation (issue 17, class 1): every request whose size the user controls is
refused with an exception (``MemoryError`` via ``bearingrs.errors.OutOfMemory``, or
``InvalidInput`` naming the field) instead of killing the interpreter with SIGABRT.

The requests run in child processes under ``ulimit -v``, where a failed Rust allocation
would abort (exit 134); each child prints one line per request and exits 0."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br
from bearingrs.errors import OutOfMemory

# 2 GB of address space: the interpreter, numpy and the extension take about 0.2 GB
LIMIT_KB = 2_000_000

CHILD = r"""
import json, sys
import numpy as np
import bearingrs as br

def attempt(case):
    kind, size = case
    if kind == "point_mass":
        br.models.PointMass(size, 1.0).inertia(np.zeros(size))
        return "ok"
    if kind == "formation_dim":
        g = np.zeros((3, size))
        g[0, 0], g[1, 1], g[2, 0] = 1.0, 1.0, -1.0
        fm = br.Formation([(0, 1), (1, 2), (2, 0)], g, leaders=[0])
        fm.bearing_laplacian()
        return "ok"
    if kind == "formation_edges":
        # a path of `size` edges: the input arrays fit, the core's copies may not
        edges = np.stack([np.arange(size), np.arange(1, size + 1)], axis=1)
        bearings = np.zeros((size, 2))
        bearings[:, 0] = 1.0
        fm = br.Formation(edges, bearings, leaders=[0])
        assert fm.n == size + 1
        return "ok"
    if kind in ("dense_bearing", "dense_graph", "sparse_bearing"):
        fm, _ = br.formations.lattice_2d(size, size)
        if kind == "dense_bearing":
            m = fm.bearing_laplacian()
            assert m.shape == (2 * size * size,) * 2
        elif kind == "dense_graph":
            m = fm.laplacian()
            assert m.shape == (size * size,) * 2
        else:
            fm.bearing_laplacian(sparse=True)
        return "ok"
    if kind == "samples":
        # within the 8 GiB default budget, beyond the 2 GB the child may have
        br.scenarios.seed_example().simulate(size * 1e-3, 1e-3, 1)
        return "ok"
    raise AssertionError(kind)

for case in json.loads(sys.argv[1]):
    try:
        outcome = [attempt(case), "", ""]
    except br.BearingError as exc:
        outcome = [type(exc).__name__, getattr(exc, "field", ""), str(exc)]
    except MemoryError as exc:
        outcome = ["MemoryError", "", str(exc)]
    print(json.dumps([case, outcome]), flush=True)
"""


def run_limited(cases: list[list]) -> list[tuple[list, list]]:
    """Runs ``cases`` in a child under ``ulimit -v``; asserts a clean exit."""
    script = f'ulimit -v {LIMIT_KB}; exec {sys.executable} -c "$0" "$1"'
    p = subprocess.run(
        ["bash", "-c", script, CHILD, json.dumps(cases)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    # 134 is SIGABRT (a failed infallible allocation), -9 / 137 the OOM killer
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    assert [r[0] for r in rows] == cases
    return rows


def test_the_issue_examples_raise_instead_of_aborting():
    rows = run_limited(
        [
            ["point_mass", 10**6],
            ["formation_dim", 100_000],
            # 2 x 10^4 rows: a 3.2 GB dense matrix
            ["dense_bearing", 100],
            # 3 x 10^6 samples of the seed example: about 2.6 GB, within the 8 GiB budget
            ["samples", 3_000_000],
            # 2.5 x 10^7 edges: 0.8 GB of input arrays, more than that again in copies
            ["formation_edges", 25_000_000],
        ]
    )
    (_, pm), (_, fd), (_, dense), (_, samples), (_, big) = rows
    # dimensions above the engine's limit (16) are refused where they are given
    assert pm[:2] == ["InvalidInput", "dim"] and "16" in pm[2]
    assert fd[:2] == ["InvalidInput", "dim"] and "16" in fd[2]
    # sizes the engine allows but the memory does not: MemoryError, naming the knob
    assert dense[:2] == ["OutOfMemory", "n"], dense
    assert samples[:2] == ["OutOfMemory", "sample_every"], samples
    # built if it fits, else refused (by numpy or by the core), the process alive
    assert big[0] in ("ok", "OutOfMemory", "MemoryError"), big


sizes = st.one_of(
    st.tuples(st.just("point_mass"), st.integers(17, 10**7)),
    st.tuples(st.just("formation_dim"), st.integers(17, 10**6)),
    st.tuples(st.sampled_from(["dense_bearing", "dense_graph"]), st.integers(40, 400)),
    st.tuples(st.just("sparse_bearing"), st.integers(100, 700)),
    st.tuples(st.just("formation_edges"), st.integers(10**6, 6 * 10**7)),
    st.tuples(st.just("samples"), st.integers(2_500_000, 40_000_000)),
)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(sizes, min_size=3, max_size=6))
def test_user_sized_requests_are_served_or_refused_never_aborted(cases):
    """Random sizes of every user-sized request: each is served (within the 2 GB) or refused
    with a BearingError or MemoryError, and the child lives on to try the next."""
    cases = [list(c) for c in cases]
    for case, (outcome, field, message) in run_limited(cases):
        kind, size = case
        if outcome == "ok":
            # only what fits can be served: dense blocks of 8 bytes an entry
            rows = {"dense_bearing": 2 * size * size, "dense_graph": size * size}.get(kind)
            if rows is not None:
                assert 8 * rows * rows < LIMIT_KB * 1024
            assert kind not in ("point_mass", "formation_dim", "samples"), case
            continue
        assert outcome in ("InvalidInput", "OutOfMemory", "MemoryError"), (case, message)
        if kind in ("point_mass", "formation_dim"):
            assert (outcome, field) == ("InvalidInput", "dim")
        if kind == "samples":
            # over the 8 GiB budget (InvalidInput) or over the 2 GB (OutOfMemory)
            assert field == "sample_every", message


def test_out_of_memory_is_a_memory_error_and_a_bearing_error():
    assert issubclass(OutOfMemory, MemoryError)
    assert issubclass(OutOfMemory, br.BearingError)


def test_samples_beyond_the_available_memory_are_refused_before_the_first_step():
    """A budget raised far above the machine: the samples are compared with what the
    process can get (MemAvailable, limits, cgroup) and refused, naming sample_every, with
    the request and what is available as attributes."""
    sc = br.scenarios.seed_example()
    with pytest.raises(OutOfMemory) as exc:
        # 1e11 steps of about 1 kB each: 100 TB
        sc.simulate(1e8, 1e-3, 1, max_output_bytes=2**62)
    err = exc.value
    assert err.field == "sample_every"
    assert err.available is not None and 0 < err.available < err.bytes
    with open("/proc/meminfo") as f:
        free_kb = int(f.read().split("MemAvailable:")[1].split()[0])
    # what the core reports is at most the free memory (the limits can only lower it); the
    # free memory moves a little between the two readings
    assert err.available <= free_kb * 1024 * 1.5
    # the request: 10^11 steps and the initial state, each sample as many bytes as a short
    # run's arrays take per sample
    short = sc.simulate(0.002, 1e-3, 1)
    arrays = [
        short.t,
        short.q,
        short.qdot,
        short.target,
        short.eta,
        short.eta_hat,
        short.s,
        short.tau,
        short.theta_hat.stacked,
        short.position_error,
        short.min_distance,
        short.V1,
        short.V2,
    ]
    per_sample = sum(a.nbytes for a in arrays) // len(short.t)
    assert err.bytes == (10**11 + 1) * per_sample


def test_dense_blocks_match_the_triplets_they_are_summed_from():
    """The dense Laplacians now come from a fallible row-major assembly: against the
    triplets, summed independently."""
    fm, _ = br.formations.lattice_2d(4, 3)
    dense = fm.bearing_laplacian()
    sparse = fm.bearing_laplacian(sparse=True).toarray()
    assert np.array_equal(dense, sparse)
    lap = fm.laplacian()
    assert np.array_equal(lap, fm.laplacian(sparse=True).toarray())
    assert np.allclose(lap.sum(axis=1), 0.0)
