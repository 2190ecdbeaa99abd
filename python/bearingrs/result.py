"""The sampled outputs of a simulation."""

from __future__ import annotations

from typing import Any

import numpy as np


class Result:
    """What a simulation recorded at its ``K`` samples, in the user's agent numbering.

    Attributes
    ----------
    t : (K,)
    q, qdot, target : (K, n, d)
        Positions, velocities and target positions of all agents (leaders' targets are
        their own positions).
    eta : (K, w)
        The leader system's state.
    eta_hat : (K, n_f, w)
        Observer states of the followers (ascending).
    s, tau : (K, n_f, d)
        Sliding variables and control inputs.
    theta_hat : list of (K, r_i)
        Parameter estimates of each follower.
    position_error : (K, n_f)
        ``|q_i - q*_i|``.
    min_distance : (K,)
        Least distance over all pairs of agents.
    V1, V2 : (K,)
        The paper's Lyapunov functions (``V2`` is NaN where ``P_f`` is not available).
    scenario : Scenario or None
        The scenario that produced it.
    """

    _ARRAYS = (
        "t",
        "q",
        "qdot",
        "target",
        "eta",
        "eta_hat",
        "s",
        "tau",
        "position_error",
        "min_distance",
        "V1",
        "V2",
    )

    def __init__(self, data: dict[str, Any], scenario: Any = None):
        for name in self._ARRAYS:
            setattr(self, name, np.asarray(data[name]))
        self.theta_hat = [np.asarray(a) for a in data["theta_hat"]]
        self.scenario = scenario

    @property
    def followers(self) -> list[int]:
        """Followers in the order of the follower axes."""
        return list(self.scenario.formation.followers) if self.scenario is not None else []

    @property
    def theta_tilde(self) -> list[np.ndarray]:
        """``theta_hat_i - theta_i`` of every follower."""
        models = self.scenario.model_list()
        return [th - m.theta for th, m in zip(self.theta_hat, models)]

    def __len__(self) -> int:
        return len(self.t)

    def summary(self) -> dict[str, float]:
        """The numbers a person asks first."""
        return {
            "t_final": float(self.t[-1]),
            "samples": len(self.t),
            "final_max_position_error": float(self.position_error[-1].max()),
            "max_position_error": float(self.position_error.max()),
            "min_distance": float(self.min_distance.min()),
            "V1_initial": float(self.V1[0]),
            "V1_final": float(self.V1[-1]),
            "V2_initial": float(self.V2[0]),
            "V2_final": float(self.V2[-1]),
        }

    def __repr__(self) -> str:
        n = self.q.shape[1] if self.q.ndim == 3 else 0
        return f"Result(samples={len(self.t)}, n={n}, t_final={self.t[-1]:.4g})"
