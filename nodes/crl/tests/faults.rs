//! Faults injected into `crl launch`: nodes SIGKILLed at random points of a
//! short sequence (each point drawn from a seed the test prints), the
//! supervisor restarts them from their state, the sequence completes, and
//! the results are those of a run without faults, to the byte where the
//! method is deterministic.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

mod common;
use common::{json, plain};

/// One graph at a time (as in graph_e2e: on 2 cores two graphs at once
/// starve each other's nodes past their timeouts).
fn one_graph() -> std::sync::MutexGuard<'static, ()> {
    static GRAPH: Mutex<()> = Mutex::new(());
    GRAPH.lock().unwrap_or_else(|e| e.into_inner())
}

/// A `crl launch` whose log (its own and its nodes', one stream) is read as it comes.
struct Launch {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    /// Lines before this one were matched by an earlier [`Launch::wait_for`].
    cursor: usize,
}

impl Launch {
    fn start(config: &Path, out: &Path, domain: u16, extra: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_crl"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .arg("launch")
            .arg(config)
            .arg("--out")
            .arg(out)
            .args(["--domain", &domain.to_string()])
            .args(extra)
            .env("RUST_LOG", "info,rustdds=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let (err, l) = (child.stderr.take().unwrap(), lines.clone());
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                l.lock().unwrap().push(plain(&line));
            }
        });
        Self { child, lines, cursor: 0 }
    }

    fn log(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }

    /// The tail of the log, and every warning and error before it (for a failure message).
    fn report(&self) -> String {
        let log = self.log();
        let bad: Vec<&str> = log.lines().filter(|l| l.contains("WARN") || l.contains("ERROR")).take(40).collect();
        format!("warnings and errors:\n{}\ntail:\n{}", bad.join("\n"), &log[log.len().saturating_sub(5000)..])
    }

    /// Waits (up to 5 min) for the next line, after the last one matched,
    /// that has every one of `parts`.
    fn wait_for(&mut self, parts: &[&str]) {
        let t0 = Instant::now();
        loop {
            let found = {
                let lines = self.lines.lock().unwrap();
                lines
                    .iter()
                    .enumerate()
                    .skip(self.cursor)
                    .find(|(_, l)| parts.iter().all(|p| l.contains(p)))
                    .map(|(k, _)| k)
            };
            if let Some(k) = found {
                self.cursor = k + 1;
                return;
            }
            if let Ok(Some(st)) = self.child.try_wait() {
                panic!("crl launch ended ({st}) before a line with {parts:?}\n{}", self.report());
            }
            assert!(t0.elapsed() < Duration::from_secs(300), "no line with {parts:?} in 5 min\n{}", self.report());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The pid of `node`'s current process, from the supervisor's log.
    fn pid(&self, node: &str) -> u32 {
        let lines = self.lines.lock().unwrap();
        let at = format!("node=\"{node}\"");
        let line = lines
            .iter()
            .rev()
            .find(|l| l.contains(&at) && (l.contains(" started ") || l.contains(" restarted ")) && l.contains("pid="))
            .unwrap_or_else(|| panic!("no pid of {node} in the log"));
        line.split("pid=").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap()
    }

    fn kill(&self, node: &str) {
        let pid = self.pid(node);
        eprintln!("SIGKILL {node} (pid {pid})");
        assert!(Command::new("kill").args(["-KILL", &pid.to_string()]).status().unwrap().success());
    }

    /// Waits (up to 5 min) for the launcher to end: its success, its whole
    /// log, and the report for a failure message.
    fn finish(mut self) -> (bool, String, String) {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                // The reader thread drains what is left of the pipe.
                std::thread::sleep(Duration::from_millis(300));
                return (st.success(), self.log(), self.report());
            }
            if t0.elapsed() > Duration::from_secs(300) {
                let _ = self.child.kill();
                return (false, self.log(), format!("crl launch did not end in 5 min\n{}", self.report()));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// The fault test's config: `base` with a driver that is declared dead after
/// 4 s without an answer (a killed simulator), `extra` appended.
fn config(dir: &Path, base: &str, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(base)).unwrap();
    let p = dir.join("faults.yaml");
    let distiller = if text.contains("method: rnd") { "  - node: {pkg: crl, exec: distiller_node}\n" } else { "" };
    std::fs::write(
        &p,
        format!(
            "{text}{extra}nodes:\n  - node: {{pkg: crl, exec: sim_node}}\n  - node: {{pkg: crl, exec: learner_node, param: [{{name: driver_timeout_secs, value: 4}}]}}\n{distiller}  - node: {{pkg: crl, exec: policy_node}}\n  - node: {{pkg: crl, exec: coordinator_node}}\n"
        ),
    )
    .unwrap();
    p
}

/// Every one of `nodes` was restarted by the supervisor (its log line).
fn assert_restarted(log: &str, nodes: &[&str], report: &str, seed: u64) {
    for node in nodes {
        let restarted = format!("node=\"{node}\"");
        assert!(
            log.lines().any(|x| x.contains(" restarted ") && x.contains(&restarted)),
            "{node} was not restarted (FAULT_SEED={seed})\n{report}"
        );
    }
}

fn digest(d: &Path) -> String {
    let b = std::fs::read(d.join("policy.safetensors")).unwrap();
    transport::bulk::hex(&transport::bulk::sha256(&b))
}

fn pause(rng: &mut rand_chacha::ChaCha8Rng, max_ms: u64) {
    std::thread::sleep(Duration::from_millis(rng.random_range(0..=max_ms)));
}

/// Fine-tuning on PPO (deterministic, and the graph trains what `crl
/// sequence` trains): the simulator killed mid-episode while the learner
/// trains task 0, the policy node while it is evaluated, the coordinator
/// between tasks, the learner in the middle of task 1 (it goes on from its
/// last mid-task state). The sequence completes with each restarted once,
/// and R, the online successes and the deployable policy equal `crl
/// sequence`'s of the same config.
#[test]
fn every_node_kind_killed_once_and_the_results_unchanged() {
    let seed: u64 = std::env::var("FAULT_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(rand::random);
    eprintln!("fault points drawn with FAULT_SEED={seed}");
    let _graph = one_graph();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let extra = "steps_per_task: 6000\n";
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/configs/valid-e2e-tiny-ppo.yaml"))
            .unwrap()
            .replace("method: rnd", "method: finetune")
            .replace("steps_per_task: 1000\n", "")
            .replace("  data: sampled_rollouts\n", "");
    std::fs::write(dir.path().join("base.yaml"), base).unwrap();
    let cfg = config(dir.path(), dir.path().join("base.yaml").to_str().unwrap(), extra);
    let out = dir.path().join("faulted");
    let mut l = Launch::start(&cfg, &out, 228, &[]);
    l.wait_for(&["task start", "index=0"]);
    l.wait_for(&["driver engaged", "to=/crl/learner"]);
    pause(&mut rng, 1500);
    l.kill("sim_node");
    // The policy node, while it drives the evaluation of task 0's row.
    l.wait_for(&["driver engaged", "to=/crl/policy"]);
    pause(&mut rng, 300);
    l.kill("policy_node");
    l.wait_for(&["row of R"]);
    l.kill("coordinator_node");
    l.wait_for(&["task start", "index=1"]);
    // After its first mid-task state of task 1 (every 1000 steps here).
    l.wait_for(&["mid-task state kept", "task=1"]);
    pause(&mut rng, 1000);
    l.kill("learner_node");
    let (ok, log, report) = l.finish();
    assert!(ok, "crl launch with faults failed (FAULT_SEED={seed})\n{report}");
    assert_restarted(&log, &["sim_node", "policy_node", "coordinator_node", "learner_node"], &report, seed);
    assert!(
        log.contains("task 1 resumes from its mid-task state"),
        "the restarted learner went on from its mid-task state (FAULT_SEED={seed})\n{report}"
    );
    let seq = dir.path().join("seq");
    let s = Command::new(env!("CARGO_BIN_EXE_crl")).arg("sequence").arg(&cfg).arg("--out").arg(&seq).output().unwrap();
    assert!(s.status.success(), "crl sequence: {}", String::from_utf8_lossy(&s.stderr));
    let (r, rs) = (json(&out.join("R.json")), json(&seq.join("R.json")));
    assert_eq!(r["completed"], 2, "{r}");
    assert_eq!(
        (&r["R"], &r["online_final"]),
        (&rs["R"], &rs["online_final"]),
        "faulted graph vs in-process (FAULT_SEED={seed})"
    );
    assert_eq!(digest(&out), digest(&seq), "the deployable policy (FAULT_SEED={seed})");
}

/// R&D on SAC: the distiller killed while it distils task 1 and the
/// recorder while it writes; then the whole graph killed after task 0 and
/// continued with `--resume`. Both complete with the success matrix and the
/// deployable policy of an uninterrupted graph run; the restarted recorder
/// wrote a second file; a resume with another config is refused.
#[test]
fn distiller_recorder_and_whole_graph_killed() {
    let seed: u64 = std::env::var("FAULT_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(rand::random);
    eprintln!("fault points drawn with FAULT_SEED={seed}");
    let _graph = one_graph();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    // Distillation long enough to be killed in the middle of.
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/configs/valid-e2e-tiny.yaml"))
        .unwrap()
        .replace("  epochs: 2\n", "  epochs: 400\n");
    std::fs::write(dir.path().join("base.yaml"), base).unwrap();
    let cfg = config(dir.path(), dir.path().join("base.yaml").to_str().unwrap(), "");

    let clean = dir.path().join("clean");
    let (ok, log, report) = Launch::start(&cfg, &clean, 229, &[]).finish();
    assert!(ok, "the run without faults failed\n{report}");
    // A clean stop is quiet: no RustDDS teardown errors from any process.
    assert!(!log.contains("Cannot remove"), "teardown errors on a clean stop\n{report}");

    let out = dir.path().join("faulted");
    let mcap = dir.path().join("session.mcap");
    let mut l = Launch::start(&cfg, &out, 230, &["--record", mcap.to_str().unwrap()]);
    l.wait_for(&["task start", "index=0"]);
    pause(&mut rng, 2000);
    l.kill("recorder_node");
    l.wait_for(&["task start", "index=1"]);
    l.wait_for(&["trained", "online="]);
    // Distilling task 1 takes ~8 s here (400 epochs).
    pause(&mut rng, 3000);
    l.kill("distiller_node");
    let (ok, log, report) = l.finish();
    assert!(ok, "crl launch with faults failed (FAULT_SEED={seed})\n{report}");
    assert!(
        log.lines().any(|x| x.contains("trying again") && x.contains("distilling button-press")),
        "the distillation was interrupted and redone (FAULT_SEED={seed})\n{report}"
    );
    assert_restarted(&log, &["recorder_node", "distiller_node"], &report, seed);
    let (r, rc) = (json(&out.join("R.json")), json(&clean.join("R.json")));
    assert_eq!(r["completed"], 2, "{r}");
    assert_eq!((&r["R"], &r["online_final"]), (&rc["R"], &rc["online_final"]), "FAULT_SEED={seed}\n{report}");
    assert_eq!(digest(&out), digest(&clean), "the deployable policy (FAULT_SEED={seed})");
    let second = dir.path().join("session.restart1.mcap");
    assert!(second.exists(), "the restarted recorder's file\n{report}");
    // The killed recorder's file: what it had written is recovered.
    let rep = Command::new(env!("CARGO_BIN_EXE_crl")).args(["bag", "repair"]).arg(&mcap).output().unwrap();
    assert!(rep.status.success(), "crl bag repair of the killed recorder's file: {}", common::text(&rep));

    // The whole graph killed after task 0 (launcher and nodes at once), then resumed.
    let out = dir.path().join("resumed");
    let mut l = Launch::start(&cfg, &out, 231, &[]);
    l.wait_for(&["position kept", "completed=1"]);
    let pids: Vec<u32> = ["sim_node", "learner_node", "distiller_node", "policy_node", "coordinator_node"]
        .iter()
        .map(|n| l.pid(n))
        .chain([l.child.id()])
        .collect();
    for p in pids {
        let _ = Command::new("kill").args(["-KILL", &p.to_string()]).status();
    }
    let _ = l.child.wait();
    let refused = Command::new(env!("CARGO_BIN_EXE_crl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["launch", "tests/configs/valid-e2e-tiny-ppo.yaml", "--resume", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && e.contains("--resume"), "a resume with another config: {e}");
    let (ok, log, report) = Launch::start(&cfg, &out, 232, &["--resume"]).finish();
    assert!(ok, "crl launch --resume failed\n{report}");
    assert!(log.contains("resuming after task 1"), "{report}");
    let r = json(&out.join("R.json"));
    assert_eq!((&r["R"], &r["online_final"]), (&rc["R"], &rc["online_final"]), "resumed vs uninterrupted\n{report}");
    assert_eq!(digest(&out), digest(&clean), "the deployable policy after --resume");
}
