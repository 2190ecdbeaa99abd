"""The ``bearingrs`` command: demo, run, check, plot and sweep, with exit codes a script can
rely on (:data:`EXIT_CODES`)."""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import sys
import time
from typing import Any, Callable

import numpy as np

DEMO_SETTINGS = {"t_final": 60.0, "dt": 1e-3, "sample_every": 50, "safety_distance": 2.0}

EXIT_OK = 0
EXIT_ASSUMPTION = 1
EXIT_USAGE = 2
EXIT_DIVERGED = 3
EXIT_OUTPUT = 4
EXIT_FAILED = 5
EXIT_INTERRUPTED = 130

#: Every exit status of the command and what it means (also in ``bearingrs --help``).
EXIT_CODES = {
    EXIT_OK: "done; a run whose assumptions fail still completes (they are printed as warnings)",
    EXIT_ASSUMPTION: "check: an assumption of the paper fails (the report is printed)",
    EXIT_USAGE: "usage: a bad command line, or an input refused (a malformed or unreadable "
    "scenario, result or sweep file, a file of the wrong kind, a value such as --dt 0, an "
    "--out that another campaign is writing to)",
    EXIT_DIVERGED: "run, demo: the simulation diverged; the partial result, its figures, the "
    "reports and error.txt are written",
    EXIT_OUTPUT: "an output could not be written (a read-only or full folder, a file where "
    "a folder should be); everything else was written",
    EXIT_FAILED: "a computation failed (NumericalError, RiccatiError, ...) or bearingrs has a "
    "bug; what could be computed was written",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); a run's partial result is written",
}

TRACEBACK_VARIABLE = "BEARINGRS_TRACEBACK"


def _epilog() -> str:
    lines = ["exit status:"]
    for code, text in EXIT_CODES.items():
        words, line = text.split(), f"  {code:<4} "
        for word in words:
            if len(line) + len(word) > 88:
                lines.append(line.rstrip())
                line = " " * 7
            line += word + " "
        lines.append(line.rstrip())
    lines.append(
        f"Every error is one line on stderr; {TRACEBACK_VARIABLE}=1 shows its traceback instead."
    )
    return "\n".join(lines)


def _code_of(exc: BaseException) -> int:
    """The exit status of an error (:data:`EXIT_CODES`)."""
    from . import errors

    if isinstance(exc, errors.SimulationDiverged):
        return EXIT_DIVERGED
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, (errors.InvalidInput, errors.CampaignBusy)):
        return EXIT_USAGE
    if isinstance(exc, OSError):
        return EXIT_OUTPUT
    return EXIT_FAILED


def _line(exc: BaseException) -> str:
    """An error as one line: its type and message (an OSError with its file)."""
    from .errors import BearingError

    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror + (f": {exc.filename}" if exc.filename is not None else "")
    else:
        text = str(exc) or type(exc).__name__
    text = " ".join(text.split())
    if isinstance(exc, BearingError) or isinstance(exc, OSError):
        return f"{type(exc).__name__}: {text}"
    return (
        f"internal error: {type(exc).__name__}: {text} (a bug in bearingrs; please report it, "
        f"{TRACEBACK_VARIABLE}=1 shows where)"
    )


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


def _warn(text: str) -> None:
    sys.stderr.write(f"bearingrs: {text}\n")
    sys.stderr.flush()


class _Outputs:
    """What one command has written and which of its steps failed: a step that fails is
    recorded (and its error written to ``error.txt``) and the command goes on with the rest,
    so that a command failing late still writes what it has."""

    def __init__(self, label: str):
        self.label = label
        self.errors: list[tuple[str, BaseException]] = []

    def attempt(self, what: str, fn: Callable[..., Any], *a: Any, **kw: Any) -> Any:
        try:
            return fn(*a, **kw)
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            if os.environ.get(TRACEBACK_VARIABLE):
                raise
            self.record(what, exc)
            return None

    def record(self, what: str, exc: BaseException) -> None:
        self.errors.append((what, exc))

    def lines(self) -> list[str]:
        return [f"{what}: {_line(exc)}" for what, exc in self.errors]

    def code(self) -> int:
        codes = [_code_of(exc) for _, exc in self.errors]
        for severe in (EXIT_INTERRUPTED, EXIT_DIVERGED):
            if severe in codes:
                return severe
        return codes[0] if codes else EXIT_OK

    def report(self) -> None:
        for line in self.lines():
            _warn(f"{self.label}: {line}")


def _into(path: pathlib.Path, write: Callable[[pathlib.Path], Any]) -> pathlib.Path:
    """``write(path)``, its OSError naming ``path`` (a full disk names no file)."""
    try:
        write(path)
    except OSError as exc:
        if exc.filename is not None or exc.errno is None:
            raise
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    return path


def _write(path: pathlib.Path, text: str) -> pathlib.Path:
    return _into(path, lambda p: p.write_text(text))


def _spectral(scenario, log: _Outputs) -> dict[str, Any]:
    """``lambda_min(B_ff)`` and ``lambda_min(L_ff)`` (the estimates; the certificate carries
    its proven bounds), each on its own: one that fails leaves the other."""
    f = scenario.formation
    return {
        key: log.attempt(f"summary: {key}", method)
        for key, method in (
            ("lambda_min_bff", f.lambda_min_bearing_ff),
            ("lambda_min_lff", f.lambda_min_laplacian_ff),
        )
    }


def _summary(scenario, result, cert, spectral, wall: float, steps: int) -> dict[str, Any]:
    f = scenario.formation
    out: dict[str, Any] = {
        "agents": f.n,
        "leaders": list(f.leaders),
        "followers": list(f.followers),
        "dim": f.dim,
        **spectral,
        "rk4_steps": steps,
        "wall_time_s": wall,
        **result.summary(),
        "V1_max_rise": float(np.max(np.diff(result.V1))) if len(result.V1) > 1 else 0.0,
    }
    if cert is not None:
        out["certificate"] = {
            k: v for k, v in cert.to_dict().items() if isinstance(v, (int, float, bool, str))
        }
    return out


def _check_settings(settings: dict[str, Any], names: dict[str, str]) -> None:
    """Refuses run settings the engine would refuse, before anything is computed; ``names``
    says where each came from (an option or the file's key)."""
    from .errors import InvalidInput

    for key in ("t_final", "dt", "sample_every", "safety_distance"):
        v = settings[key]
        if key == "safety_distance" and v is None:
            continue  # no certificate asked for
        if key == "sample_every":
            ok, expected = isinstance(v, int) and not isinstance(v, bool) and v >= 1, ">= 1"
        else:
            number = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            least = 0.0 if key == "safety_distance" else math.nextafter(0.0, 1.0)
            ok = number and v >= least
            expected = "a finite number " + (">= 0" if key == "safety_distance" else "> 0")
        if not ok:
            raise InvalidInput(f"{names[key]}: {v!r}; expected {expected}")


def _execute(args, scenario, settings: dict[str, Any], out: pathlib.Path, label: str) -> int:
    """Checks, certifies, simulates and writes every output of one scenario into ``out``:
    check.txt, certificate.txt, result.npz, summary.json, the figures, and error.txt when a
    step failed. A step that fails does not stop the others; the exit status is the worst
    failure's (:data:`EXIT_CODES`)."""
    from . import plotting
    from .errors import SimulationDiverged, SimulationInterrupted

    log = _Outputs(label)
    out.mkdir(parents=True, exist_ok=True)  # nothing can be written without it
    report = log.attempt("check", scenario.check)
    if report is not None:
        log.attempt("check.txt", _write, out / "check.txt", str(report) + "\n")
    gamma = settings.get("safety_distance")
    cert = log.attempt("certificate", scenario.certificate, gamma if gamma is not None else 0.0)
    if cert is not None:
        log.attempt("certificate.txt", _write, out / "certificate.txt", str(cert) + "\n")
    dt, t_final = settings["dt"], settings["t_final"]
    steps = int(np.ceil(t_final / dt - 1e-9))
    result = None
    start = time.perf_counter()
    try:
        result = scenario.simulate(
            t_final, dt, settings["sample_every"], progress=False if args.quiet else None
        )
    except (SimulationDiverged, SimulationInterrupted) as exc:
        result = exc.result
        log.record("simulation", exc)
    except Exception as exc:
        if os.environ.get(TRACEBACK_VARIABLE):
            raise
        log.record("simulation", exc)
    wall = time.perf_counter() - start
    summary = None
    if result is not None:
        log.attempt("result.npz", result.save, out / "result.npz")
        spectral = _spectral(scenario, log)
        summary = log.attempt("summary", _summary, scenario, result, cert, spectral, wall, steps)
        if summary is not None:
            text = json.dumps(summary, indent=2) + "\n"
            log.attempt("summary.json", _write, out / "summary.json", text)
        if not getattr(args, "no_figures", False):
            log.attempt(
                "figures",
                plotting.save_figures,
                result,
                out,
                safety_distance=gamma,
                certificate=cert,
                gif=not getattr(args, "no_gif", False),
            )
    completed = not any(what == "simulation" for what, _ in log.errors)
    told = (args, scenario, completed, report, cert, summary, gamma, steps, wall, label)
    log.attempt("printout", _tell, *told)
    error_file = out / "error.txt"
    if log.errors:
        log.attempt("error.txt", _write, error_file, "\n".join(log.lines()) + "\n")
    else:
        log.attempt("error.txt", error_file.unlink, missing_ok=True)  # a stale one
    log.report()
    if log.errors:
        _say(args, f"  wrote what it could to {out}/ (the errors are in {error_file})")
    else:
        _say(args, f"  wrote {out}/")
    return log.code()


def _tell(args, scenario, completed, report, cert, summary, gamma, steps, wall, label) -> None:
    """The run's summary on stdout; failing assumptions as warnings on stderr."""
    n = scenario.formation.n
    if completed:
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


def _settings(args, file_settings, path: str = "") -> dict[str, Any]:
    s = dict(DEMO_SETTINGS)
    names = {k: f"{k} (the default)" for k in s}
    if file_settings is not None:
        s.update({k: getattr(file_settings, k) for k in s})
        section = {"safety_distance": "certificate"}
        names = {k: f"{path}: [{section.get(k, 'simulation')}].{k}" for k in s}
    for k in ("t_final", "dt", "sample_every", "safety_distance"):
        v = getattr(args, k, None)
        if v is not None:
            s[k] = v
            names[k] = "--" + k.replace("_", "-")
    _check_settings(s, names)
    return s


def _demo(args: argparse.Namespace) -> int:
    from . import scenarios

    out = pathlib.Path(args.out)
    settings = _settings(args, None)
    runs = [
        (scenarios.seed_example, out, "as printed"),
        (scenarios.seed_example_corrected, out / "corrected", "corrected bearings and C_11"),
        (
            scenarios.seed_example_certified,
            out / "certified",
            "certified (corrected, initial errors 1/10 of the seed's)",
        ),
    ]
    if args.printed_only:
        runs = runs[:1]
    intro = "bearingrs demo: the seed paper's example as printed (its check fails by design)"
    if not args.printed_only:
        intro += ", corrected, and third an example Proposition 1 certifies for gamma = 2"
    _say(args, intro)
    code = EXIT_OK
    for make, folder, label in runs:
        status = _execute(args, make(), settings, folder, label)
        code = code or status
        if status == EXIT_INTERRUPTED:
            break
    return code


def _is_zip(path: pathlib.Path) -> bool:
    with path.open("rb") as fh:
        return fh.read(4) == b"PK\x03\x04"


def _toml_tables(path: pathlib.Path) -> set[str]:
    """The top-level tables of a TOML file, or nothing when it is not TOML text."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib
    try:
        return set(tomllib.loads(path.read_text()))
    except (ValueError, OSError):
        return set()


def _input(path: str, expected: str) -> pathlib.Path:
    """``path`` as an input file of kind ``expected`` ("scenario", "result" or "sweep"),
    refused with a message that names what it is when it is another kind."""
    from .errors import InvalidInput

    p = pathlib.Path(path)
    if not p.exists():
        raise InvalidInput(f"{p}: no such file; expected a {expected} file")
    if p.is_dir():
        raise InvalidInput(f"{p}: is a folder; expected a {expected} file")
    try:
        zipped = _is_zip(p)
    except OSError as exc:
        raise InvalidInput(f"{p}: cannot be read ({exc.strerror})") from None
    hint = {
        "result": "a result file (.npz); draw its figures with `bearingrs plot`",
        "scenario": "a scenario file (TOML); `bearingrs run FILE --out DIR` runs it",
        "sweep": "a sweep file (TOML); `bearingrs sweep FILE --out DIR` runs it",
    }
    if zipped:
        found = "result"
    elif expected == "scenario" and "[sweep]" not in _head(p):
        found = None  # a scenario file is parsed once, by its loader
    else:
        tables = _toml_tables(p)
        found = "sweep" if "sweep" in tables else "scenario" if "formation" in tables else None
    if found is not None and found != expected:
        raise InvalidInput(f"{p}: expected a {expected} file, but this is {hint[found]}")
    if expected == "result" and not zipped:
        raise InvalidInput(
            f"{p}: is not a result file (expected the .npz archive `bearingrs run` writes)"
        )
    return p


def _head(path: pathlib.Path) -> str:
    try:
        with path.open("r", errors="replace") as fh:
            return fh.read(1 << 16)
    except OSError:
        return ""


def _load(path: pathlib.Path, loader: Callable[[pathlib.Path], Any], kind: str) -> Any:
    """``loader(path)``, the errors of a file that is not what it claims (a truncated
    archive, bytes that are not text, a missing entry) turned into :class:`InvalidInput`
    naming the file; anything else is a bug and stays what it is."""
    import zipfile

    from .errors import BearingError, InvalidInput

    try:
        return loader(path)
    except BearingError:
        raise
    except (OSError, ValueError, KeyError, IndexError, EOFError, zipfile.BadZipFile) as exc:
        if os.environ.get(TRACEBACK_VARIABLE):
            raise
        raise InvalidInput(
            f"{path}: cannot be read as a {kind} file ({type(exc).__name__}: {exc})"
        ) from None


def _load_scenario(path: str):
    from . import scenario_file

    return _load(_input(path, "scenario"), scenario_file.load, "scenario")


def _run(args: argparse.Namespace) -> int:
    scenario, file_settings = _load_scenario(args.scenario)
    return _execute(
        args,
        scenario,
        _settings(args, file_settings, str(args.scenario)),
        pathlib.Path(args.out),
        str(args.scenario),
    )


def _report(args: argparse.Namespace) -> int:
    from .errors import SimulationDiverged

    scenario, file_settings = _load_scenario(args.scenario)
    s = _settings(args, file_settings, str(args.scenario))
    code = EXIT_OK
    try:
        result = scenario.simulate(
            s["t_final"], s["dt"], s["sample_every"], progress=False if args.quiet else None
        )
    except SimulationDiverged as exc:
        # the report of what was computed, and the status of a diverged run
        if exc.result is None or len(exc.result.t) == 0:
            raise
        _warn(_line(exc))
        result, code = exc.result, EXIT_DIVERGED
    path = result.report(
        pathlib.Path(args.out), safety_distance=s["safety_distance"], animation=not args.no_gif
    )
    _say(args, str(path))
    return code


def _check(args: argparse.Namespace) -> int:
    scenario, file_settings = _load_scenario(args.scenario)
    gamma = args.safety_distance
    if gamma is None:
        gamma = file_settings.safety_distance if file_settings.safety_distance is not None else 0.0
    report = scenario.check(samples=args.samples)
    sys.stdout.write(str(report) + "\n\n")
    sys.stdout.flush()
    sys.stdout.write(str(scenario.certificate(gamma)) + "\n")
    return EXIT_OK if report.passed else EXIT_ASSUMPTION


def _plot(args: argparse.Namespace) -> int:
    from . import plotting
    from .result import Result

    result = _load(_input(args.result, "result"), Result.load, "result")
    log = _Outputs(str(args.result))
    cert = None
    gamma = args.safety_distance
    if result.scenario is not None and gamma is not None:
        cert = log.attempt("certificate", result.scenario.certificate, gamma)
    paths = log.attempt(
        "figures",
        plotting.save_figures,
        result,
        pathlib.Path(args.out),
        safety_distance=gamma,
        certificate=cert,
        gif=not args.no_gif,
    )
    for p in (paths or {}).values():
        _say(args, str(p))
    log.report()
    return log.code()


def _sweep(args: argparse.Namespace) -> int:
    # the module, not br.sweep (the function of the same name that __init__ exports)
    from . import _sweep_metrics
    from .campaign import Campaign, execute

    campaign = _load(_input(args.sweep, "sweep"), Campaign.from_file, "sweep")
    out = pathlib.Path(args.out)
    client = None
    if args.scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            _warn("--scheduler needs dask.distributed: pip install 'bearingrs[dask]'")
            return EXIT_USAGE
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
    log = _Outputs(str(args.sweep))
    log.attempt("runs.csv", _into, out / "runs.csv", lambda p: frame.to_csv(p, index=False))
    counts = frame["status"].value_counts().to_dict()
    _say(
        args,
        f"  {len(frame)} runs in {wall:.1f} s: "
        + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())),
    )
    columns = set(frame.columns)
    if {"min_distance", "paper_bound", "sharp_bound"} <= columns and counts.get("ok", 0):
        by = [k for k in campaign.grid if k in columns]
        rows = log.attempt("summary", _sweep_metrics.certificate_summary, frame, by)
        if rows is not None:
            table = _sweep_metrics.summary_markdown(rows, by)
            log.attempt("summary.md", _write, out / "summary.md", table)
            text = json.dumps(rows, indent=2) + "\n"
            log.attempt("summary.json", _write, out / "summary.json", text)
            log.attempt(
                "certificate.png",
                _sweep_metrics.plot_certificate,
                frame,
                out / "certificate.png",
                by,
            )
            _say(args, table.rstrip())
    log.report()
    _say(args, f"  wrote {out}/")
    return log.code()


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
