"""The ``bearingrs`` subcommands (demo, run, report, check, plot, sweep): each reads its
inputs, does its work, writes what it can and returns its exit status."""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import sys
import time
from typing import Any, Callable

from . import _core
from ._cli_exit import (
    EXIT_ASSUMPTION,
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    TRACEBACK_VARIABLE,
    _code_of,
    _line,
    _warn,
)
from ._cli_summary import _say, _summary, _tell

DEMO_SETTINGS = {"t_final": 60.0, "dt": 1e-3, "sample_every": 50, "safety_distance": 2.0}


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
    from . import events, plotting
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
    steps = _core.step_count(t_final, dt)
    result = None
    start = time.perf_counter()
    # the first loss of the safety distance, located inside the step it happens in, beside
    # the events the file asks for
    asked = list(scenario.settings.events) if scenario.settings is not None else []
    loss = events.min_distance_below(gamma) if gamma else None
    watch = asked + ([loss] if loss is not None else [])
    try:
        result = scenario.simulate(
            t_final,
            dt,
            settings["sample_every"],
            progress=False if args.quiet else None,
            events=watch,
            estimate_error=True if getattr(args, "estimate_error", False) else None,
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
        summary = log.attempt(
            "summary", _summary, scenario, result, cert, spectral, wall, steps, loss
        )
        if summary is not None and result.error_estimate is not None:
            summary["largest_error_estimate"] = float(result.error_estimate.max())
            if gamma:
                summary["trajectory_verdict"] = result.safety_verdict(gamma)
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
