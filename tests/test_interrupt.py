"""Ctrl-C stops a long run promptly and keeps what was computed."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

# A shell that starts the test suite as a background job leaves SIGINT ignored in every
# child, and Python then installs no handler of its own: the child restores Python's.
SCRIPT = r"""
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import bearingrs as br
sc = eval(sys.argv[1])
calls = []
progress = (lambda step, total: calls.append(step)) if sys.argv[2] == "callback" else False
print("ready", flush=True)
start = time.monotonic()
try:
    sc.simulate(1e5, 1e-4, 10**7, progress=progress)
except br.SimulationInterrupted as exc:
    assert exc.__cause__ is None and (progress is False or calls)
    print("interrupted", exc.time, len(exc.result), round(time.monotonic() - start, 3), flush=True)
    sys.exit(0)
sys.exit(1)
"""


@pytest.mark.parametrize("progress", ["none", "callback"])
@pytest.mark.parametrize(
    "scenario",
    [
        "br.scenarios.seed_example()",
        # 1 054 followers: on a machine with two or more threads the time loop runs on the
        # pool and this thread only watches it
        "br.scenarios.planar_lattice(33, 32)",
    ],
)
def test_sigint_interrupts_a_long_run(scenario, progress):
    # with a progress callback too: Ctrl-C is SimulationInterrupted with the samples, while an
    # exception of the callback's own propagates as itself (tests/test_error_causes.py)
    p = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, scenario, progress], stdout=subprocess.PIPE, text=True
    )
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
    finally:
        # a run that ignored the signal would go on for hours
        if p.poll() is None:
            p.kill()
        p.communicate()
    latency = time.monotonic() - sent
    assert p.returncode == 0, out
    words = out.split()
    assert words[0] == "interrupted"
    assert float(words[1]) > 0 and int(words[2]) >= 1
    assert latency < 5.0
    assert issubclass(__import__("bearingrs").SimulationInterrupted, KeyboardInterrupt)
