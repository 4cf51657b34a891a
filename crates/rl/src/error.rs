//! The crate's one error type.

use thiserror::Error;

/// An error from the RL core.
#[derive(Debug, Error)]
pub enum RlError {
    /// A tensor is missing from a weights file.
    #[error("weights: tensor `{name}` is missing")]
    MissingTensor {
        /// Expected tensor name.
        name: String,
    },
    /// A weights file has a tensor this network does not have.
    #[error("weights: unexpected tensor `{name}`")]
    UnexpectedTensor {
        /// Name found in the file.
        name: String,
    },
    /// A tensor's shape differs from the network's.
    #[error("weights: tensor `{name}` has shape {found:?}, expected {expected:?}")]
    ShapeMismatch {
        /// Tensor name.
        name: String,
        /// Shape the network needs.
        expected: Vec<usize>,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// A tensor is not stored as f32.
    #[error("weights: tensor `{name}` has dtype {found}, expected F32")]
    DtypeMismatch {
        /// Tensor name.
        name: String,
        /// Dtype in the file.
        found: String,
    },
    /// The safetensors container itself is malformed.
    #[error("weights: {0}")]
    Safetensors(#[from] safetensors::SafeTensorError),
    /// Metadata in a weights file is missing or unreadable.
    #[error("weights metadata: {0}")]
    Metadata(String),
    /// A checkpoint was written with another configuration.
    #[error("checkpoint config mismatch: {0}")]
    ConfigMismatch(String),
    /// A non-finite value reached the learner.
    #[error("non-finite {what} at env step {step}")]
    NonFinite {
        /// Which quantity (observation, reward, action, next observation).
        what: &'static str,
        /// Env step counter when it was seen.
        step: u64,
    },
    /// A loss or parameter became non-finite during an update.
    #[error("non-finite {what} in update {update}")]
    Diverged {
        /// Which quantity.
        what: &'static str,
        /// Update counter.
        update: u64,
    },
    /// A value has the wrong length (observation, action).
    #[error("{what}: length {found}, expected {expected}")]
    BadLength {
        /// What was checked.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Found length.
        found: usize,
    },
    /// Invalid configuration.
    #[error("invalid config: {0}")]
    Config(String),
    /// The environment failed.
    #[error("environment: {0}")]
    Env(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// A caller's [`TrainHooks`](crate::TrainHooks) failed (e.g. an evaluation video).
    #[error("training hook: {0}")]
    Hook(#[source] Box<dyn std::error::Error + Send + Sync>),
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
    /// The candle reference path failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
}

/// Result alias for this crate.
pub type Result<T> = std::result::Result<T, RlError>;

impl RlError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        RlError::Io { path: path.to_path_buf(), source }
    }
}
