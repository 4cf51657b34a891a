//! Transport benchmarks, each against its reference in the same run:
//! bulk MB/s for one payload between two participants (reference: a raw
//! memcpy + SHA-256 of the same bytes, the floor any transfer pays), and a
//! service round trip p50/p99 (reference: Cyclone DDS's `ddsperf` ping/pong
//! measured in the same run, `transport::ddsperf`).
//!
//! The bulk transfer uses the settings the nodes use
//! (`BulkSenderConfig::default()`, `BulkReceiverConfig::default()`) unless
//! `--chunk-bytes` / `--rate-mb-s` override them; the receiver runs on a
//! thread of its own, as it would in its own process. The run fails (exit
//! status 1) if the payload does not arrive intact.
//!
//! `cargo run -p transport --release --example bench -- --bulk-mb 200 --calls 2000 --out bench.json`

use anyhow::{bail, Context, Result};
use clap::Parser;
use crl_msgs::crl_msgs::msg::BulkChunk;
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response};
use futures::executor::block_on;
use futures::future::{self, Either};
use serde::Serialize;
use std::time::{Duration, Instant};
use transport::bulk::{self, AssemblerConfig};
use transport::node::with_timeout;
use transport::{names, BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs};

#[derive(Parser, Debug)]
struct Args {
    /// Bulk payload size in MB (0: skip).
    #[arg(long, default_value_t = 200)]
    bulk_mb: usize,
    /// Chunk size in bytes (default: `BulkSenderConfig::default()`'s).
    #[arg(long)]
    chunk_bytes: Option<usize>,
    /// Sender pacing in MB/s, 0: unpaced (default: `BulkSenderConfig::default()`'s).
    #[arg(long)]
    rate_mb_s: Option<u64>,
    /// Flow-control window in bytes, 0: none (default: `BulkSenderConfig::default()`'s).
    #[arg(long)]
    window_bytes: Option<usize>,
    /// Readers of the chunks that never acknowledge (as a recorder or `ros2
    /// topic echo` reads them), each a node of its own: the sender paces while
    /// it sees one.
    #[arg(long, default_value_t = 0)]
    silent_readers: usize,
    /// Longest a bulk transfer may take before the run fails, in seconds.
    #[arg(long, default_value_t = 120)]
    bulk_timeout_secs: u64,
    /// Service round trips to time (0: skip).
    #[arg(long, default_value_t = 2000)]
    calls: usize,
    /// DDS domain id.
    #[arg(long, default_value_t = 71)]
    domain: u16,
    /// Also write the results as JSON to this file.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// ROS arguments for both nodes (e.g. `--ros-args -p service_mapping:=enhanced`).
    #[arg(last = true)]
    ros_args: Vec<String>,
}

/// What the bulk benchmark measured.
#[derive(Debug, Serialize)]
struct BulkResult {
    /// `Subnet` or `Localhost` (`ROS_AUTOMATIC_DISCOVERY_RANGE`): decides the datagram size.
    discovery_range: String,
    payload_bytes: usize,
    chunk_bytes: usize,
    /// Flow-control window (`None`: pacing only).
    window_bytes: Option<usize>,
    /// Pacing cap the sender started with, bytes/s (`None`: unpaced).
    pacing_bytes_per_sec: Option<u64>,
    /// From the first chunk sent to the payload verified at the receiver.
    transfer_secs: f64,
    transfer_mb_per_sec: f64,
    /// The reference: a copy of the payload into fresh memory plus its SHA-256, in this run.
    floor_secs: f64,
    floor_mb_per_sec: f64,
    /// floor_secs / transfer_secs (transfer MB/s over floor MB/s).
    ratio: f64,
    rerequests: u64,
    duplicates: u64,
    /// Readers that did not acknowledge (`--silent-readers`).
    silent_readers: usize,
    /// Chunk writes that kept to the pacing, and that waited for the window.
    paced_chunks: u64,
    held_back_chunks: u64,
    /// Received size and SHA-256 equal the sent payload's.
    intact: bool,
}

/// What the service round-trip benchmark measured.
#[derive(Debug, Serialize)]
struct RttResult {
    service_mapping: String,
    calls: usize,
    p50_us: f64,
    p99_us: f64,
    /// Cyclone `ddsperf` in the same run, if it could run.
    ddsperf: Option<transport::ddsperf::Reference>,
}

#[derive(Debug, Serialize)]
struct Report {
    command: String,
    cpus: usize,
    bulk: Option<BulkResult>,
    rtt: Option<RttResult>,
}

fn main() -> Result<()> {
    // Logs on stderr as the nodes log, results on stdout.
    transport::runtime::init_logging();
    let args = Args::parse();
    let ros = RosArgs::parse(args.ros_args.iter().cloned()).context("ROS arguments")?;
    let mut report = Report {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        cpus: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        bulk: None,
        rtt: None,
    };
    let mut intact = true;
    if args.bulk_mb > 0 {
        let r = bulk_bench(&args, &ros)?;
        println!(
            "bulk: {} MB in {:.3} s = {:.0} MB/s (chunk {} B, pacing {}, window {}, discovery range {}, re-requests {}, \
             silent readers {}, chunks paced {} / held back {}, {})",
            r.payload_bytes / 1_000_000,
            r.transfer_secs,
            r.transfer_mb_per_sec,
            r.chunk_bytes,
            r.pacing_bytes_per_sec.map_or("none".to_string(), |b| format!("{} MB/s", b / 1_000_000)),
            r.window_bytes.map_or("none".to_string(), |b| format!("{} B", b)),
            r.discovery_range,
            r.rerequests,
            r.silent_readers,
            r.paced_chunks,
            r.held_back_chunks,
            if r.intact { "SHA-256 verified" } else { "NOT INTACT" },
        );
        println!(
            "reference: memcpy + SHA-256 of the same bytes {:.0} MB/s ({:.3} s)\nratio bulk / reference: {:.2}",
            r.floor_mb_per_sec, r.floor_secs, r.ratio
        );
        intact = r.intact;
        report.bulk = Some(r);
    }
    if args.calls > 0 {
        report.rtt = Some(rtt_bench(&args, &ros)?);
    }
    if let Some(path) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    if !intact {
        bail!("the bulk payload did not arrive intact");
    }
    Ok(())
}

/// What the receiving thread saw: when the payload was verified, its size and hash.
type Received = (Instant, usize, [u8; 32], transport::bulk_dds::BulkReceiverStats);

fn bulk_bench(args: &Args, ros: &RosArgs) -> Result<BulkResult> {
    let mut tx_node = Node::new("bench_tx", ros, Some(args.domain))?;
    let mut rx_node = Node::new("bench_rx", ros, Some(args.domain))?;
    let mut cfg = BulkSenderConfig::default();
    if let Some(c) = args.chunk_bytes {
        cfg.chunk_bytes = c;
    }
    if let Some(r) = args.rate_mb_s {
        cfg.bytes_per_sec = (r > 0).then_some(r * 1_000_000);
    }
    if let Some(w) = args.window_bytes {
        cfg.window_bytes = (w > 0).then_some(w);
    }
    let (chunk_bytes, pacing, window) = (cfg.chunk_bytes, cfg.bytes_per_sec, cfg.window_bytes);
    let sender = BulkSender::new(&mut tx_node, names::LEARNER_DISTILL_DATA, cfg)?;
    let n = args.bulk_mb * 1_000_000;
    let default_rx = BulkReceiverConfig::default();
    let max_payload_bytes = default_rx.assembler.max_payload_bytes.max(n as u64);
    let rx_cfg =
        BulkReceiverConfig { assembler: AssemblerConfig { max_payload_bytes, ..default_rx.assembler }, ..default_rx };
    let rx = BulkReceiver::new(&mut rx_node, names::LEARNER_DISTILL_DATA, rx_cfg)?;
    let stop_silent = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut silent = Vec::new();
    for i in 0..args.silent_readers {
        let mut node = Node::new(&format!("bench_silent_{i}"), ros, Some(args.domain))?;
        let sub = node.subscription::<BulkChunk>(names::LEARNER_DISTILL_DATA, transport::qos::bulk_chunks())?;
        let stop = stop_silent.clone();
        silent.push(std::thread::spawn(move || {
            let _node = node;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = block_on(with_timeout(Duration::from_millis(100), sub.recv()));
            }
        }));
    }
    let data: Vec<u8> = (0..n).map(|i| (i as u32).wrapping_mul(2_654_435_761).to_le_bytes()[1]).collect();

    let t = Instant::now();
    let copy = data.clone();
    let hash = bulk::sha256(&copy);
    let floor_secs = t.elapsed().as_secs_f64();
    drop(copy);

    // The receiver on its own thread, as in its own process.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<()>();
    let (done_tx, done_rx) = futures::channel::oneshot::channel::<Result<Received>>();
    let timeout = Duration::from_secs(args.bulk_timeout_secs);
    let receiver = std::thread::spawn(move || {
        let result = block_on(async {
            with_timeout(Duration::from_secs(20), rx.request_publisher().wait_for_subscription(&rx_node))
                .await
                .context("no request reader")?;
            let _ = ready_tx.send(());
            match with_timeout(timeout, rx.next_event()).await {
                None => bail!("no payload within {} s", timeout.as_secs()),
                Some(event) => match event? {
                    BulkEvent::Complete(p) => Ok((Instant::now(), p.data.len(), p.sha256, rx.stats())),
                    BulkEvent::Rejected(e) => bail!("transfer rejected: {e}"),
                },
            }
        });
        let _ = done_tx.send(result);
    });
    let outcome = block_on(async {
        with_timeout(Duration::from_secs(20), sender.chunk_publisher().wait_for_subscription(&tx_node))
            .await
            .context("no bulk reader")?;
        let readers = 1 + args.silent_readers;
        let t_wait = Instant::now();
        while sender.chunk_publisher().subscription_count(&tx_node) < readers {
            if t_wait.elapsed() > Duration::from_secs(20) {
                bail!("the sender did not match {readers} readers within 20 s");
            }
            async_io::Timer::after(Duration::from_millis(20)).await;
        }
        ready_rx.recv_timeout(Duration::from_secs(20)).context("receiver not ready")?;
        let t0 = Instant::now();
        let done = async { done_rx.await.context("receiver thread stopped")? };
        let work = std::pin::pin!(future::join(sender.send("bench", "", data), done));
        let serve = std::pin::pin!(sender.serve_requests());
        let (sent, received) = match future::select(work, serve).await {
            Either::Left((v, _)) => v,
            Either::Right((r, _)) => bail!("serving re-requests stopped: {r:?}"),
        };
        sent?;
        let (at, len, sha, stats) = received?;
        Ok::<_, anyhow::Error>((at.duration_since(t0).as_secs_f64(), len, sha, stats))
    });
    receiver.join().map_err(|_| anyhow::anyhow!("receiver thread panicked"))?;
    stop_silent.store(true, std::sync::atomic::Ordering::Relaxed);
    for h in silent {
        h.join().map_err(|_| anyhow::anyhow!("silent reader thread panicked"))?;
    }
    let (transfer_secs, len, sha, stats) = outcome?;
    let sent_stats = sender.stats();
    let mb = n as f64 / 1e6;
    Ok(BulkResult {
        discovery_range: format!("{:?}", tx_node.discovery_range()),
        payload_bytes: n,
        chunk_bytes,
        window_bytes: window,
        pacing_bytes_per_sec: pacing,
        transfer_secs,
        transfer_mb_per_sec: mb / transfer_secs,
        floor_secs,
        floor_mb_per_sec: mb / floor_secs,
        ratio: floor_secs / transfer_secs,
        rerequests: stats.assembler.rerequests,
        duplicates: stats.assembler.duplicates,
        silent_readers: args.silent_readers,
        paced_chunks: sent_stats.paced,
        held_back_chunks: sent_stats.held_back,
        intact: len == n && sha == hash,
    })
}

fn rtt_bench(args: &Args, ros: &RosArgs) -> Result<RttResult> {
    let mut server_node = Node::new("bench_server", ros, Some(args.domain))?;
    let mut client_node = Node::new("bench_client", ros, Some(args.domain))?;
    let server = server_node.server::<Engage_Request, Engage_Response>(names::POLICY_ENGAGE)?;
    let client = client_node.client::<Engage_Request, Engage_Response>(names::POLICY_ENGAGE)?;
    // The server runs on its own thread, as it would in its own process.
    let (stop_tx, stop_rx) = futures::channel::oneshot::channel::<()>();
    let server_thread = std::thread::spawn(move || {
        block_on(async {
            let serve = std::pin::pin!(server.serve(|r| Engage_Response {
                ok: r.engage,
                message: String::new(),
                driver: String::new()
            }));
            match future::select(serve, stop_rx).await {
                Either::Left((r, _)) => r,
                Either::Right(_) => Ok(()),
            }
        })
    });
    let mut rtts = block_on(async {
        client.wait_for_service(&client_node, Duration::from_secs(20)).await?;
        for _ in 0..100 {
            client.call(Engage_Request { driver: String::new(), engage: true }, Duration::from_secs(2)).await?;
        }
        let mut rtts = Vec::with_capacity(args.calls);
        for i in 0..args.calls {
            let t = Instant::now();
            let r = client
                .call(Engage_Request { driver: String::new(), engage: i % 2 == 0 }, Duration::from_secs(2))
                .await?;
            rtts.push(t.elapsed().as_secs_f64() * 1e6);
            if r.ok != (i % 2 == 0) {
                bail!("wrong response");
            }
        }
        Ok::<_, anyhow::Error>(rtts)
    })?;
    let _ = stop_tx.send(());
    server_thread.join().map_err(|_| anyhow::anyhow!("server thread panicked"))??;
    rtts.sort_by(f64::total_cmp);
    let pct = |p: f64| rtts[((rtts.len() - 1) as f64 * p).round() as usize];
    println!(
        "service round trip ({:?}, {} calls): p50 {:.0} us, p99 {:.0} us",
        client_node.service_mapping(),
        rtts.len(),
        pct(0.5),
        pct(0.99),
    );
    let ddsperf = match transport::ddsperf::reference(args.domain, 4) {
        Ok(r) => {
            println!(
                "ddsperf reference (this run, {} round trips): p50 {:.1} us, p99 {:.1} us; ratio p50 {:.1}x, p99 {:.1}x",
                r.roundtrips,
                r.p50_us,
                r.p99_us,
                pct(0.5) / r.p50_us,
                pct(0.99) / r.p99_us
            );
            Some(r)
        }
        Err(why) => {
            println!("ddsperf reference unavailable ({why}): no ratio");
            None
        }
    };
    Ok(RttResult {
        service_mapping: format!("{:?}", client_node.service_mapping()),
        calls: rtts.len(),
        p50_us: pct(0.5),
        p99_us: pct(0.99),
        ddsperf,
    })
}
