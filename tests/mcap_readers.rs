//! Recordings of the `record` crate read by two independent readers:
//! Python `mcap` + `mcap-ros2-support` (tests/python/mcap_ros2_read.py) and
//! `rosbags` on a rosbag2 directory (tests/python/rosbags_read.py), compared
//! field by field against the values Rust wrote. Also: determinism across
//! runs, and a recorder killed with SIGKILL, then repaired.

use anyhow::{bail, ensure, Context, Result};
use crl_tests::{json_lines, run_python};
use record::qos::{to_rosbag2_yaml, QosProfile};
use record::synth::{Stream, ALL};
use record::{InfoSource, ManualClock, Recorder, RecorderConfig, SystemClock};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;

const T0: u64 = 1_700_000_000_000_000_000;

/// What Rust wrote, message by message.
struct Expected {
    topic: String,
    type_name: String,
    log_time: u64,
    sha256: String,
    json: Value,
}

fn hex_sha256(b: &[u8]) -> String {
    Sha256::digest(b).iter().map(|x| format!("{x:02x}")).collect()
}

/// The profile the graph's publishers of `type_name` offer (transport's choice).
fn qos_for(type_name: &str) -> Vec<QosProfile> {
    vec![transport::qos::to_record(&transport::qos::QosClass::for_type(type_name).offered())]
}

/// `rounds` messages of every type, 1 ms apart, declared with their QoS first.
/// Only types that `keep` accepts are written.
fn record_all_types(
    mut rec: Recorder<std::io::BufWriter<std::fs::File>>,
    clock: &ManualClock,
    seed: u64,
    rounds: usize,
    keep: fn(&str) -> bool,
) -> Result<Vec<Expected>> {
    for (name, _) in ALL.iter().filter(|(n, _)| keep(n)) {
        rec.add_topic(&record::synth::topic_for(name), name, &qos_for(name))?;
    }
    let mut stream = Stream::new(seed, 6);
    let mut out = Vec::new();
    for _ in 0..rounds * ALL.len() {
        let item = stream.next_item()?;
        if !keep(item.sample.type_name) {
            continue;
        }
        let t = record::Clock::now_nanos(clock);
        rec.write(&item.topic, item.sample.type_name, &item.sample.cdr, t)?;
        out.push(Expected {
            topic: item.topic,
            type_name: item.sample.type_name.into(),
            log_time: t,
            sha256: hex_sha256(&item.sample.cdr),
            json: item.sample.json,
        });
        clock.advance(1_000_000);
    }
    rec.finish()?;
    Ok(out)
}

fn compare_values(what: &str, got: &Value, want: &Value) -> Result<()> {
    let (got, want) = (without_placeholder(got), without_placeholder(want));
    ensure!(got == want, "{what}: decoded value differs\n  python: {got}\n  rust:   {want}");
    Ok(())
}

/// `v` without the one-byte member rosidl gives an empty message on the
/// wire (`structure_needs_at_least_one_member`, e.g. rosbag2_interfaces/srv/
/// Pause_Request): not part of the interface, so mcap-ros2-support, like
/// rclpy, shows such a message as `{}` (rosbags shows the byte; it is left
/// out of both sides).
fn without_placeholder(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| *k != "structure_needs_at_least_one_member")
                .map(|(k, x)| (k.clone(), without_placeholder(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_placeholder).collect()),
        x => x.clone(),
    }
}

#[test]
fn mcap_ros2_support_decodes_every_type_field_by_field() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("all_types.mcap");
    let clock = Arc::new(ManualClock::new(T0));
    let config = RecorderConfig { chunk_size_bytes: 2048, ..Default::default() };
    let expected = record_all_types(Recorder::create(&path, config, clock.clone())?, &clock, 42, 3, |_| true)?;
    let lines = json_lines(&run_python("mcap_ros2_read.py", &[path.to_str().context("path")?])?)?;
    let (head, msgs) = lines.split_first().context("no output")?;
    assert_eq!(head["profile"], "ros2");
    assert_eq!(head["message_count"].as_u64(), Some(expected.len() as u64));
    assert!(head["chunk_count"].as_u64().unwrap_or(0) > 1, "{head}");
    assert_eq!(msgs.len(), expected.len());
    let mut seq: BTreeMap<&str, u64> = BTreeMap::new();
    for (i, (m, e)) in msgs.iter().zip(&expected).enumerate() {
        let what = format!("message {i} ({})", e.type_name);
        assert_eq!(m["topic"].as_str(), Some(e.topic.as_str()), "{what}");
        assert_eq!(m["type"].as_str(), Some(e.type_name.as_str()), "{what}");
        assert_eq!(m["log_time"].as_u64(), Some(e.log_time), "{what}");
        assert_eq!(m["publish_time"].as_u64(), Some(e.log_time), "{what}");
        assert_eq!(m["sha256"].as_str(), Some(e.sha256.as_str()), "{what}");
        let s = seq.entry(&e.topic).or_default();
        assert_eq!(m["sequence"].as_u64(), Some(*s), "{what}");
        *s += 1;
        assert_eq!(m["qos"].as_str(), Some(to_rosbag2_yaml(&qos_for(&e.type_name)).as_str()), "{what}");
        compare_values(&what, &m["value"], &e.json)?;
    }
    // Every type was decoded (3 times each).
    assert_eq!(seq.len(), ALL.len());
    assert!(seq.values().all(|&n| n == 3));
    Ok(())
}

#[test]
fn rosbags_reads_the_rosbag2_directory_with_counts_and_values() -> Result<()> {
    assert_eq!(rosbags_reads(RecorderConfig::default(), 2)?, 1);
    Ok(())
}

/// A bag split by size (rosbag2's `--max-bag-size`) reads as one bag in
/// rosbags: every file from metadata.yaml, the counts summed, every value.
#[test]
fn rosbags_reads_a_split_rosbag2_directory() -> Result<()> {
    let config = RecorderConfig {
        chunk_size_bytes: 1024,
        max_file_bytes: 6 * 1024,
        compression: record::Compression::None,
        ..Default::default()
    };
    let files = rosbags_reads(config, 6)?;
    assert!(files >= 3, "{files} files");
    Ok(())
}

/// Records every on-topic type `reps` times into a rosbag2 directory with
/// `config`, reads it back with rosbags and compares; returns the file count.
fn rosbags_reads(config: RecorderConfig, reps: usize) -> Result<usize> {
    let dir = tempfile::tempdir()?;
    let bag = dir.path().join("session");
    let clock = Arc::new(ManualClock::new(T0));
    // Service request/response types are left out: rosbags names every type
    // `pkg/msg/T` or `pkg/action/T` and cannot register `pkg/srv/T` (they
    // never travel on topics; mcap-ros2-support decodes them above).
    let on_topics = |n: &str| !n.contains("/srv/");
    let rec = Recorder::create_rosbag2(&bag, config, clock.clone())?;
    let expected = record_all_types(rec, &clock, 7, reps, on_topics)?;
    let files = std::fs::read_dir(&bag)?
        .filter(|e| e.as_ref().is_ok_and(|e| e.path().extension().is_some_and(|x| x == "mcap")))
        .count();
    let kept: Vec<&str> = ALL.iter().map(|(n, _)| *n).filter(|n| on_topics(n)).collect();
    assert_eq!(
        kept.len(),
        46,
        "15 standard + 1 tf2_msgs + 1 control_msgs + 4 lifecycle_msgs + 9 rcl_interfaces + 10 crl_msgs messages + 6 action parts"
    );
    let lines = json_lines(&run_python("rosbags_read.py", &[bag.to_str().context("path")?])?)?;
    let (meta, msgs) = lines.split_first().context("no output")?;
    assert_eq!(meta["message_count"].as_u64(), Some(expected.len() as u64), "{meta}");
    assert_eq!(meta["start_time"].as_u64(), Some(T0));
    let topics = meta["topics"].as_object().context("topics")?;
    assert_eq!(topics.len(), kept.len());
    for name in &kept {
        let t = &topics[&record::synth::topic_for(name)];
        assert_eq!(t["type"].as_str(), Some(*name));
        assert_eq!(t["count"].as_u64(), Some(reps as u64), "{name}: metadata.yaml count");
        let q = &t["qos"][0];
        let want = qos_for(name)[0];
        assert_eq!(q["depth"].as_u64(), Some(want.depth.into()), "{name}");
        let rel = if want.reliability == record::qos::Reliability::BestEffort { "BEST_EFFORT" } else { "RELIABLE" };
        assert_eq!(q["reliability"].as_str(), Some(rel), "{name}");
    }
    assert_eq!(msgs.len(), expected.len());
    let mut counted: BTreeMap<String, u64> = BTreeMap::new();
    for (i, (m, e)) in msgs.iter().zip(&expected).enumerate() {
        let what = format!("message {i} ({})", e.type_name);
        assert_eq!(m["topic"].as_str(), Some(e.topic.as_str()), "{what}");
        assert_eq!(m["log_time"].as_u64(), Some(e.log_time), "{what}");
        compare_values(&what, &m["value"], &e.json)?;
        *counted.entry(e.topic.clone()).or_default() += 1;
    }
    assert!(counted.values().all(|&n| n == reps as u64));
    Ok(files)
}

/// sha256 of every payload, in file order, as the Python reader sees them.
fn python_payload_digests(path: &Path) -> Result<Vec<(String, u64, String)>> {
    let lines = json_lines(&run_python("mcap_ros2_read.py", &[path.to_str().context("path")?])?)?;
    Ok(lines[1..]
        .iter()
        .map(|m| {
            (
                m["topic"].as_str().unwrap_or("").to_string(),
                m["log_time"].as_u64().unwrap_or(0),
                m["sha256"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect())
}

#[test]
fn same_seed_and_config_give_identical_payloads() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mut runs = Vec::new();
    for (name, seed) in [("a", 99u64), ("b", 99), ("c", 100)] {
        let path = dir.path().join(format!("{name}.mcap"));
        // The wall clock: timestamps differ between runs, payloads must not.
        let mut rec = Recorder::create(&path, RecorderConfig::default(), Arc::new(SystemClock))?;
        let mut stream = Stream::new(seed, 6);
        for _ in 0..2 * ALL.len() {
            let item = stream.next_item()?;
            rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr)?;
        }
        rec.finish()?;
        runs.push(python_payload_digests(&path)?);
    }
    let strip = |r: &[(String, u64, String)]| r.iter().map(|(t, _, h)| (t.clone(), h.clone())).collect::<Vec<_>>();
    assert_eq!(runs[0].len(), 2 * ALL.len());
    assert_eq!(strip(&runs[0]), strip(&runs[1]), "same seed: payloads differ");
    assert_ne!(strip(&runs[0]), strip(&runs[2]), "a different seed must change the payloads");
    Ok(())
}

const CHILD_ENV: &str = "CRL_RECORD_CRASH_CHILD_OUT";
const CRASH_SEED: u64 = 2024;

/// The recorder the crash test kills: writes the synthetic stream forever
/// into `$CRL_RECORD_CRASH_CHILD_OUT`, printing `chunk N messages M` after
/// each chunk reaches the file. Run only as a child of the crash test.
#[test]
#[ignore = "helper process of sigkill_mid_recording_then_repair"]
fn crash_child_writer() -> Result<()> {
    let Some(out) = std::env::var_os(CHILD_ENV) else { bail!("{CHILD_ENV} not set: this is the crash test's child") };
    let clock = Arc::new(ManualClock::new(T0));
    let config = RecorderConfig { chunk_size_bytes: 4096, ..Default::default() };
    let mut rec = Recorder::create(Path::new(&out), config, clock.clone())?;
    let mut stream = Stream::new(CRASH_SEED, 6);
    let mut chunks = 0;
    loop {
        let item = stream.next_item()?;
        rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr)?;
        clock.advance(1_000_000);
        if rec.stats().chunks > chunks {
            chunks = rec.stats().chunks;
            println!("chunk {chunks} messages {}", rec.stats().messages_in_written_chunks);
        }
        std::thread::sleep(std::time::Duration::from_micros(100));
    }
}

#[test]
fn sigkill_mid_recording_then_repair() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("killed.mcap");
    /// Kills the child however this test ends, so no writer outlives it.
    struct KillOnDrop(std::process::Child);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = KillOnDrop(
        Command::new(std::env::current_exe()?)
            .args(["crash_child_writer", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()?,
    );
    let stdout = child.0.stdout.take().context("stdout")?;
    let mut safe = 0u64;
    for line in BufReader::new(stdout).lines() {
        let line = line?;
        let Some(at) = line.find("chunk ") else { continue };
        let parts: Vec<&str> = line[at..].split_whitespace().collect();
        let (n, m): (u64, u64) = (parts[1].parse()?, parts[3].parse()?);
        safe = m;
        if n >= 8 {
            break;
        }
    }
    child.0.kill()?; // SIGKILL
    let status = child.0.wait()?;
    ensure!(!status.success(), "the writer exited by itself: {status}");
    ensure!(safe > 0, "the child never reported a chunk");

    // No summary: the stream reader reads every complete chunk and stops at the tail.
    let lines = json_lines(&run_python("mcap_ros2_read.py", &[path.to_str().context("path")?, "--stream"])?)?;
    let (end, msgs) = lines.split_last().context("no output")?;
    assert!(end.get("end").is_some(), "{end}");
    let read = msgs.len() as u64;
    assert!(read >= safe, "python read {read} messages, the recorder had {safe} in written chunks");
    let mut stream = Stream::new(CRASH_SEED, 6);
    for (i, m) in msgs.iter().enumerate() {
        let item = stream.next_item()?;
        assert_eq!(m["topic"].as_str(), Some(item.topic.as_str()), "message {i}");
        assert_eq!(m["sha256"].as_str(), Some(hex_sha256(&item.sample.cdr).as_str()), "message {i}");
        compare_values(&format!("message {i}"), &m["value"], &item.sample.json)?;
    }
    let before = record::info(&path)?;
    assert_eq!(before.source, InfoSource::Scan);
    assert_eq!(before.message_count, read);

    let report = record::repair(&path, None)?;
    assert_eq!(report.messages_recovered, read, "{report:?}");
    assert!(report.chunks_recovered >= 8, "{report:?}");
    let after = record::info(&path)?;
    assert_eq!(after.source, InfoSource::Summary);
    assert_eq!(after.message_count, read);
    let lines = json_lines(&run_python("mcap_ros2_read.py", &[path.to_str().context("path")?])?)?;
    assert_eq!(lines[0]["message_count"].as_u64(), Some(read), "{}", lines[0]);
    assert_eq!(lines.len() as u64, read + 1);
    for (m, before) in lines[1..].iter().zip(msgs) {
        assert_eq!(m["sha256"], before["sha256"]);
        assert_eq!(m["sequence"], before["sequence"]);
        assert_eq!(m["log_time"], before["log_time"]);
    }
    Ok(())
}
