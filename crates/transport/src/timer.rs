//! Deadlines and periodic wake-ups for the async calls of this crate, on
//! `async-io` timers (so they work under any executor). A leaf module: the
//! node, action, bulk and runtime modules all use it.

use futures::future::{self, Either};
use std::time::Duration;

/// A periodic wake-up for receive loops that run once per message.
///
/// Every [`with_timeout`] registers a fresh timer, and async-io wakes its
/// reactor thread for each registration: on a lockstep loop (one action, one
/// observation) that is an extra context switch per message on each side.
/// A `Ticker` registers one timer per period instead; a loop waits with
/// [`Ticker::race`] and treats `None` as "a period passed without a message"
/// (check shutdown, resend, ...). Use it from one thread (the waker of
/// `futures::executor::block_on` is per thread, so the timer is not
/// re-registered between waits).
#[derive(Debug)]
pub struct Ticker {
    timer: async_io::Timer,
}

impl Ticker {
    /// Ticks every `period`.
    pub fn new(period: Duration) -> Self {
        Self { timer: async_io::Timer::interval(period) }
    }

    /// `fut`'s output, or `None` if the ticker ticked first.
    pub async fn race<F: std::future::Future>(&mut self, fut: F) -> Option<F::Output> {
        use futures::StreamExt;
        let fut = std::pin::pin!(fut);
        match future::select(fut, self.timer.next()).await {
            Either::Left((v, _)) => Some(v),
            Either::Right(_) => None,
        }
    }

    /// Blocking [`Ticker::race`].
    pub fn block_race<F: std::future::Future>(&mut self, fut: F) -> Option<F::Output> {
        futures::executor::block_on(self.race(fut))
    }
}

/// Runs `fut` with a deadline.
pub async fn with_timeout<F: std::future::Future>(timeout: Duration, fut: F) -> Option<F::Output> {
    let fut = std::pin::pin!(fut);
    match future::select(fut, async_io::Timer::after(timeout)).await {
        Either::Left((v, _)) => Some(v),
        Either::Right(_) => None,
    }
}

/// When to send a lockstep message again: a retransmission timeout from the
/// round trips seen, as TCP's (RFC 6298, simplified): 4 x the smoothed round
/// trip, within `[min, max]`; `max` before any round trip was seen. Only
/// answers to messages sent once are observed (Karn's rule: a repeat's answer
/// cannot tell which send it answers).
#[derive(Debug, Clone)]
pub struct Rto {
    srtt: Option<Duration>,
    min: Duration,
    max: Duration,
}

impl Rto {
    pub fn new(min: Duration, max: Duration) -> Self {
        Self { srtt: None, min, max: max.max(min) }
    }

    /// The graph's lockstep timeout (a learner or policy node waiting for the
    /// driver's next observation): 20 ms .. 500 ms. The driver answers a
    /// repeat of what it last answered, so a datagram lost on a lossy link
    /// costs about this, not RustDDS's heartbeat-driven reliable repair.
    pub fn lockstep() -> Self {
        Self::new(Self::LOCKSTEP_MIN, Duration::from_millis(500))
    }

    /// The shortest lockstep timeout; wait loops wake at least twice as often.
    pub const LOCKSTEP_MIN: Duration = Duration::from_millis(20);

    /// A round trip of a message sent once.
    pub fn observe(&mut self, rtt: Duration) {
        self.srtt = Some(match self.srtt {
            None => rtt,
            // srtt = 7/8 srtt + 1/8 rtt
            Some(s) => (s * 7 + rtt) / 8,
        });
    }

    /// The timeout now.
    pub fn timeout(&self) -> Duration {
        self.srtt.map_or(self.max, |s| (s * 4).clamp(self.min, self.max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rto_follows_the_round_trips_within_its_bounds() {
        let ms = Duration::from_millis;
        let mut r = Rto::new(ms(20), ms(500));
        assert_eq!(r.timeout(), ms(500), "nothing seen yet: the longest");
        r.observe(ms(1));
        assert_eq!(r.timeout(), ms(20), "4 x 1 ms, but not below the minimum");
        for _ in 0..100 {
            r.observe(ms(30));
        }
        let t = r.timeout();
        assert!(t > ms(110) && t <= ms(120), "{t:?}: ~4 x 30 ms");
        for _ in 0..100 {
            r.observe(ms(400));
        }
        assert_eq!(r.timeout(), ms(500), "never above the maximum");
    }
}
