//! QoS profiles as rosbag2 stores them: the `offered_qos_profiles` channel
//! metadata of an MCAP file and the topic metadata of `metadata.yaml`.
//!
//! This module only writes profiles down; which profile a topic of the graph
//! gets is chosen in one place, `transport::qos` (whose `to_record` turns a
//! DDS profile into this crate's [`QosProfile`]).
//!
//! rosbag2 (Humble; read by Jazzy and by `rosbags`) writes a YAML *string*
//! holding a list of profiles with the rmw enum values as integers and
//! "infinite" durations as `sec: 9223372036, nsec: 854775807`:
//!
//! ```yaml
//! - history: 1
//!   depth: 10
//!   reliability: 1
//!   durability: 2
//!   deadline:
//!     sec: 9223372036
//!     nsec: 854775807
//!   ...
//!   avoid_ros_namespace_conventions: false
//! ```

use std::fmt::Write as _;

/// rmw history policy (`rmw_qos_history_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    SystemDefault = 0,
    KeepLast = 1,
    KeepAll = 2,
}

/// rmw reliability policy (`rmw_qos_reliability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    SystemDefault = 0,
    Reliable = 1,
    BestEffort = 2,
}

/// rmw durability policy (`rmw_qos_durability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    SystemDefault = 0,
    TransientLocal = 1,
    Volatile = 2,
}

/// rmw liveliness policy (`rmw_qos_liveliness_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveliness {
    SystemDefault = 0,
    Automatic = 1,
    ManualByTopic = 3,
}

/// A duration as rmw writes it; `None` is "infinite" (the default).
pub type QosDuration = Option<(i64, u32)>;

/// rosbag2's rendering of an infinite duration (`RMW_DURATION_INFINITE`).
pub const INFINITE: (i64, u32) = (9_223_372_036, 854_775_807);

/// One offered QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QosProfile {
    pub history: History,
    pub depth: u32,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline: QosDuration,
    pub lifespan: QosDuration,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: QosDuration,
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// Reliable, volatile, keep-last `depth` (rclcpp's default profile).
    pub fn reliable(depth: u32) -> Self {
        Self {
            history: History::KeepLast,
            depth,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline: None,
            lifespan: None,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: None,
            avoid_ros_namespace_conventions: false,
        }
    }
}

fn duration(out: &mut String, name: &str, d: QosDuration) {
    let (sec, nsec) = d.unwrap_or(INFINITE);
    let _ = write!(out, "\n  {name}:\n    sec: {sec}\n    nsec: {nsec}");
}

/// The `offered_qos_profiles` YAML string of a list of profiles, byte for byte
/// as rosbag2 Humble writes it (empty list: empty string).
pub fn to_rosbag2_yaml(profiles: &[QosProfile]) -> String {
    let mut out = String::new();
    for (i, p) in profiles.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let _ = write!(
            out,
            "- history: {}\n  depth: {}\n  reliability: {}\n  durability: {}",
            p.history as u8, p.depth, p.reliability as u8, p.durability as u8
        );
        duration(&mut out, "deadline", p.deadline);
        duration(&mut out, "lifespan", p.lifespan);
        let _ = write!(out, "\n  liveliness: {}", p.liveliness as u8);
        duration(&mut out, "liveliness_lease_duration", p.liveliness_lease_duration);
        let _ = write!(out, "\n  avoid_ros_namespace_conventions: {}", p.avoid_ros_namespace_conventions);
    }
    out
}
