//! `record`: rosbag2-compatible MCAP recordings for the crl node system.
//!
//! - [`Recorder`] writes messages the caller already holds as CDR bytes
//!   (topic, ROS 2 type name, bytes, receive time) with the `ros2` profile,
//!   `ros2msg` schemas from `crl_msgs`, `cdr` encoding and rosbag2's
//!   `offered_qos_profiles` channel metadata, in zstd chunks that reach the
//!   disk as soon as they are complete; optionally as a rosbag2 directory.
//! - [`info`] says what a recording holds; [`repair`] rebuilds the summary of
//!   a file whose recorder died; [`play`] hands messages to a [`Sink`] with
//!   the original timing or as fast as possible.
//! - [`synth`] makes deterministic messages of every type, [`bench`] times recording.
//!
//! No DDS here: the recorder node and `crl bag play` bring the transport.

pub mod bench;
pub mod clock;
mod error;
pub mod filter;
pub mod player;
pub mod qos;
pub mod reader;
pub mod repair;
pub mod rosbag2;
pub mod scan;
pub mod synth;
pub mod writer;

pub use clock::{Clock, ManualClock, SystemClock};
pub use error::{Error, Result};
pub use filter::TopicFilter;
pub use player::{play, PlayOptions, PlayReport, Played, Sink, SinkError, Timing};
pub use qos::QosProfile;
pub use reader::{for_each_message, info, Info, InfoSource, MessageRef, TopicInfo};
pub use repair::{repair, repair_reporting, RepairReport};
pub use writer::{BulkMode, Compression, Recorder, RecorderConfig, RecordingStats, Written};
