"""Shared helpers: the independent NumPy reference driven from a Scenario; tools a test needs;
the example notebooks, executed once a session."""

from __future__ import annotations

import pytest

import bearingrs as br
from bearingrs import reference


def reference_run(sc: br.Scenario, t_final: float, dt: float, sample_every: int = 1) -> dict:
    """The NumPy reference's trajectory of a scenario."""
    return reference.simulate(
        **reference.scenario_arguments(sc), t_final=t_final, dt=dt, sample_every=sample_every
    )


def with_models(sc: br.Scenario, models, theta_hat=None) -> br.Scenario:
    """A copy of ``sc`` with other follower models (gains re-expanded, estimates reset)."""
    ini = sc.initial
    initial = br.Initial(
        ini.leader_positions,
        ini.follower_positions,
        follower_velocities=ini.follower_velocities,
        s=ini.s,
        eta_hat=ini.eta_hat,
        eta_tilde=ini.eta_tilde,
        theta_hat=theta_hat,
    )
    ctrl = br.Controller(sc.controller.observer_gain, 2.0, 1.0)
    return br.Scenario(sc.formation, sc.leader, models, ctrl, initial)


@pytest.fixture
def seed():
    return br.scenarios.seed_example()


def run_cli(*args, cwd=None, env=None):
    """``bearingrs ARGS`` in a subprocess (``python -m bearingrs.cli``), its output kept."""
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "bearingrs.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
        env=env,
    )


def one_line(stderr: str) -> str:
    """The single error line of a failed command (no traceback, nothing else)."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr and lines[0].startswith("bearingrs"), stderr
    return lines[0]


def require(module: str, hint: str) -> None:
    """Skips a test whose tool is not installed; in CI, where the test command installs it,
    the test fails instead, so that a missing install step cannot pass as a skip."""
    import importlib.util
    import os

    if importlib.util.find_spec(module) is not None:
        return
    message = f"{module} is needed ({hint})"
    if os.environ.get("CI"):
        pytest.fail(message + "; scripts/test.sh installs it")
    pytest.skip(message)


def _build_docs():
    """scripts/build_docs.py as a module: the notebooks run as the site build runs them."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parent.parent / "scripts" / "build_docs.py"
    spec = importlib.util.spec_from_file_location("build_docs", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build_docs = _build_docs()


class ExecutedExamples:
    """Each example notebook executed at most once a session, on first use, into one
    folder: the notebook tests read them and the site is built from them."""

    def __init__(self, folder):
        self.folder = folder
        self._runs: dict = {}

    def run(self, path):
        """``(executed notebook path, seconds)``; re-raises the execution's error."""
        if path.name not in self._runs:
            out = self.folder / path.name
            try:
                self._runs[path.name] = (out, build_docs.execute_notebook(path, out))
            except Exception as error:
                self._runs[path.name] = error
        run = self._runs[path.name]
        if isinstance(run, Exception):
            raise run
        return run


@pytest.fixture(scope="session")
def executed_examples(tmp_path_factory):
    require("nbclient", 'the docs extra: pip install ".[docs]"')
    require("ipykernel", 'the docs extra: pip install ".[docs]"')
    return ExecutedExamples(tmp_path_factory.mktemp("examples"))
