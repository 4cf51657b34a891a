//! Recording throughput: messages/s and MB/s of [`Recorder::write`] into a
//! file, for small (Observation, 39 floats) and large (1 MB BulkChunk)
//! messages. `crl bag bench` prints these; numbers are in the crate README.

use crate::clock::ManualClock;
use crate::writer::{Recorder, RecorderConfig};
use crate::{Error, Result};
use crl_msgs::crl_msgs::msg::{BulkChunk, Observation};
use crl_msgs::RosMessage;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Which messages to record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BenchKind {
    /// `crl_msgs/msg/Observation` with a 39-value observation (~370 bytes of CDR).
    Observation,
    /// `crl_msgs/msg/BulkChunk` carrying 1 MB of random (incompressible) bytes.
    Bulk1Mb,
}

/// One measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchResult {
    pub kind: BenchKind,
    pub messages: u64,
    pub payload_bytes: u64,
    pub file_bytes: u64,
    pub seconds: f64,
    pub messages_per_sec: f64,
    /// Payload megabytes (10^6 bytes) per second.
    pub mb_per_sec: f64,
}

fn payloads(kind: BenchKind, seed: u64) -> Result<Vec<Vec<u8>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let enc = |r: std::result::Result<Vec<u8>, crl_msgs::Error>, t: &str| {
        r.map_err(|source| Error::Cdr { topic: "bench".into(), type_name: t.into(), source })
    };
    match kind {
        BenchKind::Observation => (0..64)
            .map(|i| {
                let o = Observation {
                    task: "push".into(),
                    episode: i / 8,
                    step: i,
                    observation: (0..39).map(|_| rng.random_range(-1.0..1.0)).collect(),
                    reward: rng.random(),
                    ..Default::default()
                };
                enc(crl_msgs::to_cdr(&o), Observation::TYPE_NAME)
            })
            .collect(),
        BenchKind::Bulk1Mb => (0..4)
            .map(|i| {
                let mut data = vec![0u8; 1 << 20];
                rng.fill_bytes(&mut data);
                let c = BulkChunk {
                    transfer_id: format!("bench-{i}"),
                    kind: "weights/safetensors".into(),
                    index: i,
                    count: 4,
                    total_bytes: 4 << 20,
                    data,
                    ..Default::default()
                };
                enc(crl_msgs::to_cdr(&c), BulkChunk::TYPE_NAME)
            })
            .collect(),
    }
}

/// How often [`run_with`] reports progress, in messages (rare enough to cost
/// nothing measurable in the timed loop).
pub const PROGRESS_EVERY: u64 = 4096;

/// Records `messages` messages of `kind` into `dir/bench-<kind>.mcap` and times it
/// (file creation to a finished, flushed file; payloads are encoded beforehand).
pub fn run(dir: &Path, kind: BenchKind, messages: u64, config: &RecorderConfig) -> Result<BenchResult> {
    run_with(dir, kind, messages, config, &mut |_| {})
}

/// [`run`], calling `on_written` with the messages written so far every
/// [`PROGRESS_EVERY`] messages and at the end (a progress bar).
pub fn run_with(
    dir: &Path,
    kind: BenchKind,
    messages: u64,
    config: &RecorderConfig,
    on_written: &mut dyn FnMut(u64),
) -> Result<BenchResult> {
    let payloads = payloads(kind, 1)?;
    let (topic, type_name) = match kind {
        BenchKind::Observation => ("/crl/sim/observation", Observation::TYPE_NAME),
        BenchKind::Bulk1Mb => ("/crl/learner/online_actor", BulkChunk::TYPE_NAME),
    };
    let path = dir.join(format!(
        "bench-{}.mcap",
        match kind {
            BenchKind::Observation => "observation",
            BenchKind::Bulk1Mb => "bulk1mb",
        }
    ));
    let clock = Arc::new(ManualClock::new(1_700_000_000_000_000_000));
    let started = Instant::now();
    let mut rec = Recorder::create(&path, config.clone(), clock.clone())?;
    let mut payload_bytes = 0u64;
    for i in 0..messages {
        let p = &payloads[(i as usize) % payloads.len()];
        payload_bytes += p.len() as u64;
        rec.write_now(topic, type_name, p)?;
        clock.advance(1_000_000);
        if (i + 1) % PROGRESS_EVERY == 0 {
            on_written(i + 1);
        }
    }
    rec.finish()?;
    on_written(messages);
    let seconds = started.elapsed().as_secs_f64().max(1e-9);
    let file_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    Ok(BenchResult {
        kind,
        messages,
        payload_bytes,
        file_bytes,
        seconds,
        messages_per_sec: messages as f64 / seconds,
        mb_per_sec: payload_bytes as f64 / 1e6 / seconds,
    })
}
