//! The whole node graph secured with DDS Security, end to end: `crl security
//! create-keystore --graph` makes the keystore (a CA, signed governance, an
//! enclave per node with its permissions), and `crl launch` of a short R&D
//! sequence (PPO, two tasks) runs with every node and the launcher secured
//! (`ROS_SECURITY_ENABLE`, `ROS_SECURITY_KEYSTORE`, `ROS_SECURITY_STRATEGY=Enforce`).
//! It must end, every node must have started secured, and R and the deployable
//! policy (SHA-256) must equal the same graph's unsecured run: authentication
//! and access control change who may talk, not what is said.
//!
//! Only with the security build (`cargo test -p crl --features security --test
//! secure_graph`, which `scripts/test.sh` runs); empty otherwise.
#![cfg(feature = "security")]

mod common;
use common::{crl, plain, text};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

const CONFIG: &str = "tests/configs/valid-e2e-tiny-ppo.yaml";

/// The graph's nodes, as their `node started` lines name them.
const NODES: [&str; 5] = ["/crl/sim", "/crl/learner", "/crl/distiller", "/crl/policy", "/crl/coordinator"];

/// A launch that did not end in time (its log's tail).
struct Hung(String);

/// `crl launch CONFIG` into `out`, secured with `keys` if given; bounded in
/// time: a launch that has not ended in 2 minutes (it takes ~30 s) is stopped
/// and returned as [`Hung`]; one that fails panics with its log. Returns the log.
fn launch(out: &Path, domain: u16, keys: Option<&Path>) -> Result<String, Hung> {
    let log_path = out.with_extension("log");
    let log = std::fs::File::create(&log_path).expect("log file");
    let mut c = crl();
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["launch", CONFIG, "--domain", &domain.to_string(), "--out"])
        .arg(out)
        .env("RUST_LOG", "info")
        .stdout(Stdio::from(log.try_clone().expect("log")))
        .stderr(Stdio::from(log));
    if let Some(k) = keys {
        c.env("ROS_SECURITY_ENABLE", "true").env("ROS_SECURITY_KEYSTORE", k).env("ROS_SECURITY_STRATEGY", "Enforce");
    } else {
        c.env_remove("ROS_SECURITY_ENABLE");
    }
    let mut child = c.spawn().expect("crl launch");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if t0.elapsed() > Duration::from_secs(120) {
            // SIGTERM: the launcher stops its nodes; then whatever is left.
            let _ = std::process::Command::new("kill").arg(child.id().to_string()).status();
            std::thread::sleep(Duration::from_secs(10));
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::process::Command::new("pkill").arg("-KILL").arg("-f").arg(out).status();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let text = plain(&std::fs::read_to_string(&log_path).unwrap_or_default());
    let tail: String = text.lines().rev().take(60).collect::<Vec<_>>().into_iter().rev().collect::<Vec<_>>().join("\n");
    let mode = if keys.is_some() { "secured" } else { "unsecured" };
    match status {
        Some(s) if s.success() => Ok(text),
        Some(s) => panic!("crl launch ({mode}) failed: {s}\n{tail}"),
        None => Err(Hung(format!("crl launch ({mode}) did not end in 2 min\n{tail}"))),
    }
}

fn sha256(p: &Path) -> String {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    transport::bulk::hex(&transport::bulk::sha256(&b))
}

fn r_matrix(out: &Path) -> serde_json::Value {
    common::json(&out.join("R.json"))["R"].clone()
}

#[test]
fn the_secured_graph_runs_a_sequence_end_to_end_with_the_unsecured_result() {
    let dir = tempfile::tempdir().expect("tmp");
    let keys = dir.path().join("keys");
    let o = crl().args(["security", "create-keystore"]).arg(&keys).arg("--graph").output().expect("crl security");
    assert!(o.status.success(), "{}", text(&o));

    // RustDDS 0.15.1's security plugins can hang a secured graph for good (its
    // plugin lock held by one thread while another waits: "I need my lock!!"
    // in the log; 0 of 14 runs of `scripts/bench/secure_graph.sh` on 2026-12-24, 1 of 2
    // in an earlier session). A hang is tried once more, and said; a second
    // hang, a failure or a different result fails the test.
    let mut secured = dir.path().join("secured");
    let log = match launch(&secured, 202, Some(&keys)) {
        Ok(log) => log,
        Err(Hung(first)) => {
            eprintln!("the secured graph hung once (trying again):\n{first}");
            secured = dir.path().join("secured-again");
            launch(&secured, 204, Some(&keys)).unwrap_or_else(|Hung(second)| panic!("hung twice:\n{second}"))
        }
    };
    // Every node started secured, with its own enclave.
    for n in NODES {
        let line = log
            .lines()
            .find(|l| l.contains("node started") && l.contains(&format!("node={n} ")))
            .unwrap_or_else(|| panic!("no `node started` line of {n}\n{log}"));
        let enclave = format!("enclaves{n}");
        assert!(line.contains("secured=Some(") && line.contains(&enclave), "{n} not secured with its enclave: {line}");
    }

    let plain_run = dir.path().join("unsecured");
    let log = launch(&plain_run, 203, None).unwrap_or_else(|Hung(h)| panic!("{h}"));
    assert!(log.lines().filter(|l| l.contains("node started")).all(|l| l.contains("secured=None")), "{log}");

    assert_eq!(r_matrix(&secured), r_matrix(&plain_run), "R");
    assert_eq!(
        sha256(&secured.join("policy.safetensors")),
        sha256(&plain_run.join("policy.safetensors")),
        "the deployable policy"
    );
}
