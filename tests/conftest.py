"""Shared helpers: the independent NumPy reference driven from a Scenario; tools a test needs;
the example notebooks, executed once a session."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference


def initial_state(sc: br.Scenario):
    """Initial state of a scenario computed independently of the Rust core:
    positions of all agents, followers' velocities, observer states, parameter estimates."""
    f = sc.formation
    ini = sc.initial
    n, d = f.n, f.dim
    q0 = np.zeros((n, d))
    q0[f.leaders] = ini.leader_positions
    q0[f.followers] = ini.follower_positions
    eta0 = sc.leader.eta0
    nf = len(f.followers)
    if ini.eta_hat is not None:
        eta_hat0 = ini.eta_hat
    elif ini.eta_tilde is not None:
        eta_hat0 = ini.eta_tilde + eta0
    else:
        eta_hat0 = np.tile(eta0, (nf, 1))
    models = sc.model_list()
    if ini.theta_hat is not None:
        theta_hat0 = [np.array(t) for t in ini.theta_hat]
    elif ini.theta_tilde is not None:
        theta_hat0 = [t + m.theta for t, m in zip(ini.theta_tilde, models)]
    else:
        theta_hat0 = [np.zeros(m.n_params) for m in models]
    if ini.follower_velocities is not None:
        qdot0 = ini.follower_velocities
    else:
        # zeta_f(0) = F eta_hat_f - (B q)_f with (B q)_i = sum_j P(g*_ij)(q_i - q_j), summed
        # edge by edge (no dense B, so that benchmarks at 10^5 agents can use it too)
        e, g = np.asarray(f.edges), np.asarray(f.bearings)
        diff = q0[e[:, 0]] - q0[e[:, 1]]
        proj = diff - g * np.sum(g * diff, axis=1, keepdims=True)
        Bq_all = np.zeros((n, d))
        np.add.at(Bq_all, e[:, 0], proj)
        np.add.at(Bq_all, e[:, 1], -proj)
        Bq = Bq_all[f.followers]
        zeta = eta_hat0 @ sc.leader.F.T - Bq
        s0 = ini.s if ini.s is not None else np.zeros((nf, d))
        qdot0 = s0 + zeta
    return q0, qdot0, eta_hat0, theta_hat0


def reference_run(sc: br.Scenario, t_final: float, dt: float, sample_every: int = 1) -> dict:
    """The NumPy reference's trajectory of a scenario."""
    f = sc.formation
    q0, qdot0, eta_hat0, theta_hat0 = initial_state(sc)
    k_s, k_theta = sc.gains_per_follower()
    return reference.simulate(
        n=f.n,
        dim=f.dim,
        edges=f.edges,
        bearings=f.bearings,
        leaders=f.leaders,
        S=sc.leader.S,
        F=sc.leader.F,
        eta0=sc.leader.eta0,
        models=[(m.kind, m.theta) for m in sc.model_list()],
        observer_gain=sc.controller.observer_gain,
        k_s=k_s,
        k_theta=k_theta,
        q0=q0,
        qdot0=qdot0,
        eta_hat0=eta_hat0,
        theta_hat0=theta_hat0,
        t_final=t_final,
        dt=dt,
        sample_every=sample_every,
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
