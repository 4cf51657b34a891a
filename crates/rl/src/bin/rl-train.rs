//! `rl-train`: trains SAC or PPO on the built-in point-mass task (a smoke
//! run of the library's `train` entry point; Meta-World runs go through `crl`).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use rl::{train, AlgoConfig, MlpConfig, PointMass, PointMassConfig, PpoConfig, SacConfig, TrainOptions};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Algo {
    Sac,
    Ppo,
}

/// Train one algorithm on the point-mass toy task.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Algorithm.
    #[arg(long, value_enum, default_value = "sac")]
    algo: Algo,
    /// Env-step budget.
    #[arg(long, default_value_t = 10_000)]
    steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory (metrics.jsonl, checkpoint/, policy.safetensors).
    #[arg(long, default_value = "runs/rl-train")]
    out: PathBuf,
    /// Algorithm config as JSON (a file); defaults to a toy-sized config.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Evaluate every N env steps.
    #[arg(long, default_value_t = 2_000)]
    eval_every: u64,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 20)]
    eval_episodes: usize,
    /// Resume from OUT/checkpoint when present.
    #[arg(long)]
    resume: bool,
    /// End episodes on success (terminal states).
    #[arg(long)]
    terminate_on_success: bool,
}

fn toy_config(algo: Algo) -> AlgoConfig {
    match algo {
        Algo::Sac => AlgoConfig::Sac(SacConfig {
            actor: MlpConfig::relu(&[64, 64]),
            critic: MlpConfig::relu(&[64, 64]),
            warmup_steps: 1_000,
            update_every_steps: 50,
            target_entropy: None,
            ..SacConfig::default()
        }),
        Algo::Ppo => AlgoConfig::Ppo(PpoConfig {
            policy: MlpConfig::tanh(&[64, 64]),
            value: MlpConfig::tanh(&[64, 64]),
            steps_per_iteration: 2_000,
            epochs: 10,
            minibatch_size: 64,
            ..PpoConfig::default()
        }),
    }
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    let args = Args::parse();
    let algo = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?
        }
        None => toy_config(args.algo),
    };
    let mut env =
        PointMass::new(PointMassConfig { terminate_on_success: args.terminate_on_success, ..Default::default() });
    let opts = TrainOptions {
        total_steps: args.steps,
        seed: args.seed,
        out_dir: args.out.clone(),
        eval_every_steps: args.eval_every,
        eval_episodes: args.eval_episodes,
        log_every_steps: 2_000,
        resume: args.resume,
        ..TrainOptions::default()
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    std::fs::write(args.out.join("config.json"), serde_json::to_string_pretty(&algo)?)?;
    let s = train(&mut env, &algo, &opts).context("training")?;
    println!("{}", serde_json::to_string(&s)?);
    Ok(())
}
