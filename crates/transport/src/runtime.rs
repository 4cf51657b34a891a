//! What every node binary shares at run time: logging set-up, a shutdown
//! flag (Ctrl-C / SIGTERM, or set by an in-process launcher), ROS time
//! stamps, and serving a service until shutdown. Nodes run their loops on
//! plain threads with `futures::executor::block_on`; ros2-client needs no
//! particular executor (its spinner has its own thread, see `Node::new`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crl_msgs::builtin_interfaces::msg::Time;
use crl_msgs::RosMessage;

use crate::node::Server;
use crate::timer::with_timeout;
use crate::{Error, Result};

/// A shared stop flag.
#[derive(Clone, Debug, Default)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// A flag nobody has set.
    pub fn new() -> Self {
        Self::default()
    }
    /// A flag set on Ctrl-C or SIGTERM.
    pub fn on_signals() -> Result<Self> {
        let s = Self::new();
        let c = s.clone();
        ctrlc::set_handler(move || c.trigger())
            .map_err(|e| Error::Create { what: "signal handler".into(), reason: e.to_string() })?;
        Ok(s)
    }
    /// Asks everything holding the flag to stop.
    pub fn trigger(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// True once stopped.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
    /// A guard that sets the flag when dropped, so a scope that panics (a
    /// test's assertion) still stops the threads waiting on the flag.
    pub fn trigger_on_drop(&self) -> TriggerOnDrop {
        TriggerOnDrop(self.clone())
    }
}

/// Sets its [`Shutdown`] when dropped ([`Shutdown::trigger_on_drop`]).
#[derive(Debug)]
pub struct TriggerOnDrop(Shutdown);

impl Drop for TriggerOnDrop {
    fn drop(&mut self) {
        self.0.trigger();
    }
}

/// `tracing` to stderr, filtered by `RUST_LOG` (default info; RustDDS's
/// sender warns about every datagram over 1500 bytes, which loopback peers
/// get by the thousand in a bulk transfer, so only its errors).
pub fn init_logging() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,rustdds=warn,rustdds::network::udp_sender=error,ros2_client=warn".into()),
        )
        .with_writer(std::io::stderr)
        .try_init();
}

/// Wall-clock time as a ROS `builtin_interfaces/Time`.
pub fn stamp() -> Time {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
    Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
}

/// Answers requests with `handler` until `shutdown` is set.
pub fn serve_until<Req, Resp>(server: &Server<Req, Resp>, shutdown: &Shutdown, mut handler: impl FnMut(Req) -> Resp)
where
    Req: RosMessage + Clone + 'static,
    Resp: RosMessage + 'static,
{
    while !shutdown.is_set() {
        let Some(r) = futures::executor::block_on(with_timeout(Duration::from_millis(200), server.recv())) else {
            continue;
        };
        match r {
            Ok((id, req)) => {
                let resp = handler(req);
                if let Err(e) = futures::executor::block_on(server.respond(id, resp)) {
                    tracing::warn!(error = %e, "service response failed");
                }
            }
            Err(e) => tracing::warn!(error = %e, "service request"),
        }
    }
}
