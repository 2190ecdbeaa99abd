//! The Python exception classes the bindings raise, declared here and re-exported by
//! `bearingrs/errors.py`.
//!
//! `BearingError` is pyo3's `create_exception!`. Every other class derives from both
//! `BearingError` and a built-in (`except ValueError` keeps working), and
//! `create_exception!` takes one base: [`bearing_exception!`] creates those classes with
//! both bases, as `class InvalidInput(BearingError, ValueError)` does in Python, so the
//! classes Rust raises are the very classes users catch (a Python subclass adding the
//! built-in would not be what Rust raises, and a class cannot gain a base once made;
//! `InvalidInput`'s constructor is here too for that reason). The classes name
//! `bearingrs.errors` as their module, where users import them from, so tracebacks and
//! pickles read `bearingrs.errors.InvalidInput`.

use pyo3::create_exception;
use pyo3::exceptions::{
    PyArithmeticError, PyException, PyKeyboardInterrupt, PyMemoryError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PySuper, PyType};

/// The module every class names as its own.
const MODULE: &str = "bearingrs.errors";

/// Python's `None`, for class-level defaults of attributes that may be unset.
const UNSET: Option<u8> = None;

create_exception!(
    bearingrs.errors,
    BearingError,
    PyException,
    "Base class of every bearingrs error."
);

/// Declares `$name`, a Python exception class with bases `(BearingError, $builtin)`, the
/// docstring `$doc` and class-level defaults `attribute = value` (what an instance created
/// in Python, without the core's fields, reads). `$name($builtin) with f` gives the class
/// `__init__ = f(py)`. The class is created once, when [`register`] adds it to the module.
macro_rules! bearing_exception {
    (
        $name:ident($builtin:ty) $(with $init:path)?, $doc:literal
        $(, $attribute:ident = $value:expr)* $(,)?
    ) => {
        #[doc = $doc]
        pub struct $name;

        impl ExceptionClass for $name {
            const NAME: &'static str = stringify!($name);

            fn type_object(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
                static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
                TYPE.get_or_try_init(py, || {
                    let namespace = PyDict::new(py);
                    namespace.set_item("__doc__", $doc)?;
                    $(namespace.set_item("__init__", $init(py)?)?;)?
                    $(namespace.set_item(stringify!($attribute), $value)?;)*
                    new_class(py, stringify!($name), py.get_type::<$builtin>(), namespace)
                })
                .map(|class| class.bind(py).clone())
            }
        }
    };
}

/// A class declared by [`bearing_exception!`].
pub trait ExceptionClass {
    /// The class's name, in `bearingrs.errors` and `bearingrs._core`.
    const NAME: &'static str;
    /// The Python class, created on first use.
    fn type_object(py: Python<'_>) -> PyResult<Bound<'_, PyType>>;
}

/// `type(name, (BearingError, builtin), namespace)`: what `PyErr_NewException` does with a
/// tuple of bases, without unsafe code.
fn new_class<'py>(
    py: Python<'py>,
    name: &str,
    builtin: Bound<'py, PyType>,
    namespace: Bound<'py, PyDict>,
) -> PyResult<Py<PyType>> {
    namespace.set_item("__module__", MODULE)?;
    namespace.set_item("__qualname__", name)?;
    let bases = (py.get_type::<BearingError>(), builtin);
    let class = py.get_type::<PyType>().call1((name, bases, namespace))?;
    Ok(class.cast_into::<PyType>()?.unbind())
}

bearing_exception!(
    InvalidInput(PyValueError) with invalid_input_init_method,
    "An argument is malformed. ``field`` names it (with an index where it applies), e.g.
``bearings[3]``; the message starts with it: ``\"bearings[3]: ...\"``.",
    field = "",
);

bearing_exception!(
    AssumptionViolated(PyValueError),
    "One of the paper's assumptions fails, so the design does not apply.",
    assumption = "",
);

bearing_exception!(
    RiccatiError(PyValueError),
    "``P S^T + S P - P F^T F P + I = 0`` has no acceptable solution.",
);

bearing_exception!(
    NumericalError(PyArithmeticError),
    "A linear-algebra routine failed or hit its iteration bound.",
    routine = "",
);

bearing_exception!(
    SimulationDiverged(PyArithmeticError),
    "The state became non-finite.

Attributes: ``time``, ``follower`` (user numbering), ``suggested_dt`` and ``result``,
the :class:`bearingrs.Result` with the samples computed before the divergence.",
    time = f64::NAN,
    follower = -1,
    suggested_dt = f64::NAN,
    partial = UNSET,
    result = UNSET,
);

bearing_exception!(
    SimulationInterrupted(PyKeyboardInterrupt),
    "The run was stopped (Ctrl-C); ``result`` holds the samples computed so far.",
    time = f64::NAN,
    partial = UNSET,
    result = UNSET,
);

bearing_exception!(
    OutOfMemory(PyMemoryError),
    "The memory a request needs cannot be had (free memory, ``ulimit -v``, the cgroup's
limit), checked before allocating. ``field`` names the argument whose size asked for it,
``bytes`` is the request and ``available`` what the process could still get (``None``
where the system does not say).",
    field = "",
    bytes = 0,
    available = UNSET,
);

bearing_exception!(
    InternalError(PyRuntimeError),
    "A bug in bearingrs (a Rust panic caught at the boundary). Please report it.",
);

/// `InvalidInput(message="", field=None)` (a missing or `None` message is `""`). Every
/// message is "field: problem"; without an explicit `field` it is read back from the
/// message, so errors raised in Python carry their field as the core's do (the core also
/// sets it explicitly).
#[pyfunction]
#[pyo3(
    signature = (exc, /, message = None, field = None),
    text_signature = "(self, /, message='', field=None)"
)]
fn invalid_input_init<'py>(
    exc: &Bound<'py, PyAny>,
    message: Option<Bound<'py, PyAny>>,
    field: Option<Bound<'py, PyAny>>,
) -> PyResult<()> {
    let py = exc.py();
    let message = match message {
        Some(m) => m,
        None => "".into_pyobject(py)?.into_any(),
    };
    // `super(InvalidInput, exc)`, so a subclass's cooperative `__init__` chain runs on
    let class = InvalidInput::type_object(py)?;
    PySuper::new(&class, exc)?.call_method1("__init__", (&message,))?;
    let field = match field {
        Some(f) => f,
        None => message.call_method1("split", (": ", 1))?.get_item(0)?,
    };
    exc.setattr("field", field)
}

/// [`invalid_input_init`] as a method: a function written in Rust does not bind `self`
/// when read from a class, and `functools.partialmethod` makes it do so (the standard
/// library's documented way for a callable that is not a descriptor).
fn invalid_input_init_method(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let function = wrap_pyfunction!(invalid_input_init, py)?;
    py.import("functools")?
        .getattr("partialmethod")?
        .call1((function,))
}

/// An instance of the class `E` with `message`, as Python's `E(message)` builds it.
pub fn instance<'py, E: ExceptionClass>(
    py: Python<'py>,
    message: String,
) -> PyResult<Bound<'py, PyAny>> {
    E::type_object(py)?.call1((message,))
}

/// Adds every class to the module under its own name.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    fn add<E: ExceptionClass>(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add(E::NAME, E::type_object(m.py())?)
    }
    m.add("BearingError", m.py().get_type::<BearingError>())?;
    add::<InvalidInput>(m)?;
    add::<AssumptionViolated>(m)?;
    add::<RiccatiError>(m)?;
    add::<NumericalError>(m)?;
    add::<SimulationDiverged>(m)?;
    add::<SimulationInterrupted>(m)?;
    add::<OutOfMemory>(m)?;
    add::<InternalError>(m)
}
