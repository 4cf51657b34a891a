//! `crl sequence`: run a task sequence in-process (no DDS) from a launch
//! config, writing the continual runner's results directory.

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
    let budget = launch_config::Overrides {
        steps_per_task: a.steps_per_task,
        eval_every_steps: a.eval_every,
        eval_episodes: a.eval_episodes,
    };
    budget.apply(&mut cfg);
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
    let bar = crate::progress::steps(cfg.total_steps(), &cfg.name);
    let b = bar.clone();
    let tasks = cfg.tasks.len();
    opts.on_progress = Some(continual::ProgressFn(std::sync::Arc::new(move |p: continual::Progress<'_>| {
        if b.position() == 0 || p.global_step >= b.position() + 1000 || p.global_step == p.total_steps {
            b.set_position(p.global_step);
            b.set_message(format!("task {}/{tasks} {}", p.task + 1, p.name));
        }
    })));
    let report = continual::run_sequence(&cfg, &continual::MetaWorldTasks, &opts)
        .with_context(|| format!("sequence {} -> {}", cfg.name, out.display()));
    bar.finish_and_clear();
    let report = report?;
    print!("{}", continual::results::table_row(&cfg, &report.summary, report.completed));
    println!("results: {}", out.display());
    Ok(())
}
