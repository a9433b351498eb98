//! Errors of the runtime. Every user-input error is one line that names the
//! offending field (or `file:line`) and what is allowed.

use std::path::PathBuf;

/// A runtime error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration key that does not exist.
    #[error("unknown key '{key}'; allowed keys here: {allowed}")]
    UnknownKey {
        /// Dotted path of the key.
        key: String,
        /// The keys allowed at that level.
        allowed: String,
    },
    /// A configuration value outside its allowed range or of the wrong type.
    #[error("invalid value for '{key}': {reason}")]
    InvalidValue {
        /// Dotted path of the key.
        key: String,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// A `--set` argument that is not `key=value`.
    #[error("invalid --set '{arg}': expected key=value, e.g. quadrotor.m=0.7")]
    BadSetArgument {
        /// The argument as given.
        arg: String,
    },
    /// A syntax error in a file (TOML configuration or CSV trajectory).
    #[error("{}:{line}: {reason}", file.display())]
    FileLine {
        /// The file.
        file: PathBuf,
        /// One-based line number.
        line: usize,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// A file that cannot be read or written.
    #[error("{}: {reason}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's message.
        reason: String,
    },
    /// An unknown controller name.
    #[error("unknown controller '{name}'; allowed: {allowed}")]
    UnknownController {
        /// The name given.
        name: String,
        /// The names allowed.
        allowed: String,
    },
    /// An unknown scenario name.
    #[error("unknown scenario '{name}'; allowed: {allowed}")]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The names allowed.
        allowed: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidValue`].
    pub fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidValue {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(file: impl Into<PathBuf>, e: &std::io::Error) -> Self {
        Error::Io {
            file: file.into(),
            reason: e.to_string(),
        }
    }
}

/// Result with the runtime's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
