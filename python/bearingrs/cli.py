"""The ``bearingrs`` command: demo, run, check, plot and sweep."""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Any

import numpy as np

DEMO_SETTINGS = {"t_final": 60.0, "dt": 1e-3, "sample_every": 50, "safety_distance": 2.0}


def _say(args: argparse.Namespace, text: str) -> None:
    if not getattr(args, "quiet", False):
        sys.stdout.write(text + "\n")
        sys.stdout.flush()


def _summary(scenario, result, certificate, wall: float, steps: int) -> dict[str, Any]:
    f = scenario.formation
    s = result.summary()
    out: dict[str, Any] = {
        "agents": f.n,
        "leaders": f.leaders,
        "followers": f.followers,
        "dim": f.dim,
        "lambda_min_bff": f.lambda_min_bearing_ff(),
        "lambda_min_lff": f.lambda_min_laplacian_ff(),
        "rk4_steps": steps,
        "wall_time_s": wall,
        **s,
        "V1_max_rise": float(np.max(np.diff(result.V1))) if len(result.V1) > 1 else 0.0,
    }
    if certificate is not None:
        out["certificate"] = {
            k: v for k, v in certificate.to_dict().items() if isinstance(v, (int, float, bool, str))
        }
    return out


def _execute(args, scenario, settings: dict[str, Any], out: pathlib.Path, label: str) -> int:
    """Checks, certifies, simulates and writes every output of one scenario into ``out``."""
    from . import plotting

    out.mkdir(parents=True, exist_ok=True)
    report = scenario.check()
    (out / "check.txt").write_text(str(report) + "\n")
    gamma = settings.get("safety_distance")
    cert = scenario.certificate(gamma if gamma is not None else 0.0)
    (out / "certificate.txt").write_text(str(cert) + "\n")
    dt, t_final = settings["dt"], settings["t_final"]
    steps = int(np.ceil(t_final / dt - 1e-9))
    start = time.perf_counter()
    result = scenario.simulate(
        t_final, dt, settings["sample_every"], progress=False if args.quiet else None
    )
    wall = time.perf_counter() - start
    result.save(out / "result.npz")
    summary = _summary(scenario, result, cert, wall, steps)
    mu = scenario.controller.observer_gain
    failed = sorted({i.name for i in report.failures})
    verdict = "all hold" if report.passed else "FAIL: " + ", ".join(failed)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not getattr(args, "no_figures", False):
        plotting.save_figures(
            result,
            out,
            safety_distance=gamma,
            certificate=cert,
            gif=not getattr(args, "no_gif", False),
        )
    _say(args, f"{label}: {scenario.formation.n} agents, {steps} RK4 steps in {wall:.2f} s")
    _say(
        args,
        f"  lambda_min(B_ff) = {summary['lambda_min_bff']:.4f}, "
        f"2 lambda_min(L_ff) mu = {2 * summary['lambda_min_lff'] * mu:.3f}",
    )
    _say(
        args,
        f"  position error {summary['max_position_error']:.3f} -> "
        f"{summary['final_max_position_error']:.3e}; least distance "
        f"{summary['min_distance']:.3e}",
    )
    _say(
        args,
        f"  V1 {summary['V1_initial']:.3f} -> {summary['V1_final']:.3f}, "
        f"V2 {summary['V2_initial']:.3f} -> {summary['V2_final']:.3e}",
    )
    _say(
        args,
        f"  assumptions: {verdict}",
    )
    if gamma is not None:
        _say(
            args,
            f"  Proposition 1 with gamma = {gamma:g}: paper "
            f"{'holds' if cert.paper_holds else 'does not hold'}, sharper "
            f"{'holds' if cert.sharp_holds else 'does not hold'}"
            f"{'' if cert.valid else ' (premises fail: no guarantee)'}",
        )
    _say(args, f"  wrote {out}/")
    return 0


def _settings(args, file_settings) -> dict[str, Any]:
    s = dict(DEMO_SETTINGS)
    if file_settings is not None:
        s.update({k: getattr(file_settings, k) for k in s})
    for k in ("t_final", "dt", "sample_every", "safety_distance"):
        v = getattr(args, k, None)
        if v is not None:
            s[k] = v
    return s


def _demo(args: argparse.Namespace) -> int:
    from . import scenarios

    out = pathlib.Path(args.out)
    settings = _settings(args, None)
    _say(args, "bearingrs demo: the seed paper's example")
    code = _execute(args, scenarios.seed_example(), settings, out, "as printed")
    if not args.printed_only:
        code |= _execute(
            args,
            scenarios.seed_example_corrected(),
            settings,
            out / "corrected",
            "corrected bearings",
        )
    return code


def _run(args: argparse.Namespace) -> int:
    from . import scenario_file

    scenario, file_settings = scenario_file.load(args.scenario)
    return _execute(
        args, scenario, _settings(args, file_settings), pathlib.Path(args.out), str(args.scenario)
    )


def _check(args: argparse.Namespace) -> int:
    from . import scenario_file

    scenario, file_settings = scenario_file.load(args.scenario)
    gamma = args.safety_distance
    if gamma is None:
        gamma = file_settings.safety_distance if file_settings.safety_distance is not None else 0.0
    report = scenario.check(samples=args.samples)
    sys.stdout.write(str(report) + "\n\n")
    sys.stdout.write(str(scenario.certificate(gamma)) + "\n")
    return 0 if report.passed else 1


def _plot(args: argparse.Namespace) -> int:
    from . import plotting
    from .result import Result

    result = Result.load(args.result)
    cert = None
    gamma = args.safety_distance
    if result.scenario is not None and gamma is not None:
        cert = result.scenario.certificate(gamma)
    paths = plotting.save_figures(
        result, pathlib.Path(args.out), safety_distance=gamma, certificate=cert, gif=not args.no_gif
    )
    for p in paths.values():
        _say(args, str(p))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    # the module, not br.sweep (the function of the same name that __init__ exports)
    from . import _sweep_metrics
    from .campaign import Campaign, execute

    campaign = Campaign.from_file(args.sweep)
    out = pathlib.Path(args.out)
    client = None
    if args.scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            sys.stderr.write(
                "bearingrs: --scheduler needs dask.distributed: pip install 'bearingrs[dask]'\n"
            )
            return 2
        client = Client(args.scheduler)
    _say(args, f"{args.sweep}: {len(campaign)} runs (campaign {campaign.fingerprint})")
    start = time.perf_counter()
    try:
        frame = execute(
            campaign,
            client=client,
            workers=args.workers,
            out=out,
            progress=False if args.quiet else None,
        )
    finally:
        if client is not None:
            client.close()
    wall = time.perf_counter() - start
    frame.to_csv(out / "runs.csv", index=False)
    counts = frame["status"].value_counts().to_dict()
    _say(
        args,
        f"  {len(frame)} runs in {wall:.1f} s: "
        + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())),
    )
    columns = set(frame.columns)
    if {"min_distance", "paper_bound", "sharp_bound"} <= columns and counts.get("ok", 0):
        by = [k for k in campaign.grid if k in columns]
        rows = _sweep_metrics.certificate_summary(frame, by)
        table = _sweep_metrics.summary_markdown(rows, by)
        (out / "summary.md").write_text(table)
        (out / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
        _sweep_metrics.plot_certificate(frame, out / "certificate.png", by)
        _say(args, table.rstrip())
    _say(args, f"  wrote {out}/")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bearingrs",
        description="Simulate and certify collision-free bearing-driven formation tracking of "
        "Euler-Lagrange agents.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def run_options(p, defaults_note):
        p.add_argument(
            "--t-final", dest="t_final", type=float, help=f"final time in s ({defaults_note} 60)"
        )
        p.add_argument("--dt", type=float, help=f"RK4 step in s ({defaults_note} 1e-3)")
        p.add_argument(
            "--sample-every",
            dest="sample_every",
            type=int,
            help=f"record every k-th step ({defaults_note} 50)",
        )
        p.add_argument(
            "--safety-distance",
            dest="safety_distance",
            type=float,
            help=f"gamma of Proposition 1 ({defaults_note} 2)",
        )
        p.add_argument("--no-figures", action="store_true", help="write no figures")
        p.add_argument("--no-gif", action="store_true", help="write no animation")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")

    demo = sub.add_parser(
        "demo",
        help="run the paper's example and write every output",
        description="Simulates the seed paper's example with its data as printed (what it "
        "omits is chosen as documented in bearingrs.scenarios.seed_example), and the variant "
        "with the four misprinted bearings of agent 5 corrected, and writes figures, an "
        "animation, the result files and the assumption and certificate reports.",
    )
    demo.add_argument("--out", default="bearingrs-demo", help="output folder (bearingrs-demo)")
    demo.add_argument("--printed-only", action="store_true", help="skip the corrected variant")
    run_options(demo, "default")
    demo.set_defaults(func=_demo)

    run = sub.add_parser(
        "run",
        help="run a scenario file",
        description="Checks, certifies and simulates a TOML scenario file and writes "
        "result.npz, summary.json, check.txt, certificate.txt, figures and an animation.",
    )
    run.add_argument("scenario", help="a TOML scenario file (see scenarios/)")
    run.add_argument("--out", required=True, help="output folder")
    run_options(run, "default: the file's value, else")
    run.set_defaults(func=_run)

    check = sub.add_parser(
        "check",
        help="check a scenario's assumptions and certificate",
        description="Prints the report of every assumption of the paper and the Proposition 1 "
        "certificate; exits with status 1 when an assumption fails.",
    )
    check.add_argument("scenario", help="a TOML scenario file")
    check.add_argument(
        "--safety-distance",
        dest="safety_distance",
        type=float,
        help="gamma of Proposition 1 (default: the file's, else 0)",
    )
    check.add_argument(
        "--samples", type=int, default=1000, help="random states for the model properties (1000)"
    )
    check.set_defaults(func=_check)

    plot = sub.add_parser(
        "plot",
        help="draw the figures of a saved result",
        description="Writes every figure (and the animation) of a result.npz.",
    )
    plot.add_argument("result", help="a result.npz written by run or demo")
    plot.add_argument("--out", required=True, help="output folder")
    plot.add_argument(
        "--safety-distance",
        dest="safety_distance",
        type=float,
        help="draw gamma and the certified bound for this safety distance",
    )
    plot.add_argument("--no-gif", action="store_true", help="write no animation")
    plot.add_argument("--quiet", action="store_true", help="print nothing")
    plot.set_defaults(func=_plot)

    sweep = sub.add_parser(
        "sweep",
        help="run a campaign of simulations (parameter sweep, Monte Carlo)",
        description="Runs every run of a sweep file (see bearingrs.campaign) on the local cores "
        "or on a Dask cluster, appending each finished run to OUT/runs.jsonl (a rerun skips "
        "the runs already there), then writes OUT/runs.csv and, when the certificate and the "
        "least distance were collected, OUT/summary.md, summary.json and certificate.png.",
    )
    sweep.add_argument("sweep", help="a TOML sweep file (see scenarios/conservativeness.toml)")
    sweep.add_argument("--out", required=True, help="output folder")
    sweep.add_argument(
        "--scheduler", help="address of a Dask scheduler (default: run on this machine)"
    )
    sweep.add_argument(
        "--workers",
        type=int,
        help="threads on this machine (default: one per core; ignored with --scheduler)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    sweep.set_defaults(func=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bearingrs`` console script."""
    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help(sys.stderr)
        return 2
    args = parser.parse_args(argv)
    from .errors import BearingError

    try:
        return int(args.func(args))
    except BearingError as exc:
        sys.stderr.write(f"bearingrs: {type(exc).__name__}: {exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
