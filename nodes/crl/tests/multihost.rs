//! The node graph across hosts: `crl launch` with a launch file that places
//! nodes on named hosts (`hosts:` + each node's `host:`), here four network
//! namespaces joined by one bridge (`scripts/test-hosts.sh`; root needed),
//! DDS discovery by multicast across them.
//! - sim on one host, learner on another, distiller and policy on a third,
//!   recorder and coordinator on a fourth: the sequence completes with the
//!   same R as the whole graph on one host, and the recording holds every
//!   topic of the graph.
//! - Isolation: two graphs at once on the same hosts and wire, in two DDS
//!   domains, never meet: each gets the one-host R and records only its own
//!   messages.
//! - A lossy link: the same graph split over two hosts that each drop 10% of
//!   the UDP packets they receive (nftables `numgen random`) ends with the R
//!   and the deployable policy (SHA-256) of the lossless run: the bulk
//!   transfers arrive intact and the lockstep loses no step.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

/// One test at a time: each runs one or two six-node graphs on 2 cores.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static M: Mutex<()> = Mutex::new(());
    M.lock().unwrap_or_else(|e| e.into_inner())
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Network namespaces `<prefix>-h1..h4` and their switch, removed on drop.
struct Hosts {
    prefix: String,
}

impl Hosts {
    fn up(name: &str, subnet: u8) -> Hosts {
        let prefix = format!("crl{}-{name}", std::process::id());
        let o = Command::new(root().join("scripts/test-hosts.sh"))
            .args(["up", &prefix, "4", &subnet.to_string()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "creating test hosts (needs root and iproute2): {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        Hosts { prefix }
    }

    /// Host `h` drops a random `pct`% of the UDP packets it receives (nftables).
    fn loss(&self, h: &str, pct: u32) {
        let o = Command::new(root().join("scripts/test-hosts.sh"))
            .args(["loss", &self.prefix, h, &pct.to_string()])
            .output()
            .unwrap();
        assert!(o.status.success(), "nftables loss rule (needs nftables): {}", String::from_utf8_lossy(&o.stderr));
    }

    /// UDP packets host `h` dropped so far.
    fn dropped(&self, h: &str) -> u64 {
        let o = Command::new("ip")
            .args(["netns", "exec", &format!("{}-{h}", self.prefix), "nft", "list", "table", "inet", "crl_loss"])
            .output()
            .unwrap();
        let t = String::from_utf8_lossy(&o.stdout).to_string();
        t.split("packets ").nth(1).and_then(|x| x.split(' ').next()).and_then(|n| n.parse().ok()).unwrap_or(0)
    }

    /// The `hosts:` section naming them h1..h4.
    fn yaml(&self) -> String {
        (1..=4).map(|i| format!("  h{i}: {{exec_prefix: [ip, netns, exec, {}-h{i}]}}\n", self.prefix)).collect()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        let _ = Command::new(root().join("scripts/test-hosts.sh")).args(["down", &self.prefix]).status();
    }
}

const BASE: &str = "name: e2e-tiny-hosts
tasks: [reach, button-press]
method: rnd
algo: sac
steps_per_task: 1200
seed: 3
eval_every_steps: 1200
eval_episodes: 1
sac:
  warmup_steps: 600
  update_every_steps: 100
distill:
  data_size: 1200
  epochs: 2
  expert_states_per_task: 500
";

/// The launch file: the graph with a recorder, each node on `place[i]` (None: this host).
fn config(dir: &Path, hosts: Option<&Hosts>, place: [&str; 6], mcap: &Path) -> PathBuf {
    let mut y = BASE.to_string();
    if let Some(h) = hosts {
        y.push_str("hosts:\n");
        y.push_str(&h.yaml());
    }
    y.push_str("nodes:\n");
    let nodes = ["sim_node", "learner_node", "distiller_node", "policy_node", "recorder_node", "coordinator_node"];
    for (n, h) in nodes.iter().zip(place) {
        let host = if hosts.is_some() { format!(", host: {h}") } else { String::new() };
        let param = if *n == "recorder_node" {
            format!(", param: [{{name: output, value: {}}}]", mcap.display())
        } else {
            String::new()
        };
        y.push_str(&format!("  - node: {{pkg: crl, exec: {n}{host}{param}}}\n"));
    }
    let p = dir.join(format!("launch-{}.yaml", mcap.file_stem().unwrap().to_string_lossy()));
    std::fs::write(&p, y).unwrap();
    p
}

fn launch(config: &Path, out: &Path, domain: u16) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_crl"))
        .arg("launch")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(["--domain", &domain.to_string()])
        .env("RUST_LOG", "info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn finished(o: Output, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    let errors: Vec<&str> = err.lines().filter(|l| l.contains("rror") && !l.contains("rustdds")).take(20).collect();
    assert!(
        o.status.success(),
        "{what}: crl launch failed ({}):\n{}\n...{}",
        o.status,
        errors.join("\n"),
        &err[err.len().saturating_sub(3000)..]
    );
}

/// R and what completed.
fn results(out: &Path) -> serde_json::Value {
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("R.json")).unwrap()).unwrap();
    assert_eq!(r["completed"], 2, "{r}");
    serde_json::json!({"R": r["R"], "online_final": r["online_final"]})
}

/// `topic -> messages` of a recording (`crl bag info`).
fn topics(mcap: &Path) -> std::collections::BTreeMap<String, u64> {
    let o = Command::new(env!("CARGO_BIN_EXE_crl")).args(["bag", "info"]).arg(mcap).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("damaged chunks: 0"), "{text}");
    text.lines()
        .filter(|l| l.starts_with('/'))
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (w[0].to_string(), w[w.len() - 1].parse().unwrap())
        })
        .collect()
}

/// The topics of one graph's run that must carry messages, and how many
/// where the count is fixed by the config. (Lockstep counts are not: a late
/// answer makes the learner or policy node send a step again and the driver
/// answer it again, both recorded.)
fn check_recording(t: &std::collections::BTreeMap<String, u64>, what: &str, lossless: bool) {
    for topic in [
        "/crl/sim/observation",
        "/crl/sim/action",
        "/crl/sim/ee_pose",
        "/joint_states",
        "/clock",
        "/crl/learner/online_actor",
        "/crl/learner/distill_data",
        "/crl/distiller/offline_actor",
    ] {
        assert!(t.get(topic).copied().unwrap_or(0) > 0, "{what}: nothing recorded on {topic}: {t:?}");
    }
    // One result and one progress message per task, one offline actor per distillation.
    for (topic, n) in [("/crl/coordinator/results", 2), ("/crl/learner/progress", 2), ("/crl/distiller/policy_info", 2)]
    {
        assert_eq!(t.get(topic).copied(), Some(n), "{what}: {topic}: {t:?}");
    }
    // Every step and reset has its pose and joint state (best-effort sensor
    // streams: some are lost on a lossy link).
    if lossless {
        assert_eq!(t["/crl/sim/ee_pose"], t["/joint_states"], "{what}: {t:?}");
        assert!(t["/crl/sim/observation"] >= t["/crl/sim/ee_pose"], "{what}: {t:?}");
    }
    // 2 x 1200 training steps at least, plus the evaluations.
    assert!(t["/crl/sim/action"] >= 2400, "{what}: {t:?}");
}

const PLACE: [&str; 6] = ["h1", "h2", "h3", "h3", "h4", "h4"];

#[test]
fn graph_across_four_hosts_equals_one_host() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The reference: every node on this host.
    let local_cfg = config(d, None, PLACE, &d.join("local.mcap"));
    let local = launch(&local_cfg, &d.join("local"), 220).wait_with_output().unwrap();
    let pl = poses_published(&local);
    finished(local, "one host");
    let hosts = Hosts::up("four", 78);
    let cfg = config(d, Some(&hosts), PLACE, &d.join("hosts.mcap"));
    let o = launch(&cfg, &d.join("hosts"), 221).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let ph = poses_published(&o);
    finished(o, "four hosts");
    for (n, h) in ["sim_node", "learner_node", "distiller_node", "policy_node", "recorder_node"].iter().zip(PLACE) {
        assert!(
            err.lines().any(|l| l.contains("started") && l.contains(n) && l.contains(&format!("\"{h}\""))),
            "{n} not started on {h}"
        );
    }
    assert_eq!(results(&d.join("hosts")), results(&d.join("local")), "R across hosts differs from one host");
    let (th, tl) = (topics(&d.join("hosts.mcap")), topics(&d.join("local.mcap")));
    check_recording(&th, "four hosts", true);
    check_recording(&tl, "one host", true);
    // The resets and steps the driver took (each has one pose) are fixed by the
    // config; each recording holds its driver's poses, bar a late match's first ones.
    assert_eq!(ph, pl, "four hosts {th:?}, one host {tl:?}");
    own_poses(&th, ph, "four hosts");
    own_poses(&tl, pl, "one host");
}

#[test]
fn two_graphs_in_two_domains_on_one_network_never_meet() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hosts = Hosts::up("iso", 79);
    // Both graphs on the same four hosts, at the same time.
    let a = launch(&config(d, Some(&hosts), PLACE, &d.join("a.mcap")), &d.join("a"), 222);
    let b =
        launch(&config(d, Some(&hosts), ["h4", "h3", "h2", "h2", "h1", "h1"], &d.join("b.mcap")), &d.join("b"), 223);
    let (oa, ob) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (pa, pb) = (poses_published(&oa), poses_published(&ob));
    finished(oa, "graph a");
    finished(ob, "graph b");
    // One graph's sequence is deterministic: had either seen the other's
    // actions, observations or weights, its R or its counts would differ.
    assert_eq!(results(&d.join("a")), results(&d.join("b")));
    assert_eq!(pa, pb, "one config: the same number of resets and steps");
    let (ta, tb) = (topics(&d.join("a.mcap")), topics(&d.join("b.mcap")));
    check_recording(&ta, "graph a", true);
    check_recording(&tb, "graph b", true);
    // Each recorded only its own driver's poses: a recording that took the
    // other graph's too would hold about twice as many.
    own_poses(&ta, pa, "graph a");
    own_poses(&tb, pb, "graph b");
}

/// A recording holds its driver's poses (one per reset and step): never more
/// than the driver published, and all but the first few a recorder that
/// matched the driver late misses (volatile topics; seen: 132 of 6915 under
/// load), so the count is a bound, not an equality.
fn own_poses(t: &std::collections::BTreeMap<String, u64>, published: u64, what: &str) {
    let got = t["/crl/sim/ee_pose"];
    assert!(
        got <= published && got * 10 >= published * 9,
        "{what}: {got} poses recorded of {published} published: {t:?}"
    );
}

/// Poses the graph's driver published: one per reset and one per step (its
/// `SimStats`, logged by the sim node when it stops).
fn poses_published(o: &Output) -> u64 {
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err.lines().rev().find(|l| l.contains("SimStats { steps: ")).unwrap_or_else(|| {
        panic!("no SimStats in the log:\n...{}", &err[err.len().saturating_sub(3000)..]);
    });
    let field = |name: &str| -> u64 {
        let at = line.find(name).unwrap_or_else(|| panic!("{name} in {line}")) + name.len();
        line[at..].chars().take_while(char::is_ascii_digit).collect::<String>().parse().unwrap()
    };
    field("SimStats { steps: ") + field(", resets: ")
}

/// R and the deployable policy's SHA-256.
fn outcome(out: &Path) -> (serde_json::Value, String) {
    let b = std::fs::read(out.join("policy.safetensors")).unwrap();
    (results(out), transport::bulk::hex(&transport::bulk::sha256(&b)))
}

#[test]
fn a_lossy_link_changes_nothing_but_the_speed() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hosts = Hosts::up("loss", 80);
    // sim and distiller on h1; learner, policy, coordinator (and recorder) on
    // h2: every lockstep step and every bulk transfer crosses the link.
    let place = ["h1", "h2", "h1", "h2", "h2", "h2"];
    let cfg = |name: &str| config(d, Some(&hosts), place, &d.join(format!("{name}.mcap")));
    let (clean_cfg, lossy_cfg) = (cfg("clean"), cfg("lossy"));
    let t0 = std::time::Instant::now();
    finished(launch(&clean_cfg, &d.join("clean"), 224).wait_with_output().unwrap(), "lossless link");
    let clean_s = t0.elapsed().as_secs_f64();
    hosts.loss("h1", 10);
    hosts.loss("h2", 10);
    let t0 = std::time::Instant::now();
    finished(launch(&lossy_cfg, &d.join("lossy"), 225).wait_with_output().unwrap(), "10% loss");
    let lossy_s = t0.elapsed().as_secs_f64();
    let dropped = (hosts.dropped("h1"), hosts.dropped("h2"));
    assert!(dropped.0 > 100 && dropped.1 > 100, "the link did drop packets: {dropped:?}");
    assert_eq!(outcome(&d.join("lossy")), outcome(&d.join("clean")), "a lossy link changed the run");
    let (tl, tc) = (topics(&d.join("lossy.mcap")), topics(&d.join("clean.mcap")));
    check_recording(&tl, "lossy link", false);
    check_recording(&tc, "lossless link", true);
    eprintln!(
        "lossless {clean_s:.0} s, 10% loss {lossy_s:.0} s ({:?} packets dropped); sim/action {} vs {}",
        dropped, tc["/crl/sim/action"], tl["/crl/sim/action"]
    );
}
