//! `crl bench graph`: training throughput through the node graph against the
//! in-process runner, and the cost of recording it, measured in one run.
//!
//! For each launch config given (default: the SAC and the PPO graph configs,
//! `quickstart.yaml` and `quickstart_ppo.yaml`), the same one-task config
//! (the config's first task, its algorithm settings and `num_envs`,
//! `eval_every_steps` = the budget so no intermediate evaluation is timed)
//! runs three ways, `--repeats` times each, interleaved so drift hits all:
//! 1. `inprocess`: `continual::run_sequence` (env and learner in one loop);
//! 2. `graph`: the node graph as threads of this process over DDS (`crl run`);
//! 3. `graph+recorder`: the same graph with recorder_node recording every topic;
//! 4. with `--drivers N`: `graph N drivers`, the graph with N sim nodes sharing
//!    the slots and stepping at once (ratio to the one-driver graph printed).
//!
//! Each run's training steps/s is what its own learner measured over the
//! training loop (`task_reports[0].train_steps_per_sec` in `R.json`: warm-up
//! included, the end-of-task evaluation and distillation not). Printed: the
//! median of each, and the ratios graph/inprocess (target >= 0.95) and
//! (graph+recorder)/graph (the recorder's overhead), each the median of the
//! per-repeat ratios of back-to-back runs, so drift of a shared machine
//! cancels; `--out FILE` also writes them as JSON with the command and config.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use transport::runtime::Shutdown;

use crate::{graph_cmd, launch_config};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Training steps/s: node graph vs in-process runner, and with the recorder.
    Graph(GraphBenchArgs),
    /// `policy/act` round trip through the running policy node (p50/p99) vs a
    /// bare echo service of the same type and Cyclone's ddsperf ping/pong,
    /// all measured in the same run.
    Act(ActBenchArgs),
}

#[derive(Debug, Args)]
pub struct ActBenchArgs {
    /// Calls per variant (after 200 warm-up calls each).
    #[arg(long, default_value_t = 5000)]
    calls: usize,
    /// Launch config whose SAC actor architecture is served (default: quickstart).
    #[arg(long)]
    config: Option<PathBuf>,
    /// DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Seconds of the ddsperf ping/pong reference measured first.
    #[arg(long, default_value_t = 4)]
    ddsperf_secs: u32,
    /// Write the numbers as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct GraphBenchArgs {
    /// Launch configs, each measured in the same run (default: the SAC and PPO
    /// graph configs, launch_configs/quickstart.yaml and quickstart_ppo.yaml,
    /// with their `num_envs`); each method must run in the graph.
    configs: Vec<PathBuf>,
    /// Override each config's `num_envs` (envs per driver exchange).
    #[arg(long)]
    num_envs: Option<usize>,
    /// Task (default: the config's first).
    #[arg(long)]
    task: Option<String>,
    /// Env steps (default: the config's steps_per_task).
    #[arg(long)]
    steps: Option<u64>,
    /// Runs of each variant.
    #[arg(long, default_value_t = 1)]
    repeats: usize,
    /// Skip the recorder variant.
    #[arg(long)]
    no_recorder: bool,
    /// Also run the graph with this many drivers (sim nodes sharing the
    /// `num_envs` slots and stepping at once; the config's `num_envs` must be
    /// at least this) and print its ratio to the one-driver graph.
    #[arg(long, default_value_t = 1)]
    drivers: usize,
    /// DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Write the numbers as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(c: BenchCommand) -> Result<()> {
    match c {
        BenchCommand::Graph(a) => graph(a),
        BenchCommand::Act(a) => act(a),
    }
}

/// `task_reports[0].train_steps_per_sec` of a results directory.
fn train_sps(dir: &Path) -> Result<f64> {
    let p = dir.join("R.json");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).with_context(|| p.display().to_string())?)?;
    v["task_reports"][0]["train_steps_per_sec"]
        .as_f64()
        .with_context(|| format!("{}: no train_steps_per_sec", p.display()))
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => (s[n / 2 - 1] + s[n / 2]) / 2.0,
    }
}

fn graph(a: GraphBenchArgs) -> Result<()> {
    let paths = if a.configs.is_empty() {
        vec![PathBuf::from("launch_configs/quickstart.yaml"), PathBuf::from("launch_configs/quickstart_ppo.yaml")]
    } else {
        a.configs.clone()
    };
    anyhow::ensure!(a.task.is_none() || paths.len() == 1, "--task: with one config only");
    anyhow::ensure!(a.repeats > 0, "--repeats: must be positive");
    if let Some(d) = a.domain {
        std::env::set_var("ROS_DOMAIN_ID", d.to_string());
    }
    // Ctrl-C stops whichever graph runs (one handler for the whole command).
    let shutdown = Shutdown::on_signals()?;
    let mut reports = Vec::new();
    for path in &paths {
        reports.push(graph_one(&a, path, &shutdown)?);
    }
    if let Some(o) = &a.out {
        // One config: its report as it was; several: a list.
        let j = match reports.len() {
            1 => reports.remove(0),
            _ => serde_json::json!({
                "command": std::env::args().collect::<Vec<_>>().join(" "),
                "runs": reports,
            }),
        };
        if let Some(d) = o.parent() {
            std::fs::create_dir_all(d)?;
        }
        std::fs::write(o, serde_json::to_string_pretty(&j)?)?;
        println!("wrote {}", o.display());
    }
    Ok(())
}

/// One config's variants, interleaved over the repeats; its report as JSON.
fn graph_one(a: &GraphBenchArgs, path: &Path, shutdown: &Shutdown) -> Result<serde_json::Value> {
    let lc = launch_config::load(path)?;
    let mut cfg = lc.sequence.clone();
    let task = a.task.clone().unwrap_or_else(|| cfg.tasks[0].clone());
    anyhow::ensure!(metaworld::task_names().contains(&task.as_str()), "--task: unknown task {task:?}");
    cfg.tasks = vec![task.clone()];
    if let Some(s) = a.steps {
        anyhow::ensure!(s > 0, "--steps: must be positive");
        cfg.steps_per_task = s;
    }
    if let Some(k) = a.num_envs {
        cfg.num_envs = k;
    }
    cfg.eval_every_steps = cfg.steps_per_task;
    cfg.eval_episodes = 1;
    cfg.name = format!("bench-{}", cfg.name);
    cfg.validate(&continual::MetaWorldTasks).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let tmp = tempfile::tempdir()?;
    anyhow::ensure!(
        (1..=transport::names::MAX_DRIVERS).contains(&a.drivers) && (a.drivers == 1 || cfg.num_envs >= a.drivers),
        "--drivers: 1..={} and at most num_envs ({})",
        transport::names::MAX_DRIVERS,
        cfg.num_envs
    );
    let drivers_variant = format!("graph {} drivers", a.drivers);
    let mut variants: Vec<&str> = vec!["inprocess", "graph"];
    if !a.no_recorder {
        variants.push("graph+recorder");
    }
    if a.drivers > 1 {
        variants.push(&drivers_variant);
    }
    let mut sps: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let mut recorded_messages = Vec::new();
    // Messages per recorded topic (the first recorded run).
    let mut recorded_topics = serde_json::Map::new();
    let bar = crate::progress::counted((a.repeats * variants.len()) as u64, "runs", &format!("bench graph {task}"));
    for r in 0..a.repeats {
        for (k, v) in variants.iter().enumerate() {
            bar.set_message(format!("repeat {r} {v}"));
            let out = tmp.path().join(format!("{r}-{k}"));
            let t0 = Instant::now();
            match *v {
                "inprocess" => {
                    let mut opts = continual::RunOptions::new(&out);
                    opts.command = "crl bench graph (in-process variant)".into();
                    continual::run_sequence(&cfg, &continual::MetaWorldTasks, &opts)
                        .map_err(|e| anyhow::anyhow!("in-process run: {e}"))?;
                }
                _ => {
                    let mcap = out.with_extension("mcap");
                    let record = (*v == "graph+recorder").then_some(mcap.as_path());
                    let drivers = if *v == drivers_variant { a.drivers } else { 1 };
                    let nodes = graph_cmd::plan_config(&cfg, &out, record, None, drivers)?;
                    let sd = Shutdown::new();
                    // Ctrl-C stops the graph too.
                    let stop = shutdown;
                    std::thread::scope(|s| -> Result<()> {
                        let watcher = s.spawn(|| {
                            while !sd.is_set() {
                                if stop.is_set() {
                                    sd.trigger();
                                }
                                std::thread::sleep(std::time::Duration::from_millis(100));
                            }
                        });
                        let r = graph_cmd::run_nodes(&nodes, &sd);
                        sd.trigger();
                        let _ = watcher.join();
                        r.map(|_| ())
                    })?;
                    if record.is_some() {
                        let info = record::info(&mcap)?;
                        recorded_messages.push(info.topics.iter().map(|t| t.message_count).sum::<u64>());
                        if recorded_topics.is_empty() {
                            for t in &info.topics {
                                recorded_topics.insert(t.topic.clone(), t.message_count.into());
                            }
                        }
                    }
                }
            }
            let x = train_sps(&out)?;
            crate::progress::line(&format!(
                "bench: repeat {r} {v:<17} {x:8.1} steps/s ({:.0} s wall, {} steps of {task})",
                t0.elapsed().as_secs_f64(),
                cfg.steps_per_task
            ));
            bar.inc(1);
            sps[k].push(x);
            if shutdown.is_set() {
                anyhow::bail!("interrupted");
            }
        }
    }
    bar.finish_and_clear();
    let med: Vec<f64> = sps.iter().map(|v| median(v)).collect();
    println!(
        "{}: {:?}, training steps/s, {task}, {} steps, num_envs {}, {} repeat(s), median:",
        path.display(),
        cfg.algo,
        cfg.steps_per_task,
        cfg.num_envs,
        a.repeats
    );
    for (v, m) in variants.iter().zip(&med) {
        println!("  {v:<17} {m:8.1}");
    }
    // Ratios of back-to-back runs of the same repeat (machine drift cancels), then their median.
    let paired = |a: usize, b: usize| median(&sps[a].iter().zip(&sps[b]).map(|(x, y)| x / y).collect::<Vec<_>>());
    let graph_ratio = paired(1, 0);
    println!("ratio graph / inprocess          {graph_ratio:.3}   (target >= 0.95; median of per-repeat ratios)");
    let rec_ratio = variants.iter().position(|v| *v == "graph+recorder").map(|k| paired(k, 1));
    if let Some(r) = rec_ratio {
        println!(
            "ratio graph+recorder / graph     {r:.3}   (recorder overhead {:.1}%, {} messages recorded per run)",
            (1.0 - r) * 100.0,
            recorded_messages.first().copied().unwrap_or(0)
        );
    }
    let drivers_ratio = variants.iter().position(|v| *v == drivers_variant).map(|k| (paired(k, 1), paired(k, 0)));
    if let Some((g, i)) = drivers_ratio {
        println!(
            "ratio graph {} drivers / graph    {g:.3}   (/ inprocess {i:.3}; {} cores here)",
            a.drivers,
            std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0)
        );
    }
    Ok(serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "launch_config": path.display().to_string(),
        "config": cfg,
        "host": {"cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0)},
        "variants": variants,
        "steps_per_sec": sps,
        "median_steps_per_sec": med,
        "ratio_graph_over_inprocess": graph_ratio,
        "ratio_recorder_over_graph": rec_ratio,
        "drivers": a.drivers,
        "ratio_drivers_over_graph": drivers_ratio.map(|r| r.0),
        "ratio_drivers_over_inprocess": drivers_ratio.map(|r| r.1),
        "recorded_messages": recorded_messages,
        "recorded_topics": recorded_topics,
    }))
}

fn percentiles(mut v: Vec<f64>) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    serde_json::json!({"p50": p(0.5), "p90": p(0.9), "p99": p(0.99), "max": p(1.0), "n": v.len()})
}

fn act(a: ActBenchArgs) -> Result<()> {
    use crl_msgs::crl_msgs::srv::{Act_Request, Act_Response};
    use transport::{names, runtime::serve_until, Node, RosArgs};

    anyhow::ensure!(a.calls >= 10, "--calls: at least 10");
    if let Some(d) = a.domain {
        std::env::set_var("ROS_DOMAIN_ID", d.to_string());
    }
    let domain = a.domain.or_else(|| std::env::var("ROS_DOMAIN_ID").ok().and_then(|v| v.parse().ok())).unwrap_or(0);
    // The reference first, on the same domain, before any node of ours exists.
    eprintln!("bench: measuring the ddsperf reference ({} s)", a.ddsperf_secs);
    let reference = transport::ddsperf::reference(domain, a.ddsperf_secs);
    let path = a.config.clone().unwrap_or_else(|| PathBuf::from("launch_configs/quickstart.yaml"));
    let cfg = launch_config::load(&path)?.sequence;
    let task = cfg.tasks[0].clone();
    let tmp = tempfile::tempdir()?;
    // A freshly initialised actor of the run's architecture, served from a file.
    let mut learner = continual::learner::Learner::build(&cfg, metaworld::OBS_DIM, metaworld::ACT_DIM, 1, cfg.seed)?;
    let weights = tmp.path().join("actor.safetensors");
    std::fs::write(&weights, learner.with_policy(|p| p.to_safetensors())??)?;
    let obs: Vec<f64> = (0..metaworld::OBS_DIM).map(|k| (k as f64 * 0.37).sin() * 0.3).collect();
    // In-process cost of the same deterministic action, for reference.
    let compute_us = {
        let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let mut out = vec![0.0f32; metaworld::ACT_DIM];
        let n = 20_000;
        let t = Instant::now();
        learner.with_policy(|p| {
            for _ in 0..n {
                p.act_deterministic(&x, 0, &mut out);
            }
        })?;
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    };

    let shutdown = Shutdown::new();
    let policy_args = RosArgs::parse([
        "--ros-args".to_string(),
        "-p".into(),
        format!("weights:={}", weights.display()),
        "-p".into(),
        format!("tasks:=[{task}]"),
    ])?;
    let mut echo_node = Node::new("act_echo", &RosArgs::default(), None)?;
    // The same service type on another name: a server that answers at once.
    let echo_srv = echo_node.server::<Act_Request, Act_Response>("/crl/bench/act_echo")?;
    let mut client_node = Node::new("act_bench", &RosArgs::default(), None)?;
    let policy_client = client_node.client::<Act_Request, Act_Response>(names::POLICY_ACT)?;
    let echo_client = client_node.client::<Act_Request, Act_Response>("/crl/bench/act_echo")?;
    let result = std::thread::scope(|s| -> Result<serde_json::Value> {
        let sd = shutdown.clone();
        let policy = s.spawn(move || policy_node::run(&policy_args, &sd));
        let sd = shutdown.clone();
        s.spawn(move || {
            serve_until(&echo_srv, &sd, |_| Act_Response {
                ok: true,
                message: "echo".into(),
                action: vec![0.0; metaworld::ACT_DIM],
                policy_version: 0,
            })
        });
        let run = || -> Result<serde_json::Value> {
            policy_client.wait_ready(&client_node, std::time::Duration::from_secs(30))?;
            echo_client.wait_ready(&client_node, std::time::Duration::from_secs(30))?;
            let req = Act_Request { task: task.clone(), observation: obs.clone() };
            let timeout = std::time::Duration::from_secs(5);
            for c in [&policy_client, &echo_client] {
                for _ in 0..200 {
                    let r = c.call_idempotent(req.clone(), timeout, 3)?;
                    anyhow::ensure!(r.ok, "warm-up call refused: {}", r.message);
                }
            }
            // Interleaved blocks, so drift on the machine hits both alike.
            let (mut pol, mut echo) = (Vec::with_capacity(a.calls), Vec::with_capacity(a.calls));
            let block = (a.calls / 10).max(1);
            while pol.len() < a.calls {
                for (c, v) in [(&policy_client, &mut pol), (&echo_client, &mut echo)] {
                    for _ in 0..block.min(a.calls - v.len()) {
                        let t = Instant::now();
                        let r = futures::executor::block_on(c.call(req.clone(), timeout))?;
                        v.push(t.elapsed().as_secs_f64() * 1e6);
                        anyhow::ensure!(r.ok && r.action.len() == metaworld::ACT_DIM, "bad answer: {}", r.message);
                    }
                }
            }
            Ok(serde_json::json!({"policy_act_us": percentiles(pol), "echo_us": percentiles(echo)}))
        };
        let r = run();
        shutdown.trigger();
        policy.join().map_err(|_| anyhow::anyhow!("policy node panicked"))??;
        r
    })?;
    let (p, e) = (&result["policy_act_us"], &result["echo_us"]);
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    println!("policy/act round trip ({} calls, {task}, actor {:?}):", a.calls, cfg.sac.actor.hidden);
    println!("  policy node  p50 {:7.1} us  p99 {:7.1} us", f(p, "p50"), f(p, "p99"));
    println!("  bare echo    p50 {:7.1} us  p99 {:7.1} us", f(e, "p50"), f(e, "p99"));
    println!("  in-process deterministic action {compute_us:.1} us");
    match &reference {
        Ok(r) => println!(
            "  ddsperf      p50 {:7.1} us  p99 {:7.1} us  (Cyclone DDS C ping/pong, 12 B, {} round trips, this run)",
            r.p50_us, r.p99_us, r.roundtrips
        ),
        Err(why) => println!("  ddsperf      unavailable: {why}"),
    }
    println!("ratio policy/echo p50 {:.2}, p99 {:.2}", f(p, "p50") / f(e, "p50"), f(p, "p99") / f(e, "p99"));
    match &reference {
        Ok(r) => println!(
            "ratio policy/ddsperf p50 {:.2}, p99 {:.2}; echo/ddsperf p50 {:.2}",
            f(p, "p50") / r.p50_us,
            f(p, "p99") / r.p99_us,
            f(e, "p50") / r.p50_us
        ),
        Err(_) => println!("ratio policy/ddsperf: no reference measured, no ratio"),
    }
    if let Some(o) = &a.out {
        let j = serde_json::json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "launch_config": path.display().to_string(),
            "task": task,
            "actor_hidden": cfg.sac.actor.hidden,
            "calls": a.calls,
            "service_mapping": format!("{:?}", client_node.service_mapping()),
            "policy_act_us": p,
            "echo_us": e,
            "in_process_action_us": compute_us,
            "ddsperf_reference": match &reference {
                Ok(r) => serde_json::to_value(r)?,
                Err(why) => serde_json::json!({"unavailable": why}),
            },
            "host": {"cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0)},
        });
        if let Some(d) = o.parent() {
            std::fs::create_dir_all(d)?;
        }
        std::fs::write(o, serde_json::to_string_pretty(&j)?)?;
        println!("wrote {}", o.display());
    }
    Ok(())
}
