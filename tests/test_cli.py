"""The command line, run as a user would: in a subprocess."""

from __future__ import annotations

import re
import subprocess
import sys


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "bearingrs.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_demo_reports_the_seed_example():
    p = run("demo", "--t-final", "5", "--quiet")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    lam = float(re.search(r"lambda_min\(B_ff\) = ([0-9.]+)", out).group(1))
    assert abs(lam - 0.0964) < 1e-4
    assert "Riccati residual" in out and "position error" in out


def test_help_is_useful():
    p = run("demo", "--help")
    assert p.returncode == 0 and "--t-final" in p.stdout and "seed" in p.stdout
    p = run()
    assert p.returncode != 0 and "demo" in p.stderr
