//! Errors of the live view node.

use std::net::SocketAddr;

/// What can go wrong serving the graph to Foxglove.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// DDS, names or parameters (crates/transport).
    #[error(transparent)]
    Transport(#[from] transport::Error),
    /// Topic patterns (crates/record's filter).
    #[error(transparent)]
    Record(#[from] record::Error),
    /// A parameter with a value the node cannot use.
    #[error("parameter `{name}`: {reason}")]
    Param { name: String, reason: String },
    /// The WebSocket port cannot be opened.
    #[error("cannot listen on {address}: {source} (another live view on that port? set `port`)")]
    Listen {
        address: SocketAddr,
        #[source]
        source: std::io::Error,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
