//! DDS tests between participants in this process (each test on its own
//! domain id so parallel tests do not see each other):
//! - bulk: a 200 MB payload arrives intact, corrupted and truncated transfers
//!   are rejected while the previous payload stays current, a late joiner gets
//!   the latest transfer by asking for it, a receiver that missed the start of
//!   a transfer asks for what it missed and completes, a receiver that stops
//!   reading holds the sender back (flow control) until it times out, a
//!   chunk that comes only after a long stall still completes its transfer;
//! - services: a round trip under both service mappings;
//! - topics: remapped names meet, QoS profiles match.

#![allow(clippy::unwrap_used)] // tests may unwrap

use crl_msgs::crl_msgs::{msg, srv};
use futures::executor::block_on;
use futures::future::{self, Either};
use std::future::Future;
use std::time::{Duration, Instant};
use transport::bulk::{self, AssemblerConfig, Splitter};
use transport::node::with_timeout;
use transport::{
    names, qos, BulkError, BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs,
};

const WAIT: Duration = Duration::from_secs(20);

fn init_logs() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
}

/// Deterministic pseudo-random bytes (xorshift64), fast enough for 200 MB.
fn payload(len: usize, seed: u64) -> Vec<u8> {
    let mut x = seed | 1;
    let mut out = Vec::with_capacity(len + 8);
    while out.len() < len {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.truncate(len);
    out
}

/// Runs `fut` while `sender` answers re-requests.
async fn with_server<F: Future>(sender: &BulkSender, fut: F) -> F::Output {
    let fut = std::pin::pin!(fut);
    let serve = std::pin::pin!(sender.serve_requests());
    match future::select(fut, serve).await {
        Either::Left((v, _)) => v,
        Either::Right((r, _)) => panic!("serving requests stopped: {r:?}"),
    }
}

/// Until the sender's chunks and the receiver's requests each have a reader.
async fn matched(sender: &BulkSender, tx_node: &Node, rx: &BulkReceiver, rx_node: &Node) {
    with_timeout(WAIT, sender.chunk_publisher().wait_for_subscription(tx_node)).await.expect("chunk reader matched");
    with_timeout(WAIT, rx.request_publisher().wait_for_subscription(rx_node)).await.expect("request reader matched");
}

/// Until a receiver that joins on its own sees the chunk writer and its requests a reader.
async fn joined(rx: &BulkReceiver, rx_node: &Node) {
    with_timeout(WAIT, rx.request_publisher().wait_for_subscription(rx_node)).await.expect("request reader matched");
    with_timeout(WAIT, rx.chunk_subscription().wait_for_publisher(rx_node)).await.expect("chunk writer matched");
}

async fn next_event(rx: &BulkReceiver) -> BulkEvent {
    with_timeout(Duration::from_secs(60), rx.next_event()).await.expect("bulk event within 60 s").expect("bulk receive")
}

/// Sends `data` while serving requests; what went out, after `rx` verified the same bytes.
async fn transfer(sender: &BulkSender, rx: &BulkReceiver, data: &[u8]) -> transport::bulk_dds::TransferInfo {
    let (info, event) =
        with_server(sender, future::join(sender.send("distill/buffer", "", data.to_vec()), next_event(rx))).await;
    let BulkEvent::Complete(got) = event else { panic!("transfer rejected: {event:?}") };
    assert!(got.data == data, "the payload arrived changed");
    info.unwrap()
}

fn rx_config() -> BulkReceiverConfig {
    BulkReceiverConfig {
        assembler: AssemblerConfig {
            max_payload_bytes: 256 << 20,
            missing_timeout: Duration::from_millis(500),
            // Gives up after 15.5 s without a chunk (0.5 + 1 + 2 x 7): the
            // cut-off transfer below takes that long.
            max_missing_timeout: Duration::from_secs(2),
            max_rerequests: 8,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn bulk_200mb_arrives_intact_and_bad_transfers_keep_the_previous_payload() {
    init_logs();
    block_on(async {
        let args = RosArgs::default();
        let mut tx_node = Node::new("bulk_tx", &args, Some(61)).unwrap();
        let mut rx_node = Node::new("bulk_rx", &args, Some(61)).unwrap();
        let topic = names::DISTILLER_OFFLINE_ACTOR;
        let sender = BulkSender::new(&mut tx_node, topic, BulkSenderConfig::default()).unwrap();
        let raw = tx_node.publisher::<msg::BulkChunk>(topic, qos::bulk_chunks()).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, rx_config()).unwrap();
        matched(&sender, &tx_node, &rx, &rx_node).await;

        // 1. 200 MB, verified.
        let data = payload(200_000_000, 7);
        let want = bulk::sha256(&data);
        let t0 = Instant::now();
        let (info, event) = with_server(
            &sender,
            future::join(sender.send("weights/safetensors", "{\"task\":\"push\"}", data.clone()), next_event(&rx)),
        )
        .await;
        let secs = t0.elapsed().as_secs_f64();
        let info = info.unwrap();
        let BulkEvent::Complete(got) = event else { panic!("200 MB transfer rejected: {event:?}") };
        assert_eq!(info.sha256, want);
        assert_eq!(got.sha256, want);
        assert_eq!(bulk::sha256(&got.data), want, "the receiver's bytes hash to the sender's SHA-256");
        assert!(got.data == data, "payload differs");
        assert_eq!((got.kind.as_str(), got.metadata.as_str()), ("weights/safetensors", "{\"task\":\"push\"}"));
        eprintln!("200 MB in {secs:.2} s = {:.0} MB/s; stats {:?}", 200.0 / secs, rx.stats());
        drop(data);

        // 2. Corrupted: one flipped bit -> hash mismatch; the 200 MB payload stays current.
        let bad = Splitter::default().split("corrupt-1", "weights/safetensors", "", payload(3_500_000, 9)).unwrap();
        for mut c in bad.chunks() {
            if c.index == 1 {
                c.data[12_345] ^= 0x10;
            }
            raw.publish(c).unwrap();
        }
        match next_event(&rx).await {
            BulkEvent::Rejected(BulkError::HashMismatch { transfer_id, .. }) => assert_eq!(transfer_id, "corrupt-1"),
            other => panic!("expected a hash mismatch, got {other:?}"),
        }
        assert_eq!(rx.latest().unwrap().sha256, want, "previous payload kept after corruption");

        // 3. Truncated: the last chunk carries fewer bytes than announced.
        let short = Splitter::default().split("short-1", "weights/safetensors", "", payload(2_500_000, 11)).unwrap();
        for mut c in short.chunks() {
            if c.index == 2 {
                c.data.truncate(100);
            }
            raw.publish(c).unwrap();
        }
        match next_event(&rx).await {
            BulkEvent::Rejected(BulkError::Truncated { transfer_id, received_bytes, total_bytes }) => {
                assert_eq!((transfer_id.as_str(), received_bytes, total_bytes), ("short-1", 2_000_100, 2_500_000));
            }
            other => panic!("expected a truncated transfer, got {other:?}"),
        }
        assert_eq!(rx.latest().unwrap().sha256, want, "previous payload kept after truncation");

        // 4. Cut off: the last chunk never comes; re-requests go unanswered (the
        //    real sender does not know this transfer) -> incomplete.
        let cut = Splitter::default().split("cut-1", "weights/safetensors", "", payload(2_500_000, 13)).unwrap();
        for c in cut.chunks().filter(|c| c.index != 2) {
            raw.publish(c).unwrap();
        }
        match with_server(&sender, next_event(&rx)).await {
            BulkEvent::Rejected(BulkError::Incomplete { transfer_id, missing, count, rerequests }) => {
                assert_eq!((transfer_id.as_str(), missing, count, rerequests), ("cut-1", 1, 3, 8));
            }
            other => panic!("expected an incomplete transfer, got {other:?}"),
        }
        assert_eq!(rx.latest().unwrap().sha256, want, "previous payload kept after a cut-off transfer");
        assert_eq!(rx.stats().assembler.rejected, 3);

        // 5. A good transfer replaces the payload; a late joiner asks for it.
        let small = payload(4_200_000, 17);
        let (info, event) =
            with_server(&sender, future::join(sender.send("distill/buffer", "", small.clone()), next_event(&rx))).await;
        let BulkEvent::Complete(got) = event else { panic!("small transfer rejected: {event:?}") };
        assert_eq!(got.data, small);
        assert_eq!(rx.latest().unwrap().transfer_id, info.unwrap().transfer_id);

        let mut late_node = Node::new("late_rx", &args, Some(61)).unwrap();
        let late = BulkReceiver::new(&mut late_node, topic, rx_config()).unwrap();
        joined(&late, &late_node).await;
        late.request_latest().await.unwrap();
        let BulkEvent::Complete(got) = with_server(&sender, next_event(&late)).await else {
            panic!("late joiner got nothing")
        };
        assert_eq!(got.data, small);
    });
}

/// Chunks a receiver never saw (it matched mid-transfer, as after a burst of
/// loss): the first chunk it gets shows the gap, it asks for the missing ones
/// while the rest is still going out, and the payload completes intact.
#[test]
fn a_receiver_that_missed_the_start_asks_for_the_gap_and_completes() {
    init_logs();
    let args = RosArgs::default();
    let topic = names::LEARNER_DISTILL_DATA;
    let mut tx_node = Node::new("gap_tx", &args, Some(65)).unwrap();
    // 40 chunks at 20 MB/s: 2 s on the wire, so the receiver below joins mid-way.
    let cfg = BulkSenderConfig { bytes_per_sec: Some(20_000_000), ..Default::default() };
    let sender = BulkSender::new(&mut tx_node, topic, cfg).unwrap();
    let data = payload(40_000_000, 29);
    let want = bulk::sha256(&data);
    let (stop_tx, stop_rx) = futures::channel::oneshot::channel::<()>();
    std::thread::scope(|s| {
        let sending = s.spawn(|| {
            block_on(with_server(&sender, async {
                let info = sender.send("distill/buffer", "", data).await.unwrap();
                let _ = stop_rx.await;
                info
            }))
        });
        std::thread::sleep(Duration::from_millis(300));
        let mut rx_node = Node::new("gap_rx", &args, Some(65)).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, rx_config()).unwrap();
        let BulkEvent::Complete(got) = block_on(next_event(&rx)) else { panic!("transfer rejected") };
        let _ = stop_tx.send(());
        let info = sending.join().unwrap();
        assert_eq!((got.sha256, info.sha256, bulk::sha256(&got.data)), (want, want, want));
        let stats = rx.stats().assembler;
        assert!(stats.rerequests >= 1, "the chunks sent before it matched were asked for: {stats:?}");
        eprintln!("joined mid-transfer: {stats:?}");
    });
}

/// A chunk that takes 8 s to come (a writer still repairing it on a loaded
/// machine: what CI saw) does not fail the transfer with the default
/// receiver: its quiet-period re-requests back off (0.5, 1, 2, 4 s) and it
/// gives up only after ~35 s without a chunk. The old fixed 500 ms period
/// gave up after 5 s.
#[test]
fn a_chunk_that_comes_after_a_long_stall_still_completes_the_transfer() {
    init_logs();
    block_on(async {
        let args = RosArgs::default();
        let topic = names::LEARNER_DISTILL_DATA;
        let mut tx_node = Node::new("stall_tx", &args, Some(69)).unwrap();
        let mut rx_node = Node::new("stall_rx", &args, Some(69)).unwrap();
        let raw = tx_node.publisher::<msg::BulkChunk>(topic, qos::bulk_chunks()).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, BulkReceiverConfig::default()).unwrap();
        with_timeout(WAIT, raw.wait_for_subscription(&tx_node)).await.expect("chunk reader matched");
        with_timeout(WAIT, rx.chunk_subscription().wait_for_publisher(&rx_node)).await.expect("chunk writer matched");
        let data = payload(2_500_000, 31);
        let t = Splitter::default().split("stalled-1", "distill/buffer", "", data.clone()).unwrap();
        for c in t.chunks().filter(|c| c.index != 1) {
            raw.publish(c).unwrap();
        }
        let stall = Duration::from_secs(8);
        let t0 = Instant::now();
        let late = async {
            async_io::Timer::after(stall).await;
            raw.publish(t.chunk(1).unwrap()).unwrap();
        };
        let ((), event) = future::join(late, next_event(&rx)).await;
        let BulkEvent::Complete(got) = event else { panic!("a chunk {stall:?} late failed the transfer: {event:?}") };
        assert!(t0.elapsed() >= stall);
        assert!(got.data == data, "the payload arrived changed");
        let stats = rx.stats().assembler;
        // The gap at once, then after 0.5, 1.5, 3.5 and 7.5 s of quiet (not 16 times).
        assert!((3..=6).contains(&stats.rerequests), "re-requests backed off: {stats:?}");
        eprintln!("completed after a {stall:?} stall: {stats:?}");
    });
}

/// Flow control: a receiver that stops reading holds the sender back once
/// the sender is a window ahead of what it holds, until it stops counting
/// (no acknowledgement for `ack_timeout`); once it reads again the transfer
/// completes intact, and a reading receiver is never waited out.
#[test]
fn a_receiver_that_stops_reading_holds_the_sender_back_until_it_times_out() {
    init_logs();
    block_on(async {
        let args = RosArgs::default();
        let mut tx_node = Node::new("window_tx", &args, Some(67)).unwrap();
        let mut rx_node = Node::new("window_rx", &args, Some(67)).unwrap();
        let topic = names::LEARNER_ONLINE_ACTOR;
        // Long enough that a reading receiver is not waited out while RustDDS
        // repairs a lost fragment (NACK_FRAG rounds of 256 fragments; seen
        // taking over 1 s with other bulk tests and experiments on 2 cores).
        let ack_timeout = Duration::from_secs(3);
        let cfg =
            BulkSenderConfig { bytes_per_sec: None, window_bytes: Some(2_000_000), ack_timeout, ..Default::default() };
        let sender = BulkSender::new(&mut tx_node, topic, cfg).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, rx_config()).unwrap();
        matched(&sender, &tx_node, &rx, &rx_node).await;

        // Both sides running: the receiver acknowledges as it goes.
        transfer(&sender, &rx, &payload(8_000_000, 3)).await;
        assert_eq!(sender.stats().timed_out, 0, "{:?}", sender.stats());

        // The receiver does not read: the sender waits with chunk 2, then goes on without it.
        let second = payload(8_000_000, 5);
        let t0 = Instant::now();
        let info = with_server(&sender, sender.send("distill/buffer", "", second.clone())).await.unwrap();
        let waited = t0.elapsed();
        let stats = sender.stats();
        assert_eq!(stats.timed_out, 1, "{stats:?}");
        assert!(stats.held_back >= 1, "{stats:?}");
        assert!(waited >= ack_timeout / 2, "the send waited for the receiver: {waited:?}");
        // It reads again: everything was kept for it.
        let BulkEvent::Complete(got) = with_server(&sender, next_event(&rx)).await else { panic!("second rejected") };
        assert_eq!((got.transfer_id.as_str(), got.data == second), (info.transfer_id.as_str(), true));

        // Reading again, it counts again and is not waited out.
        transfer(&sender, &rx, &payload(8_000_000, 9)).await;
        assert_eq!(sender.stats().timed_out, 1, "{:?}", sender.stats());
    });
}

/// Pacing follows the readers: with only an acknowledging receiver the
/// window alone controls the flow (no chunk paced after its first
/// acknowledgement); once a reader that never acknowledges is matched (a
/// recorder, `ros2 topic echo`), every chunk keeps to the pacing, and that
/// reader gets the whole transfer too.
#[test]
fn chunks_are_paced_only_while_a_reader_does_not_acknowledge() {
    init_logs();
    block_on(async {
        let args = RosArgs::default();
        let mut tx_node = Node::new("pace_tx", &args, Some(53)).unwrap();
        let mut rx_node = Node::new("pace_rx", &args, Some(53)).unwrap();
        let topic = names::LEARNER_DISTILL_DATA;
        let cfg = BulkSenderConfig {
            bytes_per_sec: Some(50_000_000),
            min_bytes_per_sec: 50_000_000,
            window_bytes: Some(2_000_000),
            // Generous: a loaded machine must not turn the receiver silent.
            ack_timeout: Duration::from_secs(5),
            ..Default::default()
        };
        let sender = BulkSender::new(&mut tx_node, topic, cfg).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, rx_config()).unwrap();
        matched(&sender, &tx_node, &rx, &rx_node).await;

        let count = u64::from(transfer(&sender, &rx, &payload(16_000_000, 41)).await.count);
        let paced = sender.stats().paced;
        // Only the chunks before the receiver's first acknowledgement (at most a window) keep to the pacing.
        assert!(paced <= 3, "{paced} of {count} chunks paced with every reader acknowledging");

        // A reader that only reads, as a recorder does.
        let mut silent_node = Node::new("pace_silent", &args, Some(53)).unwrap();
        let silent = silent_node.subscription::<msg::BulkChunk>(topic, qos::bulk_chunks()).unwrap();
        with_timeout(WAIT, silent.wait_for_publisher(&silent_node)).await.expect("silent reader matched");
        let t_wait = Instant::now();
        while sender.chunk_publisher().subscription_count(&tx_node) < 2 {
            assert!(t_wait.elapsed() < WAIT, "the sender did not see the second reader");
            async_io::Timer::after(Duration::from_millis(20)).await;
        }
        // The sender counts readers at most every 100 ms.
        async_io::Timer::after(Duration::from_millis(200)).await;

        let second = payload(16_000_000, 43);
        let silent_got = async {
            let mut chunks = std::collections::BTreeSet::new();
            while (chunks.len() as u64) < count {
                let (c, _) = with_timeout(Duration::from_secs(60), silent.recv())
                    .await
                    .expect("silent reader: a chunk within 60 s")
                    .unwrap();
                if c.transfer_id.ends_with("-1") {
                    chunks.insert(c.index);
                }
            }
            chunks.len() as u64
        };
        let ((info, event), silent_chunks) = with_server(
            &sender,
            future::join(future::join(sender.send("distill/buffer", "", second.clone()), next_event(&rx)), silent_got),
        )
        .await;
        let BulkEvent::Complete(got) = event else { panic!("second transfer rejected: {event:?}") };
        assert_eq!(got.data, second);
        assert!(info.unwrap().transfer_id.ends_with("-1"));
        assert_eq!(silent_chunks, count, "the silent reader got every chunk");
        let paced_second = sender.stats().paced - paced;
        assert!(paced_second >= count, "{paced_second} of {count} chunks paced with a silent reader matched");
    });
}

/// The serve loop a node runs on its own thread: a late joiner's re-send of a
/// whole transfer, longer than the loop's shutdown check, goes out to its end,
/// and the loop stops soon after the shutdown.
#[test]
fn serve_requests_until_finishes_long_re_sends_and_stops_on_shutdown() {
    init_logs();
    let args = RosArgs::default();
    let topic = names::DISTILLER_OFFLINE_ACTOR;
    let mut tx_node = Node::new("serve_tx", &args, Some(68)).unwrap();
    // 12 chunks at 10 MB/s: every (re-)send takes ~1.2 s.
    let cfg = BulkSenderConfig { bytes_per_sec: Some(10_000_000), min_bytes_per_sec: 10_000_000, ..Default::default() };
    let sender = BulkSender::new(&mut tx_node, topic, cfg).unwrap();
    let data = payload(12_000_000, 31);
    let shutdown = transport::runtime::Shutdown::new();
    std::thread::scope(|s| {
        let serving = s.spawn(|| block_on(sender.serve_requests_until(&shutdown)));
        let info = block_on(sender.send("weights/safetensors", "", data.clone())).unwrap();
        let mut rx_node = Node::new("serve_rx", &args, Some(68)).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, topic, rx_config()).unwrap();
        block_on(joined(&rx, &rx_node));
        let t0 = Instant::now();
        block_on(rx.request_latest()).unwrap();
        let BulkEvent::Complete(got) = block_on(next_event(&rx)) else { panic!("late joiner got nothing") };
        assert_eq!((got.transfer_id.as_str(), got.data == data), (info.transfer_id.as_str(), true));
        assert_eq!(rx.stats().assembler.rerequests, 0, "one re-send, not cut off and asked for again");
        eprintln!("re-send of 12 MB took {:?}", t0.elapsed());
        let t1 = Instant::now();
        shutdown.trigger();
        serving.join().unwrap();
        assert!(t1.elapsed() < Duration::from_secs(2), "stopped {:?} after the shutdown", t1.elapsed());
    });
}

#[test]
fn service_round_trip_under_both_mappings() {
    init_logs();
    for (domain, mapping) in [(62, "cyclone"), (63, "enhanced")] {
        block_on(async {
            let args = RosArgs::parse(["--ros-args", "-p", &format!("service_mapping:={mapping}")]).unwrap();
            let mut server_node = Node::new("switch_server", &args, Some(domain)).unwrap();
            let mut client_node = Node::new("switch_client", &args, Some(domain)).unwrap();
            let server = server_node
                .server::<srv::SwitchTask_Request, srv::SwitchTask_Response>(names::SIM_SWITCH_TASK)
                .unwrap();
            let client = client_node
                .client::<srv::SwitchTask_Request, srv::SwitchTask_Response>(names::SIM_SWITCH_TASK)
                .unwrap();
            let serve = server.serve(|req| srv::SwitchTask_Response {
                ok: req.task == "push",
                message: format!("{} goal={:?} reset={}", req.task, req.goal, req.reset_networks),
                known_tasks: vec!["push".into(), "reach".into()],
            });
            let calls = async {
                client.wait_for_service(&client_node, WAIT).await.unwrap();
                let mut out = Vec::new();
                for task in ["push", "door-open"] {
                    let req = srv::SwitchTask_Request { task: task.into(), goal: vec![0.1, 0.2], reset_networks: true };
                    out.push(client.call(req, Duration::from_secs(5)).await.unwrap());
                }
                out
            };
            let calls = std::pin::pin!(calls);
            let serve = std::pin::pin!(serve);
            let Either::Left((responses, _)) = future::select(calls, serve).await else { panic!("server stopped") };
            assert!(responses[0].ok && !responses[1].ok, "{mapping}: {responses:?}");
            assert_eq!(responses[1].message, "door-open goal=[0.1, 0.2] reset=true");
            assert_eq!(responses[0].known_tasks, ["push", "reach"]);
            assert_eq!(server.malformed(), 0);
        });
    }
}

#[test]
fn remapped_topics_meet_and_profiles_match() {
    init_logs();
    block_on(async {
        // The driver publishes on /arm/obs via a remap; the policy subscribes to the default name in namespace /exp.
        let driver_args =
            RosArgs::parse(["--ros-args", "-r", "sim/observation:=/exp/sim/observation", "-r", "__ns:=/robot"])
                .unwrap();
        let policy_args = RosArgs::parse(["--ros-args", "-r", "__ns:=/exp", "-r", "__node:=policy2"]).unwrap();
        let mut driver = Node::new("sim_node", &driver_args, Some(64)).unwrap();
        let mut policy = Node::new("policy_node", &policy_args, Some(64)).unwrap();
        assert_eq!(policy.fully_qualified_name(), "/exp/policy2");
        let publisher = driver.publisher::<msg::Observation>(names::SIM_OBSERVATION, qos::control()).unwrap();
        let sub = policy.subscription::<msg::Observation>(names::SIM_OBSERVATION, qos::control()).unwrap();
        assert_eq!(publisher.topic(), "rt/exp/sim/observation");
        let latched_pub = driver.publisher::<msg::PolicyInfo>(names::DISTILLER_POLICY_INFO, qos::latched()).unwrap();
        latched_pub.publish(msg::PolicyInfo { version: 7, tasks: vec!["push".into()], ..Default::default() }).unwrap();

        with_timeout(WAIT, publisher.wait_for_subscription(&driver)).await.expect("matched");
        let obs = msg::Observation {
            task: "push".into(),
            episode: 3,
            step: 4,
            observation: vec![0.5; 39],
            reward: 1.25,
            ..Default::default()
        };
        publisher.publish(obs.clone()).unwrap();
        let (got, _) = with_timeout(WAIT, sub.recv()).await.expect("observation").unwrap();
        assert_eq!(got, obs);

        // Transient-local: a subscription created after the publish still gets the latest sample.
        let late = driver.subscription::<msg::PolicyInfo>(names::DISTILLER_POLICY_INFO, qos::latched()).unwrap();
        let (info, _) = with_timeout(WAIT, late.recv()).await.expect("latched policy info").unwrap();
        assert_eq!(info.version, 7);
    });
}
