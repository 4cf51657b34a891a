//! ROS 2 glue every node uses, over ros2-client / RustDDS:
//!
//! - [`names`]: every topic/service/action name, resolution with namespaces and remaps;
//! - [`contract`]: what the bulk topics carry: `kind` and versioned metadata structs;
//! - [`qos`]: every QoS profile, and which one a topic of a given type gets;
//! - [`ros_args`]: `--ros-args` parsing (parameters, parameter files, remaps, `__ns`, `__node`);
//! - [`node`]: a typed [`Node`] wrapper (publishers, subscriptions that count
//!   malformed samples, service servers/clients with the mapping the
//!   `service_mapping` parameter selects);
//! - [`action`]: typed ROS 2 action servers and clients (goals, feedback,
//!   results, cancel) on the same names and service mapping;
//! - [`bulk`] and [`bulk_dds`]: chunked bulk transfer with SHA-256
//!   verification, re-requests and pacing;
//! - [`erased`]: endpoints chosen by type name that take and give CDR bytes
//!   (the recorder node's subscriptions, the replay publishers);
//! - [`lifecycle`]: managed nodes (REP-2006): states, transitions, their services and events;
//! - [`param_services`]: the rcl_interfaces parameter services of every node, on its mapping;
//! - [`replay`]: a `record::Sink` that publishes a recording over DDS (`crl bag play`);
//! - [`clock`]: node time, wall or simulated (`use_sim_time`, `/clock`);
//! - [`timer`] and [`runtime`]: deadlines and wake-ups; what node binaries share at run time.

pub mod action;
pub mod bulk;
pub mod bulk_dds;
pub mod clock;
pub mod contract;
pub mod ddsperf;
pub mod driver;
pub mod erased;
pub mod error;
pub mod lifecycle;
pub mod names;
pub mod node;
pub mod param_services;
pub mod qos;
pub mod replay;
pub mod ros_args;
pub mod runtime;
pub mod security;
pub mod timer;

pub use action::{
    ActionClient, ActionServer, ActiveGoal, ClientGoal, GoalEndStatus, GoalId, GoalRejected, GoalResult, NewGoal,
};
pub use bulk_dds::{BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, BulkSenderStats};
pub use clock::Clock;
pub use error::{BulkError, ContractError, Error, Result};
pub use node::{Client, Node, Publisher, Server, Subscription};
/// Re-exported so callers can build their own profiles and name mappings.
pub use ros2_client::{self, QosProfile, ServiceMapping};
pub use ros_args::{Params, RosArgs};
pub use timer::{with_timeout, Rto, Ticker};
