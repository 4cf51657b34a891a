//! Every QoS profile of the graph, in one module (DESIGN.md "QoS"). The
//! depths follow the rmw defaults (`rmw_qos_profile_default` keeps 10,
//! `rmw_qos_profile_sensor_data` keeps 5) so rclpy peers with default
//! profiles match.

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

/// Bulk re-requests: reliable, volatile, keep-last 10.
pub const fn bulk_requests() -> QosProfile {
    reliable(10)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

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
