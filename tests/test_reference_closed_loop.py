"""The reference's closed loop as an ODE for other integrators: SciPy's adaptive RK45 on it
meets the Rust engine's RK4, two independent integrators of two independent codes."""

from __future__ import annotations

import numpy as np

import bearingrs as br
from bearingrs import reference

from conftest import require


def test_solve_ivp_on_the_reference_meets_the_rust_engine(seed):
    require("scipy", "pip install scipy")
    from scipy.integrate import solve_ivp

    t_final, dt = 2.0, 2.5e-4
    loop = reference.closed_loop(**reference.scenario_arguments(seed))
    sol = solve_ivp(
        loop.rhs, (0.0, t_final), loop.y0, method="RK45", rtol=1e-10, atol=1e-12, t_eval=[t_final]
    )
    assert sol.success, sol.message
    res = br.simulate(seed, t_final, dt, round(t_final / dt), progress=False)
    rust = res.q[-1][seed.formation.followers]
    # RK4's error at this dt and RK45's at this tolerance are both near 1e-9 of positions
    # of size 200; a wrong term in either right-hand side moves them far more in 2 s
    assert np.max(np.abs(loop.follower_positions(sol.y[:, -1]) - rust)) <= 1e-7


def test_the_closed_loop_is_the_one_simulate_integrates(seed):
    arguments = reference.scenario_arguments(seed)
    loop = reference.closed_loop(**arguments)
    h, steps = 1e-3, 5
    y = loop.y0
    for _ in range(steps):
        k1 = loop.rhs(0.0, y)
        k2 = loop.rhs(0.0, y + (0.5 * h) * k1)
        k3 = loop.rhs(0.0, y + (0.5 * h) * k2)
        k4 = loop.rhs(0.0, y + h * k3)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    ref = reference.simulate(**arguments, t_final=steps * h, dt=h, sample_every=steps)
    np.testing.assert_array_equal(loop.positions(loop.y0), ref["q"][0])
    np.testing.assert_array_equal(loop.positions(y), ref["q"][-1])
    followers = seed.formation.followers
    np.testing.assert_array_equal(loop.follower_positions(y), ref["q"][-1][followers])


def test_y0_is_a_copy(seed):
    loop = reference.closed_loop(**reference.scenario_arguments(seed))
    y = loop.y0
    y[:] = 0.0
    assert np.any(loop.y0 != 0.0)
