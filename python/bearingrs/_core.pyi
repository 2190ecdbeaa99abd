"""Type stubs of the compiled core (checked by mypy.stubtest in the test command)."""

from typing import Any, Callable, NoReturn, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "BEARING_UNIT_TOLERANCE",
    "CONSISTENT_THETA",
    "PARALLEL_FOLLOWERS",
    "SEED_THETA",
    "_CORE_ERROR_VARIANTS",
    "AssumptionViolated",
    "BearingError",
    "Formation",
    "InternalError",
    "InvalidInput",
    "LeaderSystem",
    "Model",
    "NumericalError",
    "OutOfMemory",
    "RiccatiError",
    "Scenario",
    "SimulationDiverged",
    "SimulationInterrupted",
    "__version__",
    "_raise_core_error",
    "canonical_problem",
    "canonical_scenario",
    "envelope_at",
    "generate_lattice_2d",
    "generate_lattice_3d",
    "generate_random_geometric",
    "generate_ring",
    "seed_example_data",
    "step_count",
]

__version__: str
BEARING_UNIT_TOLERANCE: float

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]

# The exception classes (re-exported, with their docstrings, by bearingrs.errors).
class BearingError(Exception): ...

class InvalidInput(BearingError, ValueError):
    field: str
    def __init__(self, message: str = "", field: str | None = None) -> None: ...

class AssumptionViolated(BearingError, ValueError):
    assumption: str

class RiccatiError(BearingError, ValueError): ...

class NumericalError(BearingError, ArithmeticError):
    routine: str

class SimulationDiverged(BearingError, ArithmeticError):
    time: float
    follower: int
    suggested_dt: float
    partial: dict[str, Any] | None
    result: Any

class SimulationInterrupted(BearingError, KeyboardInterrupt):
    time: float
    partial: dict[str, Any] | None
    result: Any

class OutOfMemory(BearingError, MemoryError):
    field: str
    bytes: int
    available: int | None

class InternalError(BearingError, RuntimeError): ...

@final
class Formation:
    def __new__(cls, n: int, edge_array: _I64, bearings: _F64, leaders: list[int]) -> Formation: ...
    @staticmethod
    def from_positions(positions: _F64, edge_array: _I64, leaders: list[int]) -> Formation: ...
    @property
    def n(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def leaders(self) -> list[int]: ...
    @property
    def followers(self) -> list[int]: ...
    @property
    def edges(self) -> _I64: ...
    @property
    def bearings(self) -> _F64: ...
    def bearing_laplacian(self, rows: str, cols: str) -> _F64: ...
    def bearing_laplacian_triplets(self, rows: str, cols: str) -> tuple[_I64, _I64, _F64]: ...
    def laplacian(self, rows: str, cols: str) -> _F64: ...
    def laplacian_triplets(self, rows: str, cols: str) -> tuple[_I64, _I64, _F64]: ...
    def target(self, leader_positions: _F64) -> _F64: ...
    def lambda_min_bearing_ff(self) -> float: ...
    def lambda_min_laplacian_ff(self) -> float: ...
    def laplacian_ff_cell_bound(self) -> float | None: ...
    def laplacian_ff_extremes(self) -> tuple[float, float]: ...

@final
class LeaderSystem:
    def __new__(cls, s: _F64, f: _F64, eta0: _F64) -> LeaderSystem: ...
    def riccati(self) -> dict[str, Any]: ...
    def detectability(self) -> tuple[bool, tuple[float, float] | None]: ...
    def state(self, t: float) -> _F64: ...
    def velocity(self, t: float) -> _F64: ...
    @property
    def w(self) -> int: ...
    @property
    def dim(self) -> int: ...

@final
class Scenario:
    def __new__(
        cls,
        formation: Formation,
        leader: LeaderSystem,
        models: list[Model],
        observer_gain: float,
        k_s: list[_F64],
        k_theta: list[_F64],
        leader_positions: _F64,
        follower_positions: _F64,
        velocity: tuple[str, _F64] | None = None,
        observer: tuple[str, _F64] | None = None,
        parameters: tuple[str, list[_F64]] | None = None,
    ) -> Scenario: ...
    def simulate(
        self,
        t_final: float,
        dt: float,
        sample_every: int = 1,
        max_output_bytes: int | None = None,
        progress: Callable[[int, int], object] | None = None,
        diagnostics: bool | None = None,
        method: str = "rk4",
        rtol: float = 1e-06,
        atol: float = 1e-09,
        t_eval: list[float] | None = None,
        events: list[tuple[str, float, tuple[int, int] | None, bool]] = ...,
        communication: tuple[Any, ...] | None = None,
    ) -> dict[str, Any]: ...
    def simulate_ensemble(
        self,
        members: list[tuple[Any, ...]],
        t_final: float,
        dt: float,
        sample_every: int = 1,
        metrics_only: bool = False,
        tolerance: float = 1.0,
        diagnostics: bool | None = None,
        max_output_bytes: int | None = None,
        progress: Callable[[int, int], object] | None = None,
    ) -> dict[str, Any]: ...
    def check(self, samples: int = 1000) -> list[dict[str, Any]]: ...
    def certificate(self, safety_distance: float) -> dict[str, Any]: ...

@final
class Model:
    def __new__(cls, kind: str, dim: int, theta: list[float]) -> Model: ...
    @property
    def kind(self) -> str: ...
    @property
    def dim(self) -> int: ...
    @property
    def theta(self) -> list[float]: ...
    @property
    def n_params(self) -> int: ...
    @property
    def inertia_lower_bound(self) -> float: ...
    def inertia(self, q: _F64) -> _F64: ...
    def inertia_rate(self, q: _F64, qdot: _F64) -> _F64: ...
    def coriolis(self, q: _F64, qdot: _F64) -> _F64: ...
    def damping(self, q: _F64, qdot: _F64) -> _F64: ...
    def restoring(self, q: _F64) -> _F64: ...
    def regressor(self, q: _F64, qdot: _F64, zeta: _F64, zeta_dot: _F64) -> _F64: ...
    def acceleration(self, q: _F64, qdot: _F64, tau: _F64) -> _F64: ...

def seed_example_data() -> dict[str, Any]: ...

SEED_THETA: tuple[float, ...]
PARALLEL_FOLLOWERS: int
CONSISTENT_THETA: tuple[float, ...]

def step_count(t_final: float, dt: float) -> int: ...
def envelope_at(
    lambda_min_bff: float, q_tilde0: float, d_bar: float, t: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...

# Test support, not API (tests/test_error_mapping.py): the CoreError variants by name, and
# the Python exception each maps to, raised from the variant's fields given as keywords.
_CORE_ERROR_VARIANTS: tuple[str, ...]

def _raise_core_error(variant: str, **fields: Any) -> NoReturn: ...
def canonical_problem(
    name: str, nx: int = 10, ny: int = 10, seed: int = 1, leader_spacing: int | None = None
) -> dict[str, Any]: ...
def canonical_scenario(
    name: str, nx: int = 10, ny: int = 10, seed: int = 1, leader_spacing: int | None = None
) -> tuple[Scenario, dict[str, Any]]: ...
def generate_lattice_2d(
    nx: int, ny: int, spacing: float, leader_spacing: int | None = None
) -> tuple[Formation, _F64]: ...
def generate_lattice_3d(
    nx: int, ny: int, nz: int, spacing: float, leader_spacing: int | None = None
) -> tuple[Formation, _F64]: ...
def generate_ring(n: int, radius: float, chords: int) -> tuple[Formation, _F64]: ...
def generate_random_geometric(
    n: int, dim: int, radius: float | None, seed: int
) -> tuple[Formation, _F64]: ...
