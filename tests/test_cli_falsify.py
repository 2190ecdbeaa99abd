"""``bearingrs falsify`` and ``bearingrs design`` as a user runs them (subprocesses), and in
process where a failure has to be provoked: what they write, what they print against an
independent computation, and their exit statuses."""

from __future__ import annotations

import itertools
import json
import pathlib

import numpy as np
import pytest

import bearingrs as br
from bearingrs import _falsify_eval, cli

from conftest import one_line
from conftest import run_cli as run

ROOT = pathlib.Path(__file__).resolve().parent.parent
CERTIFIED_TOML = ROOT / "scenarios" / "seed_example_certified.toml"
SWEEP_TOML = ROOT / "scenarios" / "conservativeness.toml"
pytest.importorskip("cma", reason="pip install 'bearingrs[falsify]'")


def test_falsify_writes_the_worst_scenario_which_reruns_to_its_value(tmp_path):
    p = run(
        "falsify",
        CERTIFIED_TOML,
        "--out",
        tmp_path,
        "--budget",
        24,
        "--t-final",
        4,
        "--eta-radius",
        0.5,
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["evaluations"] == 24 and summary["eta_radius"] == 0.5
    worst = br.Scenario.load(tmp_path / "worst.toml")
    assert worst.settings.t_final == 4.0
    assert worst.simulate(progress=False).min_distance.min() == summary["value"]
    assert np.linalg.norm(worst.initial.eta_tilde) <= 0.5 + 1e-12
    # the default box is the file's own offsets: every searched offset within them
    sc = br.Scenario.load(CERTIFIED_TOML)
    target = sc.formation.target(sc.initial.leader_positions)[sc.formation.followers]
    radius = np.abs(sc.initial.follower_positions - target).max()
    assert summary["radius"] == pytest.approx(radius)
    assert np.abs(worst.initial.follower_positions - target).max() <= radius + 1e-9
    history = (tmp_path / "history.csv").read_text().splitlines()
    assert len(history) == 1 + 24
    assert summary["value"] >= summary["least_certified_bound"]


def test_falsify_refuses_bad_input_in_one_line(tmp_path):
    p = run("falsify", CERTIFIED_TOML, "--out", tmp_path, "--budget", 0)
    assert p.returncode == cli.EXIT_USAGE and "--budget" in one_line(p.stderr)
    p = run("falsify", SWEEP_TOML, "--out", tmp_path)
    assert p.returncode == cli.EXIT_USAGE and "sweep file" in one_line(p.stderr)


def test_falsify_fails_with_the_counterexample_when_a_certificate_breaks(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(_falsify_eval, "certified_bound", lambda sc: 1e3)
    code = cli.main(
        ["falsify", str(CERTIFIED_TOML), "--out", str(tmp_path), "--budget", "8", "--t-final", "1"]
    )
    assert code == cli.EXIT_FAILED
    line = one_line(capsys.readouterr().err)
    assert "CertificateViolated" in line and str(tmp_path / "counterexample.toml") in line
    assert br.Scenario.load(tmp_path / "counterexample.toml").settings.t_final == 1.0


def bearing_laplacian(positions, edges):
    n, d = positions.shape
    B = np.zeros((n * d, n * d))
    for i, j in edges:
        g = (positions[j] - positions[i]) / np.linalg.norm(positions[j] - positions[i])
        P = np.eye(d) - np.outer(g, g)
        for a, b, sign in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            B[a * d : (a + 1) * d, b * d : (b + 1) * d] += sign * P
    return B


def test_design_leaders_prints_the_exhaustive_optimum():
    p = run("design", "leaders", CERTIFIED_TOML)
    assert p.returncode == 0, p.stderr
    sc = br.Scenario.load(CERTIFIED_TOML)
    positions = sc.formation.target(sc.initial.leader_positions)
    B = bearing_laplacian(positions, sc.formation.edges)
    n, d = positions.shape

    def value(leaders):
        rows = [a * d + c for a in range(n) if a not in leaders for c in range(d)]
        return np.linalg.eigvalsh(B[np.ix_(rows, rows)])[0]

    best = max(itertools.combinations(range(n), 2), key=value)
    out = p.stdout
    assert f"leaders          {list(best)}" in out
    printed = float(out.split("lambda_min(B_ff)")[1].split()[0])
    assert printed == pytest.approx(value(best), rel=1e-5)


def test_design_gains_prints_the_least_gain_of_the_condition():
    p = run("design", "gains", CERTIFIED_TOML, "--margin", "0.5")
    assert p.returncode == 0, p.stderr
    sc = br.Scenario.load(CERTIFIED_TOML)
    L = sc.formation.laplacian(part="ff")
    lam = np.linalg.eigvalsh(L)[0]
    printed = float(p.stdout.split("least observer gain")[1].split()[0])
    assert 2 * lam * printed == pytest.approx(1.5, rel=1e-5)
    p = run("design", "gains", CERTIFIED_TOML, "--margin", "0")
    assert p.returncode == cli.EXIT_USAGE and "--margin" in one_line(p.stderr)
