//! Recording throughput through DDS: messages/s and MB/s from a publisher
//! node into the recorder node's finished file, against the same stream
//! into a plain subscriber that only counts (the reference, same run), so the
//! ratio is what recording costs on top of the transport. `crl bag bench
//! --dds` prints it.
//!
//! Flow control: the publisher keeps at most `window` messages ahead of what
//! the receiver has taken (both run in this process and share a counter), so
//! a reliable keep-last history never evicts a sample before it is read and
//! both sides run at the rate the slower one sustains. The recorded time
//! runs from the first publish to a finished, flushed file.

use crate::error::{Error, Result};
use crate::Options;
use crl_msgs::crl_msgs::msg::{BulkChunk, Observation};
use crl_msgs::RosMessage;
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use transport::runtime::Shutdown;
use transport::{names, Node, RosArgs};

/// Which stream to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DdsBenchKind {
    /// `sim/observation`: Observation with 39 values (~370 bytes of CDR).
    Observation,
    /// `learner/online_actor`: 1 MB BulkChunks of incompressible bytes.
    Bulk1Mb,
}

/// One measurement: the plain subscriber and the recorder on the same stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DdsBenchResult {
    pub kind: DdsBenchKind,
    pub messages: u64,
    /// CDR bytes per message.
    pub message_bytes: u64,
    /// Into a counting subscriber.
    pub plain_seconds: f64,
    /// Into the recorder, until its file is finished.
    pub recorded_seconds: f64,
    pub plain_messages_per_sec: f64,
    pub recorded_messages_per_sec: f64,
    /// Payload megabytes (10^6 bytes) per second into the file.
    pub recorded_mb_per_sec: f64,
    /// Recorder throughput / plain subscriber throughput.
    pub ratio: f64,
    /// Messages in the finished file (must equal `messages`).
    pub recorded_messages: u64,
    pub file_bytes: u64,
}

const STALL: Duration = Duration::from_secs(20);

fn observation(i: u64) -> Observation {
    Observation {
        task: "push".into(),
        episode: (i / 500) as u32,
        step: (i % 500) as u32,
        observation: (0..39).map(|k| ((i * 39 + k) as f64 * 0.001).sin()).collect(),
        reward: (i as f64 * 0.01).cos(),
        ..Default::default()
    }
}

fn bulk_chunk(i: u64, count: u64) -> BulkChunk {
    // xorshift64*: incompressible bytes without a RNG dependency.
    let mut x = 0x9E37_79B9_7F4A_7C15u64 ^ i;
    let data = (0..(1usize << 20))
        .map(|_| {
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect();
    BulkChunk {
        transfer_id: "bench".into(),
        kind: "bench/bytes".into(),
        index: i as u32,
        count: count as u32,
        total_bytes: count << 20,
        data,
        ..Default::default()
    }
}

fn wait_count(counter: &AtomicU64, target: u64, what: &str) -> Result<()> {
    let (mut last, mut since) = (counter.load(Ordering::Relaxed), Instant::now());
    while counter.load(Ordering::Relaxed) < target {
        let now = counter.load(Ordering::Relaxed);
        if now != last {
            (last, since) = (now, Instant::now());
        } else if since.elapsed() > STALL {
            return Err(Error::Bench(format!("{what}: stuck at {now} of {target} messages")));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Ok(())
}

/// Publishes `count` messages from `make`, at most `window` ahead of `taken`;
/// tells `progress` how many were taken every 256 messages (outside the
/// timed path's inner wait).
fn publish_all<T: RosMessage>(
    publisher: &transport::Publisher<T>,
    count: u64,
    window: u64,
    taken: &AtomicU64,
    make: impl Fn(u64) -> T,
    progress: &dyn Fn(u64),
) -> Result<()> {
    for i in 0..count {
        if i % 256 == 0 {
            progress(taken.load(Ordering::Relaxed));
        }
        let (mut last, mut since) = (taken.load(Ordering::Relaxed), Instant::now());
        while i >= taken.load(Ordering::Relaxed) + window {
            let now = taken.load(Ordering::Relaxed);
            if now != last {
                (last, since) = (now, Instant::now());
            } else if since.elapsed() > STALL {
                return Err(Error::Bench(format!("receiver stuck at {now} while publishing {i} of {count}")));
            }
            std::thread::yield_now();
        }
        publisher.publish(make(i))?;
    }
    Ok(())
}

fn wait_matched<T: RosMessage>(publisher: &transport::Publisher<T>, node: &Node) -> Result<()> {
    let started = Instant::now();
    while publisher.subscription_count(node) == 0 {
        if started.elapsed() > STALL {
            return Err(Error::Bench(format!("no subscriber matched {}", publisher.topic())));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn bench_typed<T: RosMessage + 'static>(
    dir: &Path,
    kind: DdsBenchKind,
    topic: &str,
    count: u64,
    window: u64,
    domain: u16,
    make: impl Fn(u64) -> T + Copy,
    progress: &dyn Fn(u64),
) -> Result<DdsBenchResult> {
    let class = transport::qos::QosClass::for_type(T::TYPE_NAME);
    let depth = usize::try_from(window.max(1)).unwrap_or(usize::MAX);
    let message_bytes = crl_msgs::to_cdr(&make(0))
        .map_err(|source| Error::Cdr { topic: topic.into(), type_name: T::TYPE_NAME.into(), source })?
        .len() as u64;
    // A fresh publisher node per phase, so a match means this phase's receiver.
    let sender = |name: &str| -> Result<(Node, transport::Publisher<T>)> {
        let mut tx = Node::new(name, &RosArgs::default(), Some(domain))?;
        let publisher = tx.publisher::<T>(topic, class.deep(depth))?;
        Ok((tx, publisher))
    };

    // Reference: a subscriber that only takes and counts.
    let taken = Arc::new(AtomicU64::new(0));
    let stop = Shutdown::new();
    let plain_seconds = std::thread::scope(|s| -> Result<f64> {
        let (taken2, stop2) = (taken.clone(), stop.clone());
        let rx = s.spawn(move || -> Result<()> {
            let mut rx = Node::new("bench_subscriber", &RosArgs::default(), Some(domain))?;
            let sub = rx.subscription::<T>(topic, class.deep(depth))?;
            while !stop2.is_set() {
                let got =
                    futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(100), sub.recv()));
                if let Some(r) = got {
                    r?;
                    taken2.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(())
        });
        let timed = (|| {
            let (tx, publisher) = sender("bench_publisher")?;
            wait_matched(&publisher, &tx)?;
            let started = Instant::now();
            publish_all(&publisher, count, window, &taken, make, progress)?;
            wait_count(&taken, count, "plain subscriber")?;
            progress(count);
            Ok::<_, Error>(started.elapsed().as_secs_f64())
        })();
        stop.trigger();
        rx.join().map_err(|_| Error::Bench("subscriber thread panicked".into()))??;
        timed
    })?;

    // The recorder node on the same stream.
    let path = dir.join(format!("dds_bench_{}_{domain}.mcap", T::TYPE_NAME.replace('/', "_")));
    let resolved = transport::names::Resolver::new(names::NAMESPACE, "bench", &[])?.resolve(topic)?;
    let args = RosArgs::parse([
        "--ros-args".to_string(),
        "-p".into(),
        format!("output:={}", path.display()),
        "-p".into(),
        format!("topics:=[{resolved}]"),
        "-p".into(),
        format!("queue_depth:={depth}"),
    ])?;
    let received = Arc::new(AtomicU64::new(0));
    let stop = Shutdown::new();
    let options = Options { domain_id: Some(domain), received: Some(received.clone()), ..Default::default() };
    let (recorded_seconds, stats) = std::thread::scope(|s| -> Result<(f64, crate::RecorderStats)> {
        let stop2 = stop.clone();
        let recorder = s.spawn(move || crate::run_with(&args, &stop2, &options));
        let timed = (|| {
            let (tx, publisher) = sender("bench_publisher_2")?;
            wait_matched(&publisher, &tx)?;
            let started = Instant::now();
            publish_all(&publisher, count, window, &received, make, &|n| progress(count + n))?;
            wait_count(&received, count, "recorder")?;
            progress(2 * count);
            Ok::<_, Error>(started)
        })();
        stop.trigger();
        let stats = recorder.join().map_err(|_| Error::Bench("recorder thread panicked".into()))??;
        // The clock stops once the file is finished (last chunk + summary written).
        Ok((timed?.elapsed().as_secs_f64(), stats))
    })?;
    let file_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let recorded_messages = stats.recording.messages;
    let _ = std::fs::remove_file(&path);
    let n = count as f64;
    Ok(DdsBenchResult {
        kind,
        messages: count,
        message_bytes,
        plain_seconds,
        recorded_seconds,
        plain_messages_per_sec: n / plain_seconds,
        recorded_messages_per_sec: n / recorded_seconds,
        recorded_mb_per_sec: n * message_bytes as f64 / 1e6 / recorded_seconds,
        ratio: plain_seconds / recorded_seconds,
        recorded_messages,
        file_bytes,
    })
}

/// Sends `count` messages of `kind` on DDS domain `domain`, first into a
/// counting subscriber, then into the recorder node writing under `dir`.
pub fn run(dir: &Path, kind: DdsBenchKind, count: u64, domain: u16) -> Result<DdsBenchResult> {
    run_reporting(dir, kind, count, domain, &|_| {})
}

/// [`run`], telling `progress` the messages taken so far of both phases
/// (0..=2 x `count`: the counting subscriber's, then the recorder's).
pub fn run_reporting(
    dir: &Path,
    kind: DdsBenchKind,
    count: u64,
    domain: u16,
    progress: &dyn Fn(u64),
) -> Result<DdsBenchResult> {
    match kind {
        DdsBenchKind::Observation => {
            bench_typed(dir, kind, names::SIM_OBSERVATION, count, 500, domain, observation, progress)
        }
        DdsBenchKind::Bulk1Mb => bench_typed(
            dir,
            kind,
            names::LEARNER_ONLINE_ACTOR,
            count,
            8,
            domain,
            move |i| bulk_chunk(i, count),
            progress,
        ),
    }
}
