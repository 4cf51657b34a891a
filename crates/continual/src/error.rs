//! The crate's one error type.

use thiserror::Error;

/// An error of a continual-learning run.
#[derive(Debug, Error)]
pub enum Error {
    /// Invalid configuration; the message names the field.
    #[error("config: {0}")]
    Config(String),
    /// A task name no task set knows.
    #[error("unknown task {name:?}; known tasks: {known}")]
    UnknownTask {
        /// The name given.
        name: String,
        /// Comma-separated known names.
        known: String,
    },
    /// The results directory holds a run with another configuration.
    #[error("{dir}: holds a run with a different config ({diff}); use another --out or delete it")]
    ResumeMismatch {
        /// Results directory.
        dir: std::path::PathBuf,
        /// Fields that differ.
        diff: String,
    },
    /// A stored state (checkpoint, buffer) is inconsistent.
    #[error("state: {0}")]
    State(String),
    /// The RL core failed.
    #[error(transparent)]
    Rl(#[from] rl::RlError),
    /// An environment failed.
    #[error("environment: {0}")]
    Env(#[source] rl::EnvError),
    /// Plotting failed.
    #[error("plot: {0}")]
    Plot(#[from] report::Error),
    /// File I/O.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: std::path::PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// JSON (de)serialisation.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// Result alias for this crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Error::Io { path: path.to_path_buf(), source }
    }
}
