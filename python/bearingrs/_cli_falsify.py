"""The ``bearingrs falsify`` and ``bearingrs design`` subcommands: a search for a scenario
file's worst run, and the leaders and gains its certificate asks for."""

from __future__ import annotations

import argparse
import json
import pathlib
from typing import Any

import numpy as np

from ._cli_commands import _into, _load_scenario, _Outputs, _write
from ._cli_exit import EXIT_OK
from ._cli_summary import _fmt, _say


def _offsets(scenario) -> np.ndarray:
    f = scenario.formation
    target = np.asarray(f.target(scenario.initial.leader_positions))[f.followers]
    return np.asarray(scenario.initial.follower_positions) - target


def _falsify(args: argparse.Namespace) -> int:
    from . import sets
    from .falsification import falsify

    scenario, _ = _load_scenario(args.scenario)
    radius = args.radius
    if radius is None:
        # the file's own offsets from the target, so that its initial state is in the set
        radius = float(np.abs(_offsets(scenario)).max())
    over: dict[str, Any] = {"initial.follower_positions": sets.Box(-radius, radius, "target")}
    if args.eta_radius is not None:
        over["initial.eta_tilde"] = sets.Ball(args.eta_radius)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    found = falsify(
        scenario,
        over,
        objective=args.objective,
        budget=args.budget,
        method=args.method,
        seed=args.seed,
        t_final=args.t_final,
        dt=args.dt,
        out=out,
    )
    log = _Outputs(str(args.scenario))
    header = (
        f"The worst run found by bearingrs falsify ({found.method}, seed {found.seed}, "
        f"{found.evaluations} runs): {found.objective} = {found.value:.12g}."
    )
    log.attempt("worst.toml", _into, out / "worst.toml", lambda p: found.scenario.save(p, header))
    log.attempt(
        "history.csv", _into, out / "history.csv", lambda p: found.history.to_csv(p, index=False)
    )
    log.attempt(
        "generations.csv",
        _into,
        out / "generations.csv",
        lambda p: found.generations.to_csv(p, index=False),
    )
    summary = {
        "objective": found.objective,
        "value": found.value,
        "method": found.method,
        "seed": found.seed,
        "evaluations": found.evaluations,
        "radius": radius,
        "eta_radius": args.eta_radius,
        "least_certified_bound": float(np.nanmin(found.history["certified_bound"]))
        if found.history["certified_bound"].notna().any()
        else None,
    }
    log.attempt("summary.json", _write, out / "summary.json", json.dumps(summary, indent=2) + "\n")
    _say(
        args,
        f"{args.scenario}: worst {found.objective} {_fmt(found.value)} after "
        f"{found.evaluations} runs ({found.method}, seed {found.seed}); no run broke its "
        f"certificate\n  wrote {out}/",
    )
    log.report()
    return log.code()


def _design(args: argparse.Namespace) -> int:
    from . import design

    scenario, file_settings = _load_scenario(args.scenario)
    f = scenario.formation
    if args.what == "leaders":
        positions = np.asarray(f.target(scenario.initial.leader_positions))
        k = len(f.leaders) if args.k is None else args.k
        choice = design.select_leaders(positions, f.edges, k)
        current = f.lambda_min_bearing_ff()
        lines = [
            f"{args.scenario}: {k} leaders of {f.n} agents ({choice.method}, "
            f"{choice.evaluations} leader sets evaluated)",
            f"  leaders          {list(choice.leaders)}",
            f"  lambda_min(B_ff) {_fmt(choice.lambda_min)}",
            f"  upper bound      {_fmt(choice.upper_bound)} (lambda_(dk+1)(B), any {k} leaders)",
            f"  the file's       {list(f.leaders)}: {_fmt(current)}",
        ]
    else:
        gamma = args.safety_distance
        if gamma is None:
            gamma = file_settings.safety_distance if file_settings.safety_distance else 0.0
        g = design.gains(scenario, gamma, margin=args.margin)
        lines = [
            f"{args.scenario}: gains for safety distance {_fmt(gamma)}",
            f"  least observer gain   {_fmt(g.observer_gain)} "
            f"(2 lambda_min(L_ff) mu = {_fmt(1 + g.margin)}; the file's: "
            f"{_fmt(float(scenario.controller.observer_gain))})",
            f"  |q~_f(0)| ball        {_fmt(g.q_tilde_radius)} "
            "(the sharper condition, the file's gains)",
            f"  |eta_tilde(0)| ball   {_fmt(g.eta_tilde_radius)}",
        ]
    _say(args, "\n".join(lines))
    return EXIT_OK
