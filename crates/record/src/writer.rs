//! The recorder: writes ROS 2 messages (already CDR-encoded) into an MCAP file
//! with the `ros2` profile, so `ros2 bag`, `rosbags` and `mcap-ros2-support`
//! read it.
//!
//! Where the recorder node plugs in: `recorder_node` (DDS, in `nodes/`)
//! subscribes to every topic it discovers with `crates/transport` and, for
//! each sample, calls [`Recorder::write`] with the topic, the ROS 2 type name
//! (`crl_msgs/msg/Observation`), the serialized CDR bytes exactly as they
//! arrived (encapsulation header included) and the receive time from its
//! clock ([`Recorder::write_now`] reads the injected [`Clock`]). It calls
//! [`Recorder::add_topic`] first when it knows the publisher's offered QoS, so
//! the file carries them as `offered_qos_profiles`, and [`Recorder::finish`]
//! on shutdown. Nothing here knows about DDS.
//!
//! Crash safety: chunks are built in memory and written whole, then the file
//! is flushed to the OS, when the open chunk holds `chunk_size_bytes` or spans
//! `max_chunk_duration_nanos` of log time. A SIGKILL therefore loses only the
//! open chunk; `crate::repair` rebuilds the summary of what is on disk.

use crate::clock::{Clock, SystemClock};
use crate::error::IoContext;
use crate::qos::{to_rosbag2_yaml, QosProfile};
use crate::rosbag2;
use crate::{Error, Result, TopicFilter};
use crl_msgs::crl_msgs::msg::BulkChunk;
use crl_msgs::RosMessage;
use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The MCAP profile of ROS 2 recordings.
pub const PROFILE: &str = "ros2";
/// Schema encoding of `.msg` definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of ROS 2 payloads.
pub const MESSAGE_ENCODING: &str = "cdr";
/// The library string written into the MCAP header.
pub const LIBRARY: &str = concat!("crl-record ", env!("CARGO_PKG_VERSION"));
/// The channel metadata key of a topic's REP-2011 type hash (rosbag2's MCAP storage, Jazzy).
pub const TYPE_HASH_KEY: &str = "topic_type_hash";

/// What to do with bulk topics (types in [`RecorderConfig::bulk_types`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BulkMode {
    /// Record every chunk as it arrived (weights and buffers land in the file).
    #[default]
    Record,
    /// Record one `BulkChunk` per transfer: its last chunk (index `count - 1`,
    /// the one that carries the payload's SHA-256), the first time it is
    /// seen, with `data` emptied. `kind`, `metadata`, `count`, `total_bytes`
    /// and `sha256` still say what was sent and identify it, at about 200
    /// bytes per transfer instead of its payload; a transfer whose last
    /// chunk never came (it did not complete) leaves no summary.
    Summarize,
}

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compression {
    #[default]
    Zstd,
    None,
}

/// How to record. Every field has a default; YAML/JSON configs may give a subset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// Target uncompressed size of a chunk; a chunk is written once it holds this much.
    pub chunk_size_bytes: u64,
    /// A chunk is also written once its messages span this much log time, so a
    /// quiet topic still reaches the disk (0: size only).
    pub max_chunk_duration_nanos: u64,
    /// Chunk compression.
    pub compression: Compression,
    /// zstd level (0: zstd's default, 3).
    pub zstd_level: u32,
    /// Which topics to record.
    pub topics: TopicFilter,
    /// Types treated as bulk transfers.
    pub bulk_types: Vec<String>,
    /// Record bulk chunks whole or summarised.
    pub bulk: BulkMode,
    /// A rosbag2 directory goes on in a new file (`<name>_1.mcap`, ...) once
    /// the current one holds this many bytes on disk (0: never; rosbag2's
    /// `--max-bag-size`). Checked as each chunk is written.
    pub max_file_bytes: u64,
    /// ... or once its messages span this much log time (0: never;
    /// rosbag2's `--max-bag-duration`).
    pub max_file_duration_nanos: u64,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            chunk_size_bytes: 256 * 1024,
            max_chunk_duration_nanos: 1_000_000_000,
            compression: Compression::Zstd,
            zstd_level: 0,
            topics: TopicFilter::default(),
            bulk_types: vec![BulkChunk::TYPE_NAME.to_string()],
            bulk: BulkMode::Record,
            max_file_bytes: 0,
            max_file_duration_nanos: 0,
        }
    }
}

impl RecorderConfig {
    /// True when a recording goes on in several files.
    pub fn splits(&self) -> bool {
        self.max_file_bytes > 0 || self.max_file_duration_nanos > 0
    }
}

/// What [`Recorder::write`] did with a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// Written into the open chunk.
    Recorded,
    /// Written (as a data-less summary) because it is the first chunk of a bulk transfer.
    Summarized,
    /// Dropped: the topic filter rejects the topic.
    Filtered,
    /// Dropped: a later chunk of a summarised bulk transfer.
    SummarizedAway,
}

/// Per-topic counters of a recording.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TopicStats {
    pub type_name: String,
    pub offered_qos_profiles: String,
    pub message_count: u64,
    pub payload_bytes: u64,
}

/// Counters of a recording, kept as it goes.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RecordingStats {
    pub messages: u64,
    pub payload_bytes: u64,
    /// Chunks written to the file (and flushed).
    pub chunks: u64,
    /// Messages whose chunks have been written; a crash keeps at least these.
    pub messages_in_written_chunks: u64,
    pub filtered: u64,
    pub summarized_away: u64,
    pub start_nanos: Option<u64>,
    pub end_nanos: Option<u64>,
    /// Sorted by topic.
    pub topics: BTreeMap<String, TopicStats>,
}

struct Topic {
    channel_id: u16,
    type_name: String,
    sequence: u32,
}

/// Writes one MCAP recording. `W` is a file ([`Recorder::create`]) or any
/// seekable sink (tests, benchmarks).
pub struct Recorder<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    config: RecorderConfig,
    clock: Arc<dyn Clock>,
    schemas: HashMap<String, u16>,
    topics: HashMap<String, Topic>,
    bulk_types: BTreeSet<String>,
    transfers_seen: HashMap<String, BTreeSet<String>>,
    open_chunk_bytes: u64,
    open_chunk_start: Option<u64>,
    open_chunk_messages: u64,
    stats: RecordingStats,
    rosbag2_dir: Option<PathBuf>,
    mcap_path: Option<PathBuf>,
    split: Option<Split<W>>,
}

/// A rosbag2 directory recorded into several files.
struct Split<W> {
    dir: PathBuf,
    /// Every file of the recording so far, the one being written last.
    files: Vec<PathBuf>,
    /// Log time of the first message in the current file.
    file_start: Option<u64>,
    /// The current file reached its size when its last chunk was written.
    full: bool,
    open: Opener<W>,
}

/// Opens the next file of a split recording.
type Opener<W> = Box<dyn FnMut(&Path) -> Result<W> + Send>;

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("config", &self.config).field("stats", &self.stats).finish_non_exhaustive()
    }
}

impl Recorder<BufWriter<File>> {
    /// Records into the MCAP file `path` (created or truncated).
    pub fn create(path: &Path, config: RecorderConfig, clock: Arc<dyn Clock>) -> Result<Self> {
        if config.splits() {
            return Err(Error::Config("splitting into several files needs a rosbag2 directory".into()));
        }
        Self::create_file(path, config, clock)
    }

    fn create_file(path: &Path, config: RecorderConfig, clock: Arc<dyn Clock>) -> Result<Self> {
        let mut r = Self::new(open_file(path)?, config, clock)?;
        r.mcap_path = Some(path.into());
        Ok(r)
    }

    /// Records a rosbag2 directory: `dir/<name>_0.mcap` (then `_1`, `_2`, ...
    /// when the config splits), and `dir/metadata.yaml` listing them, written
    /// by [`Recorder::finish`] (or by `repair` after a crash).
    pub fn create_rosbag2(dir: &Path, config: RecorderConfig, clock: Arc<dyn Clock>) -> Result<Self> {
        std::fs::create_dir_all(dir).at(dir)?;
        let path = dir.join(rosbag2::mcap_file_name(dir));
        let mut r = Self::create_file(&path, config, clock)?;
        r.rosbag2_dir = Some(dir.into());
        // Split by the config's limits, or on request (Recorder::split_now).
        r.split = Some(Split {
            dir: dir.into(),
            files: vec![path],
            file_start: None,
            full: false,
            open: Box::new(|p: &Path| open_file(p)),
        });
        Ok(r)
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Records into `w`.
    pub fn new(w: W, config: RecorderConfig, clock: Arc<dyn Clock>) -> Result<Self> {
        config.topics.validate()?;
        if config.chunk_size_bytes == 0 {
            return Err(Error::Config("chunk_size_bytes must be > 0".into()));
        }
        let mcap = mcap_writer(&config, w)?;
        let bulk_types = config.bulk_types.iter().cloned().collect();
        Ok(Self {
            mcap,
            config,
            clock,
            schemas: HashMap::new(),
            topics: HashMap::new(),
            bulk_types,
            transfers_seen: HashMap::new(),
            open_chunk_bytes: 0,
            open_chunk_start: None,
            open_chunk_messages: 0,
            stats: RecordingStats::default(),
            rosbag2_dir: None,
            mcap_path: None,
            split: None,
        })
    }
}

fn open_file(path: &Path) -> Result<BufWriter<File>> {
    Ok(BufWriter::with_capacity(1 << 20, File::create(path).at(path)?))
}

/// The MCAP writer every file of a recording is written with.
fn mcap_writer<W: Write + Seek>(config: &RecorderConfig, w: W) -> Result<mcap::Writer<W>> {
    let options = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(LIBRARY)
        .compression(match config.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::None => None,
        })
        .compression_level(config.zstd_level)
        // One thread: output must not depend on the machine, and the
        // recorder shares its cores with the nodes it records.
        .compression_threads(0)
        // We decide where chunks end (size or time), see `maybe_flush`.
        .chunk_size(None)
        // Build each chunk in memory and write it whole: a crash never
        // leaves a chunk header pointing at missing data.
        .disable_seeking(true);
    Ok(options.create(w)?)
}

impl<W: Write + Seek> Recorder<W> {
    /// A recorder with the wall clock.
    pub fn with_system_clock(w: W, config: RecorderConfig) -> Result<Self> {
        Self::new(w, config, Arc::new(SystemClock))
    }

    /// Counters so far.
    pub fn stats(&self) -> &RecordingStats {
        &self.stats
    }

    /// The configuration.
    pub fn config(&self) -> &RecorderConfig {
        &self.config
    }

    /// Declares a topic with the QoS its publishers offer. Optional: a topic
    /// first seen in [`Self::write`] is added with no QoS (players then use
    /// their defaults). Returns false if the filter rejects the topic.
    pub fn add_topic(&mut self, topic: &str, type_name: &str, offered_qos: &[QosProfile]) -> Result<bool> {
        if !self.config.topics.accepts(topic) {
            return Ok(false);
        }
        self.channel(topic, type_name, offered_qos)?;
        Ok(true)
    }

    fn channel(&mut self, topic: &str, type_name: &str, offered_qos: &[QosProfile]) -> Result<u16> {
        if let Some(t) = self.topics.get(topic) {
            if t.type_name != type_name {
                return Err(Error::TypeMismatch {
                    topic: topic.into(),
                    existing: t.type_name.clone(),
                    requested: type_name.into(),
                });
            }
            return Ok(t.channel_id);
        }
        let qos = to_rosbag2_yaml(offered_qos);
        let channel_id = self.declare(topic, type_name, qos.clone())?;
        self.topics.insert(topic.into(), Topic { channel_id, type_name: type_name.into(), sequence: 0 });
        self.stats.topics.insert(
            topic.into(),
            TopicStats { type_name: type_name.into(), offered_qos_profiles: qos, ..Default::default() },
        );
        Ok(channel_id)
    }

    /// Adds `topic`'s channel (and its type's schema, once per file) to the current file.
    fn declare(&mut self, topic: &str, type_name: &str, qos_yaml: String) -> Result<u16> {
        let schema_id = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let definition = crl_msgs::definition(type_name).ok_or_else(|| Error::UnknownType(type_name.into()))?;
                let id = self.mcap.add_schema(type_name, SCHEMA_ENCODING, definition.as_bytes())?;
                self.schemas.insert(type_name.into(), id);
                id
            }
        };
        // rosbag2 (Jazzy and later) keeps each topic's REP-2011 type hash here too.
        let hash = crl_msgs::type_hash(type_name).ok_or_else(|| Error::UnknownType(type_name.into()))?;
        let metadata = BTreeMap::from([
            ("offered_qos_profiles".to_string(), qos_yaml),
            (TYPE_HASH_KEY.to_string(), hash.to_string()),
        ]);
        Ok(self.mcap.add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)?)
    }

    /// Records one message received now (by the injected clock).
    pub fn write_now(&mut self, topic: &str, type_name: &str, cdr: &[u8]) -> Result<Written> {
        let t = self.clock.now_nanos();
        self.write(topic, type_name, cdr, t)
    }

    /// Records one message: `cdr` is the serialized payload with its 4-byte
    /// encapsulation header, `receive_nanos` its receive time (MCAP log time
    /// and publish time).
    pub fn write(&mut self, topic: &str, type_name: &str, cdr: &[u8], receive_nanos: u64) -> Result<Written> {
        self.write_with_times(topic, type_name, cdr, receive_nanos, receive_nanos)
    }

    /// As [`Self::write`], with a separate publish time (e.g. the sender's source timestamp).
    pub fn write_with_times(
        &mut self,
        topic: &str,
        type_name: &str,
        cdr: &[u8],
        log_nanos: u64,
        publish_nanos: u64,
    ) -> Result<Written> {
        if !self.config.topics.accepts(topic) {
            self.stats.filtered += 1;
            return Ok(Written::Filtered);
        }
        let mut summarized: Option<Vec<u8>> = None;
        if self.config.bulk == BulkMode::Summarize && self.bulk_types.contains(type_name) {
            let mut chunk: BulkChunk = crl_msgs::from_cdr(cdr).map_err(|source| Error::Cdr {
                topic: topic.into(),
                type_name: type_name.into(),
                source,
            })?;
            let seen = self.transfers_seen.entry(topic.into()).or_default();
            if chunk.index.saturating_add(1) != chunk.count || !seen.insert(chunk.transfer_id.clone()) {
                self.stats.summarized_away += 1;
                return Ok(Written::SummarizedAway);
            }
            chunk.data.clear();
            summarized = Some(crl_msgs::to_cdr(&chunk).map_err(|source| Error::Cdr {
                topic: topic.into(),
                type_name: type_name.into(),
                source,
            })?);
        }
        let payload = summarized.as_deref().unwrap_or(cdr);
        if let Some(sp) = &self.split {
            let max = self.config.max_file_duration_nanos;
            let long = max > 0 && sp.file_start.is_some_and(|t0| log_nanos.saturating_sub(t0) >= max);
            if sp.full || long {
                self.next_file()?;
            }
        }
        if let Some(sp) = &mut self.split {
            sp.file_start.get_or_insert(log_nanos);
        }
        let channel_id = self.channel(topic, type_name, &[])?;
        let t = self.topics.get_mut(topic).ok_or_else(|| Error::Config(format!("topic {topic} vanished")))?;
        let header =
            MessageHeader { channel_id, sequence: t.sequence, log_time: log_nanos, publish_time: publish_nanos };
        t.sequence = t.sequence.wrapping_add(1);
        self.mcap.write_to_known_channel(&header, payload)?;

        let s = &mut self.stats;
        s.messages += 1;
        s.payload_bytes += payload.len() as u64;
        s.start_nanos = Some(s.start_nanos.map_or(log_nanos, |v| v.min(log_nanos)));
        s.end_nanos = Some(s.end_nanos.map_or(log_nanos, |v| v.max(log_nanos)));
        if let Some(ts) = s.topics.get_mut(topic) {
            ts.message_count += 1;
            ts.payload_bytes += payload.len() as u64;
        }
        // Message record: opcode, length, channel, sequence, two times, data.
        self.open_chunk_bytes += 31 + payload.len() as u64;
        self.open_chunk_messages += 1;
        let start = *self.open_chunk_start.get_or_insert(log_nanos);
        let too_long = self.config.max_chunk_duration_nanos > 0
            && log_nanos.saturating_sub(start) >= self.config.max_chunk_duration_nanos;
        if self.open_chunk_bytes >= self.config.chunk_size_bytes || too_long {
            self.flush()?;
        }
        Ok(if summarized.is_some() { Written::Summarized } else { Written::Recorded })
    }

    /// Writes the open chunk (if any) and flushes the file to the OS.
    pub fn flush(&mut self) -> Result<()> {
        if self.open_chunk_messages > 0 {
            self.mcap.flush()?;
            self.stats.chunks += 1;
            self.stats.messages_in_written_chunks += self.open_chunk_messages;
            if let (Some(sp), max) = (&mut self.split, self.config.max_file_bytes) {
                if max > 0 {
                    let current = sp.files.last().map(|p| std::fs::metadata(p).at(p)).transpose()?;
                    sp.full = current.is_some_and(|m| m.len() >= max);
                }
            }
        }
        self.open_chunk_bytes = 0;
        self.open_chunk_start = None;
        self.open_chunk_messages = 0;
        Ok(())
    }

    /// Goes on in the next file now (rosbag2's `~/split_bagfile`): false, and
    /// nothing done, for a plain MCAP file, which cannot split.
    pub fn split_now(&mut self) -> Result<bool> {
        if self.split.is_none() {
            return Ok(false);
        }
        self.next_file()?;
        Ok(true)
    }

    /// Ends the current file of a split recording (its summary written) and
    /// goes on in the next, `<name>_<k+1>.mcap`, declaring every topic again
    /// (same channel order, QoS and type) so each file reads on its own;
    /// per-topic sequence numbers carry on.
    fn next_file(&mut self) -> Result<()> {
        self.flush()?;
        let Some(sp) = self.split.as_mut() else { return Ok(()) };
        let path = sp.dir.join(rosbag2::mcap_file_name_at(&sp.dir, sp.files.len()));
        let w = (sp.open)(&path)?;
        let old = std::mem::replace(&mut self.mcap, mcap_writer(&self.config, w)?);
        finish_writer(old)?;
        sp.files.push(path.clone());
        sp.file_start = None;
        sp.full = false;
        self.mcap_path = Some(path);
        self.schemas.clear();
        let mut topics: Vec<(u16, String)> = self.topics.iter().map(|(k, t)| (t.channel_id, k.clone())).collect();
        topics.sort();
        for (_, topic) in topics {
            let type_name = self.topics[&topic].type_name.clone();
            let qos = self.stats.topics.get(&topic).map(|t| t.offered_qos_profiles.clone()).unwrap_or_default();
            let id = self.declare(&topic, &type_name, qos)?;
            if let Some(t) = self.topics.get_mut(&topic) {
                t.channel_id = id;
            }
        }
        Ok(())
    }

    /// Writes the last chunk and the summary (and `metadata.yaml` for a
    /// rosbag2 directory); returns the final counters.
    pub fn finish(mut self) -> Result<RecordingStats> {
        self.flush()?;
        let files = self.files();
        finish_writer(self.mcap)?;
        if let Some(dir) = &self.rosbag2_dir {
            let infos: Vec<(String, crate::Info)> = files
                .iter()
                .map(|p| Ok((p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string(), crate::info(p)?)))
                .collect::<Result<_>>()?;
            let named: Vec<(String, &crate::Info)> = infos.iter().map(|(n, i)| (n.clone(), i)).collect();
            rosbag2::write_metadata_files(dir, &named)?;
        }
        Ok(self.stats)
    }

    /// Files of the recording so far (one unless a rosbag2 directory splits).
    pub fn files(&self) -> Vec<PathBuf> {
        match &self.split {
            Some(sp) => sp.files.clone(),
            None => self.mcap_path.iter().cloned().collect(),
        }
    }
}

/// Writes an MCAP file's summary and flushes it to the OS.
fn finish_writer<W: Write + Seek>(mut mcap: mcap::Writer<W>) -> Result<()> {
    mcap.finish()?;
    let mut w = mcap.into_inner();
    w.flush()?;
    Ok(())
}
