//! The continual-learning runner on the built-in two-task toy problem
//! (`ToyTasks`: a point mass that does not see its goal; toy-a and toy-b need
//! opposite actions from the same states). Deterministic seeds throughout.

use continual::{run_sequence, Algo, Method, RunOptions, SequenceConfig, ToyTasks};
use rl::MlpConfig;

fn toy_config(method: Method) -> SequenceConfig {
    let mut c = SequenceConfig::new("toy", &["toy-a", "toy-b"], method, Algo::Sac, 4_000);
    c.seed = 7;
    // One shared head: the tasks differ only in the observation cue, so
    // forgetting cannot hide behind a per-task head.
    c.shared_head = true;
    c.eval_every_steps = 2_000;
    c.eval_episodes = 20;
    c.sac.actor = MlpConfig::relu(&[64, 64]);
    c.sac.critic = MlpConfig::relu(&[64, 64]);
    c.sac.warmup_steps = 500;
    c.sac.update_every_steps = 50;
    c.sac.buffer_size = 20_000;
    c.sac.target_entropy = None;
    c.distill.data_size = 4_000;
    c.distill.expert_states_per_task = 1_000;
    c.clonex.states_per_task = 1_000;
    c.clonex.exploration_steps = 500;
    c.ewc.fisher_states = 2_000;
    c.pandc.compression_steps = 1_000;
    c.pandc.fisher_states = 2_000;
    c
}

/// A metrics log's lines without `charts/SPS` (wall-clock): everything else
/// of a resumed run must match a straight run line for line.
fn strip(b: Vec<u8>) -> Vec<String> {
    String::from_utf8(b)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("charts/SPS");
            v.to_string()
        })
        .collect()
}

/// Seeds every behavioural claim below is checked on: a claim must hold on
/// each (or on their mean, where stated), so no test rests on one lucky seed.
const SEEDS: [u64; 3] = [1, 2, 3];

fn with_seed(mut c: SequenceConfig, seed: u64) -> SequenceConfig {
    c.seed = seed;
    c
}

/// Fine-tuning one shared head through `conflict-a` -> `conflict-b` forgets
/// by construction: the two tasks show the same observations and no episode
/// can pass both goals (see `ToyTasks`), so once the policy solves b from a
/// start it fails a from that start. The test checks the premise (both tasks
/// learned, R[1][0] + R[1][1] <= 1 on the shared evaluation starts), then the
/// forgetting that follows from it.
#[test]
fn finetune_forgets_by_construction() {
    let dir = tempfile::tempdir().unwrap();
    for seed in SEEDS {
        let mut c = toy_config(Method::Finetune);
        c.tasks = vec!["conflict-a".into(), "conflict-b".into()];
        c.steps_per_task = 10_000;
        let ft = run_sequence(&with_seed(c, seed), &ToyTasks, &RunOptions::new(dir.path().join(format!("ft{seed}"))))
            .unwrap();
        eprintln!("seed {seed}: finetune R = {:?}", ft.r);
        assert!(ft.r[0][0] >= 0.8 && ft.r[1][1] >= 0.8, "seed {seed}: finetune did not learn: {:?}", ft.r);
        assert!(ft.r[1][0] + ft.r[1][1] <= 1.0 + 1e-9, "seed {seed}: both conflict tasks solved: {:?}", ft.r);
        let f = ft.summary.forgetting.unwrap();
        assert!(f >= 0.6, "seed {seed}: fine-tuning forgetting {f}");
    }
}

/// R&D keeps `toy-a` while learning `toy-b` through one shared head, on
/// every seed: distillation plus the expert-buffer BC term on toy-a's states.
/// Would fail if distillation or the BC term were broken.
#[test]
fn rnd_does_not_forget() {
    let dir = tempfile::tempdir().unwrap();
    for seed in SEEDS {
        let out = dir.path().join(format!("rnd{seed}"));
        let rnd = run_sequence(&with_seed(toy_config(Method::Rnd), seed), &ToyTasks, &RunOptions::new(&out)).unwrap();
        eprintln!("seed {seed}: rnd R = {:?} {:?}", rnd.r, rnd.summary);
        assert!(rnd.r[0][0] >= 0.8 && rnd.r[1][1] >= 0.8, "seed {seed}: rnd did not learn: {:?}", rnd.r);
        let f_rnd = rnd.summary.forgetting.unwrap();
        assert!(f_rnd <= 0.1, "seed {seed}: R&D forgetting {f_rnd}");
        assert!(rnd.r[1][0] >= 0.8);
        // R&D's own online learners give R_single, so NT is defined.
        assert!(rnd.summary.negative_transfer.unwrap().abs() <= 0.2);
    }
    for f in [
        "config.json",
        "run.json",
        "metrics.jsonl",
        "eval.jsonl",
        "R.json",
        "R.csv",
        "summary.json",
        "summary.md",
        "success_curves.png",
        "R.png",
    ] {
        assert!(dir.path().join("rnd1").join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.path().join("rnd1/R.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
}

/// Where distillation alone overwrites toy-a, R&D without the expert-buffer
/// BC term forgets toy-a (mean over the seeds) and with it keeps toy-a on
/// every seed: the term, not luck, is what keeps it. That setting is the
/// replay-buffer distillation data (the paper's text for SAC) with PyTorch's
/// default init. Measured (seeds 1-3): with the official defaults
/// (deterministic-rollout data, Xavier init with zero biases) the offline
/// actor keeps toy-a on this toy even without BC, so those defaults cannot
/// show what the term does here.
#[test]
fn rnd_without_bc_forgets() {
    let dir = tempfile::tempdir().unwrap();
    let mut total = 0.0;
    for seed in SEEDS {
        let mut c = with_seed(toy_config(Method::Rnd), seed);
        c.distill.data = continual::DistillData::ReplayBuffer;
        c.sac.actor_init = rl::InitScheme::TorchDefault;
        c.sac.critic_init = rl::InitScheme::TorchDefault;
        let with_bc = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join(format!("bc{seed}")))).unwrap();
        eprintln!("seed {seed}: rnd (replay data) with BC: R = {:?}", with_bc.r);
        assert!(with_bc.summary.forgetting.unwrap() <= 0.1, "seed {seed}: {:?}", with_bc.r);
        c.distill.bc_weight = 0.0;
        let r = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join(format!("s{seed}")))).unwrap();
        eprintln!("seed {seed}: rnd without BC: R = {:?}", r.r);
        assert!(r.r[0][0] >= 0.8 && r.r[1][1] >= 0.8, "seed {seed}: {:?}", r.r);
        total += r.summary.forgetting.unwrap();
    }
    let mean = total / SEEDS.len() as f64;
    assert!(mean >= 0.5, "mean forgetting without BC {mean}");
}

/// Golden digest of a fixed 2-task R&D sequence (issue 11): the offline
/// actor's bytes and the R matrix are the same on every machine. Regenerate
/// after an intended numeric change with
///   CRL_GOLDEN_PRINT=1 cargo test -p continual --release --test toy golden -- --nocapture
/// (see crates/rl/tests/golden.rs for the rules).
#[test]
fn golden_two_task_sequence() {
    use sha2::{Digest, Sha256};
    const OFFLINE_SHA256: &str = "634edd490b16ac5c71d1bd42b4d632dc79783ebaeb7d2506556b6b3399f7a41b";
    const R: [[f64; 2]; 2] = [[1.0, 0.0], [1.0, 0.6]];
    let dir = tempfile::tempdir().unwrap();
    let r = run_sequence(&toy_config(Method::Rnd), &ToyTasks, &RunOptions::new(dir.path())).unwrap();
    let bytes = std::fs::read(dir.path().join("checkpoint/offline.safetensors")).unwrap();
    let digest: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    if std::env::var_os("CRL_GOLDEN_PRINT").is_some() {
        println!("    const OFFLINE_SHA256: &str = {digest:?};\n    const R: [[f64; 2]; 2] = {:?};", r.r);
    }
    let got: Vec<Vec<f64>> = r.r.clone();
    assert_eq!(
        (digest.as_str(), got),
        (OFFLINE_SHA256, R.iter().map(|row| row.to_vec()).collect::<Vec<_>>()),
        "golden two-task sequence differs (regenerate only after an intended numeric change)"
    );
}

/// A run stopped after the first task and resumed gives the same R, the same
/// offline weights and the same logs as a run straight through.
#[test]
fn resume_after_a_task_matches_a_straight_run() {
    let dir = tempfile::tempdir().unwrap();
    let c = toy_config(Method::Rnd);
    let straight = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("a"))).unwrap();
    let mut o = RunOptions::new(dir.path().join("b"));
    o.stop_after_tasks = Some(1);
    let first = run_sequence(&c, &ToyTasks, &o).unwrap();
    assert_eq!(first.completed, 1);
    assert!(!first.finished);
    o.stop_after_tasks = None;
    let resumed = run_sequence(&c, &ToyTasks, &o).unwrap();
    assert!(resumed.finished);
    assert_eq!(straight.r, resumed.r);
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    assert_eq!(read("a/checkpoint/offline.safetensors"), read("b/checkpoint/offline.safetensors"));
    assert_eq!(read("a/eval.jsonl"), read("b/eval.jsonl"));
    assert_eq!(strip(read("a/metrics.jsonl")), strip(read("b/metrics.jsonl")));
}

/// A run killed inside a task resumes from the last mid-task checkpoint (taken
/// at each evaluation) and ends exactly as a run straight through: R, the
/// deployable weights, the evaluation log and the metrics (SPS aside), for
/// R&D and fine-tuning on SAC and R&D on PPO, stopped in the first and in the
/// second task.
#[test]
fn resume_inside_a_task_matches_a_straight_run() {
    let dir = tempfile::tempdir().unwrap();
    let ppo = {
        let mut c = toy_config(Method::Rnd);
        c.algo = Algo::Ppo;
        c.ppo.policy = MlpConfig::tanh(&[32, 32]);
        c.ppo.value = MlpConfig::tanh(&[32, 32]);
        c.ppo.steps_per_iteration = 1_000;
        c.ppo.epochs = 4;
        c
    };
    for (name, c) in [("rnd", toy_config(Method::Rnd)), ("finetune", toy_config(Method::Finetune)), ("rnd-ppo", ppo)] {
        let a = dir.path().join(format!("{name}-a"));
        let straight = run_sequence(&c, &ToyTasks, &RunOptions::new(&a)).unwrap();
        for stop in [1usize, 2] {
            let b = dir.path().join(format!("{name}-b{stop}"));
            let mut o = RunOptions::new(&b);
            o.stop_after_checkpoints = Some(stop);
            let first = run_sequence(&c, &ToyTasks, &o).unwrap();
            assert!(!first.finished, "{name}: stopped at checkpoint {stop}");
            o.stop_after_checkpoints = None;
            let resumed = run_sequence(&c, &ToyTasks, &o).unwrap();
            assert!(resumed.finished);
            assert_eq!(straight.r, resumed.r, "{name} stop {stop}");
            let read = |p: &std::path::Path, f: &str| std::fs::read(p.join(f)).unwrap();
            assert_eq!(read(&a, "eval.jsonl"), read(&b, "eval.jsonl"), "{name} stop {stop}");
            assert_eq!(strip(read(&a, "metrics.jsonl")), strip(read(&b, "metrics.jsonl")), "{name} stop {stop}");
            if name.starts_with("rnd") {
                assert_eq!(read(&a, "checkpoint/offline.safetensors"), read(&b, "checkpoint/offline.safetensors"));
            }
        }
    }
}

/// A corrupted checkpoint (each file cut short, then each file garbage) is a
/// clear error on resume, never a panic, and loses nothing: the files stay
/// as they are, and once the original file is back the run resumes and ends
/// exactly as a run straight through.
#[test]
fn a_corrupted_checkpoint_is_a_clear_error_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let c = toy_config(Method::Rnd);
    let straight = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("a"))).unwrap();
    let b = dir.path().join("b");
    let mut o = RunOptions::new(&b);
    o.stop_after_checkpoints = Some(1);
    assert!(!run_sequence(&c, &ToyTasks, &o).unwrap().finished);
    o.stop_after_checkpoints = None;
    let ck = b.join("checkpoint");
    let mut files: Vec<_> = std::fs::read_dir(&ck).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    for f in &files {
        let good = std::fs::read(f).unwrap();
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        for (how, bad) in [("cut", good[..good.len() / 2].to_vec()), ("garbage", b"\x07not a checkpoint".to_vec())] {
            std::fs::write(f, &bad).unwrap();
            let r = std::panic::catch_unwind(|| run_sequence(&c, &ToyTasks, &o));
            let e = match r {
                Ok(Err(e)) => e.to_string(),
                Ok(Ok(rep)) => panic!("{name} {how}: resumed from a corrupted checkpoint ({} tasks)", rep.completed),
                Err(_) => panic!("{name} {how}: panicked"),
            };
            assert!(e.contains(&format!("checkpoint file {} is damaged", f.display())), "{name} {how}: {e}");
            assert_eq!(std::fs::read(f).unwrap(), bad, "{name} {how}: the file is left as it was");
        }
        std::fs::write(f, &good).unwrap();
    }
    let resumed = run_sequence(&c, &ToyTasks, &o).unwrap();
    assert!(resumed.finished);
    assert_eq!(straight.r, resumed.r);
    let read = |p: &std::path::Path, f: &str| std::fs::read(p.join(f)).unwrap();
    assert_eq!(read(&dir.path().join("a"), "eval.jsonl"), read(&b, "eval.jsonl"));
}

/// Fine-tuning and EWC runs resume their carried-over learner too.
#[test]
fn finetune_resume_matches() {
    for m in [Method::Ewc, Method::Finetune] {
        let dir = tempfile::tempdir().unwrap();
        let mut c = toy_config(m);
        c.steps_per_task = 2_000;
        let straight = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("a"))).unwrap();
        let mut o = RunOptions::new(dir.path().join("b"));
        o.stop_after_tasks = Some(1);
        run_sequence(&c, &ToyTasks, &o).unwrap();
        o.stop_after_tasks = None;
        let resumed = run_sequence(&c, &ToyTasks, &o).unwrap();
        assert_eq!(straight.r, resumed.r, "{m:?}");
        // Summarising a finished run again (e.g. with a reference) reloads its checkpoint.
        o.stop_after_tasks = Some(0);
        assert_eq!(run_sequence(&c, &ToyTasks, &o).unwrap().r, straight.r, "{m:?}");
    }
}

/// Every method (and the network options) runs end to end on the toy tasks
/// and fills R.
#[test]
fn every_method_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(Method, Algo, Vec<continual::NetworkOption>)> = vec![
        (Method::Ewc, Algo::Sac, vec![]),
        (Method::Clonex, Algo::Sac, vec![]),
        (Method::Clonex, Algo::Sac, vec![continual::NetworkOption::Crelu]),
        (Method::Clonex, Algo::Sac, vec![continual::NetworkOption::Infer]),
        (Method::Pandc, Algo::Sac, vec![]),
        (Method::Rnd, Algo::Ppo, vec![]),
        (Method::Bc, Algo::Ppo, vec![]),
        (Method::Ewc, Algo::Ppo, vec![]),
        (Method::Finetune, Algo::Ppo, vec![continual::NetworkOption::Crelu]),
    ];
    for (k, (m, a, net)) in cases.into_iter().enumerate() {
        let mut c = toy_config(m);
        c.shared_head = false;
        c.algo = a;
        c.network = net.clone();
        c.steps_per_task = 1_500;
        c.eval_episodes = 3;
        c.ppo.steps_per_iteration = 500;
        c.ppo.epochs = 2;
        c.ppo.minibatch_size = 64;
        c.ppo.policy = MlpConfig::tanh(&[32, 32]);
        c.ppo.value = MlpConfig::tanh(&[32, 32]);
        c.distill.data = continual::DistillData::SampledRollouts;
        let r = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join(k.to_string())))
            .unwrap_or_else(|e| panic!("{m:?} {a:?} {net:?}: {e}"));
        assert!(r.finished && r.r.len() == 2 && r.r.iter().all(|row| row.len() == 2), "{m:?} {a:?}: {:?}", r.r);
        let reports = std::fs::read_to_string(dir.path().join(k.to_string()).join("R.json")).unwrap();
        match m {
            Method::Clonex => assert!(reports.contains("best_head"), "{reports}"),
            Method::Pandc => assert!(reports.contains("kl_end"), "{reports}"),
            Method::Ewc => assert!(reports.contains("mean_fisher"), "{reports}"),
            Method::Bc => assert!(reports.contains("bc_states"), "{reports}"),
            Method::Rnd => assert!(reports.contains("kl_last_epoch"), "{reports}"),
            Method::Finetune => {}
        }
    }
}

/// Bad input: each a clear error naming what is wrong.
#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = |c: &SequenceConfig| {
        run_sequence(c, &ToyTasks, &RunOptions::new(dir.path().join("x"))).unwrap_err().to_string()
    };
    let mut c = toy_config(Method::Rnd);
    c.tasks.push("toy-z".into());
    let e = err(&c);
    assert!(e.contains("tasks[2]") && e.contains("toy-z") && e.contains("toy-a"), "{e}");
    let mut c = toy_config(Method::Rnd);
    c.tasks.clear();
    assert!(err(&c).contains("sequence is empty"));
    let mut c = toy_config(Method::Rnd);
    c.steps_per_task = 0;
    assert!(err(&c).contains("steps_per_task"));
    let e = Method::parse("distill").unwrap_err().to_string();
    assert!(e.contains("unknown") && e.contains("rnd") && e.contains("finetune"), "{e}");
    let e = serde_json::from_str::<SequenceConfig>(
        r#"{"name":"x","tasks":["toy-a"],"method":"magic","algo":"sac","steps_per_task":1}"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("magic"), "{e}");
    let mut c = toy_config(Method::Clonex);
    c.algo = Algo::Ppo;
    assert!(err(&c).contains("clonex"));
    // Resuming a directory written by another config names the field.
    let mut c = toy_config(Method::Finetune);
    c.steps_per_task = 600;
    c.sac.warmup_steps = 100;
    run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("y"))).unwrap();
    c.seed = 8;
    let e = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("y"))).unwrap_err().to_string();
    assert!(e.contains("different config") && e.contains("seed"), "{e}");
}

/// The two-task study on the toy tasks, as the official code runs it: every
/// task from scratch once per seed (shared by the pairs), then each ordered
/// group pair's second task as a one-task run starting from its first task's
/// final networks; the matrix, the from-scratch row and the plot.
#[test]
fn two_task_study_runs_the_official_design() {
    use continual::experiment::{final_success, Design, Experiment};
    use continual::study::{Group, StudySpec};
    let dir = tempfile::tempdir().unwrap();
    let mut base = toy_config(Method::Finetune);
    base.shared_head = false;
    base.steps_per_task = 1_500;
    base.eval_every_steps = 1_500;
    base.eval_episodes = 5;
    base.sac.actor = MlpConfig::relu(&[32, 32]);
    base.sac.critic = MlpConfig::relu(&[32, 32]);
    let mut spec = StudySpec::paper(base, vec![1]);
    spec.groups = vec![
        Group { name: "a".into(), tasks: vec!["toy-a".into(), "conflict-a".into()] },
        Group { name: "b".into(), tasks: vec!["toy-b".into(), "conflict-b".into()] },
    ];
    spec.rows = vec!["a".into(), "b".into()];
    spec.cols = spec.rows.clone();
    let exp = Experiment {
        name: "toy-study".into(),
        runs_dir: dir.path().join("runs"),
        results_dir: dir.path().join("results"),
        design: Design::Study(spec.clone()),
    };
    let plan = exp.plan(&ToyTasks).unwrap();
    // 4 tasks from scratch + 4 ordered pairs (2 same-group), one seed.
    assert_eq!(plan.len(), 8, "{:?}", plan.iter().map(|r| &r.id).collect::<Vec<_>>());
    let pairs = spec.pairs().unwrap();
    assert_eq!(pairs.len(), 4);
    for p in &pairs {
        if p.first_group == p.second_group {
            assert_ne!(p.first, p.second, "a same-group pair uses two different tasks");
        }
    }
    // Scratch runs first, then pairs that start from them.
    for r in &plan {
        assert_eq!(r.config.tasks.len(), 1);
        if let Some(after) = &r.after {
            assert_eq!(r.config.init_from.as_deref(), Some(exp.run_dir(after).to_str().unwrap()));
            let i = plan.iter().position(|x| &x.id == after).unwrap();
            assert!(i < plan.iter().position(|x| x.id == r.id).unwrap());
        }
    }
    // A pair cannot start before its first task's run finished: a clear error.
    let pair = plan.iter().find(|r| r.after.is_some()).unwrap();
    let e = run_sequence(&pair.config, &ToyTasks, &RunOptions::new(exp.run_dir(&pair.id))).unwrap_err().to_string();
    assert!(e.contains("init_from") && e.contains("R.json"), "{e}");
    let _ = std::fs::remove_dir_all(exp.run_dir(&pair.id));
    for r in &plan {
        run_sequence(&r.config, &ToyTasks, &RunOptions::new(exp.run_dir(&r.id))).unwrap();
    }
    let res = continual::study::aggregate(&spec, &|id: &str| exp.runs_dir.join(id), &exp.results_dir).unwrap();
    assert_eq!((res.finished_runs, res.planned_runs), (8, 8));
    for (a, row) in res.matrix.iter().enumerate() {
        for (b, c) in row.iter().enumerate() {
            let c = c.as_ref().unwrap_or_else(|| panic!("cell ({a}, {b}) missing"));
            assert_eq!(c.values.len(), 1);
            let p = pairs.iter().find(|p| p.first_group == res.groups[a] && p.second_group == res.groups[b]).unwrap();
            let v = final_success(&exp.run_dir(&continual::study::pair_id(p, 1))).unwrap().unwrap();
            assert_eq!(c.values[0], v);
        }
    }
    // The top row averages every task of the group from scratch.
    for (g, c) in spec.groups.iter().zip(&res.scratch) {
        assert_eq!(c.tasks, g.tasks);
        let want: f64 = g
            .tasks
            .iter()
            .map(|t| final_success(&exp.run_dir(&continual::study::scratch_id(t, 1))).unwrap().unwrap())
            .sum::<f64>()
            / g.tasks.len() as f64;
        assert!((c.stats.as_ref().unwrap().mean - want).abs() < 1e-12);
    }
    for f in ["study.json", "two_task_matrix.png", "summary.md"] {
        assert!(exp.results_dir.join(f).exists(), "{f}");
    }
    // Unknown task in a group: a clear error naming it.
    let mut bad = spec.clone();
    bad.groups[0].tasks.push("nope".into());
    let e = bad.plan(&exp.runs_dir, &ToyTasks).unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("study.groups.a"), "{e}");
}

/// The second task of a pair starts from the first task's FINAL networks
/// (weights only): a one-step continuation of a finished run evaluates like
/// that run's end, while the same step from scratch does not.
#[test]
fn init_from_starts_from_the_first_runs_final_networks() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = toy_config(Method::Finetune);
    a.tasks = vec!["toy-a".into()];
    a.steps_per_task = 3_000;
    a.eval_every_steps = 3_000;
    let ra = run_sequence(&a, &ToyTasks, &RunOptions::new(dir.path().join("a"))).unwrap();
    assert!(
        ra.online_final[0] > 0.5,
        "the first run must learn for the check to mean something: {:?}",
        ra.online_final
    );
    let mut b = a.clone();
    b.steps_per_task = 1;
    b.init_from = Some(dir.path().join("a").to_string_lossy().into_owned());
    let rb = run_sequence(&b, &ToyTasks, &RunOptions::new(dir.path().join("b"))).unwrap();
    assert_eq!(rb.online_final[0], ra.online_final[0]);
    let mut c = b.clone();
    c.init_from = None;
    let rc = run_sequence(&c, &ToyTasks, &RunOptions::new(dir.path().join("c"))).unwrap();
    assert!(rc.online_final[0] < ra.online_final[0], "from scratch {:?} vs {:?}", rc.online_final, ra.online_final);
    // Weights only: the continued run's optimiser, counters and buffer are its own.
    let st: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("b/checkpoint/learner.json")).unwrap()).unwrap();
    assert_eq!(st["env_steps"], 1);
    // Only fine-tuning continues another run; other methods are refused by name.
    let mut d = b.clone();
    d.method = Method::Rnd;
    let e = run_sequence(&d, &ToyTasks, &RunOptions::new(dir.path().join("d"))).unwrap_err().to_string();
    assert!(e.contains("init_from"), "{e}");
}
