//! Errors of the recorder node and its benchmark.

use std::path::PathBuf;

/// What can go wrong recording over DDS.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// DDS, names or parameters (crates/transport).
    #[error(transparent)]
    Transport(#[from] transport::Error),
    /// Writing, reading or replaying the MCAP file (crates/record).
    #[error(transparent)]
    Record(#[from] record::Error),
    /// A parameter with a value the node cannot use.
    #[error("parameter `{name}`: {reason}")]
    Param { name: String, reason: String },
    /// CDR that does not decode as the type it is recorded as.
    #[error("topic {topic}: CDR does not decode as {type_name}: {source}")]
    Cdr {
        topic: String,
        type_name: String,
        #[source]
        source: crl_msgs::Error,
    },
    /// The output path cannot be used.
    #[error("output {path}: {reason}")]
    Output { path: PathBuf, reason: String },
    /// A thread of the benchmark failed.
    #[error("{0}")]
    Bench(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
