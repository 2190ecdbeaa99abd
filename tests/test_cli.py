"""The command line, run as a user would: each subcommand in a subprocess."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np

import bearingrs as br

ROOT = pathlib.Path(__file__).resolve().parent.parent
SEED_TOML = ROOT / "scenarios" / "seed_example.toml"
CORRECTED_TOML = ROOT / "scenarios" / "seed_example_corrected.toml"


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "bearingrs.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


def test_demo_writes_every_output(tmp_path):
    p = run("demo", "--t-final", "4", "--no-gif", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "bearingrs-demo"
    for name in (
        "result.npz",
        "summary.json",
        "check.txt",
        "certificate.txt",
        "graph.png",
        "formation_profile.png",
        "observer_states.png",
        "position_errors.png",
        "min_distance.png",
        "lyapunov.png",
    ):
        assert (out / name).stat().st_size > 0, name
        assert (out / "corrected" / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    bff = br.scenarios.seed_example().formation.bearing_laplacian(part="ff")
    assert abs(summary["lambda_min_bff"] - np.linalg.eigvalsh(bff)[0]) < 1e-12
    assert "FAIL" in (out / "check.txt").read_text()
    assert "lambda_min(B_ff)" in p.stdout and "corrected" in p.stdout


def test_run_gives_the_numbers_of_the_demo(tmp_path):
    a = run("run", SEED_TOML, "--out", tmp_path / "a", "--t-final", "2", "--no-figures")
    b = run("demo", "--out", tmp_path / "b", "--t-final", "2", "--no-figures", "--printed-only")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ra = br.Result.load(tmp_path / "a" / "result.npz")
    rb = br.Result.load(tmp_path / "b" / "result.npz")
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.V1, rb.V1)


def test_check_exit_status_follows_the_assumptions():
    printed = run("check", SEED_TOML, "--samples", "100")
    assert printed.returncode == 1
    assert "Realisability" in printed.stdout and "Proposition 1" in printed.stdout
    fixed = run("check", CORRECTED_TOML, "--samples", "100")
    # the printed model still breaks Property 2.3 in the corrected variant
    assert fixed.returncode == 1 and "Property 2.3" in fixed.stdout


def test_check_passes_on_a_consistent_scenario(tmp_path):
    path = br.scenarios.lattice_3d().save(tmp_path / "lattice.toml")
    p = run("check", path, "--samples", "100", "--safety-distance", "0.1")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "every assumption holds" in p.stdout


def test_plot_redraws_a_saved_result(tmp_path):
    res = br.scenarios.lattice_3d().simulate(1.0, 0.01, 10, progress=False)
    res.save(tmp_path / "r.npz")
    p = run(
        "plot",
        tmp_path / "r.npz",
        "--out",
        tmp_path / "figs",
        "--no-gif",
        "--safety-distance",
        "0.1",
    )
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "figs" / "min_distance.png").stat().st_size > 0


def test_bad_files_give_a_clear_error_and_status_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SEED_TOML.read_text().replace("observer_gain = 1.0", "observer_gain = 0.0"))
    p = run("check", bad)
    assert p.returncode == 2 and "observer_gain" in p.stderr and "Traceback" not in p.stderr


def test_help_is_useful():
    for cmd in ("demo", "run", "check", "plot"):
        p = run(cmd, "--help")
        assert p.returncode == 0 and "usage" in p.stdout and len(p.stdout) > 300, cmd
    p = run()
    assert p.returncode != 0 and "demo" in p.stderr
