//! [`ScenarioError`]: why a scenario file cannot be used, naming the file and the dotted key.

use std::path::PathBuf;

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not have the scenario's shape (unknown key,
    /// missing key, wrong type).
    #[error("{file}: key `{key}`: {reason}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// Dotted path of the key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A value that parses but is impossible (negative mass, empty wayset, ...).
    #[error("{file}: key `{key}`: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl ScenarioError {
    /// The dotted key the error is about.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Io { .. } => None,
            Self::Parse { key, .. } | Self::Invalid { key, .. } => Some(key),
        }
    }
}
