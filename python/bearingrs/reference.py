"""Independent NumPy reference of the closed loop, used to test the Rust engine and as the benchmark baseline."""  # noqa: E501

from __future__ import annotations

import numpy as np

from ._reference_loop import ClosedLoopRef, Outputs, closed_loop, sample_steps
from ._reference_parts import (  # noqa: F401  (the parts are the reference's too)
    _DENSE_TARGET_MAX,
    _DENSE_V2_MAX,
    _MODAL_V2_MAX,
    _PAIRWISE_MAX,
    _apply,
    _cg,
    _directed,
    _gain_stack,
    _kind,
    _lyap,
    _min_distance,
    _model,
    _projectors,
    bearing_laplacian,
    laplacian,
    model_matrices,
    regressor,
    riccati,
)

__all__ = [
    "ClosedLoopRef",
    "bearing_laplacian",
    "closed_loop",
    "initial_state",
    "laplacian",
    "model_matrices",
    "regressor",
    "riccati",
    "scenario_arguments",
    "simulate",
    "simulate_communicating",
]


def simulate(
    *,
    n,
    dim,
    edges,
    bearings,
    leaders,
    S,
    F,
    eta0,
    models,
    observer_gain,
    k_s,
    k_theta,
    q0,
    qdot0,
    eta_hat0,
    theta_hat0,
    t_final,
    dt,
    sample_every=1,
):
    """Simulate the closed loop (leader system, observer, adaptive EL followers) by fixed-step RK4.

    The state (eta, leader positions, follower q, qdot, eta_hat, theta_hat) is one autonomous
    ODE; every RK4 stage is evaluated for all agents before the next. Followers are the
    non-leaders in ascending order; ``models`` (tuples (kind, theta), theta None = the kind's
    default; the kind's class provides the reference's NumPy model), ``k_s``, ``k_theta``
    (matrices or scalars), ``qdot0``, ``eta_hat0`` and ``theta_hat0`` are per follower.
    Bearings are used as given (not re-normalised). Every supported model has a diagonal
    inertia matrix, which the acceleration solve exploits.

    Time grid: n_steps = ceil(t_final/dt - 1e-9) steps of dt, step k at time k*dt; samples at
    k % sample_every == 0 and at the final step. Returned arrays (K samples), user numbering:
    t (K,); q, qdot, target (K, n, d); eta (K, w); eta_hat (K, n_f, w); s, tau (K, n_f, d);
    theta_hat (list over followers of (K, r_i)); position_error (K, n_f); min_distance, V1,
    V2 (K,).

    The target is -B_ff^{-1} B_fl q_l at t = 0 (dense solve for n_f d <= 4000, else
    Jacobi-preconditioned CG to 1e-14 relative residual), translated afterwards with leader
    0's displacement (every leader moves with v_c). min_distance is exact (chunked O(n^2) for
    n <= 5000, uniform grid above). V2 uses P_f from the dense Kronecker Lyapunov system for
    w n_f <= 60, else from the eigen-decomposition L_ff = T diag(lambda) T^T (P_f =
    (T x I) blkdiag(X_k) (T x I)^T, A_k^T X_k + X_k A_k = -I, A_k = S - mu lambda_k L_gain F)
    for n_f <= 2000, and is NaN for larger n_f.
    """
    loop = closed_loop(
        n=n,
        dim=dim,
        edges=edges,
        bearings=bearings,
        leaders=leaders,
        S=S,
        F=F,
        eta0=eta0,
        models=models,
        observer_gain=observer_gain,
        k_s=k_s,
        k_theta=k_theta,
        q0=q0,
        qdot0=qdot0,
        eta_hat0=eta_hat0,
        theta_hat0=theta_hat0,
    )
    rhs, y = loop._rhs, loop._y0
    n_steps, ks_list = sample_steps(t_final, dt, sample_every)
    h, K = float(dt), len(ks_list)
    outputs = Outputs(loop, ks_list, h)
    outputs.record(0, y, *rhs(y, extras=True)[1:])
    j = 1
    for k in range(1, n_steps + 1):
        k1 = rhs(y)
        k2 = rhs(y + (0.5 * h) * k1)
        k3 = rhs(y + (0.5 * h) * k2)
        k4 = rhs(y + h * k3)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if j < K and ks_list[j] == k:
            outputs.record(j, y, *rhs(y, extras=True)[1:])
            j += 1
    return outputs.result()


# ----------------------------------------------------------------------------------------------
# A Scenario's data as the reference's arguments
# ----------------------------------------------------------------------------------------------
def initial_state(scenario):
    """Initial state of ``scenario`` computed independently of the Rust core: positions of
    all agents (n, d), the followers' velocities, observer states and parameter estimates."""
    f = scenario.formation
    ini = scenario.initial
    n, d = f.n, f.dim
    q0 = np.zeros((n, d))
    q0[f.leaders] = ini.leader_positions
    q0[f.followers] = ini.follower_positions
    eta0 = scenario.leader.eta0
    nf = len(f.followers)
    if ini.eta_hat is not None:
        eta_hat0 = ini.eta_hat
    elif ini.eta_tilde is not None:
        eta_hat0 = ini.eta_tilde + eta0
    else:
        eta_hat0 = np.tile(eta0, (nf, 1))
    models = scenario.model_list()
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
        zeta = eta_hat0 @ scenario.leader.F.T - Bq
        s0 = ini.s if ini.s is not None else np.zeros((nf, d))
        qdot0 = s0 + zeta
    return q0, qdot0, eta_hat0, theta_hat0


def scenario_arguments(scenario) -> dict:
    """The keyword arguments of :func:`closed_loop` (and of :func:`simulate`, less the run's
    ``t_final``, ``dt`` and ``sample_every``) that describe ``scenario``."""
    f = scenario.formation
    q0, qdot0, eta_hat0, theta_hat0 = initial_state(scenario)
    k_s, k_theta = scenario.gains_per_follower()
    return {
        "n": f.n,
        "dim": f.dim,
        "edges": f.edges,
        "bearings": f.bearings,
        "leaders": f.leaders,
        "S": scenario.leader.S,
        "F": scenario.leader.F,
        "eta0": scenario.leader.eta0,
        "models": [(m.kind, m.theta) for m in scenario.model_list()],
        "observer_gain": scenario.controller.observer_gain,
        "k_s": k_s,
        "k_theta": k_theta,
        "q0": q0,
        "qdot0": qdot0,
        "eta_hat0": eta_hat0,
        "theta_hat0": theta_hat0,
    }


# The communicating reference (docs/communication.md), next to the ideal one it extends.
from ._reference_communication import simulate_communicating  # noqa: E402
