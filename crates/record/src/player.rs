//! Replay: hands the messages of a recording to a [`Sink`] in log-time
//! order, with the original timing (scaled by a rate) or as fast as possible.
//!
//! The DDS sink (publishing each message on its topic through
//! `crates/transport`) belongs to `crl bag play` once transport exists; any
//! closure `FnMut(&Played) -> Result<(), SinkError>` is a sink, so tests and
//! `--dry-run` print or collect instead.
//!
//! Chunks are merged by their message time ranges: a chunk is decoded only
//! when the next message to play could come from it, so memory holds the
//! chunks that overlap in time (one or two for our own recordings), not the file.

use crate::clock::Clock;
use crate::scan::{chunk_records, RecordScanner};
use crate::{Error, Result, TopicFilter};
use mcap::records::{op, Record};
use serde::Serialize;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::path::Path;

/// A message being played.
#[derive(Debug, Clone, Copy)]
pub struct Played<'a> {
    pub topic: &'a str,
    pub type_name: &'a str,
    /// CDR with its encapsulation header, as recorded.
    pub cdr: &'a [u8],
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    /// Log time minus the first played message's log time.
    pub offset_nanos: u64,
}

/// The error a sink returns.
pub type SinkError = Box<dyn std::error::Error + Send + Sync>;

/// Receives played messages at their time.
pub trait Sink {
    fn send(&mut self, msg: &Played<'_>) -> std::result::Result<(), SinkError>;
    /// The playback time is `log_time` ([`PlayOptions::clock_hz`]): a DDS
    /// sink publishes it on `/clock`. Others ignore it.
    fn clock(&mut self, _log_time: u64) -> std::result::Result<(), SinkError> {
        Ok(())
    }
}

impl<F: FnMut(&Played<'_>) -> std::result::Result<(), SinkError>> Sink for F {
    fn send(&mut self, msg: &Played<'_>) -> std::result::Result<(), SinkError> {
        self(msg)
    }
}

/// Pacing of a replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// No waiting between messages.
    AsFastAsPossible,
    /// Keep the recorded gaps, divided by `rate` (2.0 plays twice as fast).
    Original { rate: f64 },
}

/// What to play and how.
#[derive(Debug, Clone, PartialEq)]
pub struct PlayOptions {
    pub topics: TopicFilter,
    pub timing: Timing,
    /// Hand the sink the playback time ([`Sink::clock`]) this many times per
    /// second of recorded time, as `ros2 bag play --clock` publishes `/clock`:
    /// a tick at the first message's log time, then every `1/hz` of log time,
    /// each before the messages at or after it (with the original timing, at
    /// its own moment, through gaps too). A recorded `/clock` is then not
    /// played (two clocks would fight); it counts as skipped by the filter.
    pub clock_hz: Option<f64>,
}

/// The topic a recorded clock is on (`transport::names::CLOCK`).
pub const CLOCK_TOPIC: &str = "/clock";

impl Default for PlayOptions {
    fn default() -> Self {
        Self { topics: TopicFilter::default(), timing: Timing::Original { rate: 1.0 }, clock_hz: None }
    }
}

/// Counters of a replay.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct PlayReport {
    pub played: u64,
    pub skipped_by_filter: u64,
    /// Log time span of the played messages.
    pub span_nanos: u64,
    /// Clock time the replay took.
    pub elapsed_nanos: u64,
    pub per_topic: BTreeMap<String, u64>,
    /// Playback-time ticks handed to the sink ([`PlayOptions::clock_hz`]).
    pub clock_ticks: u64,
}

struct ChunkLoc {
    offset: u64,
    start: u64,
}

struct Pending {
    channel: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// Plays `path` into `sink`, waiting on `clock` between messages.
pub fn play(path: &Path, options: &PlayOptions, clock: &dyn Clock, sink: &mut dyn Sink) -> Result<PlayReport> {
    options.topics.validate()?;
    if let Timing::Original { rate } = options.timing {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(Error::Config(format!("play rate must be a positive number, got {rate}")));
        }
    }
    if let Some(hz) = options.clock_hz {
        if !(hz.is_finite() && hz > 0.0) {
            return Err(Error::Config(format!("clock rate must be a positive number of Hz, got {hz}")));
        }
    }
    // Pass 1: where the chunks are, and the records outside chunks.
    let mut scanner = RecordScanner::open(path)?;
    let mut chunks = Vec::new();
    let mut loose = Vec::<(u8, Vec<u8>)>::new();
    while let Some(r) = scanner.next_record()? {
        match r.opcode {
            op::CHUNK => {
                if let Record::Chunk { header, .. } = r.parse()? {
                    chunks.push(ChunkLoc { offset: r.offset, start: header.message_start_time });
                }
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => loose.push((r.opcode, r.body)),
            op::DATA_END => break,
            _ => {}
        }
    }
    chunks.sort_by_key(|c| (c.start, c.offset));

    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, (String, u16)> = HashMap::new();
    let mut heap: BinaryHeap<Reverse<(u64, u64)>> = BinaryHeap::new();
    let mut store: HashMap<u64, Pending> = HashMap::new();
    let mut order = 0u64;
    let mut take = |o: u8,
                    b: &[u8],
                    heap: &mut BinaryHeap<Reverse<(u64, u64)>>,
                    store: &mut HashMap<u64, Pending>,
                    schemas: &mut HashMap<u16, String>,
                    channels: &mut HashMap<u16, (String, u16)>|
     -> Result<()> {
        match mcap::parse_record(o, b)? {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                channels.insert(c.id, (c.topic, c.schema_id));
            }
            Record::Message { header, data } => {
                heap.push(Reverse((header.log_time, order)));
                store.insert(
                    order,
                    Pending {
                        channel: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    },
                );
                order += 1;
            }
            _ => {}
        }
        Ok(())
    };
    for (o, b) in &loose {
        take(*o, b, &mut heap, &mut store, &mut schemas, &mut channels)?;
    }

    let mut report = PlayReport::default();
    let wall_start = clock.now_nanos();
    let mut first: Option<u64> = None;
    let mut next_tick: Option<u64> = None;
    let mut next_chunk = 0usize;
    loop {
        // Load every chunk that may hold a message at or before the heap's earliest.
        while next_chunk < chunks.len() && heap.peek().is_none_or(|Reverse((t, _))| chunks[next_chunk].start <= *t) {
            scanner.seek_to(chunks[next_chunk].offset)?;
            next_chunk += 1;
            let Some(r) = scanner.next_record()? else { continue };
            match chunk_records(&r.body) {
                Ok(recs) => {
                    for (o, b) in recs {
                        take(o, &b, &mut heap, &mut store, &mut schemas, &mut channels)?;
                    }
                }
                Err(e) => tracing::warn!(offset = r.offset, error = %e, "skipping damaged chunk"),
            }
        }
        let Some(Reverse((_, id))) = heap.pop() else { break };
        let Some(m) = store.remove(&id) else { continue };
        let Some((topic, schema_id)) = channels.get(&m.channel) else {
            return Err(Error::Corrupt {
                path: path.into(),
                what: format!("message on unknown channel {}", m.channel),
            });
        };
        if !options.topics.accepts(topic) || (options.clock_hz.is_some() && topic == CLOCK_TOPIC) {
            report.skipped_by_filter += 1;
            continue;
        }
        let t0 = *first.get_or_insert(m.log_time);
        let offset_nanos = m.log_time.saturating_sub(t0);
        if let Some(hz) = options.clock_hz {
            let period = ((1e9 / hz) as u64).max(1);
            let tick = next_tick.get_or_insert(t0);
            while *tick <= m.log_time {
                if let Timing::Original { rate } = options.timing {
                    clock.sleep_until(wall_start + ((*tick - t0) as f64 / rate) as u64);
                }
                sink.clock(*tick).map_err(|e| Error::Sink { topic: CLOCK_TOPIC.into(), what: e.to_string() })?;
                report.clock_ticks += 1;
                *tick += period;
            }
        }
        if let Timing::Original { rate } = options.timing {
            clock.sleep_until(wall_start + (offset_nanos as f64 / rate) as u64);
        }
        let type_name = schemas.get(schema_id).map(String::as_str).unwrap_or("");
        let played = Played {
            topic,
            type_name,
            cdr: &m.data,
            log_time: m.log_time,
            publish_time: m.publish_time,
            sequence: m.sequence,
            offset_nanos,
        };
        sink.send(&played).map_err(|e| Error::Sink { topic: topic.clone(), what: e.to_string() })?;
        report.played += 1;
        report.span_nanos = offset_nanos;
        *report.per_topic.entry(topic.clone()).or_default() += 1;
    }
    report.elapsed_nanos = clock.now_nanos().saturating_sub(wall_start);
    Ok(report)
}
