"""Every ``CoreError`` variant crosses the boundary as its documented Python class.

``_core._raise_core_error`` builds a variant from the field values stated here and raises
it through the bindings' one mapping; each case says, independently of the bindings, the
class, its built-in base, the message the core's format gives and the attributes. The
variants are also read from the core's source, so a new variant without a case (and a
mapping) fails here.
"""

from __future__ import annotations

import inspect
import io
import math
import pickle
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import bearingrs as br
from bearingrs import _core, errors

CORE_SRC = Path(__file__).resolve().parents[1] / "crates" / "bearing-core" / "src"


def core_error_variants() -> set[str]:
    """The variant names of ``pub enum CoreError``, read from the core's source."""
    for path in sorted(CORE_SRC.rglob("*.rs")):
        text = path.read_text(encoding="utf-8")
        start = text.find("pub enum CoreError {")
        if start < 0:
            continue
        body = text[start : text.index("\n}", start)]
        # Variants sit at one indent; fields, docs and #[error] arguments deeper or marked.
        return set(re.findall(r"^    ([A-Z]\w*)\s*[{(,]", body, flags=re.MULTILINE))
    raise AssertionError(f"no `pub enum CoreError` under {CORE_SRC}")


@dataclass(frozen=True)
class Case:
    variant: str
    fields: dict[str, Any]
    cls: type[BaseException]
    builtin: type[BaseException]
    message: str
    attributes: dict[str, Any] = field(default_factory=dict)
    # Sample times of the partial trajectory, for the variants that carry one.
    partial_t: list[float] | None = None


CASES = [
    Case(
        "InvalidInput",
        {"field": "bearings[3]", "message": "has length 0; expected a non-zero vector"},
        br.InvalidInput,
        ValueError,
        "bearings[3]: has length 0; expected a non-zero vector",
        {"field": "bearings[3]"},
    ),
    Case(
        "AssumptionViolated",
        {"assumption": "Assumption 1 (B_ff nonsingular)", "message": "lambda_min = 0"},
        br.AssumptionViolated,
        ValueError,
        "Assumption 1 (B_ff nonsingular): lambda_min = 0",
        {"assumption": "Assumption 1 (B_ff nonsingular)"},
    ),
    Case(
        "Riccati",
        {"message": "(S, F) is not detectable"},
        br.RiccatiError,
        ValueError,
        "Riccati equation: (S, F) is not detectable",
    ),
    Case(
        "Numerical",
        {"routine": "lanczos", "message": "no convergence in 300 products"},
        br.NumericalError,
        ArithmeticError,
        "lanczos: no convergence in 300 products",
        {"routine": "lanczos"},
    ),
    Case(
        "Diverged",
        {"time": 1.5, "follower": 3, "suggested_dt": 0.001, "partial_t": [0.0, 0.5, 1.0]},
        br.SimulationDiverged,
        ArithmeticError,
        "simulation diverged at t = 1.5: the state of follower 3 is not finite; "
        "a step of dt <= 1.000e-3 should be stable",
        {"time": 1.5, "follower": 3, "suggested_dt": 0.001, "result": None},
        partial_t=[0.0, 0.5, 1.0],
    ),
    Case(
        "Interrupted",
        {"time": 0.25, "partial_t": [0.0, 0.125]},
        br.SimulationInterrupted,
        KeyboardInterrupt,
        "simulation interrupted at t = 0.25",
        {"time": 0.25, "result": None},
        partial_t=[0.0, 0.125],
    ),
    Case(
        "OutOfMemory",
        {"field": "sample_every", "bytes": 3_000_000_000, "available": 1_500_000_000},
        br.OutOfMemory,
        MemoryError,
        "sample_every: out of memory: 3.000 GB needed, 1.500 GB available to this process",
        {"field": "sample_every", "bytes": 3_000_000_000, "available": 1_500_000_000},
    ),
    # Without a Python error kept by the caller, a stop is a plain KeyboardInterrupt.
    Case(
        "Cancelled",
        {"routine": "check"},
        KeyboardInterrupt,
        KeyboardInterrupt,
        "check: stopped by the caller",
    ),
]

EXTRA_CASES = [
    Case(
        "OutOfMemory",
        {"field": "dim", "bytes": 2_500_000, "available": None},
        br.OutOfMemory,
        MemoryError,
        "dim: out of memory: 0.003 GB needed",
        {"field": "dim", "bytes": 2_500_000, "available": None},
    ),
]


def raised(case: Case) -> BaseException:
    with pytest.raises(BaseException) as info:
        _core._raise_core_error(case.variant, **case.fields)
    return info.value


def test_every_core_error_variant_has_a_case_and_a_mapping():
    variants = core_error_variants()
    assert len(variants) >= 8, variants
    assert {c.variant for c in CASES} == variants
    assert set(_core._CORE_ERROR_VARIANTS) == variants


@pytest.mark.parametrize("case", CASES + EXTRA_CASES, ids=lambda c: c.variant)
def test_variant_maps_to_its_class_builtin_message_and_fields(case):
    exc = raised(case)
    assert type(exc) is case.cls
    assert isinstance(exc, case.builtin)
    if case.cls is not KeyboardInterrupt:
        assert isinstance(exc, br.BearingError)
        assert case.cls.__bases__ == (br.BearingError, case.builtin)
    else:
        assert not isinstance(exc, br.BearingError)
    assert str(exc) == case.message
    assert exc.args == (case.message,)
    for name, want in case.attributes.items():
        got = getattr(exc, name)
        assert got == want and type(got) is type(want), (name, got, want)


@pytest.mark.parametrize("case", [c for c in CASES if c.partial_t], ids=lambda c: c.variant)
def test_partial_trajectory_crosses_as_arrays(case):
    exc = raised(case)
    partial = exc.partial
    assert case.partial_t is not None
    k = len(case.partial_t)
    # 2 agents in the plane, 1 follower with 1 parameter, leader system of dimension 1.
    np.testing.assert_array_equal(partial["t"], case.partial_t)
    shapes = {
        "q": (k, 2, 2),
        "qdot": (k, 2, 2),
        "target": (k, 2, 2),
        "eta": (k, 1),
        "eta_hat": (k, 1, 1),
        "s": (k, 1, 2),
        "tau": (k, 1, 2),
        "theta_hat_stacked": (k, 1),
        "position_error": (k, 1),
        "min_distance": (k,),
        "V1": (k,),
        "V2": (k,),
    }
    for name, shape in shapes.items():
        assert partial[name].shape == shape, name
        assert partial[name].dtype == np.float64, name
    np.testing.assert_array_equal(partial["n_params"], [1])


@pytest.mark.parametrize(
    "case", [c for c in CASES if c.cls is not KeyboardInterrupt], ids=lambda c: c.variant
)
def test_mapped_errors_pickle_with_their_fields(case):
    # Campaign workers send errors back to the parent process by pickle. An empty dispatch
    # table keeps to the classes' own pickling: importing dask or distributed (other tests
    # do) registers tblib's reducers for every exception class in the process.
    exc = raised(case)
    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer)
    pickler.dispatch_table = {}
    pickler.dump(exc)
    back = pickle.loads(buffer.getvalue())
    assert type(back) is case.cls and str(back) == case.message
    for name, want in case.attributes.items():
        assert getattr(back, name) == want, name


CLASSES = {
    "BearingError": (Exception,),
    "InvalidInput": ("BearingError", ValueError),
    "AssumptionViolated": ("BearingError", ValueError),
    "RiccatiError": ("BearingError", ValueError),
    "NumericalError": ("BearingError", ArithmeticError),
    "SimulationDiverged": ("BearingError", ArithmeticError),
    "SimulationInterrupted": ("BearingError", KeyboardInterrupt),
    "OutOfMemory": ("BearingError", MemoryError),
    "InternalError": ("BearingError", RuntimeError),
}


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_errors_module_reexports_the_bindings_classes(name):
    cls = getattr(errors, name)
    assert cls is getattr(_core, name) is getattr(br, name)
    bases = tuple(getattr(errors, b) if isinstance(b, str) else b for b in CLASSES[name])
    assert cls.__bases__ == bases
    assert cls.__module__ == "bearingrs.errors" and cls.__qualname__ == name
    assert inspect.getdoc(cls)


def test_classes_created_in_python_read_the_documented_defaults():
    diverged = br.SimulationDiverged("diverged")
    assert math.isnan(diverged.time) and math.isnan(diverged.suggested_dt)
    assert diverged.follower == -1 and diverged.partial is None and diverged.result is None
    interrupted = br.SimulationInterrupted("stopped")
    assert math.isnan(interrupted.time) and interrupted.partial is None
    assert interrupted.result is None
    memory = br.OutOfMemory("dim: out of memory")
    assert (memory.field, memory.bytes, memory.available) == ("", 0, None)
    assert br.AssumptionViolated("a").assumption == ""
    assert br.NumericalError("n").routine == ""


def test_invalid_input_reads_its_field_from_the_message_unless_given():
    exc = br.InvalidInput("k_s[2]: not symmetric")
    assert exc.field == "k_s[2]" and exc.args == ("k_s[2]: not symmetric",)
    exc = br.InvalidInput("no colon here")
    assert exc.field == "no colon here"
    exc = br.InvalidInput("dt: 0; expected > 0", field="options.dt")
    assert exc.field == "options.dt" and exc.args == ("dt: 0; expected > 0",)
    exc = br.InvalidInput()
    assert exc.field == "" and exc.args == ("",)
    # A subclass defined in Python runs through the same constructor.
    file_error = errors.InvalidFile("runs[4]: bad line", path="runs.jsonl", line=4)
    assert file_error.field == "runs[4]" and file_error.line == 4
    assert str(file_error) == "runs[4]: bad line"
    assert isinstance(file_error, br.InvalidInput) and isinstance(file_error, ValueError)


def test_unknown_variant_is_refused():
    with pytest.raises(ValueError, match="unknown CoreError variant"):
        _core._raise_core_error("NoSuchVariant")
    with pytest.raises(ValueError, match="field: missing"):
        _core._raise_core_error("InvalidInput", message="x")
