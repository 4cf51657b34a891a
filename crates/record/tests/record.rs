//! Library tests of `record`: writing, info, repair, play, filters, bulk
//! summaries, determinism and bad input. The Python-oracle tests live in the
//! workspace `tests/mcap_readers.rs`.

use record::qos::{to_rosbag2_yaml, Durability, QosProfile, Reliability};
use record::synth::{self, Stream};
use record::Clock;
use record::{
    for_each_message, info, play, repair, BulkMode, Error, InfoSource, ManualClock, PlayOptions, Played, Recorder,
    RecorderConfig, SinkError, Timing, TopicFilter, Written,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;

const T0: u64 = 1_700_000_000_000_000_000;

/// Writes `n` synthetic messages (1 ms apart) and returns (topic, cdr) in order.
fn write_synth(path: &Path, seed: u64, n: usize, config: RecorderConfig) -> Vec<(String, Vec<u8>)> {
    let clock = Arc::new(ManualClock::new(T0));
    let mut rec = Recorder::create(path, config, clock.clone()).expect("create");
    let mut stream = Stream::new(seed, 6);
    let mut out = Vec::new();
    for _ in 0..n {
        let item = stream.next_item().expect("synth");
        rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr).expect("write");
        out.push((item.topic, item.sample.cdr));
        clock.advance(1_000_000);
    }
    rec.finish().expect("finish");
    out
}

fn read_all(path: &Path) -> Vec<(String, Vec<u8>, u64, u32)> {
    let mut v = Vec::new();
    for_each_message(path, |m| {
        v.push((m.topic.to_string(), m.data.to_vec(), m.log_time, m.sequence));
        Ok(())
    })
    .expect("read");
    v
}

#[test]
fn synth_covers_every_generated_type() {
    let ours: BTreeSet<&str> = synth::ALL.iter().map(|(n, _)| *n).collect();
    let theirs: BTreeSet<&str> = crl_msgs::ALL_TYPES.iter().map(|(n, _, _)| *n).collect();
    assert_eq!(ours, theirs, "synth::ALL must list every type in crl_msgs::ALL_TYPES");
}

#[test]
fn round_trip_keeps_payloads_order_and_sequences() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("a.mcap");
    let config = RecorderConfig { chunk_size_bytes: 4096, ..Default::default() };
    let written = write_synth(&path, 3, 300, config);
    let read = read_all(&path);
    assert_eq!(read.len(), written.len());
    let mut seq: BTreeMap<String, u32> = BTreeMap::new();
    for (i, ((wt, wd), (rt, rd, t, s))) in written.iter().zip(&read).enumerate() {
        assert_eq!(wt, rt, "topic of message {i}");
        assert_eq!(wd, rd, "payload of message {i}");
        assert_eq!(*t, T0 + i as u64 * 1_000_000, "log time of message {i}");
        let e = seq.entry(wt.clone()).or_default();
        assert_eq!(*s, *e, "sequence of message {i} on {wt}");
        *e += 1;
    }
    let i = info(&path).expect("info");
    assert_eq!(i.source, InfoSource::Summary);
    assert_eq!(i.profile, "ros2");
    assert_eq!(i.message_count, 300);
    assert_eq!(i.topics.len(), synth::ALL.len());
    assert!(i.chunk_count > 5, "4 KiB chunks: expected many, got {}", i.chunk_count);
    assert_eq!(i.duration_nanos(), 299 * 1_000_000);
    for t in &i.topics {
        assert_eq!(t.schema_encoding, "ros2msg");
        assert_eq!(t.message_encoding, "cdr");
        assert_eq!(t.message_count, seq[&t.topic] as u64, "{}", t.topic);
        // Each channel carries its type's REP-2011 hash, as rosbag2 (Jazzy) writes it.
        assert_eq!(Some(t.type_hash.as_str()), crl_msgs::type_hash(&t.type_name), "{}", t.topic);
    }
}

#[test]
fn same_seed_gives_identical_files_and_other_seeds_do_not() {
    let dir = tempfile::tempdir().expect("tmp");
    let (a, b, c) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"), dir.path().join("c.mcap"));
    write_synth(&a, 11, 200, RecorderConfig::default());
    write_synth(&b, 11, 200, RecorderConfig::default());
    write_synth(&c, 12, 200, RecorderConfig::default());
    // With the same injected clock even the bytes of the file agree.
    assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert_ne!(
        read_all(&a).iter().map(|m| &m.1).collect::<Vec<_>>(),
        read_all(&c).iter().map(|m| &m.1).collect::<Vec<_>>()
    );
}

#[test]
fn info_without_summary_scans_and_repair_restores_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("full.mcap");
    write_synth(&path, 5, 400, RecorderConfig { chunk_size_bytes: 2048, ..Default::default() });
    let full = info(&path).expect("info");
    let bytes = std::fs::read(&path).expect("read");
    // Cut at DataEnd: a complete data section, no summary, no footer.
    let cut_path = dir.path().join("cut.mcap");
    let data_end = find_data_end(&bytes);
    std::fs::write(&cut_path, &bytes[..data_end]).expect("write");
    let scanned = info(&cut_path).expect("scan info");
    assert_eq!(scanned.source, InfoSource::Scan);
    assert_eq!(scanned.message_count, full.message_count);
    assert_eq!(scanned.topics, full.topics);
    assert_eq!(scanned.truncated_at, None);
    // The progress it reports (`crl bag repair`'s bar): bytes read, rising, of the input's size, up to what it salvaged.
    let seen = std::cell::RefCell::new(Vec::new());
    let rep = record::repair_reporting(&cut_path, None, &|read, total| seen.borrow_mut().push((read, total)))
        .expect("repair");
    let seen = seen.into_inner();
    assert!(seen.len() > 2, "{seen:?}");
    assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0), "{seen:?}");
    assert!(seen.iter().all(|&(_, t)| t == data_end as u64), "{seen:?}");
    assert_eq!(seen.last().map(|l| l.0), Some(rep.salvaged_through));
    assert_eq!(rep.messages_recovered, 400);
    assert_eq!(rep.lost_tail_bytes, 0);
    let fixed = info(&cut_path).expect("info");
    assert_eq!(fixed.source, InfoSource::Summary);
    assert_eq!(fixed.message_count, 400);
    assert_eq!(fixed.topics, full.topics);
    assert_eq!(read_all(&cut_path), read_all(&path));
}

fn find_data_end(bytes: &[u8]) -> usize {
    let mut at = 8;
    loop {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8")) as usize;
        if op == mcap::records::op::DATA_END {
            return at;
        }
        at += 9 + len;
    }
}

/// Offsets just past each chunk's message indexes, i.e. where a crash after
/// that chunk would leave the file, with the messages up to there.
fn chunk_boundaries(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut at = 8;
    let mut out = Vec::new();
    let mut messages = 0;
    let mut in_chunk = false;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8")) as usize;
        if op == mcap::records::op::DATA_END {
            break;
        }
        if op == mcap::records::op::CHUNK {
            if in_chunk {
                out.push((at, messages));
            }
            in_chunk = true;
            let recs = record::scan::chunk_records(&bytes[at + 9..at + 9 + len]).expect("chunk");
            messages += recs.iter().filter(|(o, _)| *o == mcap::records::op::MESSAGE).count();
        }
        at += 9 + len;
    }
    out.push((at, messages));
    out
}

#[test]
/// Also: `play` of the cut file itself plays the same prefix of the
/// messages, in order and intact, without an error.
fn repair_of_a_file_cut_anywhere_keeps_every_complete_chunk() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("full.mcap");
    let written = write_synth(&path, 9, 240, RecorderConfig { chunk_size_bytes: 3000, ..Default::default() });
    let bytes = std::fs::read(&path).expect("read");
    let bounds = chunk_boundaries(&bytes);
    assert!(bounds.len() > 4, "want several chunks, got {}", bounds.len());
    // Deterministic spread of cut points, plus the edges of every chunk.
    let mut cuts: Vec<usize> = (0..40).map(|i| 9 + (i * 7919 * 13) % (bytes.len() - 9)).collect();
    for &(b, _) in &bounds {
        cuts.extend([b - 1, b, b + 1]);
    }
    for cut in cuts.into_iter().filter(|&c| c > 8 && c < bytes.len()) {
        let p = dir.path().join("cut.mcap");
        let out = dir.path().join("fixed.mcap");
        std::fs::write(&p, &bytes[..cut]).expect("write");
        // Playing the cut file directly: the messages of every chunk that ends
        // before the cut, in order and intact (as repair keeps), and no error.
        let mut played: Vec<(String, Vec<u8>)> = Vec::new();
        let mut sink = |m: &Played<'_>| -> Result<(), SinkError> {
            played.push((m.topic.to_string(), m.cdr.to_vec()));
            Ok(())
        };
        let fast = PlayOptions { timing: Timing::AsFastAsPossible, ..Default::default() };
        let rep = play(&p, &fast, &ManualClock::new(0), &mut sink).unwrap_or_else(|e| panic!("play at {cut}: {e}"));
        let expect = bounds.iter().rev().find(|(b, _)| *b <= cut).map_or(0, |b| b.1);
        let next = bounds.iter().find(|(b, _)| *b > cut).map_or(written.len(), |b| b.1);
        assert!((expect..=next).contains(&played.len()), "cut {cut}: played {}, want {expect}..={next}", played.len());
        assert_eq!(rep.played as usize, played.len());
        for (i, m) in played.iter().enumerate() {
            assert_eq!((&m.0, &m.1), (&written[i].0, &written[i].1), "cut {cut}: played message {i}");
        }
        let rep = repair(&p, Some(&out)).unwrap_or_else(|e| panic!("repair at {cut}: {e}"));
        // Every chunk that ends before the cut survives; nothing after it can.
        let expect = bounds.iter().rev().find(|(b, _)| *b <= cut).map_or(0, |b| b.1);
        let next = bounds.iter().find(|(b, _)| *b > cut).map_or(written.len(), |b| b.1);
        let got = rep.messages_recovered as usize;
        assert!(got >= expect && got <= next, "cut {cut}: recovered {got}, want {expect}..={next}");
        let msgs = read_all(&out);
        assert_eq!(msgs.len(), got);
        for (i, m) in msgs.iter().enumerate() {
            assert_eq!((&m.0, &m.1), (&written[i].0, &written[i].1), "cut {cut}: message {i}");
        }
        let i = info(&out).expect("info");
        assert_eq!(i.source, InfoSource::Summary);
        assert_eq!(i.message_count as usize, got);
        // Cut after the DataEnd record (13 bytes): the data section is whole, the summary rebuilt.
        let data_end = find_data_end(&bytes);
        if cut < data_end + 13 {
            assert_eq!(rep.salvaged_through + rep.lost_tail_bytes, cut as u64, "cut {cut}");
        } else {
            assert_eq!((rep.salvaged_through, rep.lost_tail_bytes), (data_end as u64, 0), "cut {cut}");
        }
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").expect("write");
    let e = info(&empty).expect_err("empty");
    assert!(matches!(e, Error::Empty { .. }), "{e}");
    assert!(e.to_string().contains("empty file"), "{e}");
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"this is not an mcap file at all\n").expect("write");
    for e in [info(&text).expect_err("text"), repair(&text, None).expect_err("text")] {
        assert!(matches!(e, Error::NotMcap { .. }), "{e}");
        assert!(e.to_string().contains("not an MCAP file"), "{e}");
    }
    let missing = info(&dir.path().join("nope.mcap")).expect_err("missing");
    assert!(missing.to_string().contains("nope.mcap"), "{missing}");
    let mut rec =
        Recorder::new(std::io::Cursor::new(Vec::new()), RecorderConfig::default(), Arc::new(ManualClock::new(0)))
            .expect("rec");
    let e = rec.write("/x", "crl_msgs/msg/NoSuchType", &[0, 1, 0, 0], 1).expect_err("unknown type");
    assert!(matches!(e, Error::UnknownType(ref t) if t == "crl_msgs/msg/NoSuchType"), "{e}");
    rec.write("/x", "std_msgs/msg/Header", &[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0], 1).expect("header");
    let e = rec.write("/x", "builtin_interfaces/msg/Time", &[0, 1, 0, 0], 2).expect_err("type change");
    assert!(matches!(e, Error::TypeMismatch { .. }), "{e}");
    let bad =
        RecorderConfig { topics: TopicFilter { include: vec!["/a b".into()], exclude: vec![] }, ..Default::default() };
    assert!(matches!(
        Recorder::new(std::io::Cursor::new(Vec::new()), bad, Arc::new(ManualClock::new(0))),
        Err(Error::BadPattern(_))
    ));
}

#[test]
fn filters_and_bulk_summaries() {
    use crl_msgs::crl_msgs::msg::BulkChunk;
    use crl_msgs::RosMessage;
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("bulk.mcap");
    let config = RecorderConfig {
        topics: TopicFilter { include: vec!["/crl/*".into()], exclude: vec!["*/debug".into()] },
        bulk: BulkMode::Summarize,
        ..Default::default()
    };
    let mut rec = Recorder::create(&path, config, Arc::new(ManualClock::new(T0))).expect("create");
    let chunk = |id: &str, index: u32| {
        crl_msgs::to_cdr(&BulkChunk {
            transfer_id: id.into(),
            kind: "weights/safetensors".into(),
            metadata: "{\"task\":\"push\"}".into(),
            index,
            count: 3,
            total_bytes: 3000,
            // As a sender cuts them: the hash in the last chunk only.
            sha256: if index == 2 { [7; 32] } else { [0; 32] },
            data: vec![index as u8; 1000],
        })
        .expect("cdr")
    };
    let mut outcomes = Vec::new();
    for (k, id) in ["t1", "t2"].iter().enumerate() {
        for i in 0..3 {
            outcomes.push(
                rec.write(
                    "/crl/learner/online_actor",
                    BulkChunk::TYPE_NAME,
                    &chunk(id, i),
                    T0 + (k * 3 + i as usize) as u64,
                )
                .expect("w"),
            );
        }
    }
    // A re-sent last chunk is not summarised twice.
    outcomes.push(rec.write("/crl/learner/online_actor", BulkChunk::TYPE_NAME, &chunk("t2", 2), T0 + 9).expect("w"));
    outcomes.push(rec.write("/crl/learner/debug", BulkChunk::TYPE_NAME, &chunk("t3", 0), T0 + 10).expect("w"));
    outcomes.push(rec.write("/other", BulkChunk::TYPE_NAME, &chunk("t4", 0), T0 + 11).expect("w"));
    let stats = rec.finish().expect("finish");
    use Written::*;
    assert_eq!(
        outcomes,
        [
            SummarizedAway,
            SummarizedAway,
            Summarized,
            SummarizedAway,
            SummarizedAway,
            Summarized,
            SummarizedAway,
            Filtered,
            Filtered
        ]
    );
    assert_eq!((stats.messages, stats.summarized_away, stats.filtered), (2, 5, 2));
    let mut got = Vec::new();
    for_each_message(&path, |m| {
        got.push(crl_msgs::from_cdr::<BulkChunk>(m.data).map_err(|e| Error::Config(e.to_string()))?);
        Ok(())
    })
    .expect("read");
    assert_eq!(got.len(), 2);
    for (g, id) in got.iter().zip(["t1", "t2"]) {
        assert_eq!(g.transfer_id, id);
        assert!(g.data.is_empty());
        assert_eq!((g.index, g.count, g.total_bytes, g.sha256), (2, 3, 3000, [7; 32]));
        assert_eq!(g.metadata, "{\"task\":\"push\"}");
    }
}

#[test]
fn play_keeps_time_order_and_timing_and_filters() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("p.mcap");
    // Two topics written out of log-time order across chunks.
    let clock = Arc::new(ManualClock::new(T0));
    let cfg = RecorderConfig { chunk_size_bytes: 64, ..Default::default() };
    let mut rec = Recorder::create(&path, cfg, clock).expect("create");
    let t = |sec: u32| {
        crl_msgs::to_cdr(&crl_msgs::builtin_interfaces::msg::Time { sec: sec as i32, nanosec: 0 }).expect("cdr")
    };
    let ty = "builtin_interfaces/msg/Time";
    for (topic, at) in [("/a", 0u64), ("/a", 30), ("/b", 10), ("/b", 20), ("/a", 40), ("/b", 50)] {
        rec.write(topic, ty, &t(at as u32), T0 + at * 1_000_000).expect("w");
    }
    rec.finish().expect("finish");
    let clock = ManualClock::new(5_000);
    let mut seen = Vec::new();
    let mut sink = |m: &Played<'_>| -> Result<(), SinkError> {
        seen.push((m.topic.to_string(), m.offset_nanos, clock.now_nanos()));
        Ok(())
    };
    let opts = PlayOptions { topics: TopicFilter::default(), timing: Timing::Original { rate: 2.0 }, clock_hz: None };
    let rep = play(&path, &opts, &clock, &mut sink).expect("play");
    let offsets: Vec<u64> = seen.iter().map(|s| s.1 / 1_000_000).collect();
    assert_eq!(offsets, [0, 10, 20, 30, 40, 50]);
    // Rate 2: the clock reached start + offset / 2 before each send.
    for s in &seen {
        assert_eq!(s.2, 5_000 + s.1 / 2, "{s:?}");
    }
    assert_eq!(rep.played, 6);
    let clock = ManualClock::new(0);
    let mut topics = Vec::new();
    let mut sink = |m: &Played<'_>| -> Result<(), SinkError> {
        topics.push(m.topic.to_string());
        Ok(())
    };
    let opts = PlayOptions {
        topics: TopicFilter { include: vec!["/b".into()], exclude: vec![] },
        timing: Timing::AsFastAsPossible,
        clock_hz: None,
    };
    let rep = play(&path, &opts, &clock, &mut sink).expect("play");
    assert_eq!(topics, ["/b", "/b", "/b"]);
    assert_eq!((rep.played, rep.skipped_by_filter), (3, 3));
    assert_eq!(clock.now_nanos(), 0, "as fast as possible never waits");
    let mut failing = |_: &Played<'_>| -> Result<(), SinkError> { Err("sink down".into()) };
    let e = play(&path, &PlayOptions::default(), &ManualClock::new(0), &mut failing).expect_err("sink error");
    assert!(e.to_string().contains("sink down"), "{e}");
}

/// `--clock`: the playback time goes to the sink at `hz` ticks per second of
/// recorded time, each at its own moment (rate-scaled) and before the
/// messages at or after it; a recorded `/clock` is not played then.
#[test]
fn play_hands_the_playback_time_to_the_sink_at_the_clock_rate() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("clock.mcap");
    let mut rec = Recorder::create(&path, RecorderConfig::default(), Arc::new(ManualClock::new(0))).expect("rec");
    let ty = "builtin_interfaces/msg/Time";
    let t =
        |sec: u32| crl_msgs::to_cdr(&crl_msgs::builtin_interfaces::msg::Time { sec: sec as i32, nanosec: 0 }).unwrap();
    // Messages at 0, 250 and 600 ms of log time; a recorded /clock at 100 ms.
    for (topic, at) in [("/a", 0u64), ("/clock", 100), ("/a", 250), ("/a", 600)] {
        rec.write(topic, ty, &t(at as u32), T0 + at * 1_000_000).expect("w");
    }
    rec.finish().expect("finish");
    #[derive(Default)]
    struct Seen(Vec<(String, u64, u64)>, Option<Arc<ManualClock>>);
    impl record::Sink for Seen {
        fn send(&mut self, m: &Played<'_>) -> Result<(), SinkError> {
            let now = self.1.as_ref().map_or(0, |c| c.now_nanos());
            self.0.push((m.topic.to_string(), m.log_time - T0, now));
            Ok(())
        }
        fn clock(&mut self, log_time: u64) -> Result<(), SinkError> {
            let now = self.1.as_ref().map_or(0, |c| c.now_nanos());
            self.0.push(("tick".into(), log_time - T0, now));
            Ok(())
        }
    }
    let clock = Arc::new(ManualClock::new(0));
    let mut seen = Seen(Vec::new(), Some(clock.clone()));
    let opts = PlayOptions { timing: Timing::Original { rate: 2.0 }, clock_hz: Some(5.0), ..Default::default() };
    let rep = play(&path, &opts, &*clock, &mut seen).expect("play");
    let ms = |v: u64| v / 1_000_000;
    let got: Vec<(&str, u64, u64)> = seen.0.iter().map(|(t, l, w)| (t.as_str(), ms(*l), ms(*w))).collect();
    assert_eq!(
        got,
        [
            ("tick", 0, 0),
            ("/a", 0, 0),
            ("tick", 200, 100),
            ("/a", 250, 125),
            ("tick", 400, 200),
            ("tick", 600, 300),
            ("/a", 600, 300),
        ],
        "5 Hz of log time at rate 2; the recorded /clock skipped"
    );
    assert_eq!((rep.played, rep.skipped_by_filter, rep.clock_ticks), (3, 1, 4));
    // Without clock_hz the recorded /clock plays and no tick is made.
    let mut seen = Seen::default();
    let rep = play(
        &path,
        &PlayOptions { timing: Timing::AsFastAsPossible, ..Default::default() },
        &ManualClock::new(0),
        &mut seen,
    )
    .expect("play");
    assert_eq!((rep.played, rep.clock_ticks), (4, 0));
    let bad = PlayOptions { clock_hz: Some(0.0), ..Default::default() };
    assert!(play(&path, &bad, &ManualClock::new(0), &mut Seen::default()).is_err());
}

#[test]
fn qos_yaml_matches_rosbag2() {
    let y = to_rosbag2_yaml(&[QosProfile::reliable(10)]);
    assert_eq!(
        y,
        "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
    );
    let best_effort = QosProfile { reliability: Reliability::BestEffort, ..QosProfile::reliable(5) };
    let transient_local = QosProfile { durability: Durability::TransientLocal, ..QosProfile::reliable(1) };
    let two = to_rosbag2_yaml(&[best_effort, transient_local]);
    assert_eq!(two.matches("- history").count(), 2);
    assert!(two.contains("reliability: 2") && two.contains("durability: 1"));
    assert_eq!(to_rosbag2_yaml(&[]), "");
}

#[test]
fn rosbag2_directory_has_metadata_and_named_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let bag = dir.path().join("run1");
    let mut rec =
        Recorder::create_rosbag2(&bag, RecorderConfig::default(), Arc::new(ManualClock::new(T0))).expect("bag");
    rec.add_topic("/crl/sim/observation", "crl_msgs/msg/Observation", &[QosProfile::reliable(10)]).expect("topic");
    let obs = crl_msgs::to_cdr(&crl_msgs::crl_msgs::msg::Observation::default()).expect("cdr");
    for i in 0..5 {
        rec.write("/crl/sim/observation", "crl_msgs/msg/Observation", &obs, T0 + i * 10).expect("w");
    }
    rec.finish().expect("finish");
    assert!(bag.join("run1_0.mcap").exists());
    let y: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(bag.join("metadata.yaml")).expect("yaml")).expect("parse");
    let b = &y["rosbag2_bagfile_information"];
    assert_eq!(b["storage_identifier"].as_str(), Some("mcap"));
    assert_eq!(b["message_count"].as_u64(), Some(5));
    assert_eq!(b["duration"]["nanoseconds"].as_u64(), Some(40));
    assert_eq!(b["starting_time"]["nanoseconds_since_epoch"].as_u64(), Some(T0));
    assert_eq!(b["relative_file_paths"][0].as_str(), Some("run1_0.mcap"));
    let t = &b["topics_with_message_count"][0];
    assert_eq!(t["message_count"].as_u64(), Some(5));
    assert_eq!(t["topic_metadata"]["type"].as_str(), Some("crl_msgs/msg/Observation"));
    assert!(t["topic_metadata"]["offered_qos_profiles"]
        .as_str()
        .is_some_and(|q| q.starts_with("- history: 1\n  depth: 10")));
}

/// The files of a rosbag2 directory, in index order.
fn bag_files(bag: &Path) -> Vec<std::path::PathBuf> {
    let name = bag.file_name().unwrap().to_str().unwrap().to_string();
    (0..).map(|k| bag.join(format!("{name}_{k}.mcap"))).take_while(|p| p.exists()).collect()
}

/// Split by size (rosbag2's `--max-bag-size`): several complete files, each
/// with its summary and every topic's channel; together the messages in
/// order, sequences carrying on; metadata.yaml lists the files and sums.
#[test]
fn rosbag2_split_by_size_keeps_every_message_in_order() {
    let dir = tempfile::tempdir().expect("tmp");
    let bag = dir.path().join("split");
    let clock = Arc::new(ManualClock::new(T0));
    let config = RecorderConfig {
        chunk_size_bytes: 2048,
        max_file_bytes: 8 * 1024,
        compression: record::Compression::None,
        ..Default::default()
    };
    let mut rec = Recorder::create_rosbag2(&bag, config, clock.clone()).expect("bag");
    let mut stream = Stream::new(3, 6);
    let mut written = Vec::new();
    for _ in 0..600 {
        let item = stream.next_item().expect("synth");
        rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr).expect("write");
        written.push((item.topic, item.sample.cdr));
        clock.advance(1_000_000);
    }
    let stats = rec.finish().expect("finish");
    let files = bag_files(&bag);
    assert!(files.len() >= 3, "{} files", files.len());
    let mut read = Vec::new();
    let mut last_seq: BTreeMap<String, u32> = BTreeMap::new();
    let mut topics_first: Option<BTreeSet<String>> = None;
    for f in &files {
        let i = info(f).expect("info");
        assert_eq!(i.source, InfoSource::Summary, "{}: a complete file", f.display());
        // Every file but the last reached the size (checked as its chunks were written).
        if f != files.last().unwrap() {
            assert!(i.file_bytes >= 8 * 1024, "{}: {} bytes", f.display(), i.file_bytes);
        }
        let names: BTreeSet<String> = i.topics.iter().map(|t| t.topic.clone()).collect();
        match &topics_first {
            // A later file declares every topic the earlier ones had.
            Some(first) => assert!(first.is_subset(&names), "{}: topics {names:?}", f.display()),
            None => topics_first = Some(names),
        }
        for (topic, data, _, seq) in read_all(f) {
            if let Some(prev) = last_seq.insert(topic.clone(), seq) {
                assert_eq!(seq, prev + 1, "{topic}: sequence carries on across files");
            }
            read.push((topic, data));
        }
    }
    assert_eq!(read, written);
    assert_eq!(stats.messages, 600);
    let y: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(bag.join("metadata.yaml")).expect("yaml")).expect("parse");
    let b = &y["rosbag2_bagfile_information"];
    assert_eq!(b["message_count"].as_u64(), Some(600));
    let listed: Vec<&str> =
        b["relative_file_paths"].as_sequence().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    let names: Vec<String> = files.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
    assert_eq!(listed, names);
    let per_file: u64 = b["files"].as_sequence().unwrap().iter().map(|f| f["message_count"].as_u64().unwrap()).sum();
    assert_eq!(per_file, 600);
    let per_topic: u64 = b["topics_with_message_count"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|t| t["message_count"].as_u64().unwrap())
        .sum();
    assert_eq!(per_topic, 600);
    assert_eq!(b["duration"]["nanoseconds"].as_u64(), Some(599 * 1_000_000));
    // Repair's metadata (after a crash, from what is on disk) is the same file list.
    let last = info(files.last().unwrap()).expect("info");
    record::rosbag2::write_metadata(&bag, &last).expect("metadata");
    let again: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(bag.join("metadata.yaml")).expect("yaml")).expect("parse");
    assert_eq!(again, y);
}

/// Split by duration (rosbag2's `--max-bag-duration`): no file spans more
/// than the limit; a plain MCAP file refuses to split.
#[test]
fn rosbag2_split_by_duration_and_a_single_file_refuses() {
    let dir = tempfile::tempdir().expect("tmp");
    let bag = dir.path().join("timed");
    let config = RecorderConfig { max_file_duration_nanos: 1_000_000_000, ..Default::default() };
    let mut rec = Recorder::create_rosbag2(&bag, config.clone(), Arc::new(ManualClock::new(T0))).expect("bag");
    let obs = crl_msgs::to_cdr(&crl_msgs::crl_msgs::msg::Observation::default()).expect("cdr");
    // 3.5 s of messages 250 ms apart: files [0, 1), [1, 2), [2, 3), [3, 3.5].
    for k in 0..15u64 {
        rec.write("/crl/sim/observation", "crl_msgs/msg/Observation", &obs, T0 + k * 250_000_000).expect("w");
    }
    assert_eq!(rec.files().len(), 4);
    rec.finish().expect("finish");
    let files = bag_files(&bag);
    let counts: Vec<u64> = files.iter().map(|f| info(f).expect("info").message_count).collect();
    assert_eq!(counts, [4, 4, 4, 3]);
    for f in &files {
        assert!(info(f).unwrap().duration_nanos() < 1_000_000_000);
    }
    let e = Recorder::create(&dir.path().join("one.mcap"), config, Arc::new(ManualClock::new(T0))).unwrap_err();
    assert!(e.to_string().contains("rosbag2 directory"), "{e}");
}
