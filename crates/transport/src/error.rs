//! The errors of this crate: one enum for the DDS/ROS side, one for bulk
//! reassembly (so a receiver can tell a rejected transfer from a broken link),
//! one for bulk metadata that does not follow the graph contract.

use std::path::PathBuf;

/// Errors of names, arguments, parameters and DDS entities.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A `--ros-args` command line that cannot be parsed.
    #[error("--ros-args: {0}")]
    RosArgs(String),
    /// A parameter with the wrong type or an invalid value.
    #[error("parameter `{name}`: {reason}")]
    Param { name: String, reason: String },
    /// A `--params-file` that cannot be read or is not in the ROS 2 format.
    #[error("params file {}: {reason}", path.display())]
    ParamsFile { path: PathBuf, reason: String },
    /// A topic, service, node or namespace name that ROS 2 does not accept.
    #[error("invalid ROS name `{name}`: {reason}")]
    Name { name: String, reason: String },
    /// A type name not of the form `pkg/msg/Type` (or `pkg/srv/Type_Request`).
    #[error("type `{0}` is not a ROS 2 interface name of the expected form")]
    TypeName(String),
    /// Creating a context, node, topic, publisher, subscription, server or client failed.
    #[error("creating {what}: {reason}")]
    Create { what: String, reason: String },
    /// Publishing (or sending a request/response) failed.
    #[error("writing on {topic}: {reason}")]
    Write { topic: String, reason: String },
    /// Reading failed for a reason other than a malformed sample (those are counted, not returned).
    #[error("reading {topic}: {reason}")]
    Read { topic: String, reason: String },
    /// A service call got no response in time.
    #[error("service {service}: no response within {timeout_ms} ms")]
    Timeout { service: String, timeout_ms: u128 },
    /// Invalid bulk-transfer configuration.
    #[error("bulk: {0}")]
    BulkConfig(String),
    /// A type with no generated Rust type, so it cannot be subscribed or published by name ([`crate::erased`]).
    #[error("topic {topic}: type {type_name} cannot be published or subscribed (only crl_msgs `msg` types are)")]
    UnsupportedType { topic: String, type_name: String },
    /// A topic seen with two types ([`crate::replay`]).
    #[error("topic {topic} has type {existing}, but a message of type {requested} was played on it")]
    TypeMismatch { topic: String, existing: String, requested: String },
    /// CDR that does not decode as the type it is recorded or received as.
    #[error("topic {topic}: CDR does not decode as {type_name}: {source}")]
    Cdr {
        topic: String,
        type_name: String,
        #[source]
        source: crl_msgs::Error,
    },
}

/// Why the bulk [`Assembler`](crate::bulk::Assembler) rejected a transfer.
/// The receiver drops the partial payload and keeps its previous one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BulkError {
    /// The announced payload is larger than the receiver accepts.
    #[error("transfer {transfer_id}: {total_bytes} bytes exceeds the limit of {max_bytes}")]
    TooLarge { transfer_id: String, total_bytes: u64, max_bytes: u64 },
    /// A chunk whose header contradicts itself or earlier chunks of the transfer.
    #[error("transfer {transfer_id}: inconsistent chunk: {reason}")]
    Inconsistent { transfer_id: String, reason: String },
    /// Every chunk arrived but their sizes do not add up to the announced total.
    #[error("transfer {transfer_id}: truncated: {received_bytes} of {total_bytes} bytes")]
    Truncated { transfer_id: String, received_bytes: u64, total_bytes: u64 },
    /// The reassembled payload does not hash to the announced SHA-256.
    #[error("transfer {transfer_id}: SHA-256 mismatch: expected {expected}, got {actual}")]
    HashMismatch { transfer_id: String, expected: String, actual: String },
    /// Chunks stayed missing after every re-request.
    #[error("transfer {transfer_id}: {missing} of {count} chunks still missing after {rerequests} re-requests")]
    Incomplete { transfer_id: String, missing: u32, count: u32, rerequests: u32 },
}

/// Why bulk metadata ([`crate::contract`]) cannot be read. The transfer is
/// then unusable; the receiver keeps what it had.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ContractError {
    /// The metadata is not a JSON object.
    #[error("{what} metadata is not a JSON object: {reason}")]
    NotJson { what: &'static str, reason: String },
    /// No `schema` field: written before the metadata was versioned.
    #[error("{what} metadata has no `schema` field (written by a version before schema {supported}); resend it with this version")]
    NoSchema { what: &'static str, supported: u32 },
    /// A schema this version does not read.
    #[error("{what} metadata has schema {found}; this version reads schema {supported}")]
    UnknownSchema { what: &'static str, found: u64, supported: u32 },
    /// The right schema, but a field is missing, of the wrong type or inconsistent.
    #[error("{what} metadata (schema {schema}): {reason}")]
    Invalid { what: &'static str, schema: u32, reason: String },
}

/// Results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
