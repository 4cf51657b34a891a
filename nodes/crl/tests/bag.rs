//! `crl bag` on a rosbag2 directory the recorder split into several files:
//! `info` shows every file, `play` plays them all in order (and again with
//! `--loop`), `repair` completes a cut last file and lists every file in
//! `metadata.yaml` again.
mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;

use common::{crl, text};
use record::synth::Stream;
use record::{ManualClock, Recorder, RecorderConfig};

/// A bag of 300 synthetic messages split into several files; (topic, type) in order.
fn split_bag(bag: &Path) -> Vec<(String, String)> {
    let clock = Arc::new(ManualClock::new(1_700_000_000_000_000_000));
    let config = RecorderConfig {
        chunk_size_bytes: 2048,
        max_file_bytes: 8 * 1024,
        compression: record::Compression::None,
        ..Default::default()
    };
    let mut rec = Recorder::create_rosbag2(bag, config, clock.clone()).unwrap();
    let mut stream = Stream::new(11, 6);
    let mut out = Vec::new();
    for _ in 0..300 {
        let item = stream.next_item().unwrap();
        rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr).unwrap();
        out.push((item.topic, item.sample.type_name.to_string()));
        clock.advance(1_000_000);
    }
    rec.finish().unwrap();
    out
}

/// (topic, type) of `crl bag play --dry-run` lines.
fn played(line: &str) -> (String, String) {
    let mut w = line.split_whitespace().skip(1);
    (w.next().unwrap_or_default().to_string(), w.next().unwrap_or_default().to_string())
}

#[test]
fn info_play_loop_and_repair_take_every_file_of_a_split_bag() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("split");
    let written = split_bag(&bag);
    let files = record::rosbag2::files_of(&bag).unwrap();
    assert!(files.len() >= 3, "{} files", files.len());

    let o = crl().args(["bag", "info"]).arg(&bag).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(&format!("== file {} of {} ==", files.len(), files.len())), "{out}");
    let o = crl().args(["bag", "info", "--json"]).arg(&bag).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let counts: u64 = v.as_array().unwrap().iter().map(|i| i["message_count"].as_u64().unwrap()).sum();
    assert_eq!(counts, 300);

    let o = crl().args(["bag", "play", "--dry-run", "--fast"]).arg(&bag).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let lines: Vec<(String, String)> = String::from_utf8_lossy(&o.stdout).lines().map(played).collect();
    assert_eq!(lines, written, "every file, in order");

    // --loop: from the first file again after the last, until stopped.
    let mut child = crl()
        .args(["bag", "play", "--dry-run", "--fast", "--loop"])
        .arg(&bag)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut got = Vec::new();
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        got.push(played(&line.unwrap()));
        if got.len() == 650 {
            break;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(got.len(), 650, "it went on");
    assert_eq!(&got[300..600], &written[..], "the second pass is the first");
    assert_eq!(&got[600..], &written[..50]);

    // A recorder killed mid-file: the last file cut, no metadata.yaml.
    let last = files.last().unwrap();
    let before_last: u64 = files[..files.len() - 1].iter().map(|f| record::info(f).unwrap().message_count).sum();
    let bytes = std::fs::read(last).unwrap();
    std::fs::write(last, &bytes[..bytes.len() * 2 / 3]).unwrap();
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    assert_eq!(record::rosbag2::files_of(&bag).unwrap(), files, "found without metadata.yaml");
    let o = crl().args(["bag", "repair"]).arg(&bag).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for f in &files {
        assert!(record::info(f).unwrap().has_summary, "{}", f.display());
    }
    assert_eq!(record::rosbag2::files_of(&bag).unwrap(), files, "metadata.yaml lists every file again");
    let o = crl().args(["bag", "play", "--dry-run", "--fast"]).arg(&bag).output().unwrap();
    let lines: Vec<(String, String)> = String::from_utf8_lossy(&o.stdout).lines().map(played).collect();
    // The complete files whole, of the cut one what its complete chunks hold.
    assert!(written.starts_with(&lines) && lines.len() as u64 >= before_last, "{} messages", lines.len());
}
