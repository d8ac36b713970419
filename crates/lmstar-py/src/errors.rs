//! Every Python exception type of lmstar, and the one conversion from [`CoreError`].
//!
//! | Python type | bases | raised for |
//! |---|---|---|
//! | `LmstarError` | `Exception` | base of everything below |
//! | `InvalidInputError` | `LmstarError`, `ValueError` | malformed files, invalid instances, bad arguments, wrong array shapes |
//! | `PolicyError` | `LmstarError`, `RuntimeError` | an individual policy (a Python callable) that returned something unusable |
//! | `LmstarIOError` | `LmstarError`, `OSError` | a file that cannot be read or written |
//!
//! The types are created once, with `type(name, bases, namespace)`, because PyO3's
//! `create_exception!` takes a single base and these need two (so callers can catch
//! `ValueError` or `OSError` naturally).

use lmstar_core::CoreError;
use pyo3::exceptions::{PyException, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// The Python module the exception types claim to live in (they are re-exported there).
const PUBLIC_MODULE: &str = "lmstar";

struct ExceptionTypes {
    base: Py<PyType>,
    invalid_input: Py<PyType>,
    policy: Py<PyType>,
    io: Py<PyType>,
}

static TYPES: PyOnceLock<ExceptionTypes> = PyOnceLock::new();

fn new_type<'py>(py: Python<'py>, name: &str, doc: &str, bases: Vec<Bound<'py, PyType>>) -> PyResult<Py<PyType>> {
    let namespace = PyDict::new(py);
    namespace.set_item("__module__", PUBLIC_MODULE)?;
    namespace.set_item("__doc__", doc)?;
    let bases = PyTuple::new(py, bases)?;
    let ty = py.get_type::<PyType>().call1((name, bases, namespace))?;
    Ok(ty.cast_into::<PyType>()?.unbind())
}

fn types(py: Python<'_>) -> PyResult<&'static ExceptionTypes> {
    TYPES.get_or_try_init(py, || {
        let base = new_type(
            py,
            "LmstarError",
            "Base class of every error raised by lmstar.",
            vec![py.get_type::<PyException>()],
        )?;
        let invalid_input = new_type(
            py,
            "InvalidInputError",
            "Bad input: a malformed map/scenario/result file, an invalid instance (blocked, \
             out-of-bounds or duplicate starts/goals, unreachable goals), an argument out of \
             range, or an array of the wrong shape or dtype.",
            vec![base.bind(py).clone(), py.get_type::<PyValueError>()],
        )?;
        let policy = new_type(
            py,
            "PolicyError",
            "An individual policy failed or returned something unusable (wrong shape, dtype or \
             action values).",
            vec![base.bind(py).clone(), py.get_type::<PyRuntimeError>()],
        )?;
        let io = new_type(
            py,
            "LmstarIOError",
            "A file could not be read or written.",
            vec![base.bind(py).clone(), py.get_type::<PyOSError>()],
        )?;
        Ok(ExceptionTypes { base, invalid_input, policy, io })
    })
}

/// Adds the exception types to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let t = types(py)?;
    m.add("LmstarError", t.base.bind(py))?;
    m.add("InvalidInputError", t.invalid_input.bind(py))?;
    m.add("PolicyError", t.policy.bind(py))?;
    m.add("LmstarIOError", t.io.bind(py))?;
    Ok(())
}

/// The error type of every binding function: a core error, a message about bad input found
/// while converting arguments, or a Python exception to pass through unchanged (for example
/// one raised by a policy callable).
#[derive(Debug)]
pub enum Error {
    /// An error of the core crate.
    Core(CoreError),
    /// Bad input found in this crate (wrong shape, dtype, type...): an `InvalidInputError`.
    Invalid(String),
    /// A Python exception, re-raised as it is.
    Py(PyErr),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Shorthand for [`Error::Invalid`].
pub fn invalid(msg: impl Into<String>) -> Error {
    Error::Invalid(msg.into())
}

impl From<CoreError> for Error {
    fn from(e: CoreError) -> Self {
        Error::Core(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Py(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        Python::attach(|py| e.into_pyerr(py))
    }
}

impl Error {
    fn into_pyerr(self, py: Python<'_>) -> PyErr {
        let t = match types(py) {
            Ok(t) => t,
            Err(e) => return e,
        };
        match self {
            Error::Py(e) => e,
            Error::Invalid(msg) => PyErr::from_type(t.invalid_input.bind(py).clone(), msg),
            Error::Core(e) => match e {
                CoreError::Parse { .. } | CoreError::InvalidInstance(_) | CoreError::InvalidArgument(_) => {
                    PyErr::from_type(t.invalid_input.bind(py).clone(), e.to_string())
                }
                CoreError::Policy(_) => PyErr::from_type(t.policy.bind(py).clone(), e.to_string()),
                CoreError::Cancelled => pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string()),
                CoreError::Io { path, source } => {
                    let ty = t.io.bind(py).clone();
                    let filename = path.display().to_string();
                    match source.raw_os_error() {
                        // OSError(errno, strerror, filename): str() is "[Errno 2] No such file ...: 'x'"
                        // and `filename` / `errno` are set, like any OSError.
                        Some(errno) => {
                            let strerror = py
                                .import("os")
                                .and_then(|os| os.call_method1("strerror", (errno,)))
                                .and_then(|s| s.extract::<String>())
                                .unwrap_or_else(|_| source.to_string());
                            PyErr::from_type(ty, (errno, strerror, filename))
                        }
                        None => PyErr::from_type(ty, format!("{filename}: {source}")),
                    }
                }
            },
        }
    }
}
