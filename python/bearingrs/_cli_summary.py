"""What a run of ``bearingrs run`` and ``demo`` tells: the numbers of ``summary.json`` and
the printout on stdout."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from ._cli_exit import _warn


def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and (x == 0 or 1e-3 <= abs(x) < 1e5):
        return f"{x:.6g}"
    if isinstance(x, float):
        return f"{x:.3e}"
    return str(x)


def _say(args: argparse.Namespace, text: str) -> None:
    if not getattr(args, "quiet", False):
        sys.stdout.write(text + "\n")
        sys.stdout.flush()


def _summary(
    scenario,
    result,
    cert,
    spectral,
    wall: float,
    steps: int,
    watch: Any = None,
) -> dict[str, Any]:
    f = scenario.formation
    out: dict[str, Any] = {
        "agents": f.n,
        "leaders": list(f.leaders),
        "followers": list(f.followers),
        "dim": f.dim,
        **spectral,
        "rk4_steps": steps,
        "method": result.stats.get("method", "rk4"),
        "accepted_steps": result.stats.get("accepted", steps),
        "rejected_steps": result.stats.get("rejected", 0),
        "rhs_evaluations": result.stats.get("rhs_evaluations", 4 * steps),
        "wall_time_s": wall,
        **result.summary(),
        **_first_loss(result, watch),
        "V1_max_rise": float(np.max(np.diff(result.V1))) if len(result.V1) > 1 else 0.0,
    }
    if cert is not None:
        out["certificate"] = {
            k: v for k, v in cert.to_dict().items() if isinstance(v, (int, float, bool, str))
        }
    return out


def _first_loss(result, watch) -> dict[str, Any]:
    """When the run first came closer than the safety distance, and which pair did."""
    first = next((e for e in result.events if e.event == watch), None)
    return {
        "safety_distance_lost_at": None if first is None else first.time,
        "safety_distance_lost_by": None if first is None else list(first.agents),
    }


def _tell(args, scenario, completed, report, cert, summary, gamma, steps, wall, label) -> None:
    """The run's summary on stdout; failing assumptions as warnings on stderr."""
    n = scenario.formation.n
    method = "rk4" if summary is None else summary["method"]
    if completed and method != "rk4":
        _say(
            args,
            f"{label}: {n} agents, {summary['accepted_steps']} dopri5 steps "
            f"({summary['rejected_steps']} rejected) in {wall:.2f} s",
        )
    elif completed:
        _say(args, f"{label}: {n} agents, {steps} RK4 steps in {wall:.2f} s")
    else:
        _say(args, f"{label}: {n} agents, stopped before the {steps} RK4 steps asked")
    if summary is not None:
        mu = scenario.controller.observer_gain
        lff = summary.get("lambda_min_lff")
        _say(
            args,
            f"  lambda_min(B_ff) = {_fmt(summary.get('lambda_min_bff'))}, "
            f"2 lambda_min(L_ff) mu = {_fmt(None if lff is None else 2 * lff * mu)}",
        )
        _say(
            args,
            f"  position error {summary['max_position_error']:.3f} -> "
            f"{summary['final_max_position_error']:.3e}; least distance "
            f"{summary['min_distance']:.6g} (t = 0 to {summary['t_final']:.6g} s)",
        )
        _say(
            args,
            f"  V1 {summary['V1_initial']:.3f} -> {summary['V1_final']:.3f}, "
            f"V2 {summary['V2_initial']:.3f} -> {summary['V2_final']:.3e}",
        )
    if report is not None:
        failed = ", ".join(dict.fromkeys(i.name for i in report.failures))
        _say(args, f"  assumptions: {'all hold' if report.passed else 'FAIL: ' + failed}")
        for i in report.failures:
            _warn(
                f"warning: {label}: {i.name} fails ({i.condition}: {_fmt(i.value)}, "
                f"needs {i.relation} {_fmt(i.threshold)}); the run goes on, but Proposition 1 "
                "is no guarantee"
            )
    if gamma is not None and cert is not None:
        verdict = (
            f"  Proposition 1 with gamma = {gamma:g}: paper "
            f"{'holds' if cert.paper_holds else 'does not hold'} (margin "
            f"{_fmt(cert.paper_margin)}), sharper "
            f"{'holds' if cert.sharp_holds else 'does not hold'} (margin "
            f"{_fmt(cert.sharp_margin)})"
        )
        if not cert.valid:
            verdict += "; its premises fail: no guarantee"
        _say(args, verdict)
        if cert.valid and cert.sharp_holds:
            guaranteed = cert.target_min_distance - (cert.sharp_rhs - gamma)
            seen = f"; the run's: {summary['min_distance']:.6g}" if summary is not None else ""
            _say(args, f"  guaranteed least distance {guaranteed:.6g} >= gamma{seen}")
    if summary is not None and "trajectory_verdict" in summary:
        v = summary["trajectory_verdict"]
        _say(
            args,
            f"  the trajectory with RK4's estimated error (largest "
            f"{v['largest_error_estimate']:.3e}): gamma {v['verdict']} (least distance less "
            "the error "
            f"{v['least_distance_less_error']:.6g} at t = {v['at_time']:.6g} s)",
        )
    if not scenario.communication.ideal:
        _say(args, f"  communication: {scenario.communication!r} (docs/communication.md)")
    if gamma and summary is not None:
        lost = summary["safety_distance_lost_at"]
        if lost is None:
            _say(args, f"  the run keeps gamma = {gamma:g} throughout (checked inside every step)")
        else:
            i, j = summary["safety_distance_lost_by"]
            _say(
                args,
                f"  the run first loses gamma = {gamma:g} at t = {lost:.10g} s "
                f"(agents {i} and {j})",
            )
