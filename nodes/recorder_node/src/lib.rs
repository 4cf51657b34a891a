//! `recorder_node`: subscribes to the graph's topics over DDS and writes them
//! into an MCAP file with the `ros2` profile (crates/record), or a rosbag2
//! directory, so `ros2 bag`, `rosbags`, `mcap-ros2-support` and `crl bag`
//! read the run afterwards. `transport::replay::DdsSink` is the other
//! direction: `crl bag play` publishes a recording again through it.
//!
//! Parameters (`-p name:=value`):
//! - `output` (string): the `.mcap` file, or the directory with
//!   `rosbag2:=true` (default `crl_<unix seconds>.mcap` / `crl_<unix seconds>`);
//! - `rosbag2` (bool, false): write `output/` as a rosbag2 directory;
//! - `topics` (string array, default every topic): patterns (`*` wildcards)
//!   over the graph's topics ([`transport::erased::graph_topics`]: every topic and bulk
//!   topic of `transport::names::ALL`, including `/joint_states` and
//!   `coordinator/results`, and each bulk topic's `/request`); a relative
//!   pattern is taken under the node's namespace (`sim/*` = `/crl/sim/*`);
//!   a pattern that matches no topic is an error;
//! - `exclude` (string array, empty): patterns to leave out;
//! - `bulk` (`record` | `summarize`, default `record`): keep every bulk
//!   chunk, or one data-less chunk per transfer;
//! - `chunk_bytes` (integer, 262144): MCAP chunk size; a chunk reaches the
//!   disk (flushed) as soon as it is full, so a SIGKILL loses at most one;
//! - `chunk_max_ms` (integer, 1000): a chunk is also written once it is
//!   this old, even if no more messages come;
//! - `queue_depth` (integer, 1000): history depth of the subscriptions, so
//!   bursts queue while a chunk is compressed instead of being evicted;
//! - `max_bag_size` (integer bytes, 0 = off) and `max_bag_duration` (integer
//!   seconds, 0 = off), rosbag2's splitting, with `rosbag2:=true` only: the
//!   directory goes on in `<dir>_1.mcap`, `<dir>_2.mcap`, ... once a file
//!   holds that many bytes on disk or spans that long, each file complete,
//!   `metadata.yaml` listing them all;
//! - `drivers` (integer, 1): the graph's drivers; the topics of drivers 1..
//!   (`sim/*` under `driver{j}/`, and their `clock` and `joint_states`
//!   there) are graph topics too, so the default records every driver;
//! - `snapshot_mode` (bool, false) with `max_cache_size` (integer bytes, > 0):
//!   rosbag2's snapshot mode: samples go into an in-memory ring of at most
//!   that many payload bytes (the oldest dropped first), written to the
//!   recording only when `~/snapshot` is called.
//!
//! Services (rosbag2's recorder services and types, `rosbag2_interfaces/srv`,
//! under the node's name, `/crl/recorder/...`): `~/pause`, `~/resume`,
//! `~/toggle_paused`, `~/is_paused` (while paused, samples are taken from DDS
//! and dropped, counted in `paused_dropped`), `~/split_bagfile` (a rosbag2
//! directory goes on in its next file; a plain MCAP file cannot split and
//! says so in the log), `~/snapshot` (in snapshot mode: writes the ring, then
//! answers `success`; outside it answers false).
//!
//! Lost samples (`RecorderStats::lost`, per topic in `lost_by_topic`, logged
//! at the end): gaps in each writer's sequence numbers, what rosbag2 reports
//! as lost messages ([`lost`]).
//!
//! Log time = receive time (wall clock when the sample is taken from DDS, or
//! with `use_sim_time:=true` the latest /clock, as rosbag2's --use-sim-time);
//! publish time = the publisher's DDS source timestamp when it sent one. On
//! shutdown the node takes what is still queued, writes the last chunk and
//! the summary (and `metadata.yaml`); killed, it leaves a file that
//! `record::repair` (`crl bag repair`) completes.

pub mod bench;
mod error;
pub mod lost;

pub use error::{Error, Result};

use futures::stream::StreamExt;
use futures::FutureExt;
use record::{BulkMode, Clock, Recorder, RecorderConfig, RecordingStats, SystemClock, TopicFilter};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use transport::erased;
use transport::qos::{self, QosClass};
use transport::runtime::Shutdown;
use transport::{Node, Params, RosArgs};

/// The node's default name.
pub const NODE_NAME: &str = "recorder";

/// Every parameter the node reads.
pub const PARAMS: &[&str] = &[
    "output",
    "rosbag2",
    "topics",
    "exclude",
    "bulk",
    "chunk_bytes",
    "chunk_max_ms",
    "queue_depth",
    "max_bag_size",
    "max_bag_duration",
    "snapshot_mode",
    "max_cache_size",
    transport::names::DRIVERS_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// The node's configuration, resolved from its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderNodeConfig {
    /// MCAP file, or rosbag2 directory when `rosbag2`.
    pub output: PathBuf,
    /// Write a rosbag2 directory (`<dir>/<dir>_0.mcap` + `metadata.yaml`).
    pub rosbag2: bool,
    /// Include patterns (empty: every graph topic), already expanded to absolute names.
    pub topics: Vec<String>,
    /// Exclude patterns, expanded likewise.
    pub exclude: Vec<String>,
    /// Bulk chunks recorded whole or summarised.
    pub bulk: BulkMode,
    /// MCAP chunk size in bytes.
    pub chunk_bytes: u64,
    /// Longest a chunk stays open, in milliseconds (0: size only).
    pub chunk_max_ms: u64,
    /// Subscription history depth.
    pub queue_depth: usize,
    /// Split the rosbag2 directory at this many bytes per file (0: never).
    pub max_bag_size: u64,
    /// ... or at this many seconds per file (0: never).
    pub max_bag_duration: u64,
    /// Snapshot mode: keep at most this many payload bytes in memory, write
    /// them on `~/snapshot` (None: record as samples come).
    pub snapshot_cache: Option<u64>,
    /// Drivers of the graph (`drivers`, default 1): the topics of drivers
    /// 1.. (`/crl/driver{j}/sim/...`, their clock and joint states) are in
    /// the graph too.
    pub drivers: usize,
}

impl RecorderNodeConfig {
    /// Reads and checks the parameters; relative patterns go under `namespace`.
    pub fn from_params(p: &Params, namespace: &str, now_secs: u64) -> Result<Self> {
        p.check_known(PARAMS)?;
        let rosbag2 = p.bool("rosbag2", false)?;
        let default_output = if rosbag2 { format!("crl_{now_secs}") } else { format!("crl_{now_secs}.mcap") };
        let output = PathBuf::from(p.string("output", &default_output)?);
        if output.as_os_str().is_empty() {
            return Err(Error::Param { name: "output".into(), reason: "is empty".into() });
        }
        let filter = TopicFilter::under_namespace(
            p.string_array("topics", Vec::new())?,
            p.string_array("exclude", Vec::new())?,
            namespace,
        );
        let bulk = match p.string("bulk", "record")?.as_str() {
            "record" => BulkMode::Record,
            "summarize" => BulkMode::Summarize,
            other => {
                return Err(Error::Param {
                    name: "bulk".into(),
                    reason: format!("`{other}` is not record or summarize"),
                })
            }
        };
        let chunk_bytes = p.u64("chunk_bytes", RecorderConfig::default().chunk_size_bytes)?;
        if chunk_bytes == 0 {
            return Err(Error::Param { name: "chunk_bytes".into(), reason: "must be > 0".into() });
        }
        let chunk_max_ms = p.u64("chunk_max_ms", 1000)?;
        let queue_depth = usize::try_from(p.u64("queue_depth", 1000)?)
            .map_err(|e| Error::Param { name: "queue_depth".into(), reason: e.to_string() })?;
        let max_bag_size = p.u64("max_bag_size", 0)?;
        let max_bag_duration = p.u64("max_bag_duration", 0)?;
        if !rosbag2 && (max_bag_size > 0 || max_bag_duration > 0) {
            let name = if max_bag_size > 0 { "max_bag_size" } else { "max_bag_duration" };
            return Err(Error::Param {
                name: name.into(),
                reason: "splitting needs a rosbag2 directory (rosbag2:=true)".into(),
            });
        }
        let snapshot_cache = match (p.bool("snapshot_mode", false)?, p.u64("max_cache_size", 0)?) {
            (false, _) => None,
            (true, 0) => {
                return Err(Error::Param {
                    name: "max_cache_size".into(),
                    reason: "snapshot_mode needs a cache size in bytes > 0".into(),
                })
            }
            (true, n) => Some(n),
        };
        let drivers = transport::names::drivers(p)?;
        Ok(Self {
            snapshot_cache,
            drivers,
            output,
            rosbag2,
            topics: filter.include,
            exclude: filter.exclude,
            bulk,
            chunk_bytes,
            chunk_max_ms,
            queue_depth,
            max_bag_size,
            max_bag_duration,
        })
    }

    /// The record crate's configuration.
    pub fn recorder_config(&self) -> RecorderConfig {
        RecorderConfig {
            chunk_size_bytes: self.chunk_bytes,
            max_chunk_duration_nanos: self.chunk_max_ms.saturating_mul(1_000_000),
            topics: self.filter(),
            bulk: self.bulk,
            max_file_bytes: self.max_bag_size,
            max_file_duration_nanos: self.max_bag_duration.saturating_mul(1_000_000_000),
            ..RecorderConfig::default()
        }
    }

    fn filter(&self) -> TopicFilter {
        TopicFilter { include: self.topics.clone(), exclude: self.exclude.clone() }
    }

    /// The graph topics (resolved name, type) this configuration records;
    /// fails on a pattern that matches none of them.
    pub fn select(&self, graph: &[(String, String)]) -> Result<Vec<(String, String)>> {
        Ok(self.filter().select(graph)?)
    }
}

/// Hooks for callers that run the node in-process (tests, the benchmark, a launcher).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// DDS domain; `None`: `$ROS_DOMAIN_ID`, else 0.
    pub domain_id: Option<u16>,
    /// Incremented for every sample taken from DDS (recorded or not).
    pub received: Option<Arc<AtomicU64>>,
    /// Samples taken from DDS per topic, for callers that must know a
    /// subscription has matched its publisher (a reliable, volatile reader
    /// only gets what is written after *it* has matched the writer).
    pub received_by_topic: Option<Arc<std::sync::Mutex<BTreeMap<String, u64>>>>,
}

/// What a recorder run did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecorderStats {
    /// The MCAP file (inside the directory for rosbag2).
    pub mcap_path: PathBuf,
    /// Topics subscribed, sorted.
    pub subscribed: Vec<String>,
    /// Samples taken from DDS.
    pub received: u64,
    /// Samples that did not decode as their topic's type (dropped by transport).
    pub malformed: u64,
    /// Receive errors other than malformed samples (logged and skipped).
    pub receive_errors: u64,
    /// Samples the recorder never got, from gaps in each writer's sequence
    /// numbers ([`lost`]): in all, and per topic (topics with none left out).
    pub lost: u64,
    pub lost_by_topic: BTreeMap<String, u64>,
    /// Samples dropped because the recording was paused (`~/pause`).
    pub paused_dropped: u64,
    /// Files begun on `~/split_bagfile`.
    pub splits_requested: u64,
    /// Snapshots written (`~/snapshot`), and samples the ring dropped before any took them.
    pub snapshots: u64,
    pub snapshot_evicted: u64,
    /// The recorder's counters (messages, chunks, per topic).
    pub recording: RecordingStats,
}

/// The node's simulated clock as the recorder's log-time source.
struct NodeClock(transport::Clock);

impl Clock for NodeClock {
    fn now_nanos(&self) -> u64 {
        transport::clock::nanos(&self.0.now())
    }
    fn sleep_until(&self, deadline_nanos: u64) {
        while self.now_nanos() < deadline_nanos {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

/// Runs the node until `shutdown`; returns what it recorded.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<RecorderStats> {
    run_with(args, shutdown, &Options::default())
}

/// [`run`] with in-process hooks.
pub fn run_with(args: &RosArgs, shutdown: &Shutdown, options: &Options) -> Result<RecorderStats> {
    let mut node = Node::new(NODE_NAME, args, options.domain_id)?;
    // Log times: wall time, or with `use_sim_time` the latest /clock (as
    // rosbag2's `--use-sim-time`). The default file name is always wall time.
    let clock: Arc<dyn Clock> =
        if node.clock().is_sim() { Arc::new(NodeClock(node.clock())) } else { Arc::new(SystemClock) };
    let config = RecorderNodeConfig::from_params(
        node.params(),
        node.resolver().namespace(),
        SystemClock.now_nanos() / 1_000_000_000,
    )?;
    let topics = config.select(&erased::graph_topics(&node, config.drivers)?)?;

    let mut rec = if config.rosbag2 {
        Recorder::create_rosbag2(&config.output, config.recorder_config(), clock.clone())?
    } else {
        Recorder::create(&config.output, config.recorder_config(), clock.clone())?
    };
    let mcap_path = if config.rosbag2 {
        config.output.join(record::rosbag2::mcap_file_name(&config.output))
    } else {
        config.output.clone()
    };

    let mut streams = Vec::with_capacity(topics.len());
    let mut malformed = Vec::with_capacity(topics.len());
    for (index, (topic, type_name)) in topics.iter().enumerate() {
        let class = QosClass::for_type(type_name);
        rec.add_topic(topic, type_name, &[qos::to_record(&class.offered())])?;
        let sub = erased::subscribe(&mut node, topic, type_name, class.deep(config.queue_depth), index)?;
        streams.push(sub.stream);
        malformed.push(sub.malformed);
    }
    let subscribed: Vec<String> = topics.iter().map(|(t, _)| t.clone()).collect();
    let control = Control::serve(&mut node)?;
    tracing::info!(output = %config.output.display(), topics = subscribed.len(), bulk = ?config.bulk, "recording");

    // One timer for the loop's idle wake-ups (idle flush, shutdown), not one per message.
    let mut ticker = transport::Ticker::new(Duration::from_millis(100));
    let mut all = futures::stream::select_all(streams);
    let (mut received, mut receive_errors, mut paused_dropped) = (0u64, 0u64, 0u64);
    let mut lost = lost::LostSamples::default();
    // Snapshot mode: (topic index, payload, log time, publish time), oldest first.
    let ring = std::cell::RefCell::new(Ring::default());
    let paused = control.paused.clone();
    // `~/split_bagfile`: taken before the next sample is written (so what is
    // sent after the call's answer lands in the next file) and when idle.
    let splits = std::cell::Cell::new(0u64);
    let maybe_split = |rec: &mut Recorder<_>| -> Result<()> {
        if control.split.swap(false, Ordering::SeqCst) {
            if rec.split_now()? {
                splits.set(splits.get() + 1);
                let file = rec.files().last().map(|p| p.display().to_string()).unwrap_or_default();
                tracing::info!(file, "split_bagfile: next file");
            } else {
                tracing::warn!("split_bagfile: a single MCAP file cannot split (record with rosbag2:=true)");
            }
        }
        Ok(())
    };
    let mut chunks_logged = 0u64;
    // Receive time of the first message of the open chunk, for the idle flush.
    let mut open_since: Option<u64> = None;
    let chunk_max_nanos = config.chunk_max_ms.saturating_mul(1_000_000);
    let mut write = |item: Option<transport::Result<erased::Sample>>, rec: &mut Recorder<_>| -> Result<()> {
        match item {
            Some(Ok(s)) => {
                received += 1;
                lost.observe(s.index, s.publisher, s.sequence_number);
                if let Some(c) = &options.received {
                    c.fetch_add(1, Ordering::Relaxed);
                }
                let (topic, type_name) = &topics[s.index];
                if let Some(m) = &options.received_by_topic {
                    *m.lock().unwrap_or_else(|e| e.into_inner()).entry(topic.clone()).or_default() += 1;
                }
                if paused.load(Ordering::SeqCst) {
                    paused_dropped += 1;
                    return Ok(());
                }
                maybe_split(rec)?;
                let now = clock.now_nanos();
                match config.snapshot_cache {
                    Some(max) => ring.borrow_mut().push((s.index, s.cdr, now, s.source_nanos.unwrap_or(now)), max),
                    None => {
                        rec.write_with_times(topic, type_name, &s.cdr, now, s.source_nanos.unwrap_or(now))?;
                    }
                }
            }
            Some(Err(e)) => {
                receive_errors += 1;
                tracing::warn!(error = %e, "receive failed; sample skipped");
            }
            None => {}
        }
        Ok(())
    };
    let mut after_write = |rec: &mut Recorder<_>, open_since: &mut Option<u64>| -> Result<()> {
        maybe_split(rec)?;
        while let Ok(reply) = control.snapshot.try_recv() {
            let ok = config.snapshot_cache.is_some();
            if ok {
                let mut r = ring.borrow_mut();
                let n = r.items.len();
                for (i, cdr, log, publish) in r.items.drain(..) {
                    let (topic, type_name) = &topics[i];
                    rec.write_with_times(topic, type_name, &cdr, log, publish)?;
                }
                r.bytes = 0;
                r.snapshots += 1;
                rec.flush()?;
                tracing::info!(messages = n, "snapshot written");
            }
            let _ = reply.send(ok);
        }
        let now = clock.now_nanos();
        let pending = rec.stats().messages > rec.stats().messages_in_written_chunks;
        if pending && open_since.is_some_and(|t| chunk_max_nanos > 0 && now.saturating_sub(t) >= chunk_max_nanos) {
            rec.flush()?;
        }
        let s = rec.stats();
        if s.chunks > chunks_logged {
            chunks_logged = s.chunks;
            // The crash test reads this line to know what is safely on disk.
            tracing::debug!("chunk {} written, {} messages on disk", s.chunks, s.messages_in_written_chunks);
        }
        let pending = s.messages > s.messages_in_written_chunks;
        *open_since = match (*open_since, pending) {
            (_, false) => None,
            (Some(t), true) => Some(t),
            (None, true) => Some(now),
        };
        Ok(())
    };
    while !shutdown.is_set() {
        // Take what is queued without a timer per sample, then wait a little.
        while let Some(item) = all.next().now_or_never() {
            write(item, &mut rec)?;
            after_write(&mut rec, &mut open_since)?;
            if shutdown.is_set() {
                break;
            }
        }
        if let Some(item) = ticker.block_race(all.next()) {
            write(item, &mut rec)?;
        }
        after_write(&mut rec, &mut open_since)?;
    }
    // Shutdown: what already arrived still goes into the file.
    while let Some(item) = all.next().now_or_never() {
        if item.is_none() {
            break;
        }
        write(item, &mut rec)?;
    }
    let malformed: u64 = malformed.iter().map(|m| m()).sum();
    let lost_by_topic: BTreeMap<String, u64> = topics
        .iter()
        .enumerate()
        .filter(|(i, _)| lost.of(*i) > 0)
        .map(|(i, (topic, _))| (topic.clone(), lost.of(i)))
        .collect();
    let lost = lost.total();
    let splits_requested = splits.get();
    let (snapshots, snapshot_evicted) = (ring.borrow().snapshots, ring.borrow().evicted);
    control.stop();
    let recording = rec.finish()?;
    tracing::info!(
        messages = recording.messages,
        chunks = recording.chunks,
        received,
        malformed,
        lost,
        output = %config.output.display(),
        "recording finished"
    );
    if lost > 0 {
        tracing::warn!(lost, by_topic = ?lost_by_topic, "samples lost before the recorder took them (sequence-number gaps)");
    }
    Ok(RecorderStats {
        mcap_path,
        subscribed,
        received,
        malformed,
        receive_errors,
        lost,
        lost_by_topic,
        paused_dropped,
        splits_requested,
        snapshots,
        snapshot_evicted,
        recording,
    })
}

/// Snapshot mode's in-memory ring.
#[derive(Default)]
struct Ring {
    items: std::collections::VecDeque<(usize, Vec<u8>, u64, u64)>,
    bytes: u64,
    evicted: u64,
    snapshots: u64,
}

impl Ring {
    /// Keeps `item`, dropping the oldest until at most `max` payload bytes are held.
    fn push(&mut self, item: (usize, Vec<u8>, u64, u64), max: u64) {
        self.bytes += item.1.len() as u64;
        self.items.push_back(item);
        while self.bytes > max {
            let Some(old) = self.items.pop_front() else { break };
            self.bytes -= old.1.len() as u64;
            self.evicted += 1;
        }
    }
}

/// rosbag2's recorder services, each answered on its own thread until the
/// recording ends: the state they share with the recording loop.
struct Control {
    paused: Arc<std::sync::atomic::AtomicBool>,
    split: Arc<std::sync::atomic::AtomicBool>,
    /// `~/snapshot` calls, each waiting for the loop's answer.
    snapshot: std::sync::mpsc::Receiver<std::sync::mpsc::SyncSender<bool>>,
    stop: Shutdown,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Control {
    fn serve(node: &mut Node) -> Result<Self> {
        use crl_msgs::rosbag2_interfaces::srv::{
            IsPaused_Request, IsPaused_Response, Pause_Request, Pause_Response, Resume_Request, Resume_Response,
            Snapshot_Request, Snapshot_Response, SplitBagfile_Request, SplitBagfile_Response, TogglePaused_Request,
            TogglePaused_Response,
        };
        use std::sync::atomic::AtomicBool;
        let paused = Arc::new(AtomicBool::new(false));
        let split = Arc::new(AtomicBool::new(false));
        let stop = Shutdown::new();
        let mut threads = Vec::new();
        fn spawn<Req, Resp>(
            threads: &mut Vec<std::thread::JoinHandle<()>>,
            server: transport::Server<Req, Resp>,
            stop: &Shutdown,
            f: impl FnMut(Req) -> Resp + Send + 'static,
        ) where
            Req: crl_msgs::RosMessage + Clone + Send + 'static,
            Resp: crl_msgs::RosMessage + Send + 'static,
            transport::Server<Req, Resp>: Send,
        {
            let stop = stop.clone();
            threads.push(std::thread::spawn(move || transport::runtime::serve_until(&server, &stop, f)));
        }
        let set = |to: bool, what: &'static str| {
            let p = paused.clone();
            move || {
                if p.swap(to, Ordering::SeqCst) != to {
                    tracing::info!("recording {what}");
                }
            }
        };
        let (pause, resume) = (set(true, "paused"), set(false, "resumed"));
        spawn(&mut threads, node.server::<Pause_Request, Pause_Response>("~/pause")?, &stop, move |_| {
            pause();
            Pause_Response::default()
        });
        spawn(&mut threads, node.server::<Resume_Request, Resume_Response>("~/resume")?, &stop, move |_| {
            resume();
            Resume_Response::default()
        });
        let p = paused.clone();
        spawn(
            &mut threads,
            node.server::<TogglePaused_Request, TogglePaused_Response>("~/toggle_paused")?,
            &stop,
            move |_| {
                let was = p.fetch_xor(true, Ordering::SeqCst);
                tracing::info!("recording {}", if was { "resumed" } else { "paused" });
                TogglePaused_Response::default()
            },
        );
        let p = paused.clone();
        spawn(&mut threads, node.server::<IsPaused_Request, IsPaused_Response>("~/is_paused")?, &stop, move |_| {
            IsPaused_Response { paused: p.load(Ordering::SeqCst) }
        });
        let sp = split.clone();
        spawn(
            &mut threads,
            node.server::<SplitBagfile_Request, SplitBagfile_Response>("~/split_bagfile")?,
            &stop,
            move |_| {
                sp.store(true, Ordering::SeqCst);
                SplitBagfile_Response::default()
            },
        );
        let (asks, snapshot) = std::sync::mpsc::channel::<std::sync::mpsc::SyncSender<bool>>();
        spawn(&mut threads, node.server::<Snapshot_Request, Snapshot_Response>("~/snapshot")?, &stop, move |_| {
            let (tx, rx) = std::sync::mpsc::sync_channel(1);
            let success = asks.send(tx).is_ok() && rx.recv_timeout(Duration::from_secs(10)).unwrap_or(false);
            Snapshot_Response { success }
        });
        Ok(Self { paused, split, snapshot, stop, threads })
    }

    /// Ends the services and waits for their threads.
    fn stop(mut self) {
        self.stop.trigger();
        for t in std::mem::take(&mut self.threads) {
            let _ = t.join();
        }
    }
}

impl Drop for Control {
    /// A recording that ends on an error ends its services too.
    fn drop(&mut self) {
        self.stop.trigger();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn params(s: &str) -> Params {
        RosArgs::parse(s.split_whitespace()).unwrap().params_for("/crl/recorder").unwrap()
    }

    fn graph() -> Vec<(String, String)> {
        let node_free = transport::names::Resolver::new("/crl", "recorder", &[]).unwrap();
        let mut out = Vec::new();
        for (name, kind, ty) in transport::names::ALL {
            if matches!(kind, transport::names::Kind::Topic | transport::names::Kind::Bulk) {
                out.push((node_free.resolve(name).unwrap(), ty.to_string()));
            }
        }
        out
    }

    #[test]
    fn defaults_record_everything_into_a_timestamped_file() {
        let c = RecorderNodeConfig::from_params(&params(""), "/crl", 42).unwrap();
        assert_eq!(c.output, PathBuf::from("crl_42.mcap"));
        assert_eq!(c.bulk, BulkMode::Record);
        assert_eq!(c.select(&graph()).unwrap(), graph());
        let c = RecorderNodeConfig::from_params(&params("--ros-args -p rosbag2:=true"), "/crl", 42).unwrap();
        assert_eq!(c.output, PathBuf::from("crl_42"));
    }

    #[test]
    fn patterns_are_expanded_under_the_namespace_and_must_match() {
        let p = params("--ros-args -p topics:=[sim/*,/joint_states] -p exclude:=[sim/action] -p bulk:=summarize");
        let c = RecorderNodeConfig::from_params(&p, "/crl", 0).unwrap();
        assert_eq!(c.topics, ["/crl/sim/*", "/joint_states"]);
        assert_eq!(c.bulk, BulkMode::Summarize);
        let got: Vec<String> = c.select(&graph()).unwrap().into_iter().map(|(t, _)| t).collect();
        let batched = ["/crl/sim/observation_batch", "/crl/sim/action_batch"];
        let events = "/crl/sim/transition_event";
        let camera = "/crl/sim/camera/image/compressed";
        assert_eq!(
            got,
            ["/crl/sim/observation", "/joint_states", "/crl/sim/ee_pose", camera, batched[0], batched[1], events]
        );
        assert_eq!(c.drivers, 1);
        let p = params("--ros-args -p drivers:=3");
        assert_eq!(RecorderNodeConfig::from_params(&p, "/crl", 0).unwrap().drivers, 3);
        let e = RecorderNodeConfig::from_params(&params("--ros-args -p drivers:=0"), "/crl", 0).unwrap_err();
        assert!(e.to_string().contains("drivers"), "{e}");
        let p = params("--ros-args -p topics:=[sim/obsrvation]");
        let e = RecorderNodeConfig::from_params(&p, "/crl", 0).unwrap().select(&graph()).unwrap_err();
        assert!(e.to_string().contains("/crl/sim/obsrvation"), "{e}");
    }

    #[test]
    fn bad_parameters_are_named() {
        for (args, name) in [
            ("--ros-args -p bulk:=drop", "bulk"),
            ("--ros-args -p chunk_bytes:=0", "chunk_bytes"),
            ("--ros-args -p chunk_bytes:=-5", "chunk_bytes"),
            ("--ros-args -p topcs:=[a]", "topcs"),
            ("--ros-args -p rosbag2:=yes_please", "rosbag2"),
        ] {
            let e = RecorderNodeConfig::from_params(&params(args), "/crl", 0).unwrap_err().to_string();
            assert!(e.contains(&format!("`{name}`")), "{args}: {e}");
        }
    }
}
