"""One generation of a falsification: its members' scenarios from the base document and
their overrides, simulated as one ensemble, with each member's certified least distance.

A pure function of plain data, so that a Dask worker computes exactly what this process
would."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ._sweep_metrics import build_document, trajectory_metrics
from .ensemble import ENSEMBLE_METRICS
from .errors import BearingError, SimulationDiverged

#: The fields of ``[initial]`` a search may vary (``models.<k>.theta`` too).
FIELDS = (
    "initial.follower_positions",
    "initial.follower_velocities",
    "initial.s",
    "initial.eta_hat",
    "initial.eta_tilde",
    "initial.theta_hat",
    "initial.theta_tilde",
)


def member_scenario(doc: Mapping[str, Any], overrides: Mapping[str, Any]):
    """The scenario of one member: the base document with its overrides."""
    return build_document(doc, overrides, 0, "falsify")[0]


def certified_bound(scenario: Any) -> float:
    """The least distance Proposition 1 guarantees for ``scenario`` along its whole run
    (the larger of the paper's and the sharper form's), NaN when a premise fails:
    ``target_min_distance - rhs`` at safety distance 0."""
    cert = scenario.certificate(0.0)
    if not cert.valid:
        return float("nan")
    return float(cert.target_min_distance - min(cert.paper_rhs, cert.sharp_rhs))


def evaluate_members(
    overrides: Sequence[Mapping[str, Any]],
    doc: Mapping[str, Any],
    run: tuple[float, float, int],
    tolerance: float,
    check_certificate: bool,
) -> dict[str, Any]:
    """The ensemble metrics of members ``overrides`` of ``doc``: lists over members of
    ``status`` and every metric of :data:`ENSEMBLE_METRICS`, and ``certified_bound``. A
    member whose scenario cannot be built is ``status`` ``"error: ..."`` with NaN metrics."""
    count = len(overrides)
    metrics = {k: np.full(count, np.nan) for k in (*ENSEMBLE_METRICS, "certified_bound")}
    status = ["ok"] * count
    built: list[tuple[int, Any]] = []
    for k, ov in enumerate(overrides):
        try:
            built.append((k, member_scenario(doc, ov)))
        except BearingError as exc:
            status[k] = f"error: {exc}"
    vary_models = any(key.startswith("models.") for ov in overrides for key in ov)
    if built and not built[0][1].communication.ideal:
        # the ensemble engine runs the ideal links: with communication, one run a member
        for k, s in built:
            try:
                result = s.simulate(run[0], run[1], run[2], progress=False)
            except SimulationDiverged as exc:
                status[k] = "diverged"
                result = exc.result
            if result is not None and len(result.t):
                for key, value in member_metrics(result, tolerance).items():
                    metrics[key][k] = value
            if check_certificate:
                metrics["certified_bound"][k] = certified_bound(s)
        built = []
    if built:
        base = built[0][1]
        ens = base.simulate_ensemble(
            [s.initial for _, s in built],
            models=[s.models for _, s in built] if vary_models else None,
            t_final=run[0],
            dt=run[1],
            sample_every=run[2],
            metrics_only=True,
            tolerance=tolerance,
            progress=False,
        )
        for j, (k, s) in enumerate(built):
            if ens.status[j] != "ok":
                status[k] = str(ens.status[j])
            for key in ENSEMBLE_METRICS:
                metrics[key][k] = ens.columns[key][j]
            if check_certificate:
                metrics["certified_bound"][k] = certified_bound(s)
    out: dict[str, Any] = {key: value for key, value in metrics.items()}
    out["status"] = status
    return out


def member_metrics(result: Any, tolerance: float) -> dict[str, float]:
    """:data:`ENSEMBLE_METRICS` of one run, read off its samples as the ensemble folds them."""
    out = trajectory_metrics(
        result,
        (
            "min_distance",
            "final_position_error",
            "max_position_error",
            "max_formation_error",
            "convergence_time",
        ),
        tolerance,
    )
    v1 = np.asarray(result.V1, dtype=float)
    rise = v1 - np.minimum.accumulate(v1)
    out["v1_max_rise"] = float(max(rise.max(), 0.0)) if v1.size else float("nan")
    out["t_last"] = float(result.t[-1])
    return out
