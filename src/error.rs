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
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A TOML/JSON file that does not parse, or has an unknown key or a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message (with line and column where it gives them).
        message: String,
    },
    /// A parameter with an impossible value; `key` is its dotted path (e.g. `body.mass_kg`).
    #[error("{file}: invalid value for `{key}`: {message}")]
    Invalid {
        /// The file (or `defaults`, `command line`).
        file: String,
        /// Dotted path of the parameter.
        key: String,
        /// What is wrong with the value.
        message: String,
    },
    /// A CSV (cycle, loss map) with a bad row; `line` is 1-based as an editor shows it.
    #[error("{file}: line {line}: {message}")]
    Csv {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong on that line.
        message: String,
    },
    /// A name (cycle, strategy, road, scenario) that does not exist.
    #[error("unknown {what} `{name}`; known: {known}")]
    Unknown {
        /// What kind of name (`cycle`, `strategy`, ...).
        what: &'static str,
        /// The name given.
        name: String,
        /// The names that exist, comma-separated.
        known: String,
    },
    /// A run whose physics check failed (e.g. the energy balance does not close).
    #[error("{0}")]
    Physics(String),
    /// Runs of a suite that failed (each with its error), the others having been written.
    #[error("{count} run(s) failed:\n{details}")]
    RunsFailed {
        /// How many runs failed.
        count: usize,
        /// One line per failed run: `scenario/strategy: error`.
        details: String,
    },
    /// An output that could not be formatted (a time series or table the CSV writer refused).
    #[error("cannot format {what}: {message}")]
    Output {
        /// Which output.
        what: &'static str,
        /// The writer's message.
        message: String,
    },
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
