"""The ``bearingrs`` command: demo, run, check, report, plot, sweep, falsify and design, with
exit codes a script can rely on (:data:`EXIT_CODES`)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Callable

from ._cli_commands import DEMO_SETTINGS, _check, _demo, _plot, _report, _run, _sweep
from ._cli_exit import (
    EXIT_ASSUMPTION,
    EXIT_CODES,
    EXIT_DIVERGED,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_OUTPUT,
    EXIT_USAGE,
    TRACEBACK_VARIABLE,
    _code_of,
    _epilog,
    _line,
    _warn,
)
from ._cli_falsify import _design, _falsify

__all__ = [
    "DEMO_SETTINGS",
    "EXIT_ASSUMPTION",
    "EXIT_CODES",
    "EXIT_DIVERGED",
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_OUTPUT",
    "EXIT_USAGE",
    "TRACEBACK_VARIABLE",
    "main",
]


class _Formatter(argparse.HelpFormatter):
    """argparse's, with the table of exit codes kept as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("exit status:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit status 2, as argparse's)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(kind: type, least: float, strict: bool) -> Callable[[str], Any]:
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'an integer' if kind is int else 'a number'}"
            ) from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not finite")
        if value < least or (strict and value == least):
            raise argparse.ArgumentTypeError(f"{text} is not {'>' if strict else '>='} {least:g}")
        return value

    return parse


_POSITIVE = _number(float, 0.0, strict=True)
_NON_NEGATIVE = _number(float, 0.0, strict=False)
_COUNT = _number(int, 1, strict=False)


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(
        prog="bearingrs",
        description="Simulate and certify collision-free bearing-driven formation tracking of "
        "Euler-Lagrange agents.",
        epilog=_epilog(),
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"bearingrs {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, **kw) -> argparse.ArgumentParser:
        return sub.add_parser(name, epilog=_epilog(), formatter_class=_Formatter, **kw)

    def run_options(p, defaults_note):
        p.add_argument(
            "--t-final",
            dest="t_final",
            type=_POSITIVE,
            help=f"final time in s ({defaults_note} 60)",
        )
        p.add_argument("--dt", type=_POSITIVE, help=f"RK4 step in s ({defaults_note} 1e-3)")
        p.add_argument(
            "--sample-every",
            dest="sample_every",
            type=_COUNT,
            help=f"record every k-th step ({defaults_note} 50)",
        )
        p.add_argument(
            "--safety-distance",
            dest="safety_distance",
            type=_NON_NEGATIVE,
            help=f"gamma of Proposition 1 ({defaults_note} 2)",
        )
        p.add_argument("--no-figures", action="store_true", help="write no figures")
        p.add_argument("--no-gif", action="store_true", help="write no animation")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
        p.add_argument(
            "--estimate-error",
            dest="estimate_error",
            action="store_true",
            help="also run at dt/2: RK4's estimated global error and the trajectory's "
            "safety verdict counting it, beside Proposition 1's",
        )

    demo = command(
        "demo",
        help="run the paper's example and write every output",
        description="Simulates the seed paper's example three times and writes figures, an "
        "animation, the result files and the assumption and certificate reports of each: "
        "with its data as printed (what it omits is chosen as documented in "
        "bearingrs.scenarios.seed_example; its check fails by design), into OUT/; with the "
        "four misprinted bearings of agent 5 and the misprinted C_11 of the model corrected, "
        "into OUT/corrected/; and third the corrected example from initial errors a tenth "
        "of the seed's, which Proposition 1 certifies for gamma = 2 in both forms, into "
        "OUT/certified/.",
    )
    demo.add_argument("--out", default="bearingrs-demo", help="output folder (bearingrs-demo)")
    demo.add_argument(
        "--printed-only", action="store_true", help="skip the corrected and certified variants"
    )
    run_options(demo, "default")
    demo.set_defaults(func=_demo)

    run = command(
        "run",
        help="run a scenario file",
        description="Checks, certifies and simulates a TOML scenario file and writes "
        "result.npz, summary.json, check.txt, certificate.txt, figures and an animation. "
        "Failing assumptions are printed as warnings and the run goes on (exit status 0). A "
        "run that diverges, or a step that fails late, still writes what was computed, with "
        "the error in error.txt.",
    )
    run.add_argument("scenario", help="a TOML scenario file (see scenarios/)")
    run.add_argument("--out", required=True, help="output folder")
    run_options(run, "default: the file's value, else")
    run.set_defaults(func=_run)

    check = command(
        "check",
        help="check a scenario's assumptions and certificate",
        description="Prints the report of every assumption of the paper and the Proposition 1 "
        "certificate; exits with status 1 when an assumption fails.",
    )
    check.add_argument("scenario", help="a TOML scenario file")
    check.add_argument(
        "--safety-distance",
        dest="safety_distance",
        type=_NON_NEGATIVE,
        help="gamma of Proposition 1 (default: the file's, else 0)",
    )
    check.add_argument(
        "--samples", type=_COUNT, default=1000, help="random states for the model properties (1000)"
    )
    check.set_defaults(func=_check)

    report = command(
        "report",
        help="run a scenario file and write one self-contained HTML report",
        description="Simulates a TOML scenario file and writes one HTML file that opens "
        "offline in any browser: the scenario, the check of every assumption, the Proposition "
        "1 certificate with every term, the run's summary, every figure and the animation. A "
        "run that diverges is reported up to where it stopped (exit status 3).",
    )
    report.add_argument("scenario", help="a TOML scenario file")
    report.add_argument("--out", required=True, help="the HTML file to write")
    report.add_argument(
        "--t-final",
        dest="t_final",
        type=_POSITIVE,
        help="final time (default: the file's, else 60)",
    )
    report.add_argument("--dt", type=_POSITIVE, help="RK4 step (default: the file's, else 1e-3)")
    report.add_argument(
        "--sample-every", dest="sample_every", type=_COUNT, help="record every k-th step"
    )
    report.add_argument(
        "--safety-distance", dest="safety_distance", type=_NON_NEGATIVE, help="gamma"
    )
    report.add_argument("--no-gif", action="store_true", help="leave the animation out")
    report.add_argument("--quiet", action="store_true", help="no progress bar")
    report.set_defaults(func=_report)

    plot = command(
        "plot",
        help="draw the figures of a saved result",
        description="Writes every figure (and the animation) of a result.npz.",
    )
    plot.add_argument("result", help="a result.npz written by run or demo")
    plot.add_argument("--out", required=True, help="output folder")
    plot.add_argument(
        "--safety-distance",
        dest="safety_distance",
        type=_NON_NEGATIVE,
        help="draw gamma and the certified bound for this safety distance",
    )
    plot.add_argument("--no-gif", action="store_true", help="write no animation")
    plot.add_argument("--quiet", action="store_true", help="print nothing")
    plot.set_defaults(func=_plot)

    sweep = command(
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
        type=_COUNT,
        help="threads on this machine (default: one per core; ignored with --scheduler)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    sweep.set_defaults(func=_sweep)

    falsify = command(
        "falsify",
        help="search a scenario file's initial set for its worst run",
        description="Searches the followers' positions within a box around their target "
        "(half-width --radius, default the file's own largest offset) and, with --eta-radius, "
        "the observer error within a ball, for the run with the least inter-agent distance "
        "(or --objective), with CMA-ES or random sampling, and writes OUT/worst.toml (the "
        "worst scenario found, which `bearingrs run` reruns), history.csv (every run), "
        "generations.csv and summary.json. Every run is checked against the least distance "
        "Proposition 1 certifies for it: a run below it is saved as OUT/counterexample.toml "
        "and the command fails (status 5).",
    )
    falsify.add_argument("scenario", help="a TOML scenario file")
    falsify.add_argument("--out", required=True, help="output folder")
    falsify.add_argument("--budget", type=_COUNT, default=2000, help="runs (2000)")
    falsify.add_argument("--seed", type=_number(int, 0, strict=False), default=0, help="seed (0)")
    falsify.add_argument("--method", choices=("cma", "random"), default="cma", help="(cma)")
    falsify.add_argument(
        "--objective",
        choices=("min_distance", "max_position_error", "convergence_time"),
        default="min_distance",
        help="what the worst run is worst at (min_distance)",
    )
    falsify.add_argument("--radius", type=_NON_NEGATIVE, help="half-width of the offsets' box")
    falsify.add_argument(
        "--eta-radius", dest="eta_radius", type=_NON_NEGATIVE, help="radius of eta_tilde(0)'s ball"
    )
    falsify.add_argument(
        "--t-final", dest="t_final", type=_POSITIVE, help="final time (default: the file's)"
    )
    falsify.add_argument("--dt", type=_POSITIVE, help="RK4 step (default: the file's)")
    falsify.add_argument("--quiet", action="store_true", help="print nothing")
    falsify.set_defaults(func=_falsify)

    design = command(
        "design",
        help="leaders and gains for a scenario file's certificate",
        description="leaders: the k agents (default: as many as the file's leaders) whose "
        "choice as leaders maximises lambda_min(B_ff) on the file's target configuration, "
        "with an upper bound over every choice. gains: the least observer gain meeting the "
        "paper's condition with --margin, and the largest balls of |q~_f(0)| and "
        "|eta_tilde(0)| the sharper form of Proposition 1 certifies with the file's gains.",
    )
    design.add_argument("what", choices=("leaders", "gains"), help="what to design")
    design.add_argument("scenario", help="a TOML scenario file")
    design.add_argument("-k", type=_COUNT, help="leaders: how many")
    design.add_argument(
        "--safety-distance",
        dest="safety_distance",
        type=_NON_NEGATIVE,
        help="gains: gamma (default: the file's, else 0)",
    )
    design.add_argument(
        "--margin", type=_POSITIVE, default=0.1, help="gains: 2 lambda mu >= 1 + margin (0.1)"
    )
    design.add_argument("--quiet", action="store_true", help="print nothing")
    design.set_defaults(func=_design)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bearingrs`` console script; returns the exit status
    (:data:`EXIT_CODES`). Errors are one line on stderr."""
    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        _warn("interrupted")
        return EXIT_INTERRUPTED
    except Exception as exc:
        if os.environ.get(TRACEBACK_VARIABLE):
            raise
        _warn(_line(exc))
        return _code_of(exc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
