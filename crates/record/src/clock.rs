//! Injected clocks: the recorder stamps messages and the player sleeps through
//! a [`Clock`], so tests and synthetic runs are deterministic (a
//! [`ManualClock`]) while nodes use the [`SystemClock`].

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// A source of time in nanoseconds since the Unix epoch, and a way to wait.
pub trait Clock: Send + Sync {
    /// Now, in nanoseconds since the Unix epoch.
    fn now_nanos(&self) -> u64;
    /// Blocks until `now_nanos() >= deadline_nanos` (returns at once if it already is).
    fn sleep_until(&self, deadline_nanos: u64);
}

/// Wall-clock time (`SystemTime`) and real sleeps.
#[derive(Debug, Default, Clone, Copy)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now_nanos(&self) -> u64 {
        SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
    }
    fn sleep_until(&self, deadline_nanos: u64) {
        let now = self.now_nanos();
        if deadline_nanos > now {
            std::thread::sleep(Duration::from_nanos(deadline_nanos - now));
        }
    }
}

/// A clock that only moves when told to: `sleep_until` jumps to the deadline,
/// so a replay "with original timing" runs instantly yet reports the schedule.
#[derive(Debug, Default)]
pub struct ManualClock {
    nanos: AtomicU64,
}

impl ManualClock {
    /// A clock reading `start_nanos`.
    pub fn new(start_nanos: u64) -> Self {
        Self { nanos: AtomicU64::new(start_nanos) }
    }
    /// Moves the clock forward by `delta_nanos`.
    pub fn advance(&self, delta_nanos: u64) {
        self.nanos.fetch_add(delta_nanos, Ordering::SeqCst);
    }
    /// Sets the clock (it never goes backwards).
    pub fn set(&self, nanos: u64) {
        self.nanos.fetch_max(nanos, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_nanos(&self) -> u64 {
        self.nanos.load(Ordering::SeqCst)
    }
    fn sleep_until(&self, deadline_nanos: u64) {
        self.set(deadline_nanos);
    }
}
