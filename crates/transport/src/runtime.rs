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

/// A shared stop flag; a [`Shutdown::child`] is also set by its parent.
#[derive(Clone, Debug, Default)]
pub struct Shutdown(Arc<AtomicBool>, Option<Arc<Shutdown>>);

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
    /// A flag set when this one is, or by its own [`Shutdown::trigger`]
    /// (which leaves this one alone): one node of an in-process graph
    /// stopping itself (a lifecycle `shutdown`) while the launcher's flag
    /// still stops them all.
    pub fn child(&self) -> Self {
        Self(Arc::default(), Some(Arc::new(self.clone())))
    }
    /// Asks everything holding the flag (and its children) to stop.
    pub fn trigger(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// True once stopped, or once the parent is.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst) || self.1.as_ref().is_some_and(|p| p.is_set())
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
/// get by the thousand in a bulk transfer, so only its errors), less the
/// known upstream messages of [`KnownUpstreamNoise`]. Every binary of the
/// project (the nodes, `crl`, the benches) logs through this.
pub fn init_logging() {
    init_logging_with(std::io::stderr);
}

/// [`init_logging`] writing through `writer` (e.g. one that keeps a
/// terminal's progress bars intact).
pub fn init_logging_with<W>(writer: W)
where
    W: for<'w> tracing_subscriber::fmt::MakeWriter<'w> + Send + Sync + 'static,
{
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| "info,rustdds=warn,rustdds::network::udp_sender=error,ros2_client=warn".into());
    let _ = tracing_subscriber::registry()
        .with(KnownUpstreamNoise)
        .with(tracing_subscriber::fmt::layer().with_writer(writer))
        .with(filter)
        .try_init();
}

/// Drops one ERROR that every graph with a simulator logs and that is not
/// ours to fix: ros2-client 0.12's spinner subscribes to `/clock` as
/// `builtin_interfaces/msg/Time` (its `Node::spinner`, `src/node.rs`: the
/// type rclpy and rclnodejs also used before they moved to
/// `rosgraph_msgs/msg/Clock`, ros2/rclpy#303, RobotWebTools/rclnodejs#927),
/// so RustDDS's discovery reports "Inconsistent topic update ... Time_ ...
/// Clock_" once the sim node's `/clock` writer (the standard type) appears.
/// Only that message is dropped: any other inconsistent topic still shows.
#[derive(Debug, Clone, Copy)]
pub struct KnownUpstreamNoise;

impl KnownUpstreamNoise {
    /// True for the one message above.
    pub fn is_known(target: &str, message: &str) -> bool {
        target == "rustdds::discovery::discovery_db"
            && message.contains("Inconsistent topic update")
            && message.contains("\"builtin_interfaces::msg::dds_::Time_\"")
            && message.contains("\"rosgraph_msgs::msg::dds_::Clock_\"")
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for KnownUpstreamNoise {
    fn event_enabled(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) -> bool {
        // RustDDS logs through `log`: such an event's own target is "log", the
        // crate's module is its `log.target` field.
        let own = event.metadata().target();
        if own != "log" && !own.starts_with("rustdds::discovery") {
            return true;
        }
        #[derive(Default)]
        struct Fields {
            target: Option<String>,
            message: String,
        }
        impl tracing::field::Visit for Fields {
            fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
                if field.name() == "log.target" {
                    self.target = Some(value.to_string());
                }
            }
            fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
                match field.name() {
                    "message" => self.message = format!("{value:?}"),
                    "log.target" => self.target = Some(format!("{value:?}")),
                    _ => {}
                }
            }
        }
        let mut f = Fields::default();
        event.record(&mut f);
        !Self::is_known(f.target.as_deref().unwrap_or(own), &f.message)
    }
}

/// The whole `main` of a node binary: logging, the ROS arguments from the
/// command line, Ctrl-C / SIGTERM as the shutdown, the node's `run`, and
/// `report` of what it did in the log line "`name` stopped"; then
/// [`exit_code`].
pub fn node_main<S, E>(
    name: &str,
    run: impl FnOnce(&crate::RosArgs, &Shutdown) -> std::result::Result<S, E>,
    report: impl FnOnce(&S) -> String,
) -> std::process::ExitCode
where
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    type Boxed = Box<dyn std::error::Error + Send + Sync>;
    exit_code((|| -> std::result::Result<(), Boxed> {
        init_logging();
        let args = crate::RosArgs::from_env()?;
        let shutdown = Shutdown::on_signals()?;
        let stats = run(&args, &shutdown).map_err(Into::into)?;
        tracing::info!(stats = %report(&stats), "{name} stopped");
        Ok(())
    })())
}

/// How every binary of the project ends: on an error, `error: <what failed>:
/// <why>: ...` (the whole chain on one line, a cause left out where the
/// message before already says it) on stderr and exit status 1, without the
/// backtrace a set `RUST_BACKTRACE` would add (a user reads that as a
/// crash); `RUST_LIB_BACKTRACE=1` prints the full report with it.
pub fn exit_code<E>(r: std::result::Result<(), E>) -> std::process::ExitCode
where
    E: AsRef<dyn std::error::Error + Send + Sync + 'static> + std::fmt::Debug,
{
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            if std::env::var("RUST_LIB_BACKTRACE").is_ok_and(|v| v == "1") {
                eprintln!("error: {e:?}");
            } else {
                eprintln!("error: {}", error_chain(e.as_ref()));
            }
            std::process::ExitCode::FAILURE
        }
    }
}

/// `e` and its causes as one line, `: ` between, a cause whose text the line
/// already holds left out (errors that print their source themselves).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = e.to_string();
    let mut next = e.source();
    while let Some(c) = next {
        let text = c.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        next = c.source();
    }
    line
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A child stops with its parent, and stops alone without touching it.
    #[test]
    fn a_child_flag_stops_with_its_parent_and_alone() {
        let parent = Shutdown::new();
        let (a, b) = (parent.child(), parent.child());
        a.trigger();
        assert!(a.is_set() && !parent.is_set() && !b.is_set());
        let grandchild = b.child();
        parent.trigger();
        assert!(b.is_set() && grandchild.is_set());
    }

    /// A cause printed once, whether or not its parent's message has it.
    #[test]
    fn error_chains_say_each_cause_once() {
        #[derive(Debug)]
        struct E(String, Option<Box<E>>);
        impl std::fmt::Display for E {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(&self.0)
            }
        }
        impl std::error::Error for E {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                self.1.as_deref().map(|e| e as _)
            }
        }
        let io = E("No such file".into(), None);
        let rec = E("/x.mcap: No such file".into(), Some(Box::new(io)));
        let top = E("playing /x.mcap".into(), Some(Box::new(rec)));
        assert_eq!(error_chain(&top), "playing /x.mcap: /x.mcap: No such file");
        let plain = E("reading a: denied".into(), Some(Box::new(E("timeout".into(), None))));
        assert_eq!(error_chain(&plain), "reading a: denied: timeout");
    }

    /// The one upstream message is known (RustDDS's text, as logged); the
    /// same clash with any other type, or another message, is not.
    #[test]
    fn only_the_clock_type_clash_is_known_noise() {
        let t = "rustdds::discovery::discovery_db";
        let m = "Inconsistent topic update from GUID {0112b7a7fd62fa7d8ad800c3 EntityId::PARTICIPANT}: \
                 type was: \"builtin_interfaces::msg::dds_::Time_\" new type: \"rosgraph_msgs::msg::dds_::Clock_\"";
        assert!(KnownUpstreamNoise::is_known(t, m));
        assert!(!KnownUpstreamNoise::is_known("rustdds::dds::participant", m));
        let other = m.replace("rosgraph_msgs::msg::dds_::Clock_", "crl_msgs::msg::dds_::Observation_");
        assert!(!KnownUpstreamNoise::is_known(t, &other));
        assert!(!KnownUpstreamNoise::is_known(t, "Cannot remove Writer"));
    }
}
