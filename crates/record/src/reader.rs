//! Reading recordings: [`info`] (topics, types, counts, duration) from the
//! summary section when the file has one, else by scanning every chunk; and
//! [`for_each_message`] over the messages in file order.

use crate::error::IoContext;
use crate::scan::{chunk_records, open_checked, RecordScanner, ScanEnd, MAGIC};
use crate::{Error, Result};
use mcap::records::{op, Record};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicInfo {
    pub topic: String,
    pub type_name: String,
    pub message_encoding: String,
    pub schema_encoding: String,
    pub message_count: u64,
    /// The `offered_qos_profiles` channel metadata (rosbag2 YAML), empty if none.
    pub offered_qos_profiles: String,
    /// The `topic_type_hash` channel metadata (REP-2011), empty if none.
    pub type_hash: String,
}

/// Where [`Info`]'s numbers came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InfoSource {
    /// The summary section's statistics and channels.
    Summary,
    /// A scan of the data section (no summary, e.g. a recorder that was killed).
    Scan,
}

/// What a recording holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Info {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub profile: String,
    pub library: String,
    pub source: InfoSource,
    pub has_summary: bool,
    pub message_count: u64,
    pub chunk_count: u64,
    /// Chunks that could not be decoded (scan only).
    pub damaged_chunks: u64,
    /// Log time of the first and last message (ns since the epoch).
    pub start_nanos: Option<u64>,
    pub end_nanos: Option<u64>,
    /// Sorted by topic.
    pub topics: Vec<TopicInfo>,
    /// Set when a scan found the file cut inside a record at this offset.
    pub truncated_at: Option<u64>,
}

impl Info {
    /// `end - start` in nanoseconds (0 for fewer than two distinct times).
    pub fn duration_nanos(&self) -> u64 {
        match (self.start_nanos, self.end_nanos) {
            (Some(s), Some(e)) => e.saturating_sub(s),
            _ => 0,
        }
    }
}

#[derive(Default)]
struct Channels {
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, mcap::records::Channel>,
}

impl Channels {
    fn take(&mut self, opcode: u8, body: &[u8]) -> mcap::McapResult<()> {
        match mcap::parse_record(opcode, body)? {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, c);
            }
            _ => {}
        }
        Ok(())
    }
    fn topics(&self, counts: &BTreeMap<u16, u64>) -> Vec<TopicInfo> {
        let mut v: Vec<TopicInfo> = self
            .channels
            .values()
            .map(|c| {
                let (type_name, schema_encoding) = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                TopicInfo {
                    topic: c.topic.clone(),
                    type_name,
                    message_encoding: c.message_encoding.clone(),
                    schema_encoding,
                    message_count: counts.get(&c.id).copied().unwrap_or(0),
                    offered_qos_profiles: c.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
                    type_hash: c.metadata.get(crate::writer::TYPE_HASH_KEY).cloned().unwrap_or_default(),
                }
            })
            .collect();
        v.sort_by(|a, b| a.topic.cmp(&b.topic));
        v
    }
}

/// The footer of a complete file (`None` if the file does not end with one).
pub fn read_footer(path: &Path) -> Result<Option<mcap::records::Footer>> {
    let (mut f, len) = open_checked(path)?;
    // Footer record (1 + 8 + 20 bytes) then the closing magic.
    if len < 8 + 29 + 8 {
        return Ok(None);
    }
    f.seek(SeekFrom::Start(len - 37)).at(path)?;
    let mut tail = [0u8; 37];
    f.read_exact(&mut tail).at(path)?;
    if &tail[29..] != MAGIC || tail[0] != op::FOOTER {
        return Ok(None);
    }
    match mcap::parse_record(op::FOOTER, &tail[9..29])? {
        Record::Footer(footer) => Ok(Some(footer)),
        _ => Ok(None),
    }
}

fn header_of(path: &Path) -> Result<(String, String)> {
    let mut s = RecordScanner::open(path)?;
    match s.next_record()? {
        Some(r) if r.opcode == op::HEADER => match r.parse()? {
            Record::Header(h) => Ok((h.profile, h.library)),
            _ => Err(Error::Corrupt { path: path.into(), what: "first record is not a Header".into() }),
        },
        _ => Err(Error::Corrupt { path: path.into(), what: "no Header record after the magic".into() }),
    }
}

/// Topics, types, counts and duration of the recording at `path`.
pub fn info(path: &Path) -> Result<Info> {
    let (profile, library) = header_of(path)?;
    let file_bytes = std::fs::metadata(path).at(path)?.len();
    if let Some(footer) = read_footer(path)? {
        if footer.summary_start != 0 {
            if let Some(i) = info_from_summary(path, &footer, file_bytes, &profile, &library)? {
                return Ok(i);
            }
        }
    }
    info_by_scan(path, file_bytes, profile, library)
}

fn info_from_summary(
    path: &Path,
    footer: &mcap::records::Footer,
    file_bytes: u64,
    profile: &str,
    library: &str,
) -> Result<Option<Info>> {
    let footer_start = file_bytes - 37;
    if footer.summary_start < 8 || footer.summary_start > footer_start {
        return Err(Error::Corrupt {
            path: path.into(),
            what: format!("summary offset {} out of range", footer.summary_start),
        });
    }
    let (mut f, _) = open_checked(path)?;
    f.seek(SeekFrom::Start(footer.summary_start)).at(path)?;
    let mut buf = vec![0u8; (footer_start - footer.summary_start) as usize];
    f.read_exact(&mut buf).at(path)?;
    let mut ch = Channels::default();
    let mut stats = None;
    let mut at = 0usize;
    while at + 9 <= buf.len() {
        let opcode = buf[at];
        let mut l = [0u8; 8];
        l.copy_from_slice(&buf[at + 1..at + 9]);
        let n = u64::from_le_bytes(l) as usize;
        let body = buf
            .get(at + 9..at + 9 + n)
            .ok_or_else(|| Error::Corrupt { path: path.into(), what: "summary record runs past the footer".into() })?;
        if opcode == op::STATISTICS {
            if let Record::Statistics(s) = mcap::parse_record(opcode, body)? {
                stats = Some(s);
            }
        } else {
            ch.take(opcode, body)?;
        }
        at += 9 + n;
    }
    let Some(s) = stats else { return Ok(None) };
    let has_messages = s.message_count > 0;
    Ok(Some(Info {
        path: path.into(),
        file_bytes,
        profile: profile.into(),
        library: library.into(),
        source: InfoSource::Summary,
        has_summary: true,
        message_count: s.message_count,
        chunk_count: s.chunk_count.into(),
        damaged_chunks: 0,
        start_nanos: has_messages.then_some(s.message_start_time),
        end_nanos: has_messages.then_some(s.message_end_time),
        topics: ch.topics(&s.channel_message_counts),
        truncated_at: None,
    }))
}

fn info_by_scan(path: &Path, file_bytes: u64, profile: String, library: String) -> Result<Info> {
    let mut ch = Channels::default();
    let mut counts = BTreeMap::<u16, u64>::new();
    let (mut start, mut end) = (None::<u64>, None::<u64>);
    let (mut chunks, mut damaged) = (0u64, 0u64);
    let mut note = |t: u64, c: u16, counts: &mut BTreeMap<u16, u64>| {
        *counts.entry(c).or_default() += 1;
        start = Some(start.map_or(t, |v: u64| v.min(t)));
        end = Some(end.map_or(t, |v: u64| v.max(t)));
    };
    let mut has_summary = false;
    let mut s = RecordScanner::open(path)?;
    while let Some(r) = s.next_record()? {
        match r.opcode {
            op::CHUNK => match chunk_records(&r.body) {
                Ok(recs) => {
                    chunks += 1;
                    for (o, b) in recs {
                        if o == op::MESSAGE {
                            if let Ok(Record::Message { header, .. }) = mcap::parse_record(o, &b) {
                                note(header.log_time, header.channel_id, &mut counts);
                            }
                        } else {
                            ch.take(o, &b)?;
                        }
                    }
                }
                Err(e) => {
                    tracing::warn!(offset = r.offset, error = %e, "damaged chunk");
                    damaged += 1;
                }
            },
            op::MESSAGE => {
                if let Record::Message { header, .. } = r.parse()? {
                    note(header.log_time, header.channel_id, &mut counts);
                }
            }
            op::SCHEMA | op::CHANNEL => ch.take(r.opcode, &r.body)?,
            op::DATA_END => {
                has_summary = true;
                break;
            }
            _ => {}
        }
    }
    let truncated_at = match s.end() {
        Some(ScanEnd::Truncated { offset, .. }) => Some(*offset),
        _ => None,
    };
    Ok(Info {
        path: path.into(),
        file_bytes,
        profile,
        library,
        source: InfoSource::Scan,
        has_summary,
        message_count: counts.values().sum(),
        chunk_count: chunks,
        damaged_chunks: damaged,
        start_nanos: start,
        end_nanos: end,
        topics: ch.topics(&counts),
        truncated_at,
    })
}

/// One message, as [`for_each_message`] hands it out.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    pub topic: &'a str,
    pub type_name: &'a str,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// Calls `f` with every message of every complete chunk (and every loose
/// message) in file order. Damaged chunks are skipped with a warning.
pub fn for_each_message(path: &Path, mut f: impl FnMut(MessageRef<'_>) -> Result<()>) -> Result<()> {
    let mut ch = Channels::default();
    let mut s = RecordScanner::open(path)?;
    let mut emit = |ch: &Channels, o: u8, b: &[u8]| -> Result<()> {
        if let Record::Message { header, data } = mcap::parse_record(o, b)? {
            let c = ch.channels.get(&header.channel_id).ok_or_else(|| Error::Corrupt {
                path: path.into(),
                what: format!("message on unknown channel {}", header.channel_id),
            })?;
            let type_name = ch.schemas.get(&c.schema_id).map(|s| s.0.as_str()).unwrap_or("");
            f(MessageRef {
                topic: &c.topic,
                type_name,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: &data,
            })?;
        }
        Ok(())
    };
    while let Some(r) = s.next_record()? {
        match r.opcode {
            op::CHUNK => match chunk_records(&r.body) {
                Ok(recs) => {
                    for (o, b) in recs {
                        if o == op::MESSAGE {
                            emit(&ch, o, &b)?;
                        } else {
                            ch.take(o, &b)?;
                        }
                    }
                }
                Err(e) => tracing::warn!(offset = r.offset, error = %e, "skipping damaged chunk"),
            },
            op::MESSAGE => emit(&ch, r.opcode, &r.body)?,
            op::SCHEMA | op::CHANNEL => ch.take(r.opcode, &r.body)?,
            op::DATA_END => break,
            _ => {}
        }
    }
    Ok(())
}
