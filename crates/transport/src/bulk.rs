//! Chunked bulk transfer, the pure logic (no DDS): a [`Splitter`] cuts a
//! payload into [`BulkChunk`]s of at most [`MAX_CHUNK_BYTES`], all carrying the
//! transfer id, index/count and total size; the last one also carries the
//! SHA-256 of the whole payload, which the sender computes as it cuts the
//! chunks in order (so hashing overlaps sending instead of delaying the first
//! chunk; the others carry zeros there). An [`Assembler`] puts them back
//! together in any order, drops duplicates, asks for missing chunks
//! ([`BulkRequest`]), and accepts the payload only when its size and hash
//! match. The DDS side is [`crate::bulk_dds`].

use crate::error::{BulkError, Error, Result};
use crl_msgs::crl_msgs::msg::{BulkChunk, BulkRequest};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// The largest chunk data: 1 MB (RustDDS delivers 1-2 MB samples fast, far
/// larger ones slowly or never; FACTS.md section 4).
pub const MAX_CHUNK_BYTES: usize = 1_000_000;

/// SHA-256 of a payload.
pub fn sha256(data: &[u8]) -> [u8; 32] {
    Sha256::digest(data).into()
}

/// Lower-case hex of a hash, for logs and errors.
pub fn hex(hash: &[u8]) -> String {
    hash.iter().map(|b| format!("{b:02x}")).collect()
}

/// A reassembled, verified payload.
#[derive(Debug, Clone, PartialEq)]
pub struct Payload {
    pub transfer_id: String,
    pub kind: String,
    pub metadata: String,
    pub sha256: [u8; 32],
    pub data: Vec<u8>,
}

/// The `sha256` field of every chunk but the last: not known yet when the
/// chunk is cut (see the module documentation).
pub const NO_HASH: [u8; 32] = [0; 32];

/// A payload cut into chunks, kept whole so any chunk can be sent (again).
pub struct Transfer {
    pub transfer_id: String,
    pub kind: String,
    pub metadata: String,
    chunk_bytes: usize,
    data: Arc<Vec<u8>>,
    hash: Mutex<StreamHash>,
}

/// SHA-256 of a payload computed front to back as its chunks are cut.
struct StreamHash {
    /// Bytes hashed so far.
    through: usize,
    /// `None` once finalised into `digest`.
    hasher: Option<Sha256>,
    digest: Option<[u8; 32]>,
}

impl std::fmt::Debug for Transfer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transfer")
            .field("transfer_id", &self.transfer_id)
            .field("kind", &self.kind)
            .field("total_bytes", &self.data.len())
            .field("chunk_bytes", &self.chunk_bytes)
            .finish()
    }
}

impl Transfer {
    /// Hashes the payload up to byte `end` (what is not hashed yet); the
    /// digest once `end` is the payload's end.
    fn hash_through(&self, end: usize) -> Option<[u8; 32]> {
        let mut guard = self.hash.lock().unwrap_or_else(PoisonError::into_inner);
        let h = &mut *guard;
        if let Some(hasher) = h.hasher.as_mut() {
            if end > h.through {
                hasher.update(&self.data[h.through..end]);
                h.through = end;
            }
            if h.through == self.data.len() {
                h.digest = h.hasher.take().map(|d| d.finalize().into());
            }
        }
        h.digest
    }

    /// SHA-256 of the whole payload (hashing what the chunks cut so far did not).
    pub fn sha256(&self) -> [u8; 32] {
        self.hash_through(self.data.len()).unwrap_or_else(|| sha256(&self.data))
    }

    /// Number of chunks (at least 1: an empty payload is one empty chunk).
    pub fn count(&self) -> u32 {
        chunk_count(self.data.len(), self.chunk_bytes)
    }

    /// Total payload size in bytes.
    pub fn total_bytes(&self) -> u64 {
        self.data.len() as u64
    }

    /// Chunk `index`, or `None` past the end.
    pub fn chunk(&self, index: u32) -> Option<BulkChunk> {
        if index >= self.count() {
            return None;
        }
        let start = index as usize * self.chunk_bytes;
        let end = (start + self.chunk_bytes).min(self.data.len());
        // Hashed as cut; the last chunk ends the payload and carries its hash.
        let sha256 = if index + 1 == self.count() {
            self.sha256()
        } else {
            self.hash_through(end);
            NO_HASH
        };
        Some(BulkChunk {
            transfer_id: self.transfer_id.clone(),
            kind: self.kind.clone(),
            metadata: self.metadata.clone(),
            index,
            count: self.count(),
            total_bytes: self.total_bytes(),
            sha256,
            data: self.data[start..end].to_vec(),
        })
    }

    /// Every chunk in order.
    pub fn chunks(&self) -> impl Iterator<Item = BulkChunk> + '_ {
        (0..self.count()).filter_map(|i| self.chunk(i))
    }
}

fn chunk_count(len: usize, chunk_bytes: usize) -> u32 {
    len.div_ceil(chunk_bytes).max(1) as u32
}

/// Cuts payloads into chunks of `chunk_bytes`.
#[derive(Debug, Clone)]
pub struct Splitter {
    chunk_bytes: usize,
}

impl Default for Splitter {
    fn default() -> Self {
        Self { chunk_bytes: MAX_CHUNK_BYTES }
    }
}

impl Splitter {
    /// A splitter with chunks of `chunk_bytes` (1..=[`MAX_CHUNK_BYTES`]).
    pub fn new(chunk_bytes: usize) -> Result<Self> {
        if chunk_bytes == 0 || chunk_bytes > MAX_CHUNK_BYTES {
            return Err(Error::BulkConfig(format!("chunk size {chunk_bytes} not in 1..={MAX_CHUNK_BYTES}")));
        }
        Ok(Self { chunk_bytes })
    }

    /// Prepares the payload's chunks; its SHA-256 is computed as they are cut.
    pub fn split(&self, transfer_id: &str, kind: &str, metadata: &str, data: Vec<u8>) -> Result<Transfer> {
        if transfer_id.is_empty() {
            return Err(Error::BulkConfig("empty transfer id".into()));
        }
        if data.len().div_ceil(self.chunk_bytes) > u32::MAX as usize {
            return Err(Error::BulkConfig(format!("payload of {} bytes needs too many chunks", data.len())));
        }
        Ok(Transfer {
            transfer_id: transfer_id.to_string(),
            kind: kind.to_string(),
            metadata: metadata.to_string(),
            chunk_bytes: self.chunk_bytes,
            data: Arc::new(data),
            hash: Mutex::new(StreamHash { through: 0, hasher: Some(Sha256::new()), digest: None }),
        })
    }
}

/// Limits and timing of an [`Assembler`].
#[derive(Debug, Clone)]
pub struct AssemblerConfig {
    /// Largest payload accepted; larger announcements are rejected before any memory is used.
    pub max_payload_bytes: u64,
    /// Largest chunk accepted.
    pub max_chunk_bytes: usize,
    /// Quiet time (no new chunk) after which missing chunks are requested
    /// again. Each further re-request in a row (no chunk arriving in between)
    /// waits twice as long as the one before, up to `max_missing_timeout`: a
    /// reliable DDS writer repairing a 1 MB sample fragment by fragment on a
    /// loaded machine can take seconds, and asking for the same megabytes
    /// every half second only adds to what it has to repair.
    pub missing_timeout: Duration,
    /// The longest quiet period between two re-requests.
    pub max_missing_timeout: Duration,
    /// Quiet-period re-requests in a row (no chunk arriving in between)
    /// before the transfer is given up as incomplete; with the defaults,
    /// after about 35 s in which no chunk arrived (0.5 + 1 + 2 + 4 x 8).
    pub max_rerequests: u32,
    /// Most chunk indices listed in one request (the rest follow in the next one).
    pub max_missing_per_request: usize,
}

impl AssemblerConfig {
    /// How long the assembler waits, without a new chunk, after `rerequests`
    /// quiet-period re-requests in a row before the next one (or, after
    /// `max_rerequests`, before giving up).
    pub fn quiet_period(&self, rerequests: u32) -> Duration {
        let doubled = self.missing_timeout.saturating_mul(1u32.checked_shl(rerequests).unwrap_or(u32::MAX));
        doubled.min(self.max_missing_timeout.max(self.missing_timeout))
    }
}

impl Default for AssemblerConfig {
    fn default() -> Self {
        Self {
            max_payload_bytes: 1 << 30,
            max_chunk_bytes: MAX_CHUNK_BYTES,
            missing_timeout: Duration::from_millis(500),
            max_missing_timeout: Duration::from_secs(4),
            max_rerequests: 10,
            max_missing_per_request: 4096,
        }
    }
}

/// What happened to a chunk.
#[derive(Debug, Clone, PartialEq)]
pub enum Accepted {
    /// Stored; the transfer is not complete yet.
    Stored,
    /// A chunk already held, or one of a finished transfer: dropped.
    Duplicate,
    /// The last chunk: the payload is complete and verified.
    Complete(Payload),
}

/// A transfer being reassembled. Chunks are appended to `data` (and hashed)
/// in index order as they arrive, so a payload that arrives in order is
/// copied and hashed while the rest is still on the wire, and completing it
/// costs no more pass over the whole; a chunk that arrives ahead of a gap
/// waits in `early` until the gap is filled.
struct Partial {
    transfer_id: String,
    kind: String,
    metadata: String,
    count: u32,
    total_bytes: u64,
    /// The payload's SHA-256 once a chunk carrying it has arrived (the last
    /// one always does).
    sha256: Option<[u8; 32]>,
    /// Which chunks have arrived (appended or early).
    have: Vec<bool>,
    /// Chunks `0..next` in order.
    data: Vec<u8>,
    /// SHA-256 of `data` so far.
    hasher: Sha256,
    next: u32,
    /// Chunks past a gap, by index.
    early: BTreeMap<u32, Vec<u8>>,
    /// Chunks missing below this index have been asked for already because
    /// a later chunk arrived (see [`Assembler::poll`]).
    gap_requested: u32,
    received: u32,
    received_bytes: u64,
    last_progress: Instant,
    rerequests: u32,
}

impl std::fmt::Debug for Partial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Partial")
            .field("transfer_id", &self.transfer_id)
            .field("count", &self.count)
            .field("total_bytes", &self.total_bytes)
            .field("received", &self.received)
            .field("next", &self.next)
            .field("early", &self.early.len())
            .finish()
    }
}

impl Partial {
    fn missing(&self) -> impl Iterator<Item = u32> + '_ {
        self.have.iter().enumerate().filter(|(_, h)| !**h).map(|(i, _)| i as u32)
    }

    fn append(&mut self, chunk: &[u8]) {
        self.hasher.update(chunk);
        self.data.extend_from_slice(chunk);
        self.next += 1;
    }

    /// Stores chunk `index` (not held yet) and appends what is now in order.
    fn store(&mut self, index: u32, chunk: Vec<u8>) {
        self.have[index as usize] = true;
        self.received += 1;
        if index != self.next {
            self.early.insert(index, chunk);
            return;
        }
        self.append(&chunk);
        while let Some(c) = self.early.remove(&self.next) {
            self.append(&c);
        }
    }
}

/// Counters of an [`Assembler`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AssemblerStats {
    pub completed: u64,
    pub rejected: u64,
    pub duplicates: u64,
    pub rerequests: u64,
}

/// Reassembles one transfer at a time (a newer transfer id supersedes an
/// unfinished older one: the sender only keeps its latest).
#[derive(Debug)]
pub struct Assembler {
    cfg: AssemblerConfig,
    requester: String,
    current: Option<Partial>,
    /// Recently finished (completed or rejected) transfer ids, so their late
    /// or re-sent chunks are dropped instead of starting a new transfer.
    finished: VecDeque<String>,
    stats: AssemblerStats,
}

const FINISHED_MEMORY: usize = 16;

impl Assembler {
    /// An assembler whose requests name `requester` (the receiving node).
    pub fn new(requester: &str, cfg: AssemblerConfig) -> Self {
        Self {
            cfg,
            requester: requester.to_string(),
            current: None,
            finished: VecDeque::new(),
            stats: Default::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> &AssemblerStats {
        &self.stats
    }

    /// How many chunks of transfer `transfer_id` are held in order (`0..n`),
    /// if it is the one in progress.
    pub fn in_order(&self, transfer_id: &str) -> Option<u32> {
        self.current.as_ref().filter(|p| p.transfer_id == transfer_id).map(|p| p.next)
    }

    /// The transfer in progress and how many of its chunks have arrived.
    pub fn in_progress(&self) -> Option<(&str, u32, u32)> {
        self.current.as_ref().map(|p| (p.transfer_id.as_str(), p.received, p.count))
    }

    fn finish(&mut self, id: String) {
        if self.finished.len() == FINISHED_MEMORY {
            self.finished.pop_front();
        }
        self.finished.push_back(id);
    }

    fn reject(&mut self, e: BulkError) -> BulkError {
        self.stats.rejected += 1;
        if let Some(p) = self.current.take() {
            self.finish(p.transfer_id);
        }
        e
    }

    /// Takes one chunk. A chunk that contradicts the transfer, or completes it
    /// with the wrong size or hash, rejects the whole transfer.
    pub fn push(&mut self, chunk: BulkChunk, now: Instant) -> Result<Accepted, BulkError> {
        let id = chunk.transfer_id.clone();
        if self.finished.contains(&id) {
            self.stats.duplicates += 1;
            return Ok(Accepted::Duplicate);
        }
        let inconsistent = |reason: String| BulkError::Inconsistent { transfer_id: id.clone(), reason };
        // Checks that need no state: a bad chunk never starts a transfer.
        if id.is_empty() {
            return Err(self.reject_stateless(inconsistent("empty transfer id".into())));
        }
        if chunk.total_bytes > self.cfg.max_payload_bytes {
            let e = BulkError::TooLarge {
                transfer_id: id,
                total_bytes: chunk.total_bytes,
                max_bytes: self.cfg.max_payload_bytes,
            };
            return Err(self.reject_if_current(e));
        }
        if chunk.count == 0 || chunk.index >= chunk.count {
            return Err(self.reject_if_current(inconsistent(format!("index {} of count {}", chunk.index, chunk.count))));
        }
        if u64::from(chunk.count) > chunk.total_bytes.max(1) {
            return Err(
                self.reject_if_current(inconsistent(format!("{} chunks for {} bytes", chunk.count, chunk.total_bytes)))
            );
        }
        if chunk.data.len() > self.cfg.max_chunk_bytes {
            let reason =
                format!("chunk {} has {} bytes, more than {}", chunk.index, chunk.data.len(), self.cfg.max_chunk_bytes);
            return Err(self.reject_if_current(inconsistent(reason)));
        }
        let announced = (chunk.sha256 != NO_HASH).then_some(chunk.sha256);
        if chunk.index + 1 == chunk.count && announced.is_none() {
            let reason = format!("the last chunk ({}) carries no SHA-256 of the payload", chunk.index);
            return Err(self.reject_if_current(inconsistent(reason)));
        }

        if self.current.as_ref().is_some_and(|p| p.transfer_id != id) {
            if let Some(old) = self.current.take() {
                let missing = old.count - old.received;
                tracing::warn!(transfer = %old.transfer_id, by = %id, missing, "bulk transfer superseded");
                self.finish(old.transfer_id.clone());
                self.stats.rejected += 1;
            }
        }
        let p = self.current.get_or_insert_with(|| Partial {
            transfer_id: id.clone(),
            kind: chunk.kind.clone(),
            metadata: chunk.metadata.clone(),
            count: chunk.count,
            total_bytes: chunk.total_bytes,
            sha256: announced,
            have: vec![false; chunk.count as usize],
            // Within max_payload_bytes (checked above); pages are touched as chunks land.
            data: Vec::with_capacity(chunk.total_bytes as usize),
            hasher: Sha256::new(),
            next: 0,
            early: BTreeMap::new(),
            gap_requested: 0,
            received: 0,
            received_bytes: 0,
            last_progress: now,
            rerequests: 0,
        });
        if p.count != chunk.count
            || p.total_bytes != chunk.total_bytes
            || p.sha256.zip(announced).is_some_and(|(known, new)| known != new)
            || p.kind != chunk.kind
            || p.metadata != chunk.metadata
        {
            let reason = format!(
                "chunk {} announces a different count/size/hash/kind/metadata than the first chunk",
                chunk.index
            );
            return Err(self.reject(inconsistent(reason)));
        }
        p.sha256 = p.sha256.or(announced);
        if p.have[chunk.index as usize] {
            self.stats.duplicates += 1;
            return Ok(Accepted::Duplicate);
        }
        p.received_bytes += chunk.data.len() as u64;
        if p.received_bytes > p.total_bytes {
            let reason = format!("chunks carry more than the announced {} bytes", p.total_bytes);
            return Err(self.reject(inconsistent(reason)));
        }
        p.store(chunk.index, chunk.data);
        p.last_progress = now;
        // A transfer that moves is not stuck: the give-up count is of quiet
        // periods in a row (a slow link has many quiet periods in all).
        p.rerequests = 0;
        if p.received < p.count {
            return Ok(Accepted::Stored);
        }
        self.complete()
    }

    fn reject_stateless(&mut self, e: BulkError) -> BulkError {
        self.stats.rejected += 1;
        e
    }

    /// A bad chunk of the transfer in progress rejects that transfer; a bad
    /// chunk of another one is rejected alone.
    fn reject_if_current(&mut self, e: BulkError) -> BulkError {
        let id = match &e {
            BulkError::TooLarge { transfer_id, .. } | BulkError::Inconsistent { transfer_id, .. } => {
                transfer_id.clone()
            }
            _ => String::new(),
        };
        if self.current.as_ref().is_some_and(|p| p.transfer_id == id) {
            self.reject(e)
        } else {
            self.reject_stateless(e)
        }
    }

    fn complete(&mut self) -> Result<Accepted, BulkError> {
        let Some(p) = self.current.take() else {
            return Ok(Accepted::Stored);
        };
        self.finish(p.transfer_id.clone());
        if p.received_bytes != p.total_bytes {
            self.stats.rejected += 1;
            return Err(BulkError::Truncated {
                transfer_id: p.transfer_id,
                received_bytes: p.received_bytes,
                total_bytes: p.total_bytes,
            });
        }
        // Every chunk has arrived, so every chunk has been appended and hashed.
        debug_assert!(p.next == p.count && p.early.is_empty());
        let actual: [u8; 32] = p.hasher.finalize().into();
        // The last chunk, which has arrived, carries the hash (checked in `push`).
        let expected = p.sha256.unwrap_or(NO_HASH);
        if actual != expected {
            self.stats.rejected += 1;
            return Err(BulkError::HashMismatch {
                transfer_id: p.transfer_id,
                expected: hex(&expected),
                actual: hex(&actual),
            });
        }
        self.stats.completed += 1;
        Ok(Accepted::Complete(Payload {
            transfer_id: p.transfer_id,
            kind: p.kind,
            metadata: p.metadata,
            sha256: expected,
            data: p.data,
        }))
    }

    /// Called after each chunk and periodically; returns a request for missing
    /// chunks when
    /// - a chunk arrived past one that is still missing, for the missing ones
    ///   not asked for yet: a reliable DDS reader hands over a writer's samples
    ///   in order, so a sample skipped is one the protocol gave up (RustDDS
    ///   gives up a lost sample once later ones pile up); asking at once
    ///   instead of after the quiet period also tells the sender to slow down
    ///   while the rest is still on its way;
    /// - or a quiet period passed without a new chunk: every missing chunk;
    ///   the quiet period starts at `missing_timeout` and doubles with each
    ///   such request in a row ([`AssemblerConfig::quiet_period`]); after
    ///   `max_rerequests` of these with no chunk arriving in between, the
    ///   transfer is given up as [`BulkError::Incomplete`].
    pub fn poll(&mut self, now: Instant) -> Result<Option<BulkRequest>, BulkError> {
        let Some(p) = self.current.as_mut() else {
            return Ok(None);
        };
        // Every chunk at or past `next` that has arrived waits in `early`.
        let ahead = p.early.last_key_value().map_or(0, |(i, _)| *i);
        if ahead > p.gap_requested {
            let from = p.gap_requested.max(p.next);
            let missing: Vec<u32> =
                (from..ahead).filter(|i| !p.have[*i as usize]).take(self.cfg.max_missing_per_request).collect();
            p.gap_requested = if missing.len() == self.cfg.max_missing_per_request {
                missing.last().map_or(ahead, |i| i + 1)
            } else {
                ahead
            };
            if !missing.is_empty() {
                self.stats.rerequests += 1;
                return Ok(Some(BulkRequest {
                    transfer_id: p.transfer_id.clone(),
                    requester: self.requester.clone(),
                    missing,
                    ..Default::default()
                }));
            }
        }
        if now.saturating_duration_since(p.last_progress) < self.cfg.quiet_period(p.rerequests) {
            return Ok(None);
        }
        if p.rerequests >= self.cfg.max_rerequests {
            let e = BulkError::Incomplete {
                transfer_id: p.transfer_id.clone(),
                missing: p.count - p.received,
                count: p.count,
                rerequests: p.rerequests,
            };
            return Err(self.reject(e));
        }
        p.rerequests += 1;
        p.last_progress = now;
        self.stats.rerequests += 1;
        let missing = p.missing().take(self.cfg.max_missing_per_request).collect();
        Ok(Some(BulkRequest {
            transfer_id: p.transfer_id.clone(),
            requester: self.requester.clone(),
            missing,
            ..Default::default()
        }))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn payload(n: usize, seed: u8) -> Vec<u8> {
        (0..n).map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed)).collect()
    }

    fn asm() -> Assembler {
        Assembler::new(
            "/crl/test",
            AssemblerConfig { max_payload_bytes: 10_000, max_chunk_bytes: 100, ..Default::default() },
        )
    }

    fn feed(a: &mut Assembler, chunks: impl IntoIterator<Item = BulkChunk>) -> Vec<Result<Accepted, BulkError>> {
        let now = Instant::now();
        chunks.into_iter().map(|c| a.push(c, now)).collect()
    }

    fn completed(results: &[Result<Accepted, BulkError>]) -> Option<&Payload> {
        results.iter().find_map(|r| match r {
            Ok(Accepted::Complete(p)) => Some(p),
            _ => None,
        })
    }

    #[test]
    fn splitter_cuts_within_the_limit_and_hashes_the_whole() {
        let data = payload(2_500_001, 1);
        let t = Splitter::default().split("t1", "weights/safetensors", "{}", data.clone()).unwrap();
        assert_eq!(t.count(), 3);
        let chunks: Vec<_> = t.chunks().collect();
        assert!(chunks.iter().all(|c| c.data.len() <= MAX_CHUNK_BYTES && c.count == 3 && c.total_bytes == 2_500_001));
        assert_eq!(chunks[2].data.len(), 500_001);
        assert_eq!(chunks.iter().map(|c| c.index).collect::<Vec<_>>(), [0, 1, 2]);
        // Known answer: SHA-256("abc").
        assert_eq!(hex(&sha256(b"abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(t.sha256(), sha256(&data));
        // Only the last chunk carries the hash, computed as the chunks were cut.
        assert_eq!(chunks.iter().map(|c| c.sha256).collect::<Vec<_>>(), [NO_HASH, NO_HASH, sha256(&data)]);
        assert!(t.chunk(3).is_none());
        assert!(Splitter::new(0).is_err());
        assert!(Splitter::new(MAX_CHUNK_BYTES + 1).is_err());
        assert_eq!(Splitter::default().split("e", "k", "", vec![]).unwrap().count(), 1);
    }

    #[test]
    fn reassembles_out_of_order_and_drops_duplicates() {
        let data = payload(950, 7);
        let t = Splitter::new(100).unwrap().split("t1", "k", "m", data.clone()).unwrap();
        let mut chunks: Vec<_> = t.chunks().collect();
        chunks.reverse();
        chunks.insert(3, chunks[1].clone());
        let mut a = asm();
        let r = feed(&mut a, chunks);
        assert_eq!(r.iter().filter(|r| matches!(r, Ok(Accepted::Duplicate))).count(), 1);
        let p = completed(&r).expect("complete");
        assert_eq!(p.data, data);
        assert_eq!((p.kind.as_str(), p.metadata.as_str()), ("k", "m"));
        // A late re-sent chunk of the finished transfer does not start a new one.
        assert_eq!(a.push(t.chunk(0).unwrap(), Instant::now()), Ok(Accepted::Duplicate));
        assert!(a.in_progress().is_none());
        assert_eq!(a.stats(), &AssemblerStats { completed: 1, rejected: 0, duplicates: 2, rerequests: 0 });
    }

    #[test]
    fn chunks_after_a_gap_wait_until_it_is_filled() {
        let data = payload(1000, 5);
        let t = Splitter::new(100).unwrap().split("t1", "k", "", data.clone()).unwrap();
        let mut a = asm();
        let now = Instant::now();
        for i in [0, 1, 3, 4, 2, 9, 5, 6, 8] {
            assert_eq!(a.push(t.chunk(i).unwrap(), now), Ok(Accepted::Stored), "chunk {i}");
        }
        let p = a.current.as_ref().unwrap();
        assert_eq!((p.next, p.early.len(), p.data.len()), (7, 2, 700), "0..7 in order, 8 and 9 wait");
        assert_eq!(p.missing().collect::<Vec<_>>(), [7]);
        let Ok(Accepted::Complete(p)) = a.push(t.chunk(7).unwrap(), now) else { panic!("not complete") };
        assert_eq!((p.data, p.sha256), (data, t.sha256()));
    }

    #[test]
    fn a_gap_is_asked_for_once_when_a_later_chunk_arrives() {
        let t = Splitter::new(100).unwrap().split("t1", "k", "", payload(1000, 3)).unwrap();
        let cfg = AssemblerConfig { max_missing_per_request: 2, ..Default::default() };
        let mut a = Assembler::new("/crl/rx", cfg);
        let now = Instant::now();
        let mut push = |i: u32| a.push(t.chunk(i).unwrap(), now).unwrap();
        push(0);
        push(1);
        assert_eq!(push(2), Accepted::Stored);
        let poll = |a: &mut Assembler| a.poll(now).unwrap().map(|r| r.missing);
        assert_eq!(poll(&mut a), None, "in order so far");
        a.push(t.chunk(4).unwrap(), now).unwrap();
        assert_eq!(poll(&mut a), Some(vec![3]));
        assert_eq!(poll(&mut a), None, "3 asked for already");
        a.push(t.chunk(9).unwrap(), now).unwrap();
        assert_eq!(poll(&mut a), Some(vec![5, 6]), "at most max_missing_per_request");
        assert_eq!(poll(&mut a), Some(vec![7, 8]));
        assert_eq!(poll(&mut a), None);
        assert_eq!(a.stats().rerequests, 3);
    }

    #[test]
    fn empty_payload_round_trips() {
        let t = Splitter::new(100).unwrap().split("e", "k", "", vec![]).unwrap();
        let mut a = asm();
        assert_eq!(completed(&feed(&mut a, t.chunks())).unwrap().data, Vec::<u8>::new());
    }

    #[test]
    fn corrupted_chunk_fails_the_hash() {
        let t = Splitter::new(100).unwrap().split("t1", "k", "", payload(1000, 3)).unwrap();
        let mut chunks: Vec<_> = t.chunks().collect();
        chunks[4].data[17] ^= 0x01;
        let mut a = asm();
        let r = feed(&mut a, chunks);
        assert!(matches!(r.last(), Some(Err(BulkError::HashMismatch { .. }))), "{r:?}");
        assert!(completed(&r).is_none());
        assert_eq!(a.stats().rejected, 1);
    }

    #[test]
    fn truncated_chunk_is_rejected_as_truncated() {
        let t = Splitter::new(100).unwrap().split("t1", "k", "", payload(1000, 3)).unwrap();
        let mut chunks: Vec<_> = t.chunks().collect();
        chunks[9].data.truncate(60);
        let r = feed(&mut asm(), chunks);
        assert_eq!(
            r.last(),
            Some(&Err(BulkError::Truncated { transfer_id: "t1".into(), received_bytes: 960, total_bytes: 1000 }))
        );
    }

    #[test]
    fn oversized_and_inconsistent_chunks_are_rejected() {
        let t = Splitter::new(100).unwrap().split("t1", "k", "", payload(1000, 3)).unwrap();
        let mut a = asm();
        let mut big = t.chunk(0).unwrap();
        big.total_bytes = 1_000_000;
        assert!(matches!(a.push(big, Instant::now()), Err(BulkError::TooLarge { .. })));
        assert!(a.in_progress().is_none(), "no memory is taken for a too-large announcement");

        let mut bad_index = t.chunk(0).unwrap();
        bad_index.index = 10;
        assert!(matches!(a.push(bad_index, Instant::now()), Err(BulkError::Inconsistent { .. })));

        a.push(t.chunk(9).unwrap(), Instant::now()).unwrap();
        let mut other_hash = t.chunk(1).unwrap();
        other_hash.sha256 = t.sha256();
        other_hash.sha256[0] ^= 1;
        assert!(matches!(a.push(other_hash, Instant::now()), Err(BulkError::Inconsistent { .. })));
        assert!(a.in_progress().is_none(), "the transfer is dropped");

        // The last chunk must carry the hash; a sender may put it in every chunk.
        let mut unhashed_last = t.chunk(9).unwrap();
        unhashed_last.transfer_id = "t3".into();
        unhashed_last.sha256 = NO_HASH;
        assert!(matches!(asm().push(unhashed_last, Instant::now()), Err(BulkError::Inconsistent { .. })));
        let everywhere: Vec<_> =
            t.chunks().map(|c| BulkChunk { transfer_id: "t4".into(), sha256: t.sha256(), ..c }).collect();
        assert_eq!(completed(&feed(&mut asm(), everywhere)).unwrap().sha256, t.sha256());

        let mut a = Assembler::new(
            "x",
            AssemblerConfig { max_payload_bytes: 10_000, max_chunk_bytes: 1000, ..Default::default() },
        );
        let mut chunks: Vec<_> = t.chunks().collect();
        chunks[1].data.extend_from_slice(&[0; 50]);
        chunks[2].data.extend_from_slice(&[0; 60]);
        let r = feed(&mut a, chunks);
        assert!(r.iter().any(|r| matches!(r, Err(BulkError::Inconsistent { .. }))), "{r:?}");
        assert!(completed(&r).is_none());

        let mut huge_chunk = t.chunk(0).unwrap();
        huge_chunk.transfer_id = "t2".into();
        huge_chunk.data = vec![0; 101];
        assert!(matches!(asm().push(huge_chunk, Instant::now()), Err(BulkError::Inconsistent { .. })));
    }

    #[test]
    fn quiet_periods_double_up_to_the_cap() {
        let cfg = AssemblerConfig::default();
        let ms = |k: u32| cfg.quiet_period(k).as_millis();
        assert_eq!((0..6).map(ms).collect::<Vec<_>>(), [500, 1000, 2000, 4000, 4000, 4000]);
        assert_eq!(ms(40), 4000, "no overflow for a long silence");
        let silence: Duration = (0..=cfg.max_rerequests).map(|k| cfg.quiet_period(k)).sum();
        assert_eq!(silence, Duration::from_millis(35_500), "what the default gives up after");
        let below = AssemblerConfig { max_missing_timeout: Duration::from_millis(1), ..Default::default() };
        assert_eq!(below.quiet_period(3), below.missing_timeout, "a cap below the first period does not shorten it");
    }

    #[test]
    fn missing_chunks_are_requested_then_given_up() {
        let t = Splitter::new(100).unwrap().split("t1", "k", "", payload(1000, 3)).unwrap();
        let cfg =
            AssemblerConfig { missing_timeout: Duration::from_millis(100), max_rerequests: 2, ..Default::default() };
        let mut a = Assembler::new("/crl/rx", cfg);
        let t0 = Instant::now();
        for c in t.chunks().filter(|c| c.index != 2 && c.index != 7) {
            a.push(c, t0).unwrap();
        }
        // Chunks past 2 and 7 arrived: both are asked for at once, once.
        let gap = BulkRequest {
            transfer_id: "t1".into(),
            requester: "/crl/rx".into(),
            missing: vec![2, 7],
            ..Default::default()
        };
        assert_eq!(a.poll(t0), Ok(Some(gap.clone())));
        assert_eq!(a.poll(t0 + Duration::from_millis(50)), Ok(None), "asked already; not quiet long enough");
        let req = a.poll(t0 + Duration::from_millis(100)).unwrap().expect("request");
        assert_eq!(req, gap, "after the quiet period, every missing chunk again");
        // The re-sent chunk 2 arrives; 7 is still missing.
        assert_eq!(a.push(t.chunk(2).unwrap(), t0 + Duration::from_millis(150)), Ok(Accepted::Stored));
        assert_eq!(a.poll(t0 + Duration::from_millis(200)), Ok(None), "progress restarts the quiet period");
        // The arrival reset the give-up count and the quiet period: two more
        // quiet re-requests in a row, each waiting twice as long, then it gives up.
        assert_eq!(a.poll(t0 + Duration::from_millis(250)).unwrap().unwrap().missing, vec![7]);
        assert_eq!(a.poll(t0 + Duration::from_millis(350)), Ok(None), "the second quiet period is 200 ms");
        assert_eq!(a.poll(t0 + Duration::from_millis(450)).unwrap().unwrap().missing, vec![7]);
        assert_eq!(a.poll(t0 + Duration::from_millis(849)), Ok(None), "the third is 400 ms");
        let e = a.poll(t0 + Duration::from_millis(850)).unwrap_err();
        assert_eq!(e, BulkError::Incomplete { transfer_id: "t1".into(), missing: 1, count: 10, rerequests: 2 });
        assert!(a.in_progress().is_none());
        assert_eq!(a.stats().rerequests, 4, "one gap request and three after quiet periods");

        // Recovery: with the re-sent chunk the transfer completes.
        let mut a = Assembler::new("/crl/rx", AssemblerConfig::default());
        for c in t.chunks().filter(|c| c.index != 7) {
            a.push(c, t0).unwrap();
        }
        let req = a.poll(t0).unwrap().unwrap();
        assert_eq!(req.missing, [7]);
        let resent: Vec<_> = req.missing.iter().filter_map(|&i| t.chunk(i)).collect();
        assert_eq!(completed(&feed(&mut a, resent)).unwrap().sha256, t.sha256());
    }

    #[test]
    fn a_newer_transfer_supersedes_an_unfinished_one() {
        let s = Splitter::new(100).unwrap();
        let old = s.split("old", "k", "", payload(500, 1)).unwrap();
        let new = s.split("new", "k", "", payload(300, 2)).unwrap();
        let mut a = asm();
        a.push(old.chunk(0).unwrap(), Instant::now()).unwrap();
        let r = feed(&mut a, new.chunks());
        assert_eq!(completed(&r).unwrap().transfer_id, "new");
        assert_eq!(a.push(old.chunk(1).unwrap(), Instant::now()), Ok(Accepted::Duplicate), "the old one is finished");
        assert_eq!(a.stats().rejected, 1);
    }
}
