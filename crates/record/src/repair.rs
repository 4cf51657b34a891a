//! Repair: rebuilds a valid, indexed MCAP file (summary, statistics, chunk
//! and message indexes) from one that has no summary or was cut short, e.g.
//! by a recorder killed mid-run.
//!
//! Every complete chunk and every complete loose record is salvaged: schemas,
//! channels (with their QoS metadata), messages (sequence, log and publish
//! times kept), metadata and attachments. A chunk cut off by the end of the
//! file, or one whose data fails to decompress or to match its CRC, is lost;
//! the report says how many bytes and chunks that was.

use crate::error::IoContext;
use crate::scan::{chunk_records, RecordScanner, ScanEnd};
use crate::writer::{LIBRARY, PROFILE};
use crate::{Error, Result};
use mcap::records::{op, MessageHeader, Record};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What a repair recovered and lost.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RepairReport {
    pub input: PathBuf,
    pub output: PathBuf,
    pub input_bytes: u64,
    /// The input ended with a footer (it only lost nothing if also not truncated).
    pub input_had_footer: bool,
    /// Offset just past the last complete record of the input.
    pub salvaged_through: u64,
    /// Bytes after that: a partial record (usually the open chunk of a crash).
    pub lost_tail_bytes: u64,
    pub chunks_recovered: u64,
    /// Complete chunks that could not be decoded.
    pub chunks_damaged: u64,
    pub messages_recovered: u64,
    /// Of those, messages stored outside chunks.
    pub loose_messages: u64,
    /// Sorted by topic.
    pub per_topic: BTreeMap<String, u64>,
}

/// Repairs `input` into `output`; with `output` `None`, in place (through a
/// temporary file in the same directory and a rename).
pub fn repair(input: &Path, output: Option<&Path>) -> Result<RepairReport> {
    repair_reporting(input, output, &|_, _| {})
}

/// [`repair`], calling `on_bytes(read, total)` with the input's bytes read so
/// far after each record (a progress bar; it must be cheap).
pub fn repair_reporting(input: &Path, output: Option<&Path>, on_bytes: &dyn Fn(u64, u64)) -> Result<RepairReport> {
    let in_place = output.is_none();
    let target: PathBuf = match output {
        Some(o) => o.into(),
        None => {
            let mut name = input.file_name().map(|n| n.to_os_string()).unwrap_or_default();
            name.push(".repair-tmp");
            input.with_file_name(name)
        }
    };
    if !in_place && same_file(input, &target) {
        return Err(Error::Config("repair output is the input; leave -o out to repair in place".into()));
    }
    let mut scanner = RecordScanner::open(input)?;
    let input_bytes = scanner.file_len();
    let file = std::fs::File::create(&target).at(&target)?;
    let mut profile = PROFILE.to_string();
    let mut out: Option<mcap::Writer<BufWriter<std::fs::File>>> = None;
    let mut pending_file = Some(file);
    let mut open = |profile: &str, out: &mut Option<mcap::Writer<BufWriter<std::fs::File>>>| -> Result<()> {
        if out.is_none() {
            let f = pending_file.take().ok_or_else(|| Error::Config("output opened twice".into()))?;
            let w = mcap::WriteOptions::new()
                .profile(profile)
                .library(LIBRARY)
                .compression(Some(mcap::Compression::Zstd))
                .compression_threads(0)
                .chunk_size(Some(1 << 20))
                .create(BufWriter::with_capacity(1 << 20, f))?;
            *out = Some(w);
        }
        Ok(())
    };

    let mut st = State::default();
    let mut report = RepairReport {
        input: input.into(),
        output: if in_place { input.into() } else { target.clone() },
        input_bytes,
        input_had_footer: false,
        salvaged_through: 8,
        lost_tail_bytes: 0,
        chunks_recovered: 0,
        chunks_damaged: 0,
        messages_recovered: 0,
        loose_messages: 0,
        per_topic: BTreeMap::new(),
    };
    while let Some(r) = scanner.next_record()? {
        if r.opcode == op::HEADER {
            if let Record::Header(h) = r.parse()? {
                profile = h.profile;
            }
            continue;
        }
        open(&profile, &mut out)?;
        let w = out.as_mut().ok_or_else(|| Error::Config("no output".into()))?;
        match r.opcode {
            op::CHUNK => match chunk_records(&r.body) {
                Ok(recs) => {
                    report.chunks_recovered += 1;
                    for (o, b) in recs {
                        st.record(w, o, &b, &mut report, false)?;
                    }
                }
                Err(e) => {
                    tracing::warn!(offset = r.offset, error = %e, "dropping damaged chunk");
                    report.chunks_damaged += 1;
                }
            },
            op::DATA_END => break,
            o => st.record(w, o, &r.body, &mut report, true)?,
        }
        report.salvaged_through = scanner.position();
        on_bytes(report.salvaged_through, input_bytes);
    }
    report.input_had_footer = matches!(scanner.end(), Some(ScanEnd::Footer));
    if let Some(ScanEnd::Truncated { offset, .. }) = scanner.end() {
        report.salvaged_through = *offset;
    }
    report.lost_tail_bytes = match scanner.end() {
        Some(ScanEnd::Truncated { offset, .. }) => input_bytes - offset,
        _ => 0,
    };
    open(&profile, &mut out)?;
    if let Some(mut w) = out {
        w.finish()?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).at(&target)?;
        inner.get_ref().sync_all().at(&target)?;
    }
    if in_place {
        std::fs::rename(&target, input).at(input)?;
    }
    tracing::info!(
        chunks = report.chunks_recovered,
        messages = report.messages_recovered,
        lost_tail_bytes = report.lost_tail_bytes,
        "repaired {}",
        input.display()
    );
    Ok(report)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

#[derive(Default)]
struct State {
    /// Input schema id -> (name, encoding, data).
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// Input schema id -> output schema id.
    schema_map: HashMap<u16, u16>,
    /// Input channel id -> (output channel id, topic).
    channel_map: HashMap<u16, (u16, String)>,
}

impl State {
    fn record(
        &mut self,
        w: &mut mcap::Writer<BufWriter<std::fs::File>>,
        opcode: u8,
        body: &[u8],
        report: &mut RepairReport,
        loose: bool,
    ) -> Result<()> {
        match mcap::parse_record(opcode, body)? {
            Record::Schema { header, data } => {
                let id = w.add_schema(&header.name, &header.encoding, &data)?;
                self.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                self.schema_map.insert(header.id, id);
            }
            Record::Channel(c) => {
                let schema_id = if c.schema_id == 0 {
                    0
                } else {
                    *self.schema_map.get(&c.schema_id).ok_or_else(|| Error::Corrupt {
                        path: report.input.clone(),
                        what: format!("channel {} names unknown schema {}", c.topic, c.schema_id),
                    })?
                };
                let id = w.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
                self.channel_map.insert(c.id, (id, c.topic));
            }
            Record::Message { header, data } => {
                let Some((id, topic)) = self.channel_map.get(&header.channel_id) else {
                    tracing::warn!(channel = header.channel_id, "dropping a message on an unknown channel");
                    return Ok(());
                };
                w.write_to_known_channel(&MessageHeader { channel_id: *id, ..header }, &data)?;
                report.messages_recovered += 1;
                if loose {
                    report.loose_messages += 1;
                }
                *report.per_topic.entry(topic.clone()).or_default() += 1;
            }
            Record::Metadata(m) => w.write_metadata(&m)?,
            Record::Attachment { header, data, .. } => w.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: data.clone(),
            })?,
            _ => {}
        }
        Ok(())
    }
}
