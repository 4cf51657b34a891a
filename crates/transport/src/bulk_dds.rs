//! Bulk transfer over DDS: a [`BulkSender`] publishes the chunks of a payload
//! on a bulk topic (paced, keeping its latest transfer for re-requests) and
//! answers `BulkRequest`s on `<topic>/request`; a [`BulkReceiver`] feeds the
//! chunks to an [`Assembler`], asks again for what is missing, and replaces
//! its current payload only with a verified one.
//!
//! Flow control: a receiver acknowledges (a `BulkRequest` with `ack`) each
//! chunk that extends what it holds in order, and the sender writes a chunk
//! only while it is less than a window ahead of every receiver that
//! acknowledges. A burst larger than the receiving socket's buffer is lost
//! whole when the receiving participant falls behind (a loaded core); the
//! window bounds what can be in flight to less than that buffer, whatever
//! the receiver's speed. Receivers that do not acknowledge (a recorder) or
//! stop (one that left) do not hold the sender back; while discovery shows
//! more readers of the chunks than receivers acknowledging, the pacing caps
//! the rate for them, and otherwise nothing does.
//!
//! Late joiners: instead of a transient-local history of hundreds of 1 MB
//! chunks, a receiver sends a request with an empty transfer id ("the
//! latest"), and the sender re-sends its latest transfer
//! ([`BulkReceiver::request_latest`]). One sender per bulk topic.

use crate::bulk::{Accepted, Assembler, AssemblerConfig, AssemblerStats, Payload, Splitter, Transfer, MAX_CHUNK_BYTES};
use crate::error::{BulkError, Result};
use crate::names;
use crate::node::{Node, Publisher, ReaderCount, Subscription};
use crate::qos;
use crate::runtime::Shutdown;
use crl_msgs::crl_msgs::msg::{BulkChunk, BulkRequest};
use event_listener::Event;
use futures::future::{self, Either};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime};

/// Settings of a [`BulkSender`].
#[derive(Debug, Clone)]
pub struct BulkSenderConfig {
    /// Chunk size (at most [`MAX_CHUNK_BYTES`]).
    pub chunk_bytes: usize,
    /// Pacing: the most bytes per second put on the wire while a reader of the
    /// chunks may not be acknowledging (more readers are discovered on the
    /// topic than receivers have acknowledged within `ack_timeout`: a recorder,
    /// `ros2 topic echo`, a receiver that lost a chunk or has not acknowledged
    /// this transfer yet), or none is discovered yet; `None`: never paced. While every reader
    /// acknowledges, the window alone keeps them from losing a burst, and
    /// chunks go out as fast as the writer takes them. A burst that outruns a
    /// receiving participant loses UDP datagrams, which RustDDS repairs slowly
    /// for 1 MB samples, so the rate also adapts: halved (down to
    /// `min_bytes_per_sec`) for a re-request, raised by a quarter (up to this)
    /// after a send that drew none. The default, 500 MB/s, is what a same-host
    /// receiver on the 2-core development machine took without loss in
    /// loopback-sized datagrams ([`crate::node::DiscoveryRange::Localhost`])
    /// with two experiments beside it; with NIC-sized datagrams RustDDS itself
    /// stays near 150 MB/s there (`results/bench/bulk_transfer.md`). Without a
    /// window (`window_bytes: None`) every chunk is paced.
    pub bytes_per_sec: Option<u64>,
    /// Floor of the adaptive rate.
    pub min_bytes_per_sec: u64,
    /// Re-requests within this time of a halving do not halve the rate again:
    /// one burst of loss is reported in several requests (a receiver learns
    /// of each lost chunk when a later one arrives).
    pub backoff_interval: Duration,
    /// Flow control: the most bytes of a transfer written past what any
    /// acknowledging receiver holds in order (rounded down to whole chunks, at
    /// least one); `None`: no window, pacing only. The default, 4 MB, is half
    /// the receive buffer RustDDS asks for (8 MiB, `net.core.rmem_max`
    /// permitting).
    pub window_bytes: Option<usize>,
    /// A receiver that has not acknowledged for this long no longer holds the
    /// sender back (it left, or it is stuck); it counts again with its next
    /// acknowledgement.
    pub ack_timeout: Duration,
}

impl Default for BulkSenderConfig {
    fn default() -> Self {
        Self {
            chunk_bytes: MAX_CHUNK_BYTES,
            bytes_per_sec: Some(500_000_000),
            min_bytes_per_sec: 5_000_000,
            backoff_interval: Duration::from_millis(250),
            window_bytes: Some(4_000_000),
            ack_timeout: Duration::from_millis(500),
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

/// What a receiver last acknowledged.
#[derive(Debug)]
struct Ack {
    transfer_id: String,
    /// Chunks `0..received` held in order.
    received: u32,
    at: Instant,
}

impl Ack {
    /// Whether it came within `timeout` of `now` (the receiver still counts).
    fn fresh(&self, timeout: Duration, now: Instant) -> bool {
        now.saturating_duration_since(self.at) < timeout
    }
}

/// The acknowledgements of a sender's receivers, by requester.
#[derive(Debug, Default)]
struct Window {
    acks: Mutex<HashMap<String, Ack>>,
    /// Notified for every acknowledgement.
    acked: Event,
}

impl Window {
    fn record(&self, req: &BulkRequest, now: Instant) {
        let mut acks = self.acks.lock().unwrap_or_else(PoisonError::into_inner);
        let ack = acks.entry(req.requester.clone()).or_insert_with(|| Ack {
            transfer_id: String::new(),
            received: 0,
            at: now,
        });
        // Acknowledgements of one transfer only grow (a late one may overtake).
        if ack.transfer_id != req.transfer_id || req.received > ack.received {
            ack.transfer_id.clone_from(&req.transfer_id);
            ack.received = req.received;
        }
        ack.at = now;
        drop(acks);
        self.acked.notify(usize::MAX);
    }

    /// Receivers that acknowledged within `timeout`.
    fn live(&self, timeout: Duration, now: Instant) -> usize {
        let acks = self.acks.lock().unwrap_or_else(PoisonError::into_inner);
        acks.values().filter(|a| a.fresh(timeout, now)).count()
    }

    /// When chunk `index` of `transfer_id` may not go out yet: the earliest
    /// time a receiver holding it back stops counting (unless it
    /// acknowledges first). `None`: it may go out now.
    fn held_back(
        &self,
        transfer_id: &str,
        index: u32,
        window: u32,
        timeout: Duration,
        now: Instant,
    ) -> Option<Instant> {
        let acks = self.acks.lock().unwrap_or_else(PoisonError::into_inner);
        acks.values()
            .filter(|a| a.fresh(timeout, now))
            .filter(|a| {
                // A receiver that acknowledged an earlier transfer holds none of this one.
                let held = if a.transfer_id == transfer_id { a.received } else { 0 };
                index >= held.saturating_add(window)
            })
            .map(|a| a.at + timeout)
            .min()
    }
}

/// Whether to pace, given the readers discovered on the chunk topic (`None`:
/// unknown) and the receivers acknowledging: a reader beyond those may not
/// be protected by the window. With no reader yet, paced too: it costs no one
/// anything, and one that matches mid-transfer gets the rest at a rate it takes.
fn pace_for(readers: Option<usize>, acknowledging: usize) -> bool {
    readers.is_none_or(|r| r == 0 || r > acknowledging)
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
    window: Window,
    held_back: AtomicU64,
    timed_out: AtomicU64,
    /// Readers of the chunks, and the last count with when it was taken.
    readers: ReaderCount,
    readers_seen: Mutex<Option<(Instant, Option<usize>)>>,
    paced: AtomicU64,
}

/// Counters of a [`BulkSender`]'s flow control.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BulkSenderStats {
    /// Chunk writes that waited for a receiver's acknowledgement.
    pub held_back: u64,
    /// Waits that ended because a receiver stopped acknowledging (it no
    /// longer counts until it acknowledges again).
    pub timed_out: u64,
    /// Chunk writes that kept to the pacing (a reader was not acknowledging).
    pub paced: u64,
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
        let readers = chunks.reader_count(node);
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
            window: Window::default(),
            held_back: AtomicU64::new(0),
            timed_out: AtomicU64::new(0),
            readers,
            readers_seen: Mutex::new(None),
            paced: AtomicU64::new(0),
        })
    }

    /// The flow-control counters so far.
    pub fn stats(&self) -> BulkSenderStats {
        BulkSenderStats {
            held_back: self.held_back.load(Ordering::Relaxed),
            timed_out: self.timed_out.load(Ordering::Relaxed),
            paced: self.paced.load(Ordering::Relaxed),
        }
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
        *self.latest.lock().unwrap_or_else(PoisonError::into_inner) = Some(t.clone());
        if !self.rerequested.swap(false, Ordering::Relaxed) {
            if let Some(max) = self.cfg.bytes_per_sec {
                self.pacer.set_rate((self.pacer.rate() / 4 * 5).min(max));
            }
        }
        tracing::info!(topic = self.chunks.topic(), transfer = %t.transfer_id, bytes = t.total_bytes(), chunks = t.count(), "bulk send");
        self.publish(&t, 0..t.count()).await?;
        Ok(TransferInfo {
            transfer_id: t.transfer_id.clone(),
            sha256: t.sha256(),
            count: t.count(),
            total_bytes: t.total_bytes(),
        })
    }

    /// The window in chunks, if there is one.
    fn window_chunks(&self) -> Option<u32> {
        let chunk = self.cfg.chunk_bytes.max(1);
        self.cfg.window_bytes.map(|w| u32::try_from(w / chunk).unwrap_or(u32::MAX).max(1))
    }

    /// Waits until chunk `index` of `t` is within the window of every
    /// receiver that acknowledges.
    async fn wait_window(&self, t: &Transfer, index: u32) {
        let Some(window) = self.window_chunks() else { return };
        let mut waited = false;
        loop {
            // Listen before looking, so an acknowledgement in between is not missed.
            let acked = self.window.acked.listen();
            let now = Instant::now();
            let Some(until) = self.window.held_back(&t.transfer_id, index, window, self.cfg.ack_timeout, now) else {
                return;
            };
            if !waited {
                waited = true;
                self.held_back.fetch_add(1, Ordering::Relaxed);
            }
            if let Either::Right(_) = future::select(acked, std::pin::pin!(async_io::Timer::at(until))).await {
                self.timed_out.fetch_add(1, Ordering::Relaxed);
                tracing::info!(topic = self.chunks.topic(), transfer = %t.transfer_id, chunk = index, "a bulk receiver stopped acknowledging; not waiting for it");
            }
        }
    }

    /// How often the readers on the chunk topic are counted again.
    const READERS_REFRESH: Duration = Duration::from_millis(100);

    /// Whether the next chunk keeps to the pacing: while some reader of the
    /// chunks may not be acknowledging (see [`BulkSenderConfig::bytes_per_sec`]).
    fn must_pace(&self) -> bool {
        if self.cfg.bytes_per_sec.is_none() {
            return false;
        }
        if self.window_chunks().is_none() {
            return true;
        }
        let now = Instant::now();
        let readers = {
            let mut seen = self.readers_seen.lock().unwrap_or_else(PoisonError::into_inner);
            match *seen {
                Some((at, n)) if now.saturating_duration_since(at) < Self::READERS_REFRESH => n,
                _ => {
                    let n = self.readers.get();
                    *seen = Some((now, n));
                    n
                }
            }
        };
        pace_for(readers, self.window.live(self.cfg.ack_timeout, now))
    }

    async fn publish(&self, t: &Transfer, indices: impl IntoIterator<Item = u32>) -> Result<()> {
        for i in indices {
            self.wait_window(t, i).await;
            if let Some(chunk) = t.chunk(i) {
                if self.must_pace() {
                    self.paced.fetch_add(1, Ordering::Relaxed);
                    self.pacer.wait(chunk.data.len()).await;
                }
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
        if req.ack {
            self.window.record(req, Instant::now());
            return Ok(());
        }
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
    /// (`futures::join!`, a task of your executor, or another thread).
    /// Acknowledgements are taken while re-sends go out (a re-send waits for
    /// them, like any chunk); re-sends go out one request after the other.
    pub async fn serve_requests(&self) -> Result<()> {
        let (resend_tx, mut resend_rx) = futures::channel::mpsc::unbounded::<BulkRequest>();
        let read = async move {
            loop {
                let (req, _) = self.requests.recv().await?;
                if req.ack {
                    self.handle_request(&req).await?;
                } else if resend_tx.unbounded_send(req).is_err() {
                    return Ok(());
                }
            }
        };
        let resend = async move {
            while let Some(req) = futures::StreamExt::next(&mut resend_rx).await {
                self.handle_request(&req).await?;
            }
            Ok::<_, crate::error::Error>(())
        };
        match future::select(std::pin::pin!(read), std::pin::pin!(resend)).await {
            Either::Left((r, _)) | Either::Right((r, _)) => r,
        }
    }

    /// Serves requests until `shutdown` is set (looked at every 100 ms), what
    /// a node's thread runs: a re-send in progress goes on to its end instead
    /// of being cut off by a timeout around [`Self::serve_requests`], and a
    /// failed read is logged and serving starts again.
    pub async fn serve_requests_until(&self, shutdown: &Shutdown) {
        while !shutdown.is_set() {
            let serve = std::pin::pin!(self.serve_requests());
            let stop = std::pin::pin!(async {
                while !shutdown.is_set() {
                    async_io::Timer::after(Duration::from_millis(100)).await;
                }
            });
            if let Either::Left((Err(e), _)) = future::select(serve, stop).await {
                tracing::warn!(topic = self.chunks.topic(), error = %e, "serving bulk requests failed; serving again");
                async_io::Timer::after(Duration::from_millis(100)).await;
            }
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
        let req = BulkRequest { requester: self.requester.clone(), ..Default::default() };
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
                    let (id, count) = (chunk.transfer_id.clone(), chunk.count);
                    // What the chunk did, with the assembler unlocked before any await.
                    let (done, ack, polled) = {
                        let mut a = self.assembler.lock().unwrap_or_else(PoisonError::into_inner);
                        let before = a.in_order(&id);
                        match a.push(chunk, now) {
                            Ok(Accepted::Complete(p)) => (Some(Ok(p)), Some(count), Ok(None)),
                            Err(e) => (Some(Err(e)), None, Ok(None)),
                            // A chunk past a gap asks for the gap at once.
                            Ok(Accepted::Stored | Accepted::Duplicate) => {
                                let after = a.in_order(&id);
                                (None, after.filter(|n| Some(*n) != before), a.poll(now))
                            }
                        }
                    };
                    if let Some(received) = ack {
                        self.acknowledge(id, received).await?;
                    }
                    match done {
                        Some(Ok(p)) => return Ok(self.accept(p)),
                        Some(Err(e)) => return Ok(self.reject(e)),
                        None => polled,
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

    /// Tells the sender that chunks `0..received` of `transfer_id` are here (flow control).
    async fn acknowledge(&self, transfer_id: String, received: u32) -> Result<()> {
        let ack =
            BulkRequest { transfer_id, requester: self.requester.clone(), missing: Vec::new(), ack: true, received };
        self.requests.publish_async(ack).await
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

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(requester: &str, transfer_id: &str, received: u32) -> BulkRequest {
        BulkRequest {
            transfer_id: transfer_id.into(),
            requester: requester.into(),
            ack: true,
            received,
            ..Default::default()
        }
    }

    #[test]
    fn the_window_holds_back_chunks_past_the_slowest_acknowledging_receiver() {
        let w = Window::default();
        let t0 = Instant::now();
        let timeout = Duration::from_millis(500);
        let held = |index: u32, now: Instant| w.held_back("t2", index, 3, timeout, now);
        assert_eq!(held(100, t0), None, "no receiver acknowledges: nothing holds the sender");
        w.record(&ack("/a", "t2", 5), t0);
        assert_eq!(held(7, t0), None, "5 held, 3 ahead");
        assert_eq!(held(8, t0), Some(t0 + timeout));
        // A second receiver still on the previous transfer holds none of this one.
        let t1 = t0 + Duration::from_millis(100);
        w.record(&ack("/b", "t1", 40), t1);
        assert_eq!(held(2, t1), None);
        assert_eq!(held(3, t1), Some(t1 + timeout), "/b holds 3 back");
        assert_eq!(held(8, t1), Some(t0 + timeout), "both do: the earliest time one of them stops counting");
        assert_eq!(held(8, t0 + timeout), Some(t1 + timeout), "/a timed out, /b still counts");
        assert_eq!(held(8, t1 + timeout), None, "both timed out");
        // Acknowledgements of one transfer only grow; a new transfer restarts them.
        w.record(&ack("/b", "t2", 9), t1);
        w.record(&ack("/b", "t2", 4), t1);
        w.record(&ack("/a", "t2", 20), t1);
        assert_eq!(held(11, t1), None);
        assert_eq!(held(12, t1), Some(t1 + timeout));
        w.record(&ack("/b", "t3", 0), t1);
        assert_eq!(w.held_back("t3", 3, 3, timeout, t1), Some(t1 + timeout), "/a holds none of t3");
    }

    #[test]
    fn pacing_applies_while_a_reader_is_not_acknowledging() {
        let w = Window::default();
        let t0 = Instant::now();
        let timeout = Duration::from_millis(500);
        assert!(pace_for(None, 0), "readers unknown (node gone): paced");
        assert!(pace_for(Some(1), w.live(timeout, t0)), "one reader, no acknowledgement yet: paced");
        assert!(pace_for(Some(0), 0), "no reader yet: paced (one may match mid-transfer)");
        w.record(&ack("/a", "t1", 1), t0);
        assert_eq!(w.live(timeout, t0), 1);
        assert!(!pace_for(Some(1), w.live(timeout, t0)), "the one reader acknowledges: the window protects it");
        assert!(pace_for(Some(2), w.live(timeout, t0)), "a second reader (a recorder) does not: paced");
        w.record(&ack("/b", "t1", 1), t0 + Duration::from_millis(400));
        assert!(!pace_for(Some(2), w.live(timeout, t0 + Duration::from_millis(400))));
        let later = t0 + timeout;
        assert_eq!(w.live(timeout, later), 1, "/a stopped acknowledging");
        assert!(pace_for(Some(2), w.live(timeout, later)));
    }
}
