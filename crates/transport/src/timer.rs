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
