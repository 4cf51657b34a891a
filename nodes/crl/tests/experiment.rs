//! `crl experiment` end to end on the toy tasks (CI-sized): the spec's
//! expansion into runs, the process pool, skipping finished runs, resuming
//! after a SIGKILL of the whole experiment (runs included) to the same bits as
//! an uninterrupted experiment, `--status`, and the aggregation over seeds.
//! The two-task study's smoke run on two Meta-World groups is here too.
mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{crl, experiment, json, spec, text};

/// eval.jsonl and R.json of every run (what must not depend on interruptions).
fn outcome(runs: &Path) -> Vec<(String, String, serde_json::Value)> {
    let mut v = Vec::new();
    for id in ["rnd_s1", "rnd_s2", "finetune_s1", "finetune_s2"] {
        let d = runs.join(id);
        let mut r = json(&d.join("R.json"));
        // R_single in a run's own R.json depends on whether its reference run
        // had results when it started (they may run side by side); the
        // aggregation reads both when done and is checked below.
        r.as_object_mut().unwrap().remove("R_single");
        // Wall-clock fields differ between invocations.
        if let Some(reps) = r["task_reports"].as_array_mut() {
            for t in reps {
                let o = t.as_object_mut().unwrap();
                o.remove("seconds");
                o.remove("train_steps_per_sec");
                if let Some(f) = o.get_mut("finish").and_then(|f| f.as_object_mut()) {
                    f.retain(|k, _| !k.contains("sec"));
                }
            }
        }
        v.push((id.to_string(), std::fs::read_to_string(d.join("eval.jsonl")).unwrap(), r));
    }
    v
}

#[test]
fn plan_lists_every_run_and_rejects_bad_specs() {
    let dir = tempfile::tempdir().unwrap();
    let o = experiment(&spec("toy.yaml"), &dir.path().join("r"), &dir.path().join("o"), &["--plan"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    for id in ["rnd_s1", "rnd_s2", "finetune_s1", "finetune_s2"] {
        assert!(t.contains(id), "{id} missing: {t}");
    }
    assert!(t.contains("4 runs"), "{t}");
    // The paper's Figure 2 design: 24 tasks from scratch + 64 pairs, per seed.
    let y = dir.path().join("study.yaml");
    std::fs::write(&y, "name: s\nseeds: [0, 1]\nstudy:\n  algo: ppo\n").unwrap();
    let o = experiment(&y, &dir.path().join("r2"), &dir.path().join("o2"), &["--plan"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains(&format!("{} runs", 2 * (24 + 64))), "{t}");
    assert!(t.contains("pair/") && t.contains("(after scratch/"), "{t}");
    for (bad, want) in [
        ("name: x\nseeds: [0]\n", "nothing to run"),
        ("name: x\nseeds: [0]\nstudy: {algo: ppo, rows: [spoon]}\n", "unknown group \"spoon\""),
        ("name: x\nseeds: [0]\nsequences: [{config: nope.yaml}]\n", "nope.yaml"),
        ("name: x\nseeds: [0]\nstudy: {algo: dqn}\n", "study.algo"),
        ("name: x\nseeds: [0]\nsteps: 3\nstudy: {algo: ppo}\n", "unknown field `steps`"),
    ] {
        std::fs::write(&y, bad).unwrap();
        let o = experiment(&y, &dir.path().join("r3"), &dir.path().join("o3"), &["--plan"]);
        assert!(!o.status.success() && text(&o).contains(want), "{bad}: {}", text(&o));
    }
}

#[test]
fn runs_skips_finished_resumes_after_sigkill_and_aggregates() {
    let dir = tempfile::tempdir().unwrap();
    let s = spec("toy.yaml");
    // Reference: one uninterrupted experiment.
    let (runs_a, res_a) = (dir.path().join("runs-a"), dir.path().join("res-a"));
    let o = experiment(&s, &runs_a, &res_a, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    // Again: everything is finished, nothing starts, nothing changes.
    let before = std::fs::metadata(runs_a.join("rnd_s1/R.json")).unwrap().modified().unwrap();
    let o = experiment(&s, &runs_a, &res_a, &["--jobs", "2"]);
    let t = text(&o);
    assert!(o.status.success() && t.contains("4 finished") && !t.contains("started"), "{t}");
    assert_eq!(std::fs::metadata(runs_a.join("rnd_s1/R.json")).unwrap().modified().unwrap(), before);

    // Interrupted: kill -9 the whole experiment (scheduler and runs) once a run
    // has written a mid-task checkpoint, then run the same command again.
    let (runs_b, res_b) = (dir.path().join("runs-b"), dir.path().join("res-b"));
    let mut child = {
        use std::os::unix::process::CommandExt;
        crl()
            .arg("experiment")
            .arg(&s)
            .arg("--runs-dir")
            .arg(&runs_b)
            .arg("--results-dir")
            .arg(&res_b)
            .args(["--jobs", "1"])
            .env("RUST_LOG", "warn")
            .process_group(0)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    // rnd_s1 runs first (--jobs 1): kill at its first mid-task checkpoint of
    // task 1, with most of that task still to run.
    let state = runs_b.join("rnd_s1/checkpoint/runner.json");
    let t0 = Instant::now();
    let killed_inside = loop {
        if let Ok(b) = std::fs::read(&state) {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&b) {
                if v["in_task"]["index"] == 1 {
                    break true;
                }
            }
        }
        if t0.elapsed() > Duration::from_secs(120) || child.try_wait().unwrap().is_some() {
            break false;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let pgid = child.id() as i32;
    let k = Command::new("kill").args(["-KILL", "--", &format!("-{pgid}")]).status().unwrap();
    assert!(k.success(), "kill failed");
    let _ = child.wait();
    assert!(killed_inside, "no mid-task checkpoint appeared before the experiment ended");
    let rnd = experiment::progress_line(&experiment(&s, &runs_b, &res_b, &["--status"]), "rnd_s1");
    assert!(rnd.contains("partial"), "after the kill rnd_s1 is a stopped, partly done run: {rnd}");
    let o = experiment(&s, &runs_b, &res_b, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(outcome(&runs_a), outcome(&runs_b), "a resumed experiment must equal an uninterrupted one");

    // A stored config that lacks a field added to the code since (here: one
    // removed by hand) is refused by name, and accepted with --upgrade-configs,
    // which keeps the old file.
    let cfg_path = runs_b.join("rnd_s1/config.json");
    let mut stored = json(&cfg_path);
    stored["ewc"].as_object_mut().unwrap().remove("fisher_batch").expect("field");
    std::fs::write(&cfg_path, serde_json::to_string(&stored).unwrap()).unwrap();
    let run_again = |extra: &[&str]| {
        let mut args = vec!["--run", "rnd_s1"];
        args.extend_from_slice(extra);
        experiment(&s, &runs_b, &res_b, &args)
    };
    // --run names one planned run: another id is refused by name, and it
    // does not combine with the whole-experiment modes.
    let o = experiment(&s, &runs_b, &res_b, &["--run", "rnd_s9"]);
    assert!(!o.status.success() && text(&o).contains("no run \"rnd_s9\""), "{}", text(&o));
    let o = run_again(&["--status"]);
    assert!(!o.status.success() && text(&o).contains("cannot be used with"), "{}", text(&o));
    let o = run_again(&[]);
    assert!(!o.status.success() && text(&o).contains("ewc.fisher_batch"), "{}", text(&o));
    let o = run_again(&["--upgrade-configs"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(runs_b.join("rnd_s1/config.before-upgrade.json").exists());
    assert!(json(&cfg_path)["ewc"]["fisher_batch"].is_number());
    let prov = json(&runs_b.join("rnd_s1/provenance.json"));
    let last = prov.as_array().unwrap().last().unwrap();
    assert!(last["config_upgraded"][0].as_str().unwrap().contains("ewc.fisher_batch"), "{prov}");
    // A real difference is never upgraded away.
    let mut stored = json(&cfg_path);
    stored["seed"] = serde_json::json!(99);
    std::fs::write(&cfg_path, serde_json::to_string(&stored).unwrap()).unwrap();
    let o = run_again(&["--upgrade-configs"]);
    assert!(!o.status.success() && text(&o).contains("seed"), "{}", text(&o));
    stored["seed"] = serde_json::json!(1);
    std::fs::write(&cfg_path, serde_json::to_string(&stored).unwrap()).unwrap();

    // --status: every run done.
    let o = experiment(&s, &runs_b, &res_b, &["--status"]);
    let t = text(&o);
    assert!(o.status.success() && t.contains("4 runs: 4 done"), "{t}");

    // Aggregation: the mean over seeds of each run's own R and metrics.
    let agg = json(&res_a.join("aggregate.json"));
    for entry in ["rnd", "finetune"] {
        let a = &agg[entry];
        assert_eq!(a["finished_seeds"], serde_json::json!([1, 2]), "{entry}");
        let rs: Vec<f64> = [1, 2]
            .iter()
            .map(|s| json(&runs_a.join(format!("{entry}_s{s}/R.json")))["R"][1][0].as_f64().unwrap())
            .collect();
        let cell = &a["r_stats"][1][0];
        assert!((cell["mean"].as_f64().unwrap() - (rs[0] + rs[1]) / 2.0).abs() < 1e-12, "{entry}: {cell}");
        assert_eq!(cell["min"].as_f64().unwrap(), rs[0].min(rs[1]));
        let avg = &a["metrics"]["average_success"];
        let per_seed: Vec<f64> =
            a["seeds"].as_array().unwrap().iter().map(|s| s["summary"]["average_success"].as_f64().unwrap()).collect();
        assert!((avg["mean"].as_f64().unwrap() - per_seed.iter().sum::<f64>() / 2.0).abs() < 1e-12);
        assert!(avg["ci95"].as_f64().is_some(), "two seeds give an interval");
    }
    // Fine-tuning's NT uses the R&D run of the same seed as R_single.
    let ft = &agg["finetune"]["seeds"][0]["summary"]["negative_transfer_per_task"];
    let rnd_online = json(&runs_a.join("rnd_s1/R.json"))["online_final"].clone();
    let ft_r = json(&runs_a.join("finetune_s1/R.json"))["R"].clone();
    let want = rnd_online[1].as_f64().unwrap() - ft_r[1][1].as_f64().unwrap();
    assert!((ft[1].as_f64().unwrap() - want).abs() < 1e-12, "{ft} vs {want}");
    for f in [
        "summary.md",
        "online.png",
        "online.svg",
        "tasks.png",
        "tasks.svg",
        "rnd_deployable.png",
        "finetune_online.png",
        "rnd_curves.csv",
        "experiment.json",
    ] {
        assert!(res_a.join(f).exists(), "{f}");
    }
    // Each task's deployable curve ends at the R row after the last task (R&D: after
    // the last distillation, which the in-task evaluation at the same step precedes).
    let curves = std::fs::read_to_string(res_a.join("rnd_curves.csv")).unwrap();
    let r_last: Vec<Vec<f64>> = [1, 2]
        .iter()
        .map(|s| {
            let r = json(&runs_a.join(format!("rnd_s{s}/R.json")))["R"].clone();
            let rows = r.as_array().unwrap();
            rows.last().unwrap().as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
        })
        .collect();
    let tasks = json(&runs_a.join("rnd_s1/config.json"))["tasks"].clone();
    for (j, t) in tasks.as_array().unwrap().iter().enumerate() {
        let end = curves
            .lines()
            .filter(|l| l.starts_with(&format!("deployable,{},", t.as_str().unwrap())))
            .last()
            .unwrap_or_else(|| panic!("no curve for {t}: {curves}"));
        let mean: f64 = end.split(',').nth(3).unwrap().parse().unwrap();
        assert!((mean - (r_last[0][j] + r_last[1][j]) / 2.0).abs() < 1e-12, "{t}: {end} vs {r_last:?}");
    }
    assert!(res_a.join("runs/finetune_s2/R.json").exists() && res_a.join("runs/finetune_s2/provenance.json").exists());
    // The record keeps the learner's updates (metrics.jsonl's lines with losses), not its episodes.
    let metrics = std::fs::read_to_string(runs_a.join("finetune_s2/metrics.jsonl")).unwrap();
    let updates = std::fs::read_to_string(res_a.join("runs/finetune_s2/updates.jsonl")).unwrap();
    let want: Vec<&str> = metrics.lines().filter(|l| l.contains("\"losses/")).collect();
    assert!(!want.is_empty() && want.len() < metrics.lines().count(), "updates and episodes both logged");
    assert_eq!(
        updates.lines().collect::<Vec<_>>(),
        continual::experiment::thin(&want, continual::experiment::MAX_UPDATE_LINES)
    );
    let prov = json(&runs_a.join("rnd_s1/provenance.json"));
    assert!(prov[0]["machine"]["cpu"].is_string() && prov[0]["machine"]["commit"].is_string(), "{prov}");
    // The CPU beyond its name (machines of one name have had AVX2 only or AVX-512).
    let m = &prov[0]["machine"];
    assert!(m["simd"].as_array().is_some_and(|a| a.iter().all(|f| f.is_string())), "{prov}");
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    if cpuinfo.contains("cpu family") {
        assert!(m["cpu_family"].is_string() && m["cpu_model"].is_string(), "{prov}");
    }
    if cpuinfo.split_whitespace().any(|w| w == "avx2") {
        assert!(m["simd"].as_array().is_some_and(|a| a.iter().any(|f| f == "avx2")), "{prov}");
    }
}

mod experiment {
    /// The `--status` line of run `id`.
    pub fn progress_line(o: &std::process::Output, id: &str) -> String {
        String::from_utf8_lossy(&o.stdout).lines().find(|l| l.starts_with(&format!("{id} "))).unwrap_or("").to_string()
    }
}

/// `crl study` (the official design) on two Meta-World groups with a tiny
/// PPO budget: every task from scratch, the 4 ordered pairs (2 same-group)
/// from their first task's networks, the matrix and its plot.
#[test]
fn study_smoke_on_two_metaworld_groups() {
    let dir = tempfile::tempdir().unwrap();
    let o = crl()
        .args(["study", "--algo", "ppo", "--budget", "600", "--seeds", "1", "--eval-episodes", "2"])
        .args(["--groups", "faucet,window", "--jobs", "2", "--name", "smoke"])
        .arg("--spec-out")
        .arg(dir.path().join("smoke.yaml"))
        .env("CRL_RUNS", dir.path().join("runs"))
        .env("RUST_LOG", "warn")
        .current_dir(dir.path())
        .output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let s = json(&dir.path().join("results/smoke/study.json"));
    assert_eq!(s["groups"], serde_json::json!(["faucet", "window"]), "{s}");
    assert_eq!((s["finished_runs"].as_u64(), s["planned_runs"].as_u64()), (Some(8), Some(8)), "{s}");
    for row in s["matrix"].as_array().unwrap() {
        for c in row.as_array().unwrap() {
            let v = c["values"][0].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{c}");
        }
    }
    assert!(dir.path().join("results/smoke/two_task_matrix.png").exists());
    // A pair's run started from its first task's run.
    let pair = s["pairs"][1].clone();
    let id = format!("pair/{}--{}_s0", pair["first"].as_str().unwrap(), pair["second"].as_str().unwrap());
    let r = json(&dir.path().join("runs/smoke").join(&id).join("R.json"));
    let from = r["task_reports"][0]["init_from"].as_str().unwrap().to_string();
    assert!(from.ends_with(&format!("scratch/{}_s0", pair["first"].as_str().unwrap())), "{from}");

    // A new machine: the results directory (committed) is all that is left.
    // Every run it records comes back as it is: nothing runs again, and the
    // matrix is unchanged.
    // `crl experiment SPEC ARGS` in the test's directory with its own runs directory (a machine).
    let on_machine = |spec: &str, runs: &str, args: &[&str]| {
        crl()
            .arg("experiment")
            .arg(spec)
            .args(args)
            .env("CRL_RUNS", dir.path().join(runs))
            .env("RUST_LOG", "warn")
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let o = on_machine("smoke.yaml", "runs-status", &["--status"]);
    assert!(o.status.success() && text(&o).contains("8 restored"), "{}", text(&o));
    let o = on_machine("smoke.yaml", "runs-new-machine", &["--jobs", "2"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("8 finished run(s) brought back") && !t.contains("reruns of recorded runs"), "{t}");
    let again = json(&dir.path().join("results/smoke/study.json"));
    assert_eq!((&again["matrix"], &again["scratch"]), (&s["matrix"], &s["scratch"]));
    // A run brought back is recorded again where its record has gone (a runs
    // directory shared by two specs restores from the other's record).
    let pair_record = dir.path().join("results/smoke/runs").join(&id);
    let eval = std::fs::read(pair_record.join("eval.jsonl")).unwrap();
    std::fs::remove_dir_all(&pair_record).unwrap();
    let o = on_machine("smoke.yaml", "runs-new-machine", &["--aggregate"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read(pair_record.join("eval.jsonl")).unwrap(), eval);
    // A pair whose record is gone must run again, from its first task's
    // networks, which are not recorded: that first task runs again too and
    // must give its recorded bits; every other run comes back.
    let first = format!("scratch/{}_s0", pair["first"].as_str().unwrap());
    let drop_pair_record = || std::fs::remove_dir_all(dir.path().join("results/smoke/runs").join(&id)).unwrap();
    drop_pair_record();
    let o = on_machine("smoke.yaml", "runs-status-2", &["--status"]);
    assert!(text(&o).contains("6 restored") && text(&o).contains("2 pending"), "{}", text(&o));
    let o = on_machine("smoke.yaml", "runs-second", &["--jobs", "2"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("6 finished run(s) brought back"), "{t}");
    let log = std::fs::read_to_string(dir.path().join("runs-second/smoke").join(format!("{first}.log"))).unwrap();
    assert!(log.contains(&format!("{first}: reproduces its record bit for bit")), "{first}: {log}");
    let rep = json(&dir.path().join("results/smoke/runs").join(&first).join("reproduced.json"));
    assert_eq!(rep["identical"], true, "{rep}");
    assert!(t.contains("1 identical to their record, 0 differ"), "{t}");
    let again = json(&dir.path().join("results/smoke/study.json"));
    assert_eq!((&again["matrix"], &again["scratch"]), (&s["matrix"], &s["scratch"]));
    // Aggregating where nothing has been rerun yet takes every run from the
    // record, the first tasks included: the same matrix and top row.
    let o = on_machine("smoke.yaml", "runs-sixth", &["--aggregate"]);
    assert!(o.status.success(), "{}", text(&o));
    let agg = json(&dir.path().join("results/smoke/study.json"));
    assert_eq!((&agg["matrix"], &agg["scratch"]), (&s["matrix"], &s["scratch"]));
    assert_eq!(agg["finished_runs"], 8, "{agg}");
    // A recorded run that differs from the plan is not brought back.
    let y = std::fs::read_to_string(dir.path().join("smoke.yaml")).unwrap();
    std::fs::write(dir.path().join("other.yaml"), y.replace("eval_episodes: 2", "eval_episodes: 3")).unwrap();
    let o = on_machine("other.yaml", "runs-fourth", &["--status"]);
    let t = text(&o);
    assert!(o.status.success() && !t.contains("restored") && t.contains("8 pending"), "{t}");
    // A pair to run after its first task was brought back (no networks):
    // a clear error, nothing run.
    let o = on_machine("smoke.yaml", "runs-third", &["--status"]);
    assert!(text(&o).contains("8 restored"), "{}", text(&o));
    std::fs::remove_dir_all(dir.path().join("runs-third/smoke").join(&id)).unwrap();
    drop_pair_record();
    let o = on_machine("smoke.yaml", "runs-third", &["--run", id.as_str()]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("was brought back from its record") && t.contains("remove"), "{t}");
    assert!(!dir.path().join("runs-third/smoke").join(&id).join("R.json").exists());
    // A rerun that does not give its record's bits is reported by name.
    let rec = dir.path().join("results/smoke/runs").join(&first).join("eval.jsonl");
    let evals = std::fs::read_to_string(&rec).unwrap();
    std::fs::write(&rec, evals.replacen("\"task_step\":", "\"task_step\":1", 1)).unwrap();
    let o = on_machine("smoke.yaml", "runs-fifth", &["--jobs", "2"]);
    let t = text(&o);
    assert!(o.status.success() && t.contains(&format!("1 differ: {first}")), "{t}");
    let rep = json(&dir.path().join("runs-fifth/smoke").join(&first).join("reproduced.json"));
    assert_eq!(rep["identical"], false, "{rep}");
    assert!(rep["recorded"]["evals"][0]["task_step"] != rep["now"]["evals"][0]["task_step"], "{rep}");
}

/// Long commands draw a progress bar on a terminal (a pseudo-terminal from
/// util-linux's `script`, Debian's bsdutils) and write nothing of it to a pipe.
#[test]
fn progress_bar_on_a_terminal_only() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/configs/valid-e2e-tiny.yaml");
    let piped = crl().arg("sequence").arg(&cfg).arg("--out").arg(dir.path().join("pipe")).output().unwrap();
    let err = String::from_utf8_lossy(&piped.stderr);
    assert!(piped.status.success(), "{err}");
    assert!(!err.contains("env steps,") && !err.contains('\r'), "a bar on a pipe:\n{err}");
    let log = dir.path().join("tty.log");
    let cmd =
        format!("{} sequence {} --out {}", env!("CARGO_BIN_EXE_crl"), cfg.display(), dir.path().join("tty").display());
    let s = Command::new("script")
        .args(["-q", "-e", "-c", &cmd])
        .arg(&log)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("script (bsdutils)");
    let tty = String::from_utf8_lossy(&std::fs::read(&log).unwrap()).to_string();
    assert!(s.status.success(), "{}\n{tty}", text(&s));
    // The whole sequence (2 tasks x 1200 steps), the task it was on at the end.
    assert!(tty.contains("2,400/2,400 env steps") && tty.contains("task 2/2 button-press"), "{tty}");
    // The results are the pipe's: the bar changes nothing else.
    let r = |d: &str| json(&dir.path().join(d).join("R.json"))["R"].clone();
    assert_eq!(r("pipe"), r("tty"));

    // `crl bag play` counts messages (a synthetic recording, over DDS domain 227).
    let bag = dir.path().join("synth.mcap");
    let n = 200;
    let o = crl().args(["bag", "record-demo", "--count", &n.to_string(), "--out"]).arg(&bag).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let log = dir.path().join("play.log");
    let cmd = format!(
        "{} bag play {} --fast --domain 227 --wait-subscribers-secs 0 --linger-ms 0",
        env!("CARGO_BIN_EXE_crl"),
        bag.display()
    );
    let s = Command::new("script")
        .args(["-q", "-e", "-c", &cmd])
        .arg(&log)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let tty = String::from_utf8_lossy(&std::fs::read(&log).unwrap()).to_string();
    assert!(s.status.success(), "{}\n{tty}", text(&s));
    assert!(tty.contains(&format!("/{n} messages")), "no bar of {n} messages:\n{tty}");
    let piped =
        crl().args(["bag", "play", "--fast", "--domain", "227", "--linger-ms", "0"]).arg(&bag).output().unwrap();
    let err = String::from_utf8_lossy(&piped.stderr);
    assert!(piped.status.success() && !err.contains(" messages,") && !err.contains('\r'), "a bar on a pipe:\n{err}");
}

/// The two-task study's partial resets (`study.resets`) on the toy tasks: the
/// plan adds one run per pair, seed and reset after the first task; each run
/// records what it reset; resetting both actor and critic IS learning from
/// scratch (every evaluation equal to the from-scratch run's, bit for bit),
/// so a partial reset keeps exactly the fresh initialisation of the parts it
/// names; the aggregate has a row per pair with every arm.
#[test]
fn study_partial_resets_on_toy_tasks() {
    let dir = tempfile::tempdir().unwrap();
    let (runs, out) = (dir.path().join("runs"), dir.path().join("out"));
    let o = experiment(&spec("toy_resets.yaml"), &runs, &out, &["--plan"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    // 2 from scratch, the pair, 4 resets.
    assert!(t.contains("7 runs"), "{t}");
    for r in ["actor", "critic", "log_std", "actor-critic"] {
        let line = t.lines().find(|l| l.contains(&format!("+reset-{r}_s3"))).unwrap_or_else(|| panic!("{r}: {t}"));
        assert!(line.contains("(after scratch/toy-a_s3)"), "{line}");
    }
    assert!(t.contains("critic reset"), "{t}");
    // The same pair given by its tasks plans the same runs.
    let good = std::fs::read_to_string(spec("toy_resets.yaml")).unwrap();
    let by_tasks =
        good.replace("  rows: [first]\n  cols: [second]\n  diagonal: false\n", "  pairs: [[toy-a, toy-b]]\n");
    assert_ne!(by_tasks, good);
    let y = dir.path().join("pairs.yaml");
    std::fs::write(&y, &by_tasks).unwrap();
    let o = experiment(&y, &runs, &out, &["--plan"]);
    let sorted = |t: &str| {
        let mut l: Vec<String> = t.lines().map(str::to_string).collect();
        l.sort();
        l
    };
    assert_eq!(sorted(&text(&o)), sorted(&t), "explicit pairs");
    let o = experiment(&spec("toy_resets.yaml"), &runs, &out, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    let run = |id: &str| runs.join(id);
    let full = run("pair/toy-a--toy-b+reset-actor-critic_s3");
    let scratch = run("scratch/toy-b_s3");
    let evals = |d: &Path| std::fs::read_to_string(d.join("eval.jsonl")).unwrap();
    let weights = |d: &Path| std::fs::read(d.join("checkpoint/learner.safetensors")).unwrap();
    assert_eq!(evals(&full), evals(&scratch), "a full reset must be the from-scratch run");
    assert!(weights(&full) == weights(&scratch), "a full reset must end with the from-scratch run's networks");
    let r = json(&full.join("R.json"));
    assert_eq!(r["task_reports"][0]["init_reset"], serde_json::json!(["actor", "critic"]), "{r}");
    assert!(r["task_reports"][0]["init_from"].as_str().unwrap().ends_with("scratch/toy-a_s3"), "{r}");
    let ft = json(&run("pair/toy-a--toy-b_s3").join("R.json"));
    assert!(ft["task_reports"][0].get("init_reset").is_none(), "{ft}");
    // Starting from the first task changes the run (else nothing above tests
    // anything), and so does a reset of one part only.
    for id in ["pair/toy-a--toy-b_s3", "pair/toy-a--toy-b+reset-actor_s3", "pair/toy-a--toy-b+reset-critic_s3"] {
        assert!(weights(&run(id)) != weights(&scratch), "{id}");
    }
    let s = json(&out.join("study.json"));
    assert_eq!((s["finished_runs"].as_u64(), s["planned_runs"].as_u64()), (Some(7), Some(7)), "{s}");
    let row = &s["resets"][0];
    let arms: Vec<&str> = row["arms"].as_array().unwrap().iter().map(|a| a["arm"].as_str().unwrap()).collect();
    assert_eq!(
        arms,
        ["from scratch", "fine-tuning", "reset actor", "reset critic", "reset log_std", "reset actor+critic"],
        "{row}"
    );
    assert_eq!(row["arms"][0]["runs"], row["arms"][5]["runs"], "{row}");
    assert_eq!(row["arms"][1]["runs"][0][1][0], 2000, "(env steps into the task, success): {row}");
    assert!(out.join("partial_resets.png").exists() && out.join("partial_resets.svg").exists());
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Partial resets at the switch") && md.contains("| toy-a -> toy-b | 3 |"), "{md}");
    // A spec that asks for what cannot be reset is refused before anything runs.
    let y = dir.path().join("bad.yaml");
    for (bad, want) in [
        (by_tasks.replace("[[toy-a, toy-b]]", "[[toy-a, toy-c]]"), "second task \"toy-c\" is in none of the groups"),
        (by_tasks.replace("[[toy-a, toy-b]]", "[[toy-b, toy-b]]"), "a pair needs two tasks"),
        (good.replace("algo: ppo", "algo: sac"), "only PPO learns a log-std vector"),
        (good.replace("[log_std], [actor, critic]", "[log_std], [actor, log_std]"), "log_std is a part of actor"),
        (good.replace("[log_std], [actor, critic]", "[log_std], []"), "name at least one part"),
        (good.replace("[log_std]", "[bogus]"), "bogus"),
    ] {
        std::fs::write(&y, bad).unwrap();
        let o = experiment(&y, &dir.path().join("r2"), &dir.path().join("o2"), &["--plan"]);
        assert!(!o.status.success() && text(&o).contains(want), "{want}: {}", text(&o));
    }
}
