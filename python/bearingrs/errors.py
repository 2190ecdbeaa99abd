"""Exceptions raised by bearingrs.

Every error the library raises derives from :class:`BearingError`; each specific error
also derives from the matching built-in, so ``except ValueError`` keeps working.
The Rust core's structured errors map one-to-one onto these classes.
"""

from __future__ import annotations

from typing import Any


class BearingError(Exception):
    """Base class of every bearingrs error."""


class InvalidInput(BearingError, ValueError):
    """An argument is malformed. ``field`` names it (with an index where it applies), e.g.
    ``bearings[3]``; the message starts with it: ``"bearings[3]: ..."``."""

    field: str = ""

    def __init__(self, message: str = "", field: str | None = None):
        super().__init__(message)
        # Every message is "field: problem"; reading the field back from it keeps errors
        # raised in Python and in the core alike (the core also sets it explicitly).
        self.field = field if field is not None else message.split(": ", 1)[0]


class AssumptionViolated(BearingError, ValueError):
    """One of the paper's assumptions fails, so the design does not apply."""

    assumption: str = ""


class RiccatiError(BearingError, ValueError):
    """``P S^T + S P - P F^T F P + I = 0`` has no acceptable solution."""


class NumericalError(BearingError, ArithmeticError):
    """A linear-algebra routine failed or hit its iteration bound."""

    routine: str = ""


class SimulationDiverged(BearingError, ArithmeticError):
    """The state became non-finite.

    Attributes: ``time``, ``follower`` (user numbering), ``suggested_dt`` and ``result``,
    the :class:`bearingrs.Result` with the samples computed before the divergence.
    """

    time: float = float("nan")
    follower: int = -1
    suggested_dt: float = float("nan")
    partial: Any = None
    result: Any = None


class SimulationInterrupted(BearingError, KeyboardInterrupt):
    """The run was stopped (Ctrl-C); ``result`` holds the samples computed so far."""

    time: float = float("nan")
    partial: Any = None
    result: Any = None


class InvalidFile(InvalidInput):
    """A file is not what it should be (a campaign's runs file with a corrupted line, a
    result ``.npz`` with a missing, malformed or oversized member, a scenario file where a
    result is expected). ``path`` is the file; ``line`` (text files, from 1) or ``member``
    (archives) says where, when known."""

    path: str = ""
    line: int | None = None
    member: str | None = None

    def __init__(
        self,
        message: str = "",
        field: str | None = None,
        *,
        path: Any = "",
        line: int | None = None,
        member: str | None = None,
    ):
        super().__init__(message, field)
        self.path = str(path)
        self.line = line
        self.member = member


class CampaignBusy(BearingError, RuntimeError):
    """Another campaign (in this or another process) is writing to the same runs file;
    ``path`` is the file. Wait for it to finish, or give another ``out``."""

    path: str = ""

    def __init__(self, message: str = "", *, path: Any = ""):
        super().__init__(message)
        self.path = str(path)


class OutOfMemory(BearingError, MemoryError):
    """The memory a request needs cannot be had (free memory, ``ulimit -v``, the cgroup's
    limit), checked before allocating. ``field`` names the argument whose size asked for it,
    ``bytes`` is the request and ``available`` what the process could still get (``None``
    where the system does not say)."""

    field: str = ""
    bytes: int = 0
    available: int | None = None


class OutputError(BearingError, OSError):
    """A file could not be written (a read-only or full folder, a path that is a folder);
    ``path`` is the file. The message names it and the system's reason."""

    path: str = ""

    def __init__(self, message: str = "", *, path: Any = ""):
        super().__init__(message)
        self.path = str(path)


class InternalError(BearingError, RuntimeError):
    """A bug in bearingrs (a Rust panic caught at the boundary). Please report it."""


__all__ = [
    "AssumptionViolated",
    "BearingError",
    "CampaignBusy",
    "InternalError",
    "InvalidFile",
    "InvalidInput",
    "NumericalError",
    "OutOfMemory",
    "OutputError",
    "RiccatiError",
    "SimulationDiverged",
    "SimulationInterrupted",
]
