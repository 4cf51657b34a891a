//! Transport benchmarks, each against its reference in the same run:
//! bulk MB/s for one payload between two participants (reference: a raw
//! memcpy + SHA-256 of the same bytes, the floor any transfer pays), and a
//! service round trip p50/p99 (reference: Cyclone DDS's `ddsperf` ping/pong
//! measured in the same run, `transport::ddsperf`).
//!
//! `cargo run -p transport --release --example bench -- --bulk-mb 200 --calls 2000`

use anyhow::{bail, Context, Result};
use clap::Parser;
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response};
use futures::executor::block_on;
use futures::future::{self, Either};
use std::time::{Duration, Instant};
use transport::bulk::{self, AssemblerConfig};
use transport::node::with_timeout;
use transport::{names, BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs};

#[derive(Parser, Debug)]
struct Args {
    /// Bulk payload size in MB (0: skip).
    #[arg(long, default_value_t = 200)]
    bulk_mb: usize,
    /// Chunk size in bytes.
    #[arg(long, default_value_t = bulk::MAX_CHUNK_BYTES)]
    chunk_bytes: usize,
    /// Sender pacing in MB/s (0: unpaced).
    #[arg(long, default_value_t = 100)]
    rate_mb_s: u64,
    /// Service round trips to time (0: skip).
    #[arg(long, default_value_t = 2000)]
    calls: usize,
    /// DDS domain id.
    #[arg(long, default_value_t = 71)]
    domain: u16,
    /// ROS arguments for both nodes (e.g. `--ros-args -p service_mapping:=enhanced`).
    #[arg(last = true)]
    ros_args: Vec<String>,
}

fn main() -> Result<()> {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).init();
    let args = Args::parse();
    let ros = RosArgs::parse(args.ros_args.iter().cloned()).context("ROS arguments")?;
    if args.bulk_mb > 0 {
        bulk_bench(&args, &ros)?;
    }
    if args.calls > 0 {
        rtt_bench(&args, &ros)?;
    }
    Ok(())
}

fn bulk_bench(args: &Args, ros: &RosArgs) -> Result<()> {
    let mut tx_node = Node::new("bench_tx", ros, Some(args.domain))?;
    let mut rx_node = Node::new("bench_rx", ros, Some(args.domain))?;
    let cfg = BulkSenderConfig {
        chunk_bytes: args.chunk_bytes,
        bytes_per_sec: (args.rate_mb_s > 0).then_some(args.rate_mb_s * 1_000_000),
        ..Default::default()
    };
    let sender = BulkSender::new(&mut tx_node, names::LEARNER_DISTILL_DATA, cfg)?;
    let rx_cfg = BulkReceiverConfig {
        assembler: AssemblerConfig { max_payload_bytes: 4 << 30, ..Default::default() },
        ..Default::default()
    };
    let rx = BulkReceiver::new(&mut rx_node, names::LEARNER_DISTILL_DATA, rx_cfg)?;
    let n = args.bulk_mb * 1_000_000;
    let data: Vec<u8> = (0..n).map(|i| (i as u32).wrapping_mul(2_654_435_761).to_le_bytes()[1]).collect();

    let t = Instant::now();
    let copy = data.clone();
    let hash = bulk::sha256(&copy);
    let floor_s = t.elapsed().as_secs_f64();
    drop(copy);

    block_on(async {
        with_timeout(Duration::from_secs(20), sender.chunk_publisher().wait_for_subscription(&tx_node))
            .await
            .context("no bulk reader")?;
        with_timeout(Duration::from_secs(20), rx.request_publisher().wait_for_subscription(&rx_node))
            .await
            .context("no request reader")?;
        let t = Instant::now();
        let work = std::pin::pin!(future::join(sender.send("bench", "", data), rx.next_event()));
        let serve = std::pin::pin!(sender.serve_requests());
        let (sent, event) = match future::select(work, serve).await {
            Either::Left((v, _)) => v,
            Either::Right((r, _)) => bail!("serving re-requests stopped: {r:?}"),
        };
        let secs = t.elapsed().as_secs_f64();
        sent?;
        match event? {
            BulkEvent::Complete(p) if p.sha256 == hash => {}
            other => bail!("transfer failed: {other:?}"),
        }
        let stats = rx.stats();
        println!(
            "bulk: {} MB in {secs:.2} s = {:.0} MB/s (chunk {} B, pacing {} MB/s, re-requests {}); memcpy+SHA-256 floor {:.0} MB/s; ratio {:.2}",
            args.bulk_mb,
            args.bulk_mb as f64 / secs,
            args.chunk_bytes,
            args.rate_mb_s,
            stats.assembler.rerequests,
            args.bulk_mb as f64 / floor_s,
            floor_s / secs,
        );
        Ok(())
    })
}

fn rtt_bench(args: &Args, ros: &RosArgs) -> Result<()> {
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
    match transport::ddsperf::reference(args.domain, 4) {
        Ok(r) => println!(
            "ddsperf reference (this run, {} round trips): p50 {:.1} us, p99 {:.1} us; ratio p50 {:.1}x, p99 {:.1}x",
            r.roundtrips,
            r.p50_us,
            r.p99_us,
            pct(0.5) / r.p50_us,
            pct(0.99) / r.p99_us
        ),
        Err(why) => println!("ddsperf reference unavailable ({why}): no ratio"),
    }
    Ok(())
}
