"""A result as the tables researchers analyse in: a tidy pandas DataFrame (one row per time
and agent) and a labelled xarray Dataset with units and descriptions. pandas and xarray are
optional dependencies, imported only here and only when used."""

from __future__ import annotations

from typing import Any

import numpy as np

AXES = ("x", "y", "z")

#: (units, description) of every variable of the Dataset; lengths are in the formation's
#: length unit, times in its time unit (the paper's example: metres and seconds).
DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "q": ("length", "position q_i of every agent"),
    "qdot": ("length / time", "velocity qdot_i of every agent"),
    "target": ("length", "target position q*_i (a leader's target is its own position)"),
    "eta": ("1", "state eta of the leader exosystem, eta_dot = S eta"),
    "eta_hat": ("1", "observer state eta_hat_i of every follower"),
    "s": ("length / time", "sliding variable s_i = qdot_i - zeta_i"),
    "tau": ("force", "control input tau_i = Y_i theta_hat_i - Lambda_s s_i"),
    "position_error": ("length", "|q_i - q*_i| of every follower"),
    "min_distance": ("length", "least distance between two agents"),
    "V1": ("energy", "V1 = 1/2 (s^T M s + theta_tilde^T Lambda_theta^-1 theta_tilde)"),
    "V2": ("1", "V2 = eta_tilde^T P_f eta_tilde (NaN where P_f is not available)"),
    "theta_hat": ("1", "parameter estimates theta_hat_i (NaN past a follower's own count)"),
    "theta_mask": ("1", "whether follower i has parameter k"),
}


def _axes(d: int) -> list[str]:
    return list(AXES[:d]) if d <= len(AXES) else [f"x{k}" for k in range(d)]


def _labels(result: Any) -> np.ndarray:
    """The agents' labels as a 1-D object array (a label may itself be a tuple, as the nodes
    of ``networkx.grid_2d_graph``, which ``np.asarray`` would turn into a second axis)."""
    agents = result.agents
    labels = np.empty(len(agents), dtype=object)
    for k, label in enumerate(agents):
        labels[k] = label
    return labels


def _roles(result: Any) -> list[str]:
    n = result.q.shape[1]
    if result.scenario is None:
        return ["unknown"] * n
    leaders = set(result.scenario.formation.leaders)
    return ["leader" if k in leaders else "follower" for k in range(n)]


def result_frame(result: Any) -> Any:
    """One row per sample time and agent: ``t``, ``agent`` (its label), ``index``, ``role``,
    the position (``x``, ``y`` (, ``z``)), velocity (``vx`` ...), target (``target_x`` ...),
    position error components (``error_x`` ...) and ``position_error`` (0 for a leader, which
    is its own target)."""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            "Result.to_dataframe needs pandas, an optional dependency: "
            "pip install 'bearingrs[sweep]'"
        ) from None
    k, n, d = result.q.shape
    names = _axes(d)
    labels = _labels(result)
    columns: dict[str, Any] = {
        "t": np.repeat(result.t, n),
        "agent": np.tile(labels, k),
        "index": np.tile(np.arange(n), k),
        "role": np.tile(np.asarray(_roles(result), dtype=object), k),
    }
    q = result.q.reshape(k * n, d)
    qdot = result.qdot.reshape(k * n, d)
    target = result.target.reshape(k * n, d)
    for a, name in enumerate(names):
        columns[name] = q[:, a]
    for a, name in enumerate(names):
        columns[f"v{name}"] = qdot[:, a]
    for a, name in enumerate(names):
        columns[f"target_{name}"] = target[:, a]
    for a, name in enumerate(names):
        columns[f"error_{name}"] = q[:, a] - target[:, a]
    error = np.zeros((k, n))
    followers = result.followers or []
    if followers:
        error[:, followers] = result.position_error
    columns["position_error"] = error.reshape(-1)
    frame = pd.DataFrame(columns)
    frame["role"] = frame["role"].astype("category")
    return frame


def result_dataset(result: Any) -> Any:
    """The result as an ``xarray.Dataset``: dimensions ``time``, ``agent``, ``follower``,
    ``axis`` (coordinates ``x``, ``y`` (, ``z``)), ``eta_index`` and ``parameter``; a
    ``role`` coordinate on ``agent``; ``theta_hat`` over ``(time, follower, parameter)``,
    NaN (and ``theta_mask`` False) past a follower's own parameter count; units and
    descriptions in every variable's ``attrs``."""
    try:
        import xarray as xr
    except ImportError:
        raise ImportError(
            "Result.to_xarray needs xarray, an optional dependency: pip install 'bearingrs[xarray]'"
        ) from None
    k, n, d = result.q.shape
    followers = result.followers or list(range(result.s.shape[1]))
    counts = np.diff(result.theta_hat.offsets).astype(np.int64)
    width = int(counts.max()) if counts.size else 0
    theta = np.full((k, len(counts), width), np.nan)
    mask = np.zeros((len(counts), width), dtype=bool)
    for i, th in enumerate(result.theta_hat):
        theta[:, i, : th.shape[1]] = th
        mask[i, : th.shape[1]] = True
    coords = {
        "time": ("time", np.asarray(result.t), {"units": "time", "long_name": "time t"}),
        "agent": ("agent", np.arange(n), {"long_name": "agent index"}),
        "label": ("agent", _labels(result), {"long_name": "agent label"}),
        "role": ("agent", np.asarray(_roles(result), dtype=object), {"long_name": "role"}),
        "follower": ("follower", np.asarray(followers), {"long_name": "agent index of follower"}),
        "axis": ("axis", np.asarray(_axes(d), dtype=object), {"long_name": "coordinate"}),
        "eta_index": ("eta_index", np.arange(result.eta.shape[1])),
        "parameter": ("parameter", np.arange(width)),
    }
    dims = {
        "q": ("time", "agent", "axis"),
        "qdot": ("time", "agent", "axis"),
        "target": ("time", "agent", "axis"),
        "eta": ("time", "eta_index"),
        "eta_hat": ("time", "follower", "eta_index"),
        "s": ("time", "follower", "axis"),
        "tau": ("time", "follower", "axis"),
        "position_error": ("time", "follower"),
        "min_distance": ("time",),
        "V1": ("time",),
        "V2": ("time",),
    }
    data = {}
    for name, dim in dims.items():
        units, description = DESCRIPTIONS[name]
        data[name] = (dim, np.asarray(getattr(result, name)), _attrs(units, description))
    data["theta_hat"] = (
        ("time", "follower", "parameter"),
        theta,
        _attrs(*DESCRIPTIONS["theta_hat"]),
    )
    data["theta_mask"] = (("follower", "parameter"), mask, _attrs(*DESCRIPTIONS["theta_mask"]))
    attrs: dict[str, Any] = {"title": "bearingrs simulation result"}
    attrs.update({f"version_{k}": str(v) for k, v in result.metadata.get("versions", {}).items()})
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _attrs(units: str, description: str) -> dict[str, str]:
    return {"units": units, "description": description}
