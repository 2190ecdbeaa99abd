"""The command line, run as a user would (each subcommand in a subprocess) and, where a
failure has to be provoked, in-process through ``main([...])``: every exit status of the
table in ``bearingrs --help``, one line on stderr per error, and what is written."""

from __future__ import annotations

import json
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import bearingrs as br
from bearingrs import _cli_commands, cli

from conftest import one_line
from conftest import run_cli as run

ROOT = pathlib.Path(__file__).resolve().parent.parent
SEED_TOML = ROOT / "scenarios" / "seed_example.toml"
CORRECTED_TOML = ROOT / "scenarios" / "seed_example_corrected.toml"
CERTIFIED_TOML = ROOT / "scenarios" / "seed_example_certified.toml"
SWEEP_TOML = ROOT / "scenarios" / "conservativeness.toml"


def test_demo_writes_every_output_and_runs_the_certified_example_third(tmp_path):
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
        assert (out / "certified" / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    bff = br.scenarios.seed_example().formation.bearing_laplacian(part="ff")
    assert abs(summary["lambda_min_bff"] - np.linalg.eigvalsh(bff)[0]) < 1e-12
    assert "FAIL" in (out / "check.txt").read_text()
    assert "FAIL" not in (out / "corrected" / "check.txt").read_text()
    certified = json.loads((out / "certified" / "summary.json").read_text())
    cert = certified["certificate"]
    assert cert["valid"] and cert["paper_holds"] and cert["sharp_holds"]
    assert certified["min_distance"] >= cert["target_min_distance"] - cert["sharp_rhs"] + 2.0
    # the three runs in this order, the third said to be certified
    heads = [line.split(":")[0] for line in p.stdout.splitlines() if " agents, " in line]
    assert len(heads) == 3
    order = [next(i for i, h in enumerate(heads) if k in h) for k in ("printed", "C_11", "cert")]
    assert order == sorted(order)
    assert re.search(r"certified.*\n(.*\n)*.*paper holds.*sharper holds", p.stdout)
    # the printed example's failing assumptions are warnings, the demo still succeeds
    assert "warning: as printed" in p.stderr and "Traceback" not in p.stderr


def test_run_gives_the_numbers_of_the_demo(tmp_path):
    a = run("run", SEED_TOML, "--out", tmp_path / "a", "--t-final", "2", "--no-figures")
    b = run("demo", "--out", tmp_path / "b", "--t-final", "2", "--no-figures", "--printed-only")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ra = br.Result.load(tmp_path / "a" / "result.npz")
    rb = br.Result.load(tmp_path / "b" / "result.npz")
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.V1, rb.V1)
    assert not (tmp_path / "b" / "certified").exists()


def test_run_locates_the_first_loss_of_gamma_and_estimates_its_error(tmp_path):
    out = tmp_path / "seed"
    p = run("run", SEED_TOML, "--out", out, "--t-final", "2", "--no-figures", "--estimate-error")
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    # the first loss against the recorded samples: after the last sample above gamma, no
    # later than the first sample below it
    res = br.Result.load(out / "result.npz")
    gamma = summary["certificate"]["safety_distance"]
    lost = summary["safety_distance_lost_at"]
    below = int(np.flatnonzero(res.min_distance < gamma)[0])
    assert res.t[below - 1] < lost <= res.t[below]
    i, j = summary["safety_distance_lost_by"]
    assert f"first loses gamma = {gamma:g} at t = {lost:.10g} s (agents {i} and {j})" in p.stdout
    verdict = summary["trajectory_verdict"]
    assert verdict["verdict"] == "lost" and summary["largest_error_estimate"] > 0
    assert "the trajectory with RK4's estimated error" in p.stdout


def test_run_warns_of_failing_assumptions_and_exits_0(tmp_path):
    p = run("run", SEED_TOML, "--out", tmp_path, "--t-final", "1", "--no-figures")
    assert p.returncode == 0, p.stderr
    failures = br.scenarios.seed_example().check().failures
    warnings = [line for line in p.stderr.splitlines() if "warning" in line]
    assert len(warnings) == len(failures) > 0
    for item, line in zip(failures, warnings):
        assert item.name in line
    assert br.Result.load(tmp_path / "result.npz").t[-1] == pytest.approx(1.0)
    assert not (tmp_path / "error.txt").exists()


def test_shipped_scenario_files_pass_check_except_the_printed_one():
    shipped = sorted(ROOT.glob("scenarios/*.toml"))
    scenario_files = [p for p in shipped if "[formation]" in p.read_text()]
    assert {SEED_TOML, CORRECTED_TOML, CERTIFIED_TOML} <= set(scenario_files)
    for path in scenario_files:
        p = run("check", path, "--samples", "200")
        if path == SEED_TOML:  # the data as printed fail by design
            assert p.returncode == 1, p.stderr
            assert "FAIL" in p.stdout and "Property 2.3" in p.stdout
        else:
            assert p.returncode == 0, path.name + p.stdout + p.stderr
            assert "every assumption holds" in p.stdout
    cert = run("check", CERTIFIED_TOML, "--samples", "100")
    assert "paper condition:   holds" in cert.stdout and "sharper condition: holds" in cert.stdout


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


def test_version():
    p = run("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"bearingrs {br.__version__}"


def test_help_has_the_table_of_exit_codes():
    p = run("--help")
    assert p.returncode == 0
    table = p.stdout[p.stdout.index("exit status:") :]
    for code in cli.EXIT_CODES:
        assert re.search(rf"^  {code}\s+\S", table, re.M), code
    for cmd in ("demo", "run", "check", "plot", "sweep"):
        p = run(cmd, "--help")
        assert p.returncode == 0 and "usage" in p.stdout and "exit status:" in p.stdout, cmd
    p = run()
    assert p.returncode == 2 and "demo" in p.stderr


@pytest.mark.parametrize(
    "argv, says",
    [
        (["run", CERTIFIED_TOML], "--out"),
        (["run", CERTIFIED_TOML, "--out", "x", "--dt", "0"], "--dt"),
        (["run", CERTIFIED_TOML, "--out", "x", "--t-final", "nan"], "--t-final"),
        (["demo", "--sample-every", "2.5"], "--sample-every"),
        (["check", CERTIFIED_TOML, "--samples", "0"], "--samples"),
        (["check", CERTIFIED_TOML, "--safety-distance", "-1"], "--safety-distance"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_usage_errors_exit_2_on_one_line(argv, says, tmp_path):
    p = run(*argv, cwd=tmp_path)
    assert p.returncode == 2
    assert says in one_line(p.stderr)
    assert not (tmp_path / "x").exists()


def test_bad_files_give_a_clear_error_and_status_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SEED_TOML.read_text().replace("observer_gain = 1.0", "observer_gain = 0.0"))
    p = run("check", bad)
    assert p.returncode == 2 and "observer_gain" in one_line(p.stderr)
    zero = tmp_path / "dt0.toml"
    zero.write_text(CERTIFIED_TOML.read_text().replace("dt = 0.001", "dt = 0.0"))
    p = run("run", zero, "--out", tmp_path / "out")
    assert p.returncode == 2 and "[simulation].dt" in one_line(p.stderr)
    assert not (tmp_path / "out").exists()  # refused before any work


def test_a_file_of_the_wrong_kind_is_named(tmp_path):
    result = tmp_path / "result.npz"
    br.scenarios.seed_example_certified().simulate(0.1, 1e-3, 10, progress=False).save(result)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(result.read_bytes()[:200])
    for argv, says in (
        (["run", result, "--out", tmp_path / "o"], "result file"),
        (["check", result], "result file"),
        (["check", SWEEP_TOML], "sweep file"),
        (["plot", CERTIFIED_TOML, "--out", tmp_path / "o"], "scenario file"),
        (["sweep", CERTIFIED_TOML, "--out", tmp_path / "o"], "scenario file"),
        (["plot", truncated, "--out", tmp_path / "o"], str(truncated)),
        (["check", tmp_path / "missing.toml"], "no such file"),
        (["plot", tmp_path, "--out", tmp_path / "o"], "folder"),
    ):
        p = run(*argv)
        assert p.returncode == 2, argv
        assert says in one_line(p.stderr), argv
    assert not (tmp_path / "o").exists()


def test_a_diverged_run_writes_what_it_computed_and_exits_3(tmp_path):
    out = tmp_path / "out"
    p = run("run", CERTIFIED_TOML, "--out", out, "--dt", "0.2", "--sample-every", "1", "--no-gif")
    assert p.returncode == 3, p.stderr
    assert "diverged" in one_line(p.stderr)
    partial = br.Result.load(out / "result.npz")
    assert 0 < partial.t[-1] < 60.0 and np.all(np.isfinite(partial.q))
    # the samples are those of the same run stopped before the divergence
    again = br.Scenario.load(CERTIFIED_TOML).simulate(partial.t[-1], 0.2, 1, progress=False)
    assert np.array_equal(again.q, partial.q)
    assert "SimulationDiverged" in (out / "error.txt").read_text()
    for name in ("summary.json", "check.txt", "certificate.txt", "min_distance.png"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "summary.json").read_text())["t_final"] == partial.t[-1]


def test_an_output_folder_that_cannot_be_made_exits_4(tmp_path):
    (tmp_path / "afile").write_text("")
    p = run("run", CERTIFIED_TOML, "--out", tmp_path / "afile" / "out", "--t-final", "0.1")
    assert p.returncode == 4 and "afile" in one_line(p.stderr)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_disk_loses_only_the_file_it_could_not_write(tmp_path):
    (tmp_path / "check.txt").symlink_to("/dev/full")  # writes to it fail with ENOSPC
    p = run("run", CERTIFIED_TOML, "--out", tmp_path, "--t-final", "1", "--no-gif")
    assert p.returncode == 4, p.stderr
    assert "check.txt" in one_line(p.stderr)
    assert br.Result.load(tmp_path / "result.npz").t[-1] == pytest.approx(1.0)
    for name in ("summary.json", "certificate.txt", "min_distance.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "check.txt" in (tmp_path / "error.txt").read_text()


def test_a_command_that_fails_late_still_writes_what_it_has(tmp_path, monkeypatch, capsys):
    def fails(*args, **kwargs):
        raise br.NumericalError("lanczos: no convergence in 3000 products")

    monkeypatch.setattr(br.Scenario, "certificate", fails)
    monkeypatch.setattr(br.Formation, "lambda_min_laplacian_ff", fails)
    code = cli.main(["run", str(CERTIFIED_TOML), "--out", str(tmp_path), "--t-final", "1"])
    assert code == cli.EXIT_FAILED
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 2
    assert br.Result.load(tmp_path / "result.npz").t[-1] == pytest.approx(1.0)
    summary = json.loads((tmp_path / "summary.json").read_text())
    bff = br.Scenario.load(CERTIFIED_TOML).formation.bearing_laplacian(part="ff")
    assert summary["lambda_min_bff"] == pytest.approx(np.linalg.eigvalsh(bff)[0], rel=1e-10)
    assert summary["lambda_min_lff"] is None and "certificate" not in summary
    for name in ("check.txt", "min_distance.png", "formation.gif"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert not (tmp_path / "certificate.txt").exists()
    assert len((tmp_path / "error.txt").read_text().splitlines()) == 2
    # a rerun that succeeds removes the stale error file
    monkeypatch.undo()
    argv = ["run", str(CERTIFIED_TOML), "--out", str(tmp_path), "--t-final", "1", "--no-figures"]
    assert cli.main(argv) == cli.EXIT_OK
    assert not (tmp_path / "error.txt").exists()


def test_an_interrupted_run_keeps_its_partial_result(tmp_path, monkeypatch, capsys):
    partial = br.Scenario.load(CERTIFIED_TOML).simulate(0.5, 1e-3, 50, progress=False)

    def interrupted(self, *args, **kwargs):
        exc = br.SimulationInterrupted("simulation interrupted at t = 0.5")
        exc.result = partial
        raise exc

    monkeypatch.setattr(br.Scenario, "simulate", interrupted)
    code = cli.main(["run", str(CERTIFIED_TOML), "--out", str(tmp_path), "--no-figures"])
    assert code == cli.EXIT_INTERRUPTED
    assert "interrupted" in capsys.readouterr().err
    assert np.array_equal(br.Result.load(tmp_path / "result.npz").q, partial.q)


@pytest.mark.parametrize(
    "exc, code",
    [
        (br.InvalidInput("dt: 0; expected a finite dt > 0"), 2),
        (br.AssumptionViolated("Assumption 1: B_ff singular"), 5),
        (br.RiccatiError("no stabilising solution"), 5),
        (br.NumericalError("lanczos: no convergence"), 5),
        (br.InternalError("a panic"), 5),
        (br.SimulationDiverged("diverged at t = 1"), 3),
        (PermissionError(13, "Permission denied", "out/result.npz"), 4),
        (KeyboardInterrupt(), 130),
        (TypeError("a bug"), 5),
    ],
)
def test_every_error_is_one_line_with_its_documented_code(exc, code, monkeypatch, capsys):
    def raises(path):
        raise exc

    monkeypatch.setattr(_cli_commands, "_load_scenario", raises)
    assert cli.main(["check", str(CERTIFIED_TOML)]) == code
    assert code in cli.EXIT_CODES
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("bearingrs: ")
    if not isinstance(exc, KeyboardInterrupt):
        assert str(exc.args[-1] if isinstance(exc, OSError) else exc) in err
    if isinstance(exc, TypeError):
        assert "internal error" in err and cli.TRACEBACK_VARIABLE in err
        monkeypatch.setenv(cli.TRACEBACK_VARIABLE, "1")
        with pytest.raises(TypeError):
            cli.main(["check", str(CERTIFIED_TOML)])


def test_plot_draws_the_figures_when_the_certificate_fails(tmp_path, monkeypatch, capsys):
    res = br.Scenario.load(CERTIFIED_TOML).simulate(1.0, 1e-3, 50, progress=False)
    res.save(tmp_path / "r.npz")

    def fails(*args, **kwargs):
        raise br.NumericalError("lanczos: no convergence in 3000 products")

    monkeypatch.setattr(br.Scenario, "certificate", fails)
    argv = ["plot", str(tmp_path / "r.npz"), "--out", str(tmp_path / "figs"), "--no-gif"]
    assert cli.main([*argv, "--safety-distance", "2"]) == cli.EXIT_FAILED
    assert "NumericalError" in capsys.readouterr().err
    assert (tmp_path / "figs" / "min_distance.png").stat().st_size > 0
    (tmp_path / "afile").write_text("")
    argv[3] = str(tmp_path / "afile" / "figs")
    assert cli.main(argv) == cli.EXIT_OUTPUT


# the child restores Python's SIGINT handler: a suite started as a background job leaves
# SIGINT ignored in every child (see test_interrupt.py)
CHILD = r"""
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
from bearingrs.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_on_a_run_exits_130_with_its_partial_result(tmp_path):
    import signal
    import time

    argv = ["run", CERTIFIED_TOML, "--out", tmp_path, "--t-final", "1e4", "--dt", "1e-4"]
    argv += ["--sample-every", "10000", "--no-figures", "--quiet"]
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, *map(str, argv)], stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "certificate.txt").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # into the run
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:  # a run that ignored the signal would go on for hours
            p.kill()
            p.communicate()
    assert p.returncode == cli.EXIT_INTERRUPTED, err
    assert "interrupted" in one_line(err).lower()
    partial = br.Result.load(tmp_path / "result.npz")
    assert 0 < partial.t[-1] < 1e4
    assert "SimulationInterrupted" in (tmp_path / "error.txt").read_text()


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_sweep_that_cannot_write_its_table_writes_the_rest_and_exits_4(tmp_path):
    pytest.importorskip("pandas")
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f"[sweep]\nbase = {json.dumps(str(CERTIFIED_TOML))}\nseed = 1\nruns = 1\n"
        "t_final = 0.1\nsafety_distance = 2.0\n\n"
        '[grid]\n"controller.observer_gain" = [1.0, 2.0]\n'
    )
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").symlink_to("/dev/full")
    p = run("sweep", sweep, "--out", out, "--quiet", "--workers", "1")
    assert p.returncode == 4, p.stderr
    assert str(out / "runs.csv") in one_line(p.stderr)
    records = (out / "runs.jsonl").read_text().splitlines()
    assert sum('"status": "ok"' in line for line in records) == 2  # every run recorded
    assert (out / "summary.md").stat().st_size > 0
