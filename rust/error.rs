//! The one error type of the core, and its `Result` alias.
//!
//! Every variant carries the numbers a user needs to find the problem; `python.rs` maps each
//! variant to one Python exception class (ValueError, TypeError or OSError). The hot loop never
//! returns an error: everything is validated once, in `scene.rs`, `mesh.rs` and `camera.rs`.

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
}

impl Error {
    /// A `Value` error for argument `name`.
    pub fn value(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Value {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;
