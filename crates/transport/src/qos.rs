//! Every QoS profile of the graph, in one module (DESIGN.md "QoS"): the
//! profiles themselves, the profiles of an action's services and topics
//! ([`action_server`], [`action_client`]), and which profile a topic gets
//! from its type alone ([`QosClass`]: what the recorder subscribes with and
//! what `crl bag play` offers again). Nothing else in the workspace picks a
//! profile; `record` only writes down (as rosbag2 YAML) what it is handed,
//! through [`to_record`].
//!
//! The depths follow the rmw defaults (`rmw_qos_profile_default` keeps 10,
//! `rmw_qos_profile_sensor_data` keeps 5) so rclpy peers with default
//! profiles match.

use crl_msgs::RosMessage as _;
use ros2_client::action::{ActionClientQosPolicies, ActionServerQosPolicies};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;
use std::time::Duration;

/// How long a reliable `publish` waits for room in the send window before failing.
const WRITE_BLOCK: WhenFull = WhenFull::Wait(Duration::from_millis(500));

const fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full: WRITE_BLOCK })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Observations and actions (`sim/observation`, `sim/action`), progress and
/// results: reliable, volatile, keep-last 10, as `rmw_qos_profile_default`.
pub const fn control() -> QosProfile {
    reliable(10)
}

/// `/joint_states` and other sensor streams: best-effort, volatile, keep-last 5,
/// as `rmw_qos_profile_sensor_data`.
pub const fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// `/clock`: best-effort, volatile, keep-last 1, as rclcpp's `ClockQoS`
/// (a newer time makes an older one worthless).
pub const fn clock() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// `/tf`: reliable, volatile, keep-last 100, as tf2_ros' `DynamicListenerQoS`.
pub const fn tf() -> QosProfile {
    reliable(100)
}

/// `/tf_static`: reliable, transient-local, keep-last 100, as tf2_ros'
/// `StaticListenerQoS` (a late subscriber gets the static transforms).
pub const fn tf_static() -> QosProfile {
    reliable(100).durability(Durability::TransientLocal)
}

/// Latched state (`distiller/policy_info`): reliable, transient-local,
/// keep-last 1, so a late subscriber gets the latest sample.
pub const fn latched() -> QosProfile {
    reliable(1).durability(Durability::TransientLocal)
}

/// Service request and reply topics: reliable, volatile, keep-last 10, as
/// `rmw_qos_profile_services_default`.
pub const fn services() -> QosProfile {
    reliable(10)
}

/// Bulk chunks: reliable, volatile, keep-all. Keep-all so the reliable
/// protocol repairs every lost fragment instead of evicting chunks a slow
/// reader has not acknowledged yet (a writer holds at most the transfer it is
/// sending, which the sender keeps anyway). Late joiners do not rely on
/// durability: a receiver asks for the latest transfer with a `BulkRequest`.
pub const fn bulk_chunks() -> QosProfile {
    reliable(1).history(History::KeepAll)
}

/// Bulk re-requests and acknowledgements (one per chunk, cumulative):
/// reliable, volatile, keep-last 100, so a burst of acknowledgements does
/// not push a re-request out of the history.
pub const fn bulk_requests() -> QosProfile {
    reliable(100)
}

/// An action server's services (goal, result, cancel: [`services`]),
/// feedback ([`control`]) and status ([`latched`]) profiles.
pub fn action_server() -> ActionServerQosPolicies {
    ActionServerQosPolicies {
        goal_service: services(),
        result_service: services(),
        cancel_service: services(),
        feedback_publisher: control(),
        status_publisher: latched(),
    }
}

/// An action client's profiles, matching [`action_server`].
pub fn action_client() -> ActionClientQosPolicies {
    ActionClientQosPolicies {
        goal_service: services(),
        result_service: services(),
        cancel_service: services(),
        feedback_subscription: control(),
        status_subscription: latched(),
    }
}

/// The QoS a topic's publishers offer in this graph, from the topic's type
/// alone (in this graph the type decides).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosClass {
    /// Observations, actions, progress, results: [`control`].
    Control,
    /// `/joint_states`, `sim/ee_pose`, `/clock`: [`sensor_data`] (best-effort,
    /// what rclcpp's `ClockQoS` also is; the simulator offers [`clock`]).
    Sensor,
    /// `distiller/policy_info`: [`latched`].
    Latched,
    /// `BulkChunk` topics: [`bulk_chunks`].
    Bulk,
    /// `BulkRequest` topics (`<bulk>/request`): [`bulk_requests`].
    BulkRequest,
}

impl QosClass {
    /// The class of a topic carrying `type_name` (`pkg/msg/Type`).
    pub fn for_type(type_name: &str) -> Self {
        use crl_msgs::crl_msgs::msg::{BulkChunk, BulkRequest, PolicyInfo};
        use crl_msgs::geometry_msgs::msg::PoseStamped;
        use crl_msgs::rosgraph_msgs::msg::Clock;
        use crl_msgs::sensor_msgs::msg::{CompressedImage, JointState};
        match type_name {
            t if t == JointState::TYPE_NAME
                || t == PoseStamped::TYPE_NAME
                || t == Clock::TYPE_NAME
                || t == CompressedImage::TYPE_NAME =>
            {
                Self::Sensor
            }
            t if t == PolicyInfo::TYPE_NAME => Self::Latched,
            t if t == BulkChunk::TYPE_NAME => Self::Bulk,
            t if t == BulkRequest::TYPE_NAME => Self::BulkRequest,
            _ => Self::Control,
        }
    }

    /// What the graph's publishers offer (and what a player offers again).
    pub fn offered(self) -> QosProfile {
        match self {
            Self::Control => control(),
            Self::Sensor => sensor_data(),
            Self::Latched => latched(),
            Self::Bulk => bulk_chunks(),
            Self::BulkRequest => bulk_requests(),
        }
    }

    /// The same request/offer-relevant policies (reliability, durability) with
    /// a history of `depth` samples, so a burst is queued instead of evicted
    /// while the recorder writes a chunk or a fast replay waits for acks.
    /// Keep-all stays keep-all; the latched topic keeps its depth 1 (a late
    /// joiner wants the latest sample, not more).
    pub fn deep(self, depth: usize) -> QosProfile {
        let p = self.offered();
        match (self, p.history) {
            (Self::Latched, _) | (_, History::KeepAll) => p,
            _ => p.history(History::KeepLast { depth: depth.max(1) }),
        }
    }
}

/// A profile as `record` writes it into a recording (rosbag2's
/// `offered_qos_profiles`): the same policies in rmw's terms.
pub fn to_record(p: &QosProfile) -> record::QosProfile {
    let d = |d: Option<Duration>| d.map(|d| (d.as_secs() as i64, d.subsec_nanos()));
    let (history, depth) = match p.history {
        History::KeepLast { depth } => (record::qos::History::KeepLast, depth as u32),
        History::KeepAll => (record::qos::History::KeepAll, 0),
    };
    record::QosProfile {
        history,
        depth,
        reliability: match p.reliability {
            Reliability::BestEffort => record::qos::Reliability::BestEffort,
            Reliability::Reliable { .. } => record::qos::Reliability::Reliable,
        },
        durability: match p.durability {
            Durability::Volatile => record::qos::Durability::Volatile,
            Durability::TransientLocal => record::qos::Durability::TransientLocal,
        },
        deadline: d(p.deadline),
        lifespan: d(p.lifespan),
        liveliness_lease_duration: d(p.liveliness_lease),
        ..record::QosProfile::reliable(0)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    #[test]
    fn qos_classes_follow_the_design() {
        assert_eq!(QosClass::for_type("sensor_msgs/msg/JointState"), QosClass::Sensor);
        assert_eq!(QosClass::for_type("crl_msgs/msg/PolicyInfo"), QosClass::Latched);
        assert_eq!(QosClass::for_type("crl_msgs/msg/BulkChunk"), QosClass::Bulk);
        assert_eq!(QosClass::for_type("crl_msgs/msg/Observation"), QosClass::Control);
        let deep = QosClass::Control.deep(1000);
        assert_eq!(deep.history, History::KeepLast { depth: 1000 });
        assert_eq!(deep.reliability, control().reliability);
        assert_eq!(QosClass::Bulk.deep(1000).history, History::KeepAll);
        assert_eq!(QosClass::Latched.deep(1000).history, History::KeepLast { depth: 1 });
    }

    #[test]
    fn recorded_profiles_are_rosbag2s_rendering_of_the_offered_ones() {
        use record::qos::{to_rosbag2_yaml, Durability as D, History as H, Reliability as R};
        let r = to_record(&sensor_data());
        assert_eq!((r.history, r.depth, r.reliability, r.durability), (H::KeepLast, 5, R::BestEffort, D::Volatile));
        let r = to_record(&latched());
        assert_eq!((r.history, r.depth, r.reliability, r.durability), (H::KeepLast, 1, R::Reliable, D::TransientLocal));
        let r = to_record(&bulk_chunks());
        assert_eq!((r.history, r.depth, r.reliability), (H::KeepAll, 0, R::Reliable));
        assert_eq!(to_rosbag2_yaml(&[to_record(&control())]), to_rosbag2_yaml(&[record::QosProfile::reliable(10)]));
    }

    #[test]
    fn profiles_match_the_design() {
        assert!(matches!(control().reliability, Reliability::Reliable { .. }));
        assert_eq!(control().history, History::KeepLast { depth: 10 });
        assert_eq!(control().durability, Durability::Volatile);
        assert_eq!(sensor_data().reliability, Reliability::BestEffort);
        assert_eq!(latched().durability, Durability::TransientLocal);
        assert_eq!(latched().history, History::KeepLast { depth: 1 });
        assert!(matches!(latched().reliability, Reliability::Reliable { .. }));
        assert!(matches!(services().reliability, Reliability::Reliable { .. }));
        assert_eq!(bulk_chunks().history, History::KeepAll);
    }
}
