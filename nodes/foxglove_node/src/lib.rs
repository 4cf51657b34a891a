//! `foxglove_node`: the live view. Subscribes to the graph's topics over DDS
//! and serves them to Foxglove (or any `foxglove.websocket.v1` client) over
//! WebSocket, as foxglove_bridge does for ROS 2: each topic a channel with
//! `cdr` encoding and its `ros2msg` schema, samples forwarded as their CDR
//! (encapsulation header included), so Foxglove's ROS 2 panels (plots of
//! `learner/progress`, the arm's `/joint_states` and `/tf`, raw messages)
//! decode them with no plugin. Open Foxglove, "Open connection", Foxglove
//! WebSocket, `ws://HOST:8765`.
//!
//! Parameters (`-p name:=value`):
//! - `address` (string, `0.0.0.0`) and `port` (integer, 8765; 0: any free
//!   port, logged): where to listen (foxglove_bridge's defaults);
//! - `topics`, `exclude` (string arrays): patterns over the graph's topics,
//!   as the recorder reads them (`*` wildcards, relative patterns under the
//!   node's namespace, an include pattern matching nothing is an error);
//! - `bulk` (bool, false): also serve the bulk topics (weights and
//!   distillation data in 1 MB chunks, and their requests); off, they are
//!   not even subscribed;
//! - `send_buffer` (integer, 1000): samples held for clients that have not
//!   read them; a slower client loses the oldest (counted, and told in a
//!   Status message);
//! - `drivers` (integer, 1): the graph's drivers, as for the recorder;
//! - `use_sim_time` (bool, false): stamp samples with the graph's `/clock`
//!   and declare Foxglove's `time` capability (a Time message per `/clock`
//!   sample), so Foxglove's timeline follows simulated time.
//!
//! Read-only: a client cannot publish, set parameters or call services
//! (the graph's protected topics drive the arm). Stopping (Ctrl-C, SIGTERM)
//! closes every connection.

mod error;
pub mod protocol;
pub mod server;

pub use error::{Error, Result};
pub use server::{Event, Server, ServerConfig, ServerStats};

use crl_msgs::RosMessage;
use futures::stream::StreamExt;
use futures::FutureExt;
use record::TopicFilter;
use std::net::{IpAddr, SocketAddr};
use std::time::Duration;
use transport::erased;
use transport::qos::QosClass;
use transport::runtime::Shutdown;
use transport::{Node, Params, RosArgs};

/// The node's default name.
pub const NODE_NAME: &str = "foxglove_bridge";
/// Foxglove's default port.
pub const DEFAULT_PORT: u16 = 8765;

/// Every parameter the node reads.
pub const PARAMS: &[&str] = &[
    "address",
    "port",
    "topics",
    "exclude",
    "bulk",
    "send_buffer",
    transport::names::DRIVERS_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// History depth of the DDS subscriptions: bursts wait there while a client is served.
const QUEUE_DEPTH: usize = 100;

/// The node's configuration, resolved from its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct FoxgloveConfig {
    pub address: SocketAddr,
    /// Which graph topics to serve (relative patterns already expanded).
    pub filter: TopicFilter,
    /// Serve the bulk topics too.
    pub bulk: bool,
    pub send_buffer: usize,
    pub drivers: usize,
}

impl FoxgloveConfig {
    /// Reads and checks the parameters; relative patterns go under `namespace`.
    pub fn from_params(p: &Params, namespace: &str) -> Result<Self> {
        p.check_known(PARAMS)?;
        let param = |name: &str, reason: String| Error::Param { name: name.into(), reason };
        let ip: IpAddr =
            p.string("address", "0.0.0.0")?.parse().map_err(|e| param("address", format!("not an IP address: {e}")))?;
        let port = u16::try_from(p.u64("port", u64::from(DEFAULT_PORT))?)
            .map_err(|_| param("port", "must be 0..=65535".into()))?;
        let filter = TopicFilter::under_namespace(
            p.string_array("topics", Vec::new())?,
            p.string_array("exclude", Vec::new())?,
            namespace,
        );
        let send_buffer = match p.u64("send_buffer", 1000)? {
            0 => return Err(param("send_buffer", "must be > 0".into())),
            n => usize::try_from(n).map_err(|e| param("send_buffer", e.to_string()))?,
        };
        Ok(FoxgloveConfig {
            address: SocketAddr::new(ip, port),
            filter,
            bulk: p.bool("bulk", false)?,
            send_buffer,
            drivers: transport::names::drivers(p)?,
        })
    }

    /// The graph topics (resolved name, type) this configuration serves.
    pub fn select(&self, graph: &[(String, String)]) -> Result<Vec<(String, String)>> {
        use crl_msgs::crl_msgs::msg::{BulkChunk, BulkRequest};
        let graph: Vec<(String, String)> = graph
            .iter()
            .filter(|(_, t)| self.bulk || (t != BulkChunk::TYPE_NAME && t != BulkRequest::TYPE_NAME))
            .cloned()
            .collect();
        Ok(self.filter.select(&graph)?)
    }
}

/// Hooks for callers that run the node in-process (tests, a launcher).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// DDS domain; `None`: `$ROS_DOMAIN_ID`, else 0.
    pub domain_id: Option<u16>,
    /// Told where the server listens once it does (port 0 picks one).
    pub listening: Option<std::sync::mpsc::Sender<SocketAddr>>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FoxgloveStats {
    /// Where it listened.
    pub address: String,
    /// Topics served, sorted.
    pub topics: Vec<String>,
    /// Samples taken from DDS.
    pub received: u64,
    /// Samples that did not decode as their topic's type (dropped by transport).
    pub malformed: u64,
    /// The WebSocket side.
    pub server: ServerStats,
}

/// Runs the node until `shutdown`.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<FoxgloveStats> {
    run_with(args, shutdown, &Options::default())
}

/// [`run`] with in-process hooks.
pub fn run_with(args: &RosArgs, shutdown: &Shutdown, options: &Options) -> Result<FoxgloveStats> {
    let mut node = Node::new(NODE_NAME, args, options.domain_id)?;
    let config = FoxgloveConfig::from_params(node.params(), node.resolver().namespace())?;
    let topics = config.select(&erased::graph_topics(&node, config.drivers)?)?;
    let clock = node.clock();
    let time = clock.is_sim();
    let clock_type = crl_msgs::rosgraph_msgs::msg::Clock::TYPE_NAME;

    let mut channels = Vec::with_capacity(topics.len());
    let mut streams = Vec::with_capacity(topics.len());
    let mut malformed = Vec::with_capacity(topics.len());
    for (index, (topic, type_name)) in topics.iter().enumerate() {
        let id = u32::try_from(index).map_err(|_| Error::Param { name: "topics".into(), reason: "too many".into() })?;
        channels.push(protocol::Channel::ros2(id, topic, type_name).ok_or_else(|| Error::Param {
            name: "topics".into(),
            reason: format!("{topic}: no definition of {type_name}"),
        })?);
        let class = QosClass::for_type(type_name);
        let sub = erased::subscribe(&mut node, topic, type_name, class.deep(QUEUE_DEPTH), index)?;
        streams.push(sub.stream);
        malformed.push(sub.malformed);
    }
    let metadata = [
        ("node".to_string(), format!("{}/{}", node.resolver().namespace().trim_end_matches('/'), NODE_NAME)),
        ("ROS_DISTRO".to_string(), "crl (ros2-client)".to_string()),
    ]
    .into_iter()
    .collect();
    let server = Server::start(ServerConfig {
        address: config.address,
        name: format!("crl {NODE_NAME}"),
        metadata,
        channels,
        time,
        send_buffer: config.send_buffer,
    })
    .map_err(|source| Error::Listen { address: config.address, source })?;
    let address = server.local_addr();
    tracing::info!(url = %format!("ws://{address}"), topics = topics.len(), sim_time = time, "live view serving");
    if let Some(tx) = &options.listening {
        let _ = tx.send(address);
    }

    let mut received = 0u64;
    let mut forward = |s: erased::Sample| {
        received += 1;
        // Nothing to stamp, decode or copy for nobody.
        if server.connected() == 0 {
            return;
        }
        let (_, type_name) = &topics[s.index];
        let receive_nanos = transport::clock::nanos(&clock.now());
        if time && type_name == clock_type {
            match crl_msgs::from_cdr::<crl_msgs::rosgraph_msgs::msg::Clock>(&s.cdr) {
                Ok(c) => server.publish(Event::Time(transport::clock::nanos(&c.clock))),
                Err(e) => tracing::warn!(error = %e, "a /clock sample did not decode"),
            }
        }
        server.publish(Event::Message { channel: s.index as u32, receive_nanos, cdr: s.cdr });
    };
    let mut ticker = transport::Ticker::new(Duration::from_millis(100));
    let mut all = futures::stream::select_all(streams);
    let mut take = |item: Option<transport::Result<erased::Sample>>| match item {
        Some(Ok(s)) => forward(s),
        Some(Err(e)) => tracing::warn!(error = %e, "receive failed; sample skipped"),
        None => {}
    };
    while !shutdown.is_set() {
        while let Some(item) = all.next().now_or_never() {
            take(item);
            if shutdown.is_set() {
                break;
            }
        }
        if let Some(item) = ticker.block_race(all.next()) {
            take(item);
        }
    }
    let server = server.stop();
    let malformed: u64 = malformed.iter().map(|m| m()).sum();
    tracing::info!(
        clients = server.clients,
        sent = server.messages_sent,
        dropped = server.dropped,
        "live view stopped"
    );
    Ok(FoxgloveStats {
        address: address.to_string(),
        topics: topics.into_iter().map(|(t, _)| t).collect(),
        received,
        malformed,
        server,
    })
}

/// The stats line `crl run` prints for this node.
pub fn summary(s: &FoxgloveStats) -> String {
    format!(
        "ws://{}: {} topics, {} clients, {} messages sent, {} dropped",
        s.address,
        s.topics.len(),
        s.server.clients,
        s.server.messages_sent,
        s.server.dropped
    )
}

/// A handle on a running in-process live view (tests, benchmarks).
#[derive(Debug)]
pub struct Running {
    pub address: SocketAddr,
    pub thread: std::thread::JoinHandle<Result<FoxgloveStats>>,
}

/// Starts the node on a thread and waits until it listens.
pub fn spawn(args: RosArgs, shutdown: Shutdown, domain_id: Option<u16>) -> Result<Running> {
    let (tx, rx) = std::sync::mpsc::channel();
    let options = Options { domain_id, listening: Some(tx) };
    let thread = std::thread::spawn(move || run_with(&args, &shutdown, &options));
    match rx.recv_timeout(Duration::from_secs(30)) {
        Ok(address) => Ok(Running { address, thread }),
        Err(_) => match thread.join() {
            Ok(Err(e)) => Err(e),
            _ => Err(Error::Param { name: "port".into(), reason: "the node did not start listening".into() }),
        },
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn config(args: &[&str]) -> Result<FoxgloveConfig> {
        let mut v = vec!["--ros-args"];
        for a in args {
            v.extend(["-p", a]);
        }
        let ros = RosArgs::parse(v)?;
        FoxgloveConfig::from_params(&ros.params_for("/crl/foxglove_bridge")?, "/crl")
    }

    #[test]
    fn parameters_have_foxglove_bridge_defaults_and_bad_values_are_refused() {
        let c = config(&[]).unwrap();
        assert_eq!(c.address, "0.0.0.0:8765".parse().unwrap());
        assert!(!c.bulk);
        assert_eq!(c.send_buffer, 1000);
        let e = |a: &[&str]| config(a).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e(&["port:=70000"]).contains("port"));
        assert!(e(&["address:=localhost"]).contains("address"));
        assert!(e(&["send_buffer:=0"]).contains("send_buffer"));
        assert!(e(&["colour:=red"]).contains("colour"));
    }

    #[test]
    fn bulk_topics_are_left_out_unless_asked_for() {
        use crl_msgs::crl_msgs::msg::{BulkChunk, Progress};
        let graph = vec![
            ("/crl/learner/progress".to_string(), Progress::TYPE_NAME.to_string()),
            ("/crl/learner/online_actor".to_string(), BulkChunk::TYPE_NAME.to_string()),
        ];
        let names = |c: FoxgloveConfig| c.select(&graph).unwrap().into_iter().map(|(t, _)| t).collect::<Vec<_>>();
        assert_eq!(names(config(&[]).unwrap()), ["/crl/learner/progress"]);
        assert_eq!(names(config(&["bulk:=true"]).unwrap()).len(), 2);
        assert!(config(&["topics:=[learner/nothing]"]).unwrap().select(&graph).is_err());
    }
}
