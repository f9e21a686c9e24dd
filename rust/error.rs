//! The one error type of the core, and its `Result` alias.
//!
//! Every variant carries the numbers a user needs to find the problem. User errors (`Value`,
//! `Parse`, `Io`) are told apart from faults of phongtrace itself (`Internal`);
//! `python/error.rs` maps each variant to one Python exception class (ValueError, OSError,
//! RuntimeError, KeyboardInterrupt). A value of the wrong Python type never reaches the core:
//! the bindings' conversions (`python/convert.rs`) raise TypeError for it. The hot loop never
//! returns an error: everything is validated once, in `scene/` and `render/plan.rs`.

use thiserror::Error;

/// Everything that can go wrong between a user's description and a rendered frame.
#[derive(Debug, Error)]
pub enum Error {
    /// A value is outside its allowed range or malformed (maps to ValueError).
    /// Shown as `name must ...` when the message states a rule, else `name: message`.
    #[error("{name}{} {message}", if message.starts_with("must") { "" } else { ":" })]
    Value {
        /// The argument or field at fault, as the user spelled it.
        name: String,
        /// What was expected and what was got.
        message: String,
    },
    /// A file could not be opened or read (maps to OSError).
    #[error("{path}: {message}")]
    Io {
        /// The path as given.
        path: String,
        /// What the operating system or reader said.
        message: String,
    },
    /// A file was read but its contents are malformed (maps to ValueError).
    #[error("{path}: {message}")]
    Parse {
        /// The path as given.
        path: String,
        /// What is wrong and where.
        message: String,
    },
    /// The render was cancelled from outside (Ctrl-C in Python; maps to KeyboardInterrupt).
    #[error("render cancelled")]
    Cancelled,
    /// A fault of phongtrace, not of the input: a panic caught in a render job, a worker that
    /// stopped, an output buffer of the wrong size (maps to RuntimeError).
    #[error("{name}: {message}")]
    Internal {
        /// The operation that failed.
        name: String,
        /// What went wrong, and that it is a bug to report.
        message: String,
    },
}

impl Error {
    /// A `Value` error for argument `name`.
    pub fn value(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Value {
            name: name.into(),
            message: message.into(),
        }
    }

    /// An `Internal` fault of operation `name`.
    pub fn internal(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Internal {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;
