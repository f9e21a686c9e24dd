//! The one mapping of the core's `Error` to Python exceptions, total over its variants.
//!
//! User errors: `Value` and `Parse` -> ValueError, `Io` -> OSError; a cancelled render ->
//! KeyboardInterrupt; a fault of phongtrace itself (`Internal`: a panic, a lost worker) ->
//! RuntimeError. TypeError is raised before the core sees a value, by the conversions of
//! `convert.rs` (PyO3's extraction), so no variant maps to it.

use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

use crate::error::Error;

/// The Python exception class of `e`, with its message.
pub(crate) fn to_py(e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::Value { .. } | Error::Parse { .. } => PyValueError::new_err(message),
        Error::Io { .. } => PyOSError::new_err(message),
        Error::Cancelled => PyKeyboardInterrupt::new_err(message),
        Error::Internal { .. } => PyRuntimeError::new_err(message),
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        to_py(e)
    }
}

#[cfg(test)]
mod tests {
    use pyo3::prelude::*;

    use super::*;

    #[test]
    fn every_variant_maps_to_its_exception_with_its_message() {
        let path = || "a.obj".to_string();
        let cases = [
            (
                Error::value("spp", "must be >= 1, got 0"),
                "ValueError",
                "spp must be >= 1, got 0",
            ),
            (
                Error::Parse {
                    path: path(),
                    message: "line 3: bad face".into(),
                },
                "ValueError",
                "a.obj: line 3: bad face",
            ),
            (
                Error::Io {
                    path: path(),
                    message: "no such file".into(),
                },
                "OSError",
                "a.obj: no such file",
            ),
            (Error::Cancelled, "KeyboardInterrupt", "render cancelled"),
            (
                Error::internal("render", "the render thread stopped unexpectedly"),
                "RuntimeError",
                "render: the render thread stopped unexpectedly",
            ),
        ];
        Python::initialize();
        Python::attach(|py| {
            for (error, class, message) in cases {
                let e = to_py(error);
                assert_eq!(e.get_type(py).name().unwrap().to_string(), class);
                assert_eq!(e.value(py).to_string(), message);
            }
        });
    }
}
