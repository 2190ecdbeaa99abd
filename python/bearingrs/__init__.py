"""bearingrs: collision-free bearing-driven formation tracking for heterogeneous
Euler-Lagrange multi-agent systems, with a Rust core.

>>> import bearingrs as br
>>> sc = br.scenarios.seed_example()
>>> res = sc.simulate(t_final=1.0, dt=1e-3, sample_every=100, progress=False)
>>> res.q.shape
(11, 6, 2)
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING

from . import (
    communication,
    design,
    ensemble,
    errors,
    events,
    formations,
    models,
    reference,
    scenarios,
    sets,
)
from ._core import __version__
from ._sandwich import conservativeness
from .campaign import sweep
from .communication import Communication, Switch
from .errors import (
    AssumptionViolated,
    BearingError,
    CampaignBusy,
    CertificateViolated,
    InternalError,
    InvalidFile,
    InvalidInput,
    NumericalError,
    OutOfMemory,
    OutputError,
    RiccatiError,
    SimulationDiverged,
    SimulationInterrupted,
)
from .falsification import Falsification, falsify
from .formation import Formation
from .leader import LeaderSystem
from .result import Result
from .scenario import Controller, Initial, Scenario, Settings, simulate

__all__ = [
    "AssumptionViolated",
    "BearingError",
    "CampaignBusy",
    "CertificateViolated",
    "Communication",
    "Controller",
    "Falsification",
    "Formation",
    "Initial",
    "InternalError",
    "InvalidFile",
    "InvalidInput",
    "LeaderSystem",
    "NumericalError",
    "OutOfMemory",
    "OutputError",
    "Result",
    "RiccatiError",
    "Scenario",
    "Settings",
    "SimulationDiverged",
    "SimulationInterrupted",
    "Switch",
    "__version__",
    "communication",
    "conservativeness",
    "design",
    "ensemble",
    "errors",
    "events",
    "falsify",
    "formations",
    "models",
    "plotting",
    "reference",
    "scenarios",
    "sets",
    "simulate",
    "sweep",
]


if TYPE_CHECKING:  # type checkers see the module; `import bearingrs` does not import it
    from . import plotting


def __getattr__(name: str) -> ModuleType:
    # bearingrs.plotting (and so matplotlib) is imported on first use, not by `import bearingrs`
    if name == "plotting":
        import importlib

        return importlib.import_module(".plotting", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
