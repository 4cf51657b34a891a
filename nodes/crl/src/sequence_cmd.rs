//! `crl sequence`: run a task sequence in-process (no DDS) from a launch
//! config, writing the continual runner's results directory; `crl study`:
//! the two-task study (the paper's Figure 2).

use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

use crate::launch_config;

#[derive(Debug, Args)]
pub struct SequenceArgs {
    /// Launch config (launch_configs/*.yaml).
    config: PathBuf,
    /// Results directory (default: the config's `out`, else results/<name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Results directory of an R&D run of the same tasks: its from-scratch
    /// online learners give R_single (negative transfer) and FT's reference.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Override the env-step budget per task.
    #[arg(long)]
    steps_per_task: Option<u64>,
    /// Override the evaluation interval.
    #[arg(long)]
    eval_every: Option<u64>,
    /// Override the evaluation episodes.
    #[arg(long)]
    eval_episodes: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Recompute the summary (with --reference) without training.
    #[arg(long)]
    summarize_only: bool,
    /// Play every evaluation and rollout episode even when they repeat bit
    /// for bit (same results, slower: for timing what folding saves).
    #[arg(long)]
    play_every_episode: bool,
}

pub fn run(a: SequenceArgs) -> Result<()> {
    let lc = launch_config::load(&a.config)?;
    let mut cfg = lc.sequence.clone();
    if let Some(s) = a.steps_per_task {
        cfg.steps_per_task = s;
    }
    if let Some(s) = a.eval_every {
        cfg.eval_every_steps = s;
    }
    if let Some(s) = a.eval_episodes {
        cfg.eval_episodes = s;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(&lc.out));
    let mut opts = continual::RunOptions::new(&out);
    opts.reference = a.reference.clone();
    opts.play_every_episode = a.play_every_episode;
    if a.summarize_only {
        opts.stop_after_tasks = Some(0);
    }
    let report = continual::run_sequence(&cfg, &continual::MetaWorldTasks, &opts)
        .with_context(|| format!("sequence {} -> {}", cfg.name, out.display()))?;
    print!("{}", continual::runner::table_row(&cfg, &report.summary, report.completed));
    println!("results: {}", out.display());
    Ok(())
}

#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Tasks (default: one per group of the paper's 8).
    #[arg(long, value_delimiter = ',')]
    tasks: Option<Vec<String>>,
    /// Env steps per task.
    #[arg(long, default_value_t = 100_000)]
    steps_per_task: u64,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 10)]
    eval_episodes: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Results directory.
    #[arg(long, default_value = "results/two-task")]
    out: PathBuf,
}

pub fn run_study(a: StudyArgs) -> Result<()> {
    let tasks: Vec<String> =
        a.tasks.unwrap_or_else(|| continual::study::DEFAULT_TASKS.iter().map(|s| s.to_string()).collect());
    let names: Vec<&str> = tasks.iter().map(String::as_str).collect();
    let mut base = continual::SequenceConfig::new(
        "two-task",
        &names,
        continual::Method::Finetune,
        continual::Algo::Sac,
        a.steps_per_task,
    );
    base.seed = a.seed;
    base.eval_episodes = a.eval_episodes;
    base.eval_every_steps = a.steps_per_task;
    let cfg = continual::study::StudyConfig { tasks, base };
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let r = continual::study::run_study(&cfg, &continual::MetaWorldTasks, &a.out, &command)?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}
