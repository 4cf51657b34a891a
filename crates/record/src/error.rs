//! The error type of the recording library.

use std::path::PathBuf;

/// Everything that can go wrong while recording, reading, repairing or playing.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("I/O: {0}")]
    Stream(#[from] std::io::Error),
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("{path}: not an MCAP file (the first 8 bytes are not the MCAP magic)")]
    NotMcap { path: PathBuf },
    #[error("{path}: empty file (0 bytes), not an MCAP recording")]
    Empty { path: PathBuf },
    #[error("unknown message type {0:?}: not a crl_msgs or standard type this build knows (see crl_msgs::ALL_TYPES)")]
    UnknownType(String),
    #[error("topic {topic:?} was added as {existing} and is now written as {requested}")]
    TypeMismatch { topic: String, existing: String, requested: String },
    #[error("invalid topic pattern {0:?}: patterns are topic names with `*` (any characters) wildcards")]
    BadPattern(String),
    #[error("topic pattern `{pattern}` matches no topic of the graph ({known})")]
    NoMatch { pattern: String, known: String },
    #[error("CDR of {type_name} on {topic}: {source}")]
    Cdr {
        topic: String,
        type_name: String,
        #[source]
        source: crl_msgs::Error,
    },
    #[error("{path}: {what}")]
    Corrupt { path: PathBuf, what: String },
    #[error("rosbag2 metadata: {0}")]
    Yaml(#[from] serde_yaml_ng::Error),
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("synthetic data for {type_name}: {what}")]
    Synth { type_name: String, what: String },
    #[error("play sink failed on {topic}: {what}")]
    Sink { topic: String, what: String },
    #[error("invalid configuration: {0}")]
    Config(String),
}

/// Results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Attaches a path to an I/O error.
pub(crate) trait IoContext<T> {
    fn at(self, path: &std::path::Path) -> Result<T>;
}

impl<T> IoContext<T> for std::io::Result<T> {
    fn at(self, path: &std::path::Path) -> Result<T> {
        self.map_err(|source| Error::Io { path: path.to_path_buf(), source })
    }
}
