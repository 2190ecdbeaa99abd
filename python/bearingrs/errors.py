"""Exceptions raised by bearingrs.

Every error the library raises derives from :class:`BearingError`; each specific error
also derives from the matching built-in, so ``except ValueError`` keeps working.
The Rust core's structured errors map one-to-one onto these classes, which the bindings
declare (``bearingrs._core``) and this module re-exports; the errors that never come from
the core (files, campaigns) are defined here.
"""

from __future__ import annotations

from typing import Any

from ._core import (
    AssumptionViolated,
    BearingError,
    InternalError,
    InvalidInput,
    NumericalError,
    OutOfMemory,
    RiccatiError,
    SimulationDiverged,
    SimulationInterrupted,
)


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


class OutputError(BearingError, OSError):
    """A file could not be written (a read-only or full folder, a path that is a folder);
    ``path`` is the file. The message names it and the system's reason."""

    path: str = ""

    def __init__(self, message: str = "", *, path: Any = ""):
        super().__init__(message)
        self.path = str(path)


class CertificateViolated(BearingError, AssertionError):
    """A run went below the least distance that Proposition 1 certifies for it, with every
    premise of the certificate holding: a bug in the certificate or in the engine, never a
    property of the scenario. ``path`` is the scenario file of the counterexample (it reruns
    with ``bearingrs run``), ``value`` the run's least distance and ``bound`` the certified
    one."""

    path: str = ""
    value: float = float("nan")
    bound: float = float("nan")

    def __init__(
        self,
        message: str = "",
        *,
        path: Any = "",
        value: float = float("nan"),
        bound: float = float("nan"),
    ):
        super().__init__(message)
        self.path = str(path)
        self.value = value
        self.bound = bound


__all__ = [
    "AssumptionViolated",
    "BearingError",
    "CampaignBusy",
    "CertificateViolated",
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
