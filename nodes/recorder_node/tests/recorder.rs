//! recorder_node over real DDS (loopback), one DDS domain per test (91-96, 196-199;
//! transport uses 61-64 and 71, the interop tests 81-85, the DDS bench 97):
//!
//! - `in_process`: the node on a thread, fed by a publisher node; the file
//!   read back with the record crate (counts, payloads, order), as a plain
//!   MCAP file with bulk chunks recorded, and as a rosbag2 directory with
//!   bulk transfers summarised.
//! - `crash`: the real binary, SIGKILLed mid-run; the file is read up to the
//!   last complete chunk, then `record::repair` restores the summary.
//! - `replay`: a recording played through `transport::replay::DdsSink` (the
//!   other direction of the recorder, which `crl bag play` uses) arrives at a
//!   subscriber byte for byte and in order.

use anyhow::{bail, ensure, Context, Result};
use crl_msgs::crl_msgs::msg::{BulkChunk, Observation};
use crl_msgs::sensor_msgs::msg::JointState;
use crl_msgs::RosMessage;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use transport::qos::QosClass;
use transport::runtime::Shutdown;
use transport::{names, Node, Publisher, RosArgs, Subscription};

const OBS: &str = "/crl/sim/observation";
const JOINTS: &str = "/joint_states";
const ACTOR: &str = "/crl/learner/online_actor";

fn observation(i: u32) -> Observation {
    Observation {
        task: "push".into(),
        episode: i / 50,
        step: i % 50,
        observation: (0..39).map(|k| f64::from(i) + f64::from(k) * 0.25).collect(),
        reward: f64::from(i) * 0.5,
        success: matches!(i % 7, 0),
        ..Default::default()
    }
}

fn joints(i: u32) -> JointState {
    JointState {
        name: vec!["right_j0".into(), "right_j1".into()],
        position: vec![f64::from(i), -f64::from(i)],
        ..Default::default()
    }
}

fn chunk(transfer: u32, index: u32, count: u32) -> BulkChunk {
    BulkChunk {
        transfer_id: format!("transfer-{transfer}"),
        kind: "weights/safetensors".into(),
        metadata: format!("{{\"task\":{transfer}}}"),
        index,
        count,
        total_bytes: u64::from(count) * 10_000,
        sha256: [transfer as u8; 32],
        data: (0..10_000u32).map(|b| (b * 7 + index * 13 + transfer) as u8).collect(),
    }
}

fn cdr<T: RosMessage>(v: &T) -> Vec<u8> {
    crl_msgs::to_cdr(v).expect("encodes")
}

fn ros_args(params: &[String]) -> Result<RosArgs> {
    let mut a = vec!["--ros-args".to_string()];
    for p in params {
        a.push("-p".into());
        a.push(p.clone());
    }
    Ok(RosArgs::parse(a)?)
}

fn wait_matched<T: RosMessage>(p: &Publisher<T>, node: &Node) -> Result<()> {
    let started = Instant::now();
    while p.subscription_count(node) == 0 {
        ensure!(started.elapsed() < Duration::from_secs(20), "nobody subscribed to {}", p.topic());
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

type Counts = Arc<Mutex<BTreeMap<String, u64>>>;

fn count(c: &Counts, topic: &str) -> u64 {
    c.lock().unwrap().get(topic).copied().unwrap_or(0)
}

/// Waits until the recorder has taken at least `want` samples of each
/// `(topic, want)` and then nothing more for half a second (late warm-ups,
/// best-effort stragglers).
fn wait_for(c: &Counts, want: &[(&str, u64)]) -> Result<()> {
    let started = Instant::now();
    while want.iter().any(|(t, n)| count(c, t) < *n) {
        let got: Vec<_> = want.iter().map(|(t, n)| format!("{t}: {} of {n}", count(c, t))).collect();
        ensure!(started.elapsed() < Duration::from_secs(30), "recorder received {}", got.join(", "));
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut last = c.lock().unwrap().clone();
    loop {
        std::thread::sleep(Duration::from_millis(500));
        let now = c.lock().unwrap().clone();
        if now == last {
            return Ok(());
        }
        last = now;
    }
}

/// Publishes warm-up samples on every topic of the mix until the recorder
/// has taken one of each: a reliable, volatile reader only receives what is
/// written after it has matched the writer, and that side of discovery can
/// lag the writer's side by seconds on a loaded machine.
fn warm_up(
    c: &Counts,
    obs: &Publisher<Observation>,
    js: &Publisher<JointState>,
    bulk: &Publisher<BulkChunk>,
) -> Result<()> {
    let started = Instant::now();
    while [OBS, JOINTS, ACTOR].iter().any(|t| count(c, t) == 0) {
        ensure!(started.elapsed() < Duration::from_secs(30), "recorder never matched: {:?}", c.lock().unwrap());
        if count(c, OBS) == 0 {
            obs.publish(Observation { task: WARM_UP.into(), ..Default::default() })?;
        }
        if count(c, JOINTS) == 0 {
            js.publish(JointState { name: vec![WARM_UP.into()], ..Default::default() })?;
        }
        if count(c, ACTOR) == 0 {
            bulk.publish(BulkChunk { transfer_id: WARM_UP.into(), count: 1, ..Default::default() })?;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

const WARM_UP: &str = "warm-up";

/// Drops the warm-up samples of a recorded topic.
fn without_warm_up(topic: &str, msgs: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
    let warm = |b: &Vec<u8>| match topic {
        OBS => crl_msgs::from_cdr::<Observation>(b).map(|m| m.task == WARM_UP).unwrap_or(false),
        JOINTS => crl_msgs::from_cdr::<JointState>(b).map(|m| m.name == [WARM_UP]).unwrap_or(false),
        ACTOR => crl_msgs::from_cdr::<BulkChunk>(b).map(|m| m.transfer_id == WARM_UP).unwrap_or(false),
        _ => false,
    };
    msgs.into_iter().filter(|b| !warm(b)).collect()
}

/// A best-effort topic's recording: in order, nothing invented, nothing
/// duplicated, at least one sample (`got` is a subsequence of `sent`).
fn assert_subsequence(got: &[Vec<u8>], sent: &[Vec<u8>], what: &str) {
    assert!(!got.is_empty(), "{what}: nothing recorded");
    let mut it = sent.iter();
    for (i, g) in got.iter().enumerate() {
        assert!(it.any(|s| s == g), "{what}: recorded sample {i} was not sent, or is out of order");
    }
}

/// (topic, type, payload) of every message of `path`, in file order.
fn messages(path: &Path) -> Result<Vec<(String, String, Vec<u8>)>> {
    let mut out = Vec::new();
    record::for_each_message(path, |m| {
        out.push((m.topic.to_string(), m.type_name.to_string(), m.data.to_vec()));
        Ok(())
    })?;
    Ok(out)
}

/// The payloads recorded on `topic`, in file order, warm-up samples dropped.
fn of_topic(msgs: &[(String, String, Vec<u8>)], topic: &str) -> Vec<Vec<u8>> {
    without_warm_up(topic, msgs.iter().filter(|(t, _, _)| t == topic).map(|(_, _, d)| d.clone()).collect())
}

/// What the publisher sent in [`publish_mix`].
struct Sent {
    obs: Vec<Vec<u8>>,
    joints: Vec<Vec<u8>>,
    chunks: Vec<BulkChunk>,
}

/// Publishes 300 observations, 30 joint states (paced: best effort) and 3
/// bulk transfers of 3 chunks each, once the recorder has matched them all,
/// and returns once the recorder has them.
fn publish_mix(domain: u16, counts: &Counts) -> Result<Sent> {
    let mut node = Node::new("test_publisher", &RosArgs::default(), Some(domain))?;
    let obs = node.publisher::<Observation>(names::SIM_OBSERVATION, QosClass::Control.deep(1000))?;
    let js = node.publisher::<JointState>(names::JOINT_STATES, QosClass::Sensor.offered())?;
    let bulk = node.publisher::<BulkChunk>(names::LEARNER_ONLINE_ACTOR, QosClass::Bulk.offered())?;
    wait_matched(&obs, &node)?;
    wait_matched(&js, &node)?;
    wait_matched(&bulk, &node)?;
    warm_up(counts, &obs, &js, &bulk)?;
    let mut sent = Sent { obs: Vec::new(), joints: Vec::new(), chunks: Vec::new() };
    for i in 0..300u32 {
        let o = observation(i);
        sent.obs.push(cdr(&o));
        obs.publish(o)?;
        if i % 10 == 0 {
            let j = joints(i);
            sent.joints.push(cdr(&j));
            js.publish(j)?;
            std::thread::sleep(Duration::from_millis(2));
        }
        if i % 100 == 50 {
            for k in 0..3 {
                let c = chunk(i / 100, k, 3);
                bulk.publish(c.clone())?;
                sent.chunks.push(c);
            }
        }
    }
    // Reliable topics: everything (plus the warm-up); best effort: at least
    // the warm-up. The writers stay alive meanwhile: a dropped writer cannot
    // repair what the loaded loopback lost.
    wait_for(counts, &[(OBS, 1 + sent.obs.len() as u64), (ACTOR, 1 + sent.chunks.len() as u64), (JOINTS, 1)])?;
    Ok(sent)
}

/// Runs the recorder in-process with `params`, feeds it [`publish_mix`], stops it.
fn record_mix(domain: u16, params: &[String]) -> Result<(recorder_node::RecorderStats, Sent)> {
    record_with(domain, params, |counts| publish_mix(domain, counts))
}

/// Runs the recorder in-process with `params` while `feed` publishes (it
/// sees what the recorder has taken per topic), then stops it.
fn record_with<T>(
    domain: u16,
    params: &[String],
    feed: impl FnOnce(&Counts) -> Result<T>,
) -> Result<(recorder_node::RecorderStats, T)> {
    let args = ros_args(params)?;
    let shutdown = Shutdown::new();
    let counts = Counts::default();
    let options = recorder_node::Options {
        domain_id: Some(domain),
        received_by_topic: Some(counts.clone()),
        ..Default::default()
    };
    std::thread::scope(|s| {
        let sd = shutdown.clone();
        let recorder = s.spawn(move || recorder_node::run_with(&args, &sd, &options));
        let fed = feed(&counts);
        shutdown.trigger();
        let stats = recorder.join().map_err(|_| anyhow::anyhow!("recorder panicked"))??;
        Ok((stats, fed?))
    })
}

mod in_process {
    use super::*;

    #[test]
    fn records_observations_joint_states_and_bulk_chunks_with_their_payloads() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("run.mcap");
        let (stats, sent) = record_mix(91, &[format!("output:={}", path.display()), "chunk_bytes:=8192".into()])?;
        assert_eq!(stats.mcap_path, path);
        assert_eq!(stats.malformed + stats.receive_errors, 0, "{stats:?}");
        // Every graph topic is subscribed by default, including results and bulk requests.
        for t in [OBS, JOINTS, ACTOR, "/crl/coordinator/results", "/crl/learner/online_actor/request"] {
            assert!(stats.subscribed.iter().any(|s| s == t), "{t} not in {:?}", stats.subscribed);
        }
        assert!(stats.recording.chunks > 3, "small chunks: {stats:?}");

        let info = record::info(&path)?;
        assert_eq!(info.source, record::InfoSource::Summary);
        assert_eq!(info.profile, "ros2");
        let counts: BTreeMap<&str, u64> =
            info.topics.iter().map(|t| (t.topic.as_str(), t.message_count)).filter(|(_, n)| *n > 0).collect();
        // Declared topics carry the graph's QoS, as rosbag2 writes it.
        let js = info.topics.iter().find(|t| t.topic == JOINTS).context("joint_states")?;
        assert!(js.offered_qos_profiles.contains("reliability: 2"), "{}", js.offered_qos_profiles);

        let msgs = messages(&path)?;
        // The summary counts what the file holds (warm-up samples included).
        let in_file = |topic: &str| msgs.iter().filter(|(t, _, _)| t == topic).count() as u64;
        let want: BTreeMap<&str, u64> = [OBS, JOINTS, ACTOR].into_iter().map(|t| (t, in_file(t))).collect();
        assert_eq!(counts, want);
        assert_eq!(of_topic(&msgs, OBS), sent.obs, "observations: payloads and order");
        assert_subsequence(&of_topic(&msgs, JOINTS), &sent.joints, "joint states (best effort)");
        let chunks: Vec<Vec<u8>> = sent.chunks.iter().map(cdr).collect();
        assert_eq!(of_topic(&msgs, ACTOR), chunks, "bulk chunks are recorded whole");
        for (t, ty, _) in &msgs {
            let want = names::ALL.iter().find(|(n, _, _)| t.ends_with(n.trim_start_matches('/'))).map(|x| x.2);
            assert_eq!(Some(ty.as_str()), want, "{t}");
        }
        Ok(())
    }

    #[test]
    fn rosbag2_directory_with_summarised_bulk_transfers() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let bag = dir.path().join("bag");
        let (stats, sent) = record_mix(
            92,
            &[
                format!("output:={}", bag.display()),
                "rosbag2:=true".into(),
                "bulk:=summarize".into(),
                "topics:=[sim/observation, /joint_states, learner/*]".into(),
            ],
        )?;
        assert_eq!(stats.mcap_path, bag.join("bag_0.mcap"));
        assert!(!stats.subscribed.iter().any(|t| t == "/crl/sim/action"), "{:?}", stats.subscribed);
        assert_eq!(stats.recording.summarized_away, 6, "3 transfers x (3 chunks - 1 kept)");
        let meta = std::fs::read_to_string(bag.join("metadata.yaml"))?;
        assert!(meta.contains("storage_identifier: mcap") && meta.contains("bag_0.mcap"), "{meta}");
        let msgs = messages(&stats.mcap_path)?;
        let observations = msgs.iter().filter(|(t, _, _)| t == OBS).count();
        assert!(observations > 300 && meta.contains(&format!("message_count: {observations}")), "{meta}");
        assert_eq!(of_topic(&msgs, OBS), sent.obs);
        assert_subsequence(&of_topic(&msgs, JOINTS), &sent.joints, "joint states (best effort)");
        let summaries: Vec<BulkChunk> =
            of_topic(&msgs, ACTOR).iter().map(|b| crl_msgs::from_cdr(b)).collect::<Result<_, _>>()?;
        assert_eq!(summaries.len(), 3, "one data-less chunk per transfer (its last)");
        for (s, want) in summaries.iter().zip(sent.chunks.iter().skip(2).step_by(3)) {
            assert!(s.data.is_empty());
            assert_eq!(
                (&s.transfer_id, &s.kind, &s.metadata, s.count, s.total_bytes, s.sha256),
                (&want.transfer_id, &want.kind, &want.metadata, want.count, want.total_bytes, want.sha256)
            );
        }
        Ok(())
    }

    /// `max_bag_size` splits the rosbag2 directory (rosbag2's
    /// `--max-bag-size`): several complete files, metadata.yaml listing them,
    /// together every observation in order.
    #[test]
    fn rosbag2_directory_split_by_size() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let bag = dir.path().join("split");
        let (stats, sent) = record_mix(
            199,
            &[
                format!("output:={}", bag.display()),
                "rosbag2:=true".into(),
                "chunk_bytes:=4096".into(),
                "max_bag_size:=16384".into(),
                "topics:=[sim/observation, /joint_states, learner/*]".into(),
            ],
        )?;
        let files: Vec<std::path::PathBuf> =
            (0..).map(|k| bag.join(format!("split_{k}.mcap"))).take_while(|p| p.exists()).collect();
        assert!(files.len() >= 2, "{} files", files.len());
        let meta = std::fs::read_to_string(bag.join("metadata.yaml"))?;
        let mut obs = Vec::new();
        for f in &files {
            assert_eq!(record::info(f)?.source, record::InfoSource::Summary, "{}", f.display());
            let name = f.file_name().and_then(|n| n.to_str()).context("name")?;
            assert!(meta.contains(&format!("- {name}")), "{name} not listed:\n{meta}");
            obs.extend(of_topic(&messages(f)?, OBS));
        }
        assert!(meta.contains(&format!("message_count: {}", stats.recording.messages)), "{meta}");
        assert_eq!(without_warm_up(OBS, obs), sent.obs, "observations across the files, in order");
        // Without rosbag2:=true it is refused, before anything is recorded.
        let p = RosArgs::parse(["--ros-args", "-p", "max_bag_size:=100"])?.params_for("/crl/recorder")?;
        let e = recorder_node::RecorderNodeConfig::from_params(&p, "/crl", 1).unwrap_err().to_string();
        assert!(e.contains("max_bag_size") && e.contains("rosbag2"), "{e}");
        Ok(())
    }

    /// An observation whose `task` names it (`a7`).
    fn tagged(tag: &str, i: u32) -> Observation {
        Observation { task: format!("{tag}{i}"), ..observation(i) }
    }

    /// The `task` tags of the observations in `file`, warm-ups left out.
    fn tags(file: &Path) -> Result<Vec<String>> {
        let all: Vec<String> = of_topic(&messages(file)?, OBS)
            .iter()
            .map(|b| crl_msgs::from_cdr::<Observation>(b).map(|o| o.task))
            .collect::<Result<_, _>>()?;
        Ok(all.into_iter().filter(|t| t != WARM_UP).collect())
    }

    /// Runs the recorder in-process (domain `domain`, `params`) with a test
    /// node publishing observations: once the recorder takes them, `body`
    /// gets the node and a `send(tag, n)` that publishes `n` tagged
    /// observations and waits until the recorder has taken them. Then the
    /// recorder is stopped and its stats returned.
    fn with_recorder(
        domain: u16,
        params: &[String],
        body: impl FnOnce(&mut Node, &mut dyn FnMut(&str, u32) -> Result<()>) -> Result<()>,
    ) -> Result<recorder_node::RecorderStats> {
        let args = ros_args(params)?;
        let shutdown = Shutdown::new();
        let counts = Counts::default();
        let options = recorder_node::Options {
            domain_id: Some(domain),
            received_by_topic: Some(counts.clone()),
            ..Default::default()
        };
        std::thread::scope(|s| {
            let sd = shutdown.clone();
            let _stop = shutdown.trigger_on_drop();
            let recorder = s.spawn(move || recorder_node::run_with(&args, &sd, &options));
            let mut node = Node::new("control_test", &RosArgs::default(), Some(domain))?;
            let obs = node.publisher::<Observation>(names::SIM_OBSERVATION, QosClass::Control.deep(1000))?;
            wait_matched(&obs, &node)?;
            // Warm up until the recorder takes samples (its reader matched too).
            let t0 = Instant::now();
            while count(&counts, OBS) == 0 {
                ensure!(t0.elapsed() < Duration::from_secs(30), "the recorder never received");
                obs.publish(Observation { task: WARM_UP.into(), ..observation(0) })?;
                std::thread::sleep(Duration::from_millis(50));
            }
            wait_for(&counts, &[(OBS, 1)])?;
            let mut taken = count(&counts, OBS);
            let mut send = |tag: &str, n: u32| -> Result<()> {
                for i in 0..n {
                    obs.publish(tagged(tag, i))?;
                }
                taken += u64::from(n);
                wait_for(&counts, &[(OBS, taken)])
            };
            body(&mut node, &mut send)?;
            shutdown.trigger();
            recorder.join().map_err(|_| anyhow::anyhow!("recorder panicked"))?.map_err(Into::into)
        })
    }

    /// rosbag2's recorder services (`rosbag2_interfaces/srv`, under the
    /// node's name): pause drops what comes meanwhile, is_paused says so,
    /// resume records again, split_bagfile goes on in the next file with
    /// what is sent after its answer; snapshot outside snapshot mode fails.
    #[test]
    fn pause_resume_and_split_bagfile_services() -> Result<()> {
        use crl_msgs::rosbag2_interfaces::srv::*;
        let dir = tempfile::tempdir()?;
        let bag = dir.path().join("ctl");
        let params = [format!("output:={}", bag.display()), "rosbag2:=true".into(), "topics:=[sim/observation]".into()];
        let stats = with_recorder(198, &params, |node, send| {
            let pause = node.client::<Pause_Request, Pause_Response>("/crl/recorder/pause")?;
            let resume = node.client::<Resume_Request, Resume_Response>("/crl/recorder/resume")?;
            let is_paused = node.client::<IsPaused_Request, IsPaused_Response>("/crl/recorder/is_paused")?;
            let split = node.client::<SplitBagfile_Request, SplitBagfile_Response>("/crl/recorder/split_bagfile")?;
            let snap = node.client::<Snapshot_Request, Snapshot_Response>("/crl/recorder/snapshot")?;
            let call = Duration::from_secs(5);
            send("a", 20)?;
            pause.call_idempotent(Pause_Request::default(), call, 3)?;
            ensure!(is_paused.call_idempotent(IsPaused_Request::default(), call, 3)?.paused, "not paused");
            send("p", 20)?;
            resume.call_idempotent(Resume_Request::default(), call, 3)?;
            ensure!(!is_paused.call_idempotent(IsPaused_Request::default(), call, 3)?.paused, "still paused");
            send("b", 20)?;
            split.call_idempotent(SplitBagfile_Request::default(), call, 3)?;
            send("c", 20)?;
            ensure!(!snap.call_idempotent(Snapshot_Request::default(), call, 3)?.success, "not in snapshot mode");
            Ok(())
        })?;
        assert_eq!(stats.paused_dropped, 20, "{stats:?}");
        assert_eq!(stats.splits_requested, 1);
        let want = |tags: &[&str]| -> Vec<String> {
            tags.iter().flat_map(|t| (0..20).map(move |i| format!("{t}{i}"))).collect()
        };
        assert_eq!(tags(&bag.join("ctl_0.mcap"))?, want(&["a", "b"]), "nothing of the pause, then resumed");
        assert_eq!(tags(&bag.join("ctl_1.mcap"))?, want(&["c"]), "after split_bagfile, the next file");
        let meta = std::fs::read_to_string(bag.join("metadata.yaml"))?;
        assert!(meta.contains("- ctl_0.mcap") && meta.contains("- ctl_1.mcap"), "{meta}");
        Ok(())
    }

    /// Snapshot mode (rosbag2's `--snapshot-mode --max-cache-size`): nothing
    /// is written until `~/snapshot`, which writes the ring (the newest
    /// samples within the cache size) and answers success; later samples
    /// wait for the next snapshot.
    #[test]
    fn snapshot_mode_writes_the_ring_on_request() -> Result<()> {
        use crl_msgs::rosbag2_interfaces::srv::{Snapshot_Request, Snapshot_Response};
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("snap.mcap");
        // Room for exactly the last ten of thirty.
        let cache: usize = (20..30).map(|i| cdr(&tagged("a", i)).len()).sum();
        let params = [
            format!("output:={}", path.display()),
            "topics:=[sim/observation]".into(),
            "snapshot_mode:=true".into(),
            format!("max_cache_size:={cache}"),
        ];
        let stats = with_recorder(197, &params, |node, send| {
            let snap = node.client::<Snapshot_Request, Snapshot_Response>("/crl/recorder/snapshot")?;
            send("a", 30)?;
            ensure!(snap.call_idempotent(Snapshot_Request::default(), Duration::from_secs(5), 1)?.success, "snapshot");
            send("b", 5)
        })?;
        assert_eq!(stats.snapshots, 1, "{stats:?}");
        let want: Vec<String> = (20..30).map(|i| format!("a{i}")).collect();
        assert_eq!(tags(&path)?, want, "the newest within the cache, nothing after the snapshot");
        Ok(())
    }

    /// With `use_sim_time:=true` log times are the latest /clock (rosbag2's
    /// --use-sim-time), and /clock itself is recorded.
    #[test]
    fn with_use_sim_time_log_times_follow_clock() -> Result<()> {
        use crl_msgs::builtin_interfaces::msg::Time;
        use crl_msgs::rosgraph_msgs::msg::Clock;
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("sim.mcap");
        let args = ros_args(&[format!("output:={}", path.display()), "use_sim_time:=true".into()])?;
        let options = recorder_node::Options { domain_id: Some(96), ..Default::default() };
        let shutdown = Shutdown::new();
        std::thread::scope(|s| -> Result<()> {
            let sd = shutdown.clone();
            let recorder = s.spawn(move || recorder_node::run_with(&args, &sd, &options));
            let mut tx = Node::new("sim_time_tx", &RosArgs::default(), Some(96))?;
            let clock = tx.publisher::<Clock>(names::CLOCK, transport::qos::clock())?;
            let obs = tx.publisher::<Observation>(names::SIM_OBSERVATION, QosClass::Control.offered())?;
            wait_matched(&clock, &tx)?;
            wait_matched(&obs, &tx)?;
            // Both of the recorder's /clock readers (its recording and its
            // clock) are announced together; give discovery time to match both.
            std::thread::sleep(Duration::from_millis(500));
            for (i, t) in [(1u32, Time { sec: 5, nanosec: 0 }), (2, Time { sec: 7, nanosec: 500_000_000 })] {
                clock.publish(Clock { clock: t })?;
                std::thread::sleep(Duration::from_millis(400));
                obs.publish(observation(i))?;
                std::thread::sleep(Duration::from_millis(400));
            }
            shutdown.trigger();
            recorder.join().map_err(|_| anyhow::anyhow!("recorder panicked"))??;
            Ok(())
        })?;
        let mut got = Vec::new();
        record::for_each_message(&path, |m| {
            got.push((m.topic.to_string(), m.log_time));
            Ok(())
        })?;
        let obs_times: Vec<u64> = got.iter().filter(|(t, _)| t == OBS).map(|(_, l)| *l).collect();
        assert_eq!(obs_times, [5_000_000_000, 7_500_000_000], "{got:?}");
        // /clock itself is recorded (its log time is the clock before or after
        // the sample itself was taken in: the listener is another reader).
        assert!(got.iter().any(|(t, _)| t == "/clock"), "{got:?}");
        Ok(())
    }

    /// A subscription queue of depth 1 under a burst evicts samples before
    /// the recorder takes them; the recorder counts them (sequence-number
    /// gaps): from the first sample it saw to the last, every published
    /// sample is either in the file or counted as lost.
    #[test]
    fn samples_evicted_from_a_full_queue_are_counted_as_lost() -> Result<()> {
        let domain = 196u16;
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("lossy.mcap");
        let params =
            [format!("output:={}", path.display()), "topics:=[sim/observation]".into(), "queue_depth:=1".into()];
        let (stats, published) = record_with(domain, &params, |counts| {
            let mut node = Node::new("lossy_publisher", &RosArgs::default(), Some(domain))?;
            let obs = node.publisher::<Observation>(names::SIM_OBSERVATION, QosClass::Control.deep(1000))?;
            wait_matched(&obs, &node)?;
            let mut n = 0u32;
            let started = Instant::now();
            // Until the recorder's reader has matched this writer.
            while count(counts, OBS) == 0 {
                ensure!(started.elapsed() < Duration::from_secs(30), "recorder never matched");
                obs.publish(observation(n))?;
                n += 1;
                std::thread::sleep(Duration::from_millis(50));
            }
            // A burst far faster than the recorder takes samples one by one.
            for _ in 0..20_000 {
                obs.publish(observation(n))?;
                n += 1;
            }
            // Then slowly, until the recorder has taken the last one (none lost at the end).
            let mut tail = 0;
            while tail < 5 {
                ensure!(started.elapsed() < Duration::from_secs(60), "the tail never arrived");
                let before = count(counts, OBS);
                obs.publish(observation(n))?;
                n += 1;
                std::thread::sleep(Duration::from_millis(100));
                tail = if count(counts, OBS) > before { tail + 1 } else { 0 };
            }
            wait_for(counts, &[(OBS, 1)])?;
            Ok(n)
        })?;
        let msgs = messages(&stats.mcap_path)?;
        let recorded: Vec<Observation> =
            of_topic(&msgs, OBS).iter().map(|b| crl_msgs::from_cdr(b)).collect::<Result<_, _>>()?;
        let first = recorded.first().map(|o| o.episode * 50 + o.step).context("nothing recorded")?;
        let last = recorded.last().map(|o| o.episode * 50 + o.step).context("nothing recorded")?;
        assert_eq!(last, published - 1, "the last sample published is the last recorded");
        let seen_span = u64::from(published - first);
        assert_eq!(recorded.len() as u64 + stats.lost, seen_span, "recorded {} lost {}", recorded.len(), stats.lost);
        assert!(stats.lost > 0, "a 20000-sample burst into a depth-1 queue lost nothing: {stats:?}");
        assert_eq!(stats.lost_by_topic.get(OBS), Some(&stats.lost));
        eprintln!("published {published}, first seen {first}, recorded {}, lost {}", recorded.len(), stats.lost);
        Ok(())
    }

    #[test]
    fn a_pattern_matching_no_graph_topic_is_an_error() {
        let args = ros_args(&["topics:=[sim/obsrvation]".into()]).expect("args");
        let options = recorder_node::Options { domain_id: Some(95), ..Default::default() };
        let e = recorder_node::run_with(&args, &Shutdown::new(), &options).expect_err("typo must fail");
        assert!(e.to_string().contains("/crl/sim/obsrvation"), "{e}");
    }
}

mod crash {
    use super::*;
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};

    /// Kills the child however the test ends.
    struct KillOnDrop(std::process::Child);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    /// `chunk N written, M messages on disk` (the node's debug line) -> (N, M).
    fn chunk_line(line: &str) -> Option<(u64, u64)> {
        let rest = &line[line.find("chunk ")? + 6..];
        let mut words = rest.split([' ', ',']).filter(|w| !w.is_empty());
        let n = words.next()?.parse().ok()?;
        (words.next()? == "written").then_some(())?;
        let m = words.next()?.parse().ok()?;
        Some((n, m))
    }

    #[test]
    fn sigkill_mid_run_leaves_every_complete_chunk_and_repair_restores_the_summary() -> Result<()> {
        let domain = 93u16;
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("killed.mcap");
        let mut child = KillOnDrop(
            Command::new(env!("CARGO_BIN_EXE_recorder_node"))
                .args(["--ros-args", "-p", &format!("output:={}", path.display())])
                .args(["-p", "chunk_bytes:=4096", "-p", "topics:=[sim/observation]"])
                .env("ROS_DOMAIN_ID", domain.to_string())
                .env("RUST_LOG", "recorder_node=debug")
                .env("NO_COLOR", "1")
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()?,
        );
        let stderr = child.0.stderr.take().context("stderr")?;

        let stop = Shutdown::new();
        let published = AtomicU64::new(0);
        let (safe, chunks) = std::thread::scope(|s| -> Result<(u64, u64)> {
            let publisher = s.spawn(|| -> Result<()> {
                let mut node = Node::new("crash_publisher", &RosArgs::default(), Some(domain))?;
                let p = node.publisher::<Observation>(names::SIM_OBSERVATION, QosClass::Control.deep(1000))?;
                wait_matched(&p, &node)?;
                std::thread::sleep(Duration::from_millis(300));
                let mut i = 0u32;
                while !stop.is_set() {
                    p.publish(observation(i))?;
                    published.fetch_add(1, Ordering::SeqCst);
                    i += 1;
                    std::thread::sleep(Duration::from_micros(500));
                }
                Ok(())
            });
            let mut last = (0, 0);
            let mut lines = BufReader::new(stderr).lines();
            let started = Instant::now();
            while last.0 < 20 {
                let Some(line) = lines.next() else { bail!("recorder_node exited early") };
                if let Some(c) = chunk_line(&line?) {
                    last = c;
                }
                ensure!(started.elapsed() < Duration::from_secs(40), "only {} chunks in 40 s", last.0);
            }
            child.0.kill()?; // SIGKILL, mid-run: messages keep coming
            stop.trigger();
            publisher.join().map_err(|_| anyhow::anyhow!("publisher panicked"))??;
            Ok((last.1, last.0))
        })?;
        let status = child.0.wait()?;
        ensure!(!status.success(), "recorder_node exited by itself: {status}");

        // No summary; a scan reads every complete chunk: at least what the node reported.
        let before = record::info(&path)?;
        assert!(!before.has_summary);
        assert_eq!(before.source, record::InfoSource::Scan);
        assert!(before.chunk_count >= chunks, "{before:?}");
        let msgs = messages(&path)?;
        let n = msgs.len() as u64;
        assert!(n >= safe, "read {n} messages, the node had {safe} on disk");
        assert!(n <= published.load(Ordering::SeqCst));
        assert_eq!(before.message_count, n);
        for (i, (topic, _, data)) in msgs.iter().enumerate() {
            assert_eq!(topic, OBS);
            assert_eq!(data, &cdr(&observation(i as u32)), "message {i}: payloads are the stream's prefix");
        }

        let report = record::repair(&path, None)?;
        assert_eq!(report.messages_recovered, n, "{report:?}");
        assert!(report.chunks_recovered >= chunks, "{report:?}");
        assert_eq!(report.per_topic.get(OBS), Some(&n));
        let after = record::info(&path)?;
        assert_eq!(after.source, record::InfoSource::Summary);
        assert_eq!(after.message_count, n);
        assert_eq!(messages(&path)?, msgs, "repair keeps every message as it was");
        Ok(())
    }

    #[test]
    fn chunk_lines_parse() {
        let l = "2026-01-01T00:00:00Z DEBUG recorder_node: chunk 12 written, 345 messages on disk";
        assert_eq!(chunk_line(l), Some((12, 345)));
        assert_eq!(chunk_line("chunk 1 lost"), None);
    }
}

mod replay {
    use super::*;
    use crl_msgs::crl_msgs::srv::SwitchTask_Request;
    use record::{ManualClock, PlayOptions, Recorder, RecorderConfig, SystemClock, Timing, TopicFilter};
    use transport::replay::{DdsSink, DEFAULT_DEPTH};

    /// 200 observations and 20 joint states (1 ms apart), one 3-chunk bulk
    /// transfer, and a service request a player cannot publish.
    fn recording(path: &Path) -> Result<BTreeMap<&'static str, Vec<Vec<u8>>>> {
        let clock = Arc::new(ManualClock::new(1_700_000_000_000_000_000));
        let mut rec = Recorder::create(path, RecorderConfig::default(), clock.clone())?;
        let mut want: BTreeMap<&str, Vec<Vec<u8>>> = BTreeMap::new();
        let mut put = |rec: &mut Recorder<_>, topic: &'static str, ty: &str, b: Vec<u8>| -> Result<()> {
            rec.write_now(topic, ty, &b)?;
            want.entry(topic).or_default().push(b);
            clock.advance(1_000_000);
            Ok(())
        };
        for i in 0..200u32 {
            put(&mut rec, OBS, Observation::TYPE_NAME, cdr(&observation(i)))?;
            if i % 10 == 0 {
                put(&mut rec, JOINTS, JointState::TYPE_NAME, cdr(&joints(i)))?;
            }
            if i == 100 {
                for k in 0..3 {
                    put(&mut rec, ACTOR, BulkChunk::TYPE_NAME, cdr(&chunk(1, k, 3)))?;
                }
                let req = SwitchTask_Request { task: "push".into(), ..Default::default() };
                put(&mut rec, "/crl/sim/switch_task_log", SwitchTask_Request::TYPE_NAME, cdr(&req))?;
            }
        }
        rec.finish()?;
        Ok(want)
    }

    fn drain<T: RosMessage + 'static>(sub: &Subscription<T>, want: usize) -> Result<Vec<Vec<u8>>> {
        let mut got = Vec::new();
        let started = Instant::now();
        while got.len() < want && started.elapsed() < Duration::from_secs(15) {
            let r = futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(100), sub.recv()));
            if let Some(r) = r {
                got.push(cdr(&r?.0));
            }
        }
        Ok(got)
    }

    #[test]
    fn played_messages_arrive_byte_for_byte_and_in_order() -> Result<()> {
        let domain = 94;
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("play.mcap");
        let want = recording(&path)?;

        let mut rx = Node::new("play_receiver", &RosArgs::default(), Some(domain))?;
        let obs = rx.subscription::<Observation>(names::SIM_OBSERVATION, QosClass::Control.deep(1000))?;
        let js = rx.subscription::<JointState>(names::JOINT_STATES, QosClass::Sensor.deep(1000))?;
        let bulk = rx.subscription::<BulkChunk>(names::LEARNER_ONLINE_ACTOR, QosClass::Bulk.deep(1000))?;

        let mut tx = Node::new("player", &RosArgs::default(), Some(domain))?;
        let mut sink = DdsSink::new(&mut tx, DEFAULT_DEPTH);
        let info = record::info(&path)?;
        sink.prepare(info.topics.iter().map(|t| (t.topic.as_str(), t.type_name.as_str())))?;
        let missing = sink.wait_for_subscribers(Duration::from_secs(20));
        assert!(missing.is_empty(), "no subscriber on {missing:?}");
        std::thread::sleep(Duration::from_millis(300));
        // Original timing: ~0.2 s of recorded time, paced like the run.
        let options = PlayOptions { timing: Timing::Original { rate: 1.0 }, ..Default::default() };
        let report = record::play(&path, &options, &SystemClock, &mut sink)?;
        assert_eq!(report.played, 224);
        assert!(report.elapsed_nanos >= report.span_nanos, "{report:?}");
        let stats = sink.stats().clone();
        assert_eq!(stats.published, BTreeMap::from([(ACTOR.into(), 3), (JOINTS.into(), 20), (OBS.into(), 200)]));
        assert_eq!(stats.unsupported, BTreeMap::from([("/crl/sim/switch_task_log".into(), 1)]));

        assert_eq!(drain(&obs, 200)?, want[OBS], "observations");
        assert_eq!(drain(&js, 20)?, want[JOINTS], "joint states");
        assert_eq!(drain(&bulk, 3)?, want[ACTOR], "bulk chunks");

        // As fast as possible, with a topic filter: only observations go out.
        let options = PlayOptions {
            timing: Timing::AsFastAsPossible,
            topics: TopicFilter { include: vec!["/crl/sim/*".into()], exclude: vec![] },
            clock_hz: None,
        };
        drop(sink);
        let mut sink = DdsSink::new(&mut tx, DEFAULT_DEPTH);
        sink.prepare([(OBS, Observation::TYPE_NAME)])?;
        assert!(sink.wait_for_subscribers(Duration::from_secs(20)).is_empty());
        std::thread::sleep(Duration::from_millis(300));
        let report = record::play(&path, &options, &SystemClock, &mut sink)?;
        assert_eq!(report.played, 201, "observations and the unpublishable request");
        assert_eq!(sink.stats().published, BTreeMap::from([(OBS.into(), 200)]));
        assert_eq!(drain(&obs, 200)?, want[OBS], "fast replay keeps every observation, in order");
        Ok(())
    }
}
