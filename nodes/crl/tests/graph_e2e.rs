//! The whole node graph (sim, learner, distiller, policy, coordinator) over
//! DDS on a tiny budget, once inside one process (`crl run`) and once as
//! supervised processes (`crl launch`); both must leave a complete results
//! directory with a 2x2 success matrix whose cells are success rates.

use std::path::Path;
use std::process::Command;
use std::sync::{Mutex, MutexGuard};

mod common;
use common::plain;

/// One graph at a time: each is six DDS nodes with their own timeouts, and on
/// a 2-core machine several at once (with the rest of the suite) can starve a
/// node past them. Serialising costs little and keeps the tests about the graph.
fn one_graph() -> MutexGuard<'static, ()> {
    static GRAPH: Mutex<()> = Mutex::new(());
    GRAPH.lock().unwrap_or_else(|e| e.into_inner())
}

fn check_results(out: &Path) {
    check_results_of(out, 1200);
}

fn check_results_of(out: &Path, steps: u64) {
    for f in ["config.json", "R.json", "R.csv", "summary.json", "summary.md", "R.png", "success_curves.png"] {
        assert!(out.join(f).exists(), "{f} missing in {}", out.display());
    }
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("R.json")).unwrap()).unwrap();
    let rows = r["R"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{r}");
    for row in rows {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), 2);
        assert!(row.iter().all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap())), "{r}");
    }
    assert_eq!(r["completed"], 2);
    assert_eq!(r["online_final"].as_array().unwrap().len(), 2);
    // R&D: the online learners are the single-task references, so NT is a number.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["summary"]["negative_transfer"].is_number(), "{s}");
    assert!(s["summary"]["forgetting"].is_number(), "{s}");
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["method"], "rnd");
    assert_eq!(cfg["steps_per_task"], steps);
}

/// For a failure message: every error line (a node's reason is often far
/// from the tail), then the tail.
fn error_lines(err: &str) -> String {
    let errors: Vec<&str> = err.lines().filter(|l| l.contains("rror") && !l.contains("rustdds")).take(20).collect();
    format!("errors:\n{}\ntail:\n{}", errors.join("\n"), &err[err.len().saturating_sub(4000)..])
}

fn crl(sub: &str, out: &Path, domain: u16) -> std::process::Output {
    crl_with(sub, "tests/configs/valid-e2e-tiny.yaml", out, domain)
}

fn crl_with(sub: &str, config: &str, out: &Path, domain: u16) -> std::process::Output {
    crl_with_args(sub, config, out, domain, &[])
}

fn crl_with_args(sub: &str, config: &str, out: &Path, domain: u16, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_crl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([sub, config, "--out"])
        .arg(out)
        .args(["--domain", &domain.to_string()])
        .args(extra)
        .env("RUST_LOG", "info")
        .output()
        .unwrap()
}

#[test]
fn graph_in_one_process() {
    let _graph = one_graph();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = crl("run", &out, 181);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "crl run failed: {}\n{}", o.status, &err[err.len().saturating_sub(4000)..]);
    check_results(&out);
    // Progress went through the learner and the distiller really distilled task 2.
    assert!(err.contains("task trained") && err.contains("distilled"), "{}", &err[err.len().saturating_sub(3000)..]);
}

/// R&D on PPO through the graph: PPO's rollout updates in the learner node,
/// distillation data sampled through the driver, PPO's policy distilled.
#[test]
fn graph_runs_ppo() {
    let _graph = one_graph();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ppo");
    let o = crl_with("run", "tests/configs/valid-e2e-tiny-ppo.yaml", &out, 185);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "crl run (ppo) failed: {}\n{}", o.status, &err[err.len().saturating_sub(4000)..]);
    check_results_of(&out, 1000);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["algo"], "ppo");
    assert!(err.contains("distilled"), "{}", &err[err.len().saturating_sub(3000)..]);
}

/// `crl launch`: the graph as supervised processes, as the launch file's
/// `nodes` section declares it.
#[test]
fn graph_as_processes() {
    let _graph = one_graph();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("launch");
    // The graph as the launch file declares it (`nodes`), the policy node renamed.
    let o = crl_with("launch", "tests/configs/valid-e2e-tiny-nodes.yaml", &out, 182);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "crl launch failed: {}\n{}", o.status, error_lines(&err));
    check_results(&out);
}

/// A config the graph cannot run is refused before any node starts.
#[test]
fn graph_refuses_bad_configs() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.yaml");
    std::fs::write(&bad, "name: x\ntasks: [reach, no-such-task]\nmethod: rnd\nalgo: sac\nsteps_per_task: 10\n")
        .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_crl")).arg("run").arg(&bad).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("tasks[1]") && err.contains("no-such-task"), "{err}");
    std::fs::write(&bad, "name: x\ntasks: [reach]\nmethod: ewc\nalgo: sac\nsteps_per_task: 10\nshared_head: true\n")
        .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_crl")).arg("run").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("shared_head") && err.contains("crl sequence"), "{err}");
}

/// The benchmarks run end to end and print their same-run ratios (numbers
/// are not asserted: this is a 2-core CI machine running other tests).
#[test]
fn benchmarks_print_their_ratios() {
    let _graph = one_graph();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("graph.json");
    let o = Command::new(env!("CARGO_BIN_EXE_crl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["bench", "graph", "tests/configs/valid-e2e-tiny.yaml", "--steps", "800", "--num-envs", "4"])
        .args(["--domain", "183", "--out"])
        .arg(&json)
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "crl bench graph: {}\n{out}\n{}", o.status, &err[err.len().saturating_sub(3000)..]);
    assert!(out.contains("ratio graph / inprocess") && out.contains("ratio graph+recorder / graph"), "{out}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let med = j["median_steps_per_sec"].as_array().unwrap();
    assert_eq!(med.len(), 3, "{j}");
    assert!(med.iter().all(|v| v.as_f64().unwrap() > 0.0), "{j}");
    assert!(j["recorded_messages"][0].as_u64().unwrap() > 200, "the recorder recorded the run: {j}");
    // The batched contract's messages (one per step of the 4 envs) are recorded too.
    let batches = j["recorded_topics"]["/crl/sim/observation_batch"].as_u64().unwrap_or(0);
    assert!(batches >= 200, "observation batches recorded: {}", j["recorded_topics"]);
    assert!(j["recorded_topics"]["/crl/sim/action_batch"].as_u64().unwrap_or(0) >= 200, "{}", j["recorded_topics"]);

    let o = Command::new(env!("CARGO_BIN_EXE_crl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["bench", "act", "--config", "tests/configs/valid-e2e-tiny.yaml", "--calls", "300", "--domain", "184"])
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "crl bench act: {}\n{out}\n{}", o.status, &err[err.len().saturating_sub(3000)..]);
    assert!(out.contains("policy node  p50") && out.contains("ratio policy/echo"), "{out}");
}

/// The graph trains what `crl sequence` trains: the same config through the
/// node graph (lockstep over DDS) and in-process gives the same success
/// matrix and the same deployable policy, byte for byte (`policy.safetensors`,
/// written by the coordinator from the policy node's weights topic). One
/// rollout loop (`rl::rollout`) and one run-level RNG stream
/// (`continual::runner::run_rng`, drawn at the same points) make it so.
/// Covers the baselines, whose method step runs in the learner node: EWC's
/// Fisher, ClonEx's exploration and cloning data, P&C's lateral column and
/// compression (SAC), BC's cloning data and fine-tuning (PPO), and the
/// batched driver contract (`num_envs` > 1: the training loop overlaps two
/// halves of the slots, one exchange per half-step, acting for one half
/// while the other steps; against as many env copies stepped one after the
/// other in-process). R&D is not
/// in it: the distiller node draws its minibatches from its own stream, the
/// in-process runner from the run-level one (FIDELITY.md, "Graph and
/// in-process").
#[test]
fn graph_equals_in_process() {
    let _graph = one_graph();
    let dir = tempfile::tempdir().unwrap();
    let read = |f: &str| std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(f)).unwrap();
    let (sac, ppo) = (read("tests/configs/valid-e2e-tiny.yaml"), read("tests/configs/valid-e2e-tiny-ppo.yaml"));
    let ppo = ppo.replace("  data: sampled_rollouts\n", "");
    let cases = [
        (&sac, "ewc", "ewc:\n  fisher_states: 300\n  fisher_batch: 20\n"),
        (&sac, "clonex", "clonex:\n  states_per_task: 300\n  exploration_steps: 500\n"),
        (&sac, "pandc", "pandc:\n  compression_steps: 50\n  fisher_states: 200\n"),
        (&ppo, "bc", ""),
        (&ppo, "finetune", ""),
        // The batched driver contract against in-process copies of the env.
        // Evaluations there play a repeated deterministic episode once (2 of 3
        // played, on two slots at once in the learner), as in-process.
        (&ppo, "finetune", "num_envs: 5\neval_episodes: 3\n"),
        // Two drivers (sim nodes) stepping their halves of the slots at once.
        (&sac, "pandc", "pandc:\n  compression_steps: 50\n  fisher_states: 200\nnum_envs: 4\ndrivers: 2\n"),
        (&ppo, "finetune", "num_envs: 4\ndrivers: 2\n"),
    ];
    for (k, (base, method, yaml)) in cases.iter().enumerate() {
        let cfg = dir.path().join(format!("{method}-{k}.yaml"));
        let text = base.replace("method: rnd", &format!("method: {method}")).replace("name: e2e-tiny", "name: e2e");
        // The case's top-level keys replace the base's.
        let keys: Vec<String> = yaml
            .lines()
            .filter(|l| !l.starts_with(' '))
            .map(|l| l.split(':').next().unwrap().to_string() + ":")
            .collect();
        let text: String = text
            .lines()
            .filter(|l| !keys.iter().any(|k| l.starts_with(k.as_str())))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(&cfg, format!("{text}{yaml}")).unwrap();
        let out = dir.path().join(format!("{method}-{k}-graph"));
        // With two drivers, also recorded: the recorder records both drivers' topics.
        let mcap = dir.path().join(format!("{method}-{k}.mcap"));
        let record = yaml.contains("drivers: 2").then(|| mcap.to_str().unwrap());
        let extra: Vec<&str> = record.into_iter().flat_map(|m| ["--record", m]).collect();
        let o = crl_with_args("run", cfg.to_str().unwrap(), &out, 186 + k as u16, &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "crl run ({method}): {}\n{}", o.status, error_lines(&err));
        // A clean run ends cleanly: no RustDDS teardown errors (transport::Node's drop order),
        // and not the upstream /clock type clash (transport::runtime::KnownUpstreamNoise).
        let noise =
            plain(&err).lines().filter(|l| l.contains("Cannot remove") || l.contains("Inconsistent topic")).count();
        assert_eq!(noise, 0, "{method}: teardown or topic-type errors\n{}", error_lines(&err));
        let seq = dir.path().join(format!("{method}-{k}-seq"));
        let s = Command::new(env!("CARGO_BIN_EXE_crl"))
            .args(["sequence", cfg.to_str().unwrap(), "--out"])
            .arg(&seq)
            .output()
            .unwrap();
        assert!(s.status.success(), "crl sequence ({method}): {}", String::from_utf8_lossy(&s.stderr));
        assert!(!String::from_utf8_lossy(&s.stderr).contains("env steps,"), "a progress bar on a pipe");
        let json = |d: &Path, f: &str| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
        };
        let (r, rs) = (json(&out, "R.json"), json(&seq, "R.json"));
        assert_eq!(r["completed"], 2, "{method}: {r}");
        assert_eq!(json(&out, "config.json")["method"], *method);
        assert_eq!((&r["R"], &r["online_final"]), (&rs["R"], &rs["online_final"]), "{method}: graph vs in-process");
        let digest = |d: &Path| {
            let b = std::fs::read(d.join("policy.safetensors")).unwrap();
            assert!(rl::policy_from_safetensors(&b).is_ok(), "{method}: {} is a policy", d.display());
            transport::bulk::hex(&transport::bulk::sha256(&b))
        };
        assert_eq!(digest(&out), digest(&seq), "{method}: the graph's deployable policy is the in-process one");
        assert!(err.contains("method step"), "{method}: {}", &err[err.len().saturating_sub(3000)..]);
        let envs = yaml.split("num_envs: ").nth(1).map_or("1", |v| v.lines().next().unwrap().trim());
        assert!(plain(&err).contains(&format!("num_envs={envs}")), "{method}: trained on {envs} envs");
        if envs != "1" {
            // The training loop overlapped: batches went out while another step was out.
            let p = plain(&err);
            let stats = p.lines().find(|l| l.contains("node stopped") && l.contains("LearnerStats")).unwrap_or("");
            let n: u64 =
                stats.split("overlapped: ").nth(1).and_then(|v| v.split(' ').next()?.parse().ok()).unwrap_or(0);
            assert!(n > 0, "{method}: overlapped steps in {stats:?}");
        }
        if yaml.contains("drivers: 2") {
            let p = plain(&err);
            assert!(p.contains("drivers=2") && p.contains("node=/crl/driver1/sim"), "{method}: two drivers");
            // Both drivers stepped slots (the stats each sim node reports when it stops).
            let stepped = p
                .lines()
                .filter(|l| l.contains("node stopped") && l.contains("SimStats"))
                .filter(|l| !l.contains("batch_steps: 0,"))
                .count();
            assert_eq!(stepped, 2, "{method}: both drivers stepped\n{}", error_lines(&err));
            let info = record::info(&mcap).unwrap();
            let count = |t: &str| info.topics.iter().find(|x| x.topic == t).map_or(0, |x| x.message_count);
            for t in
                ["/crl/sim/observation_batch", "/crl/driver1/sim/observation_batch", "/crl/driver1/sim/action_batch"]
            {
                assert!(count(t) > 0, "{method}: {t} recorded: {:?}", info.topics);
            }
        }
        if yaml.contains("eval_episodes: 3") {
            assert!(plain(&err).contains("played=[2, 2]"), "{method}: rows of R played 2 of 3 episodes");
        }
        if *method == "clonex" {
            assert!(err.contains("clonex best-return exploration"), "{}", &err[err.len().saturating_sub(3000)..]);
        }
    }
}
