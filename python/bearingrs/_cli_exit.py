"""What the ``bearingrs`` command tells a script: its exit statuses, which error maps to
which, and an error as the one line written to stderr."""

from __future__ import annotations

import sys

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


def _warn(text: str) -> None:
    sys.stderr.write(f"bearingrs: {text}\n")
    sys.stderr.flush()
