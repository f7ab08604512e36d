//! One error type for everything a user can get wrong (SPEC "bad input").
//!
//! Policy, as in the crates we learn from: user input (files, flags, values) that is
//! malformed or physically impossible is an [`Error`] naming the file, line and field;
//! a solver that does not converge is a *status*, not an error; a broken internal
//! invariant is a bug and may panic.

use std::path::PathBuf;

/// Everything that can go wrong with user input or output files.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A TOML/JSON file that does not parse, or has an unknown key or a wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A parameter with an impossible value; `key` is its dotted path (e.g. `body.mass_kg`).
    #[error("{file}: invalid value for `{key}`: {message}")]
    Invalid { file: String, key: String, message: String },
    /// A CSV (cycle, loss map) with a bad row; `line` is 1-based as an editor shows it.
    #[error("{file}: line {line}: {message}")]
    Csv { file: String, line: usize, message: String },
    /// A name (cycle, strategy, road, scenario) that does not exist.
    #[error("unknown {what} `{name}`; known: {known}")]
    Unknown {
        what: &'static str,
        name: String,
        known: String,
    },
    /// A run whose physics check failed (e.g. the energy balance does not close).
    #[error("{0}")]
    Physics(String),
    /// Any other invalid request (bad flag combination, impossible horizon...).
    #[error("{0}")]
    Usage(String),
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for an [`Error::Invalid`].
    pub fn invalid(file: &str, key: &str, message: impl Into<String>) -> Self {
        Error::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Shorthand for an [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
