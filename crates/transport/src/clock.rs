//! Node time as ROS 2 defines it ("Clock and Time" design article): wall time,
//! or with the `use_sim_time` parameter the simulator's time, the latest
//! `rosgraph_msgs/msg/Clock` on `/clock`.
//!
//! The simulator node publishes `/clock` (Meta-World: 5 x 2.5 ms of simulated
//! time per env step) and stamps with its own simulated time; a node started
//! with `use_sim_time:=true` stamps its messages with the last `/clock` it
//! received (zero before the first, as rclcpp). `crl bag play --clock`
//! publishes the recording's time on `/clock`.
//!
//! ros2-client has a built-in sim clock, but it subscribes to `/clock` as
//! `builtin_interfaces/Time` (FACTS.md), a type ROS 2 tools never publish
//! there, so this module keeps its own subscription with the standard type.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crl_msgs::builtin_interfaces::msg::Time;

/// The ROS 2 parameter every node takes: stamp with `/clock` instead of wall time.
pub const USE_SIM_TIME_PARAM: &str = "use_sim_time";

/// A node's clock: cheap to clone; clones share the simulated time.
#[derive(Clone, Debug, Default)]
pub struct Clock {
    /// Simulated time in nanoseconds; `None`: wall time.
    sim: Option<Arc<AtomicU64>>,
}

impl Clock {
    /// Wall time (`use_sim_time` false).
    pub fn wall() -> Self {
        Self { sim: None }
    }

    /// Simulated time, at zero until [`Clock::advance_to`] moves it.
    pub fn sim() -> Self {
        Self { sim: Some(Arc::new(AtomicU64::new(0))) }
    }

    /// Whether this clock follows simulated time.
    pub fn is_sim(&self) -> bool {
        self.sim.is_some()
    }

    /// The time to stamp with now.
    pub fn now(&self) -> Time {
        match &self.sim {
            Some(ns) => time_from_nanos(ns.load(Ordering::Acquire)),
            None => crate::runtime::stamp(),
        }
    }

    /// Simulated time in nanoseconds (0 for a wall clock).
    pub fn sim_nanos(&self) -> u64 {
        self.sim.as_ref().map_or(0, |ns| ns.load(Ordering::Acquire))
    }

    /// Moves simulated time to `t` (never back: a `/clock` sample that
    /// arrives late is ignored); a wall clock ignores it.
    pub fn advance_to(&self, t: &Time) {
        if let Some(ns) = &self.sim {
            ns.fetch_max(nanos(t), Ordering::AcqRel);
        }
    }
}

/// `builtin_interfaces/Time` from nanoseconds.
pub fn time_from_nanos(ns: u64) -> Time {
    Time { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
}

/// Nanoseconds of a `builtin_interfaces/Time` (negative times count as 0).
pub fn nanos(t: &Time) -> u64 {
    u64::try_from(t.sec).unwrap_or(0) * 1_000_000_000 + u64::from(t.nanosec)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One Meta-World env step: 5 x 2.5 ms.
    const SIM_STEP_NANOS: u64 = 12_500_000;

    #[test]
    fn sim_clock_moves_forward_only_and_clones_share_it() {
        let c = Clock::sim();
        let d = c.clone();
        assert_eq!(nanos(&c.now()), 0);
        c.advance_to(&time_from_nanos(3 * SIM_STEP_NANOS));
        assert_eq!(d.now(), Time { sec: 0, nanosec: 37_500_000 });
        d.advance_to(&time_from_nanos(SIM_STEP_NANOS));
        assert_eq!(nanos(&c.now()), 3 * SIM_STEP_NANOS, "a late sample does not move time back");
        c.advance_to(&Time { sec: 90, nanosec: 5 });
        assert_eq!(c.sim_nanos(), 90_000_000_005);
        let w = Clock::wall();
        w.advance_to(&Time { sec: 1, nanosec: 0 });
        assert!(w.now().sec > 1_700_000_000, "wall time");
        assert!(!w.is_sim() && c.is_sim());
    }
}
