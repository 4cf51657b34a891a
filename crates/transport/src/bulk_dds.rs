//! Bulk transfer over DDS: a [`BulkSender`] publishes the chunks of a payload
//! on a bulk topic (paced, keeping its latest transfer for re-requests) and
//! answers `BulkRequest`s on `<topic>/request`; a [`BulkReceiver`] feeds the
//! chunks to an [`Assembler`], asks again for what is missing, and replaces
//! its current payload only with a verified one.
//!
//! Late joiners: instead of a transient-local history of hundreds of 1 MB
//! chunks, a receiver sends a request with an empty transfer id ("the
//! latest"), and the sender re-sends its latest transfer
//! ([`BulkReceiver::request_latest`]). One sender per bulk topic.

use crate::bulk::{Accepted, Assembler, AssemblerConfig, AssemblerStats, Payload, Splitter, Transfer, MAX_CHUNK_BYTES};
use crate::error::{BulkError, Result};
use crate::names;
use crate::node::{Node, Publisher, Subscription};
use crate::qos;
use crl_msgs::crl_msgs::msg::{BulkChunk, BulkRequest};
use futures::future::{self, Either};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime};

/// Settings of a [`BulkSender`].
#[derive(Debug, Clone)]
pub struct BulkSenderConfig {
    /// Chunk size (at most [`MAX_CHUNK_BYTES`]).
    pub chunk_bytes: usize,
    /// Pacing: the most bytes per second put on the wire; `None`: as fast as
    /// the writer takes them. A burst that outruns the receiving participant
    /// loses UDP datagrams, which RustDDS repairs slowly for 1 MB samples, so
    /// the rate also adapts: halved (down to `min_bytes_per_sec`) for a
    /// re-request, raised by a quarter (up to this) after a send that drew none.
    /// The default, 300 MB/s, is what a same-host receiver on the loaded 2-core
    /// development machine took without loss in loopback-sized datagrams
    /// ([`crate::node::DiscoveryRange::Localhost`]; 400 MB/s lost some in most runs); with
    /// NIC-sized datagrams RustDDS itself stays near 100 MB/s there.
    pub bytes_per_sec: Option<u64>,
    /// Floor of the adaptive rate.
    pub min_bytes_per_sec: u64,
    /// Re-requests within this time of a halving do not halve the rate again:
    /// one burst of loss is reported in several requests (a receiver learns
    /// of each lost chunk when a later one arrives).
    pub backoff_interval: Duration,
}

impl Default for BulkSenderConfig {
    fn default() -> Self {
        Self {
            chunk_bytes: MAX_CHUNK_BYTES,
            bytes_per_sec: Some(300_000_000),
            min_bytes_per_sec: 5_000_000,
            backoff_interval: Duration::from_millis(250),
        }
    }
}

/// What [`BulkSender::send`] published.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransferInfo {
    pub transfer_id: String,
    pub sha256: [u8; 32],
    pub count: u32,
    pub total_bytes: u64,
}

/// Spaces the chunks a sender writes at its current rate, read for every
/// chunk, so a re-request that halves the rate slows the rest of a transfer
/// still going out. Shared by every publish loop of the sender (a transfer
/// and the re-sends it draws), so together they keep to the rate. Time lost
/// (a slow write) is not made up with a burst.
#[derive(Debug)]
struct Pacer {
    /// Current adaptive rate in bytes/s (0: unpaced).
    rate: AtomicU64,
    /// When the next chunk may go out.
    next: Mutex<Instant>,
}

impl Pacer {
    fn new(bytes_per_sec: u64) -> Self {
        Self { rate: AtomicU64::new(bytes_per_sec), next: Mutex::new(Instant::now()) }
    }

    fn rate(&self) -> u64 {
        self.rate.load(Ordering::Relaxed)
    }

    fn set_rate(&self, bytes_per_sec: u64) {
        self.rate.store(bytes_per_sec, Ordering::Relaxed);
    }

    /// Waits until a chunk of `bytes` may be written, and books its time.
    async fn wait(&self, bytes: usize) {
        let slot = {
            let mut next = self.next.lock().unwrap_or_else(PoisonError::into_inner);
            let slot = (*next).max(Instant::now());
            let rate = self.rate();
            *next = if rate == 0 { slot } else { slot + Duration::from_secs_f64(bytes as f64 / rate as f64) };
            slot
        };
        if slot > Instant::now() {
            async_io::Timer::at(slot).await;
        }
    }
}

/// Returns to the executor once, so the other futures of the task get polled.
async fn yield_now() {
    let mut yielded = false;
    future::poll_fn(|cx| {
        if yielded {
            std::task::Poll::Ready(())
        } else {
            yielded = true;
            cx.waker().wake_by_ref();
            std::task::Poll::Pending
        }
    })
    .await
}

/// Publishes payloads in chunks on one bulk topic and serves re-requests.
pub struct BulkSender {
    chunks: Publisher<BulkChunk>,
    requests: Subscription<BulkRequest>,
    splitter: Splitter,
    cfg: BulkSenderConfig,
    node_name: String,
    counter: AtomicU64,
    latest: Mutex<Option<Arc<Transfer>>>,
    pacer: Pacer,
    /// Whether a re-request arrived since the last send started.
    rerequested: AtomicBool,
    /// When the rate was last halved.
    last_backoff: Mutex<Option<Instant>>,
}

impl std::fmt::Debug for BulkSender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BulkSender").field("topic", &self.chunks.topic()).field("cfg", &self.cfg).finish()
    }
}

impl BulkSender {
    /// A sender on bulk topic `topic` (chunks there, requests on `<topic>/request`).
    pub fn new(node: &mut Node, topic: &str, cfg: BulkSenderConfig) -> Result<Self> {
        let splitter = Splitter::new(cfg.chunk_bytes)?;
        let rate = cfg.bytes_per_sec.unwrap_or(0);
        let chunks = node.publisher::<BulkChunk>(topic, qos::bulk_chunks())?;
        let requests = node.subscription::<BulkRequest>(&names::bulk_request_topic(topic), qos::bulk_requests())?;
        Ok(Self {
            chunks,
            requests,
            splitter,
            cfg,
            node_name: node.fully_qualified_name(),
            counter: AtomicU64::new(0),
            latest: Mutex::new(None),
            pacer: Pacer::new(rate),
            rerequested: AtomicBool::new(false),
            last_backoff: Mutex::new(None),
        })
    }

    /// The chunk publisher (to wait for a subscriber, for instance).
    pub fn chunk_publisher(&self) -> &Publisher<BulkChunk> {
        &self.chunks
    }

    fn new_transfer_id(&self) -> String {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let nanos = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        format!("{}/{nanos}-{n}", self.node_name)
    }

    /// Splits, keeps (for re-requests) and publishes a payload.
    pub async fn send(&self, kind: &str, metadata: &str, data: Vec<u8>) -> Result<TransferInfo> {
        let t = Arc::new(self.splitter.split(&self.new_transfer_id(), kind, metadata, data)?);
        let info = TransferInfo {
            transfer_id: t.transfer_id.clone(),
            sha256: t.sha256,
            count: t.count(),
            total_bytes: t.total_bytes(),
        };
        *self.latest.lock().unwrap_or_else(PoisonError::into_inner) = Some(t.clone());
        if !self.rerequested.swap(false, Ordering::Relaxed) {
            if let Some(max) = self.cfg.bytes_per_sec {
                self.pacer.set_rate((self.pacer.rate() / 4 * 5).min(max));
            }
        }
        tracing::info!(topic = self.chunks.topic(), transfer = %info.transfer_id, bytes = info.total_bytes, chunks = info.count, "bulk send");
        self.publish(&t, 0..t.count()).await?;
        Ok(info)
    }

    async fn publish(&self, t: &Transfer, indices: impl IntoIterator<Item = u32>) -> Result<()> {
        for i in indices {
            if let Some(chunk) = t.chunk(i) {
                self.pacer.wait(chunk.data.len()).await;
                self.chunks.publish_async(chunk).await?;
                // A write with room and a pacer behind schedule complete at
                // once: let `serve_requests` run beside us in the same task.
                yield_now().await;
            }
        }
        Ok(())
    }

    /// Answers one request: the listed chunks (all if none are listed) of the
    /// latest transfer, if the request names it or names none.
    pub async fn handle_request(&self, req: &BulkRequest) -> Result<()> {
        let latest = self.latest.lock().unwrap_or_else(PoisonError::into_inner).clone();
        let Some(t) = latest else {
            tracing::debug!(requester = %req.requester, "bulk request before any transfer");
            return Ok(());
        };
        if !req.transfer_id.is_empty() && req.transfer_id != t.transfer_id {
            tracing::debug!(requester = %req.requester, transfer = %req.transfer_id, "bulk request for an old transfer");
            return Ok(());
        }
        if !req.missing.is_empty() && self.cfg.bytes_per_sec.is_some() {
            // Lost chunks: slow down for the re-send and what follows,
            // including the rest of a transfer still going out.
            self.rerequested.store(true, Ordering::Relaxed);
            let now = Instant::now();
            let mut last = self.last_backoff.lock().unwrap_or_else(PoisonError::into_inner);
            if last.is_none_or(|t| now.saturating_duration_since(t) >= self.cfg.backoff_interval) {
                *last = Some(now);
                self.pacer.set_rate((self.pacer.rate() / 2).max(self.cfg.min_bytes_per_sec));
            }
        }
        tracing::info!(requester = %req.requester, transfer = %t.transfer_id, chunks = req.missing.len(), rate = self.pacer.rate(), "bulk re-send");
        if req.missing.is_empty() {
            self.publish(&t, 0..t.count()).await
        } else {
            self.publish(&t, req.missing.iter().copied()).await
        }
    }

    /// Serves requests until reading them fails; run it beside [`Self::send`]
    /// (`futures::join!`, or a task of your executor).
    pub async fn serve_requests(&self) -> Result<()> {
        loop {
            let (req, _) = self.requests.recv().await?;
            self.handle_request(&req).await?;
        }
    }
}

/// Settings of a [`BulkReceiver`].
#[derive(Debug, Clone)]
pub struct BulkReceiverConfig {
    pub assembler: AssemblerConfig,
    /// How often missing chunks are checked for.
    pub poll_interval: Duration,
}

impl Default for BulkReceiverConfig {
    fn default() -> Self {
        Self { assembler: AssemblerConfig::default(), poll_interval: Duration::from_millis(100) }
    }
}

/// What [`BulkReceiver::next_event`] saw.
#[derive(Debug, Clone)]
pub enum BulkEvent {
    /// A verified payload; it is now [`BulkReceiver::latest`].
    Complete(Arc<Payload>),
    /// A transfer was rejected; the previous payload stays current.
    Rejected(BulkError),
}

/// Counters of a [`BulkReceiver`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BulkReceiverStats {
    pub assembler: AssemblerStats,
    /// Chunk samples that did not decode.
    pub malformed: u64,
}

/// Receives payloads from one bulk topic.
pub struct BulkReceiver {
    chunks: Subscription<BulkChunk>,
    requests: Publisher<BulkRequest>,
    assembler: Mutex<Assembler>,
    latest: Mutex<Option<Arc<Payload>>>,
    cfg: BulkReceiverConfig,
    requester: String,
}

impl std::fmt::Debug for BulkReceiver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BulkReceiver").field("topic", &self.chunks.topic()).field("cfg", &self.cfg).finish()
    }
}

impl BulkReceiver {
    /// A receiver on bulk topic `topic`.
    pub fn new(node: &mut Node, topic: &str, cfg: BulkReceiverConfig) -> Result<Self> {
        let chunks = node.subscription::<BulkChunk>(topic, qos::bulk_chunks())?;
        let requests = node.publisher::<BulkRequest>(&names::bulk_request_topic(topic), qos::bulk_requests())?;
        let requester = node.fully_qualified_name();
        let assembler = Mutex::new(Assembler::new(&requester, cfg.assembler.clone()));
        Ok(Self { chunks, requests, assembler, latest: Mutex::new(None), cfg, requester })
    }

    /// The chunk subscription (to wait for the sender, for instance).
    pub fn chunk_subscription(&self) -> &Subscription<BulkChunk> {
        &self.chunks
    }

    /// The request publisher.
    pub fn request_publisher(&self) -> &Publisher<BulkRequest> {
        &self.requests
    }

    /// The last verified payload.
    pub fn latest(&self) -> Option<Arc<Payload>> {
        self.latest.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Counters so far.
    pub fn stats(&self) -> BulkReceiverStats {
        let assembler = self.assembler.lock().unwrap_or_else(PoisonError::into_inner).stats().clone();
        BulkReceiverStats { assembler, malformed: self.chunks.malformed() }
    }

    /// Asks the sender for its latest transfer (what a late joiner does).
    pub async fn request_latest(&self) -> Result<()> {
        let req = BulkRequest { transfer_id: String::new(), requester: self.requester.clone(), missing: Vec::new() };
        self.requests.publish_async(req).await
    }

    /// Runs until a transfer completes or is rejected, asking for missing
    /// chunks on the way.
    pub async fn next_event(&self) -> Result<BulkEvent> {
        loop {
            let recv = std::pin::pin!(self.chunks.recv());
            let polled = match future::select(recv, async_io::Timer::after(self.cfg.poll_interval)).await {
                Either::Left((chunk, _)) => {
                    let (chunk, _) = chunk?;
                    let now = Instant::now();
                    let mut a = self.assembler.lock().unwrap_or_else(PoisonError::into_inner);
                    match a.push(chunk, now) {
                        Ok(Accepted::Complete(p)) => return Ok(self.accept(p)),
                        Err(e) => return Ok(self.reject(e)),
                        // A chunk past a gap asks for the gap at once.
                        Ok(Accepted::Stored | Accepted::Duplicate) => a.poll(now),
                    }
                }
                Either::Right(_) => self.assembler.lock().unwrap_or_else(PoisonError::into_inner).poll(Instant::now()),
            };
            match polled {
                Ok(None) => {}
                Ok(Some(req)) => {
                    tracing::info!(topic = self.chunks.topic(), transfer = %req.transfer_id, missing = req.missing.len(), "bulk re-request");
                    self.requests.publish_async(req).await?;
                }
                Err(e) => return Ok(self.reject(e)),
            }
        }
    }

    fn accept(&self, p: Payload) -> BulkEvent {
        tracing::info!(topic = self.chunks.topic(), transfer = %p.transfer_id, bytes = p.data.len(), "bulk payload verified");
        let p = Arc::new(p);
        *self.latest.lock().unwrap_or_else(PoisonError::into_inner) = Some(p.clone());
        BulkEvent::Complete(p)
    }

    fn reject(&self, e: BulkError) -> BulkEvent {
        tracing::warn!(topic = self.chunks.topic(), error = %e, "bulk transfer rejected; keeping the previous payload");
        BulkEvent::Rejected(e)
    }
}
