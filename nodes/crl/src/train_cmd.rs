//! `crl train`: one task, one algorithm, a step budget, a seed.

use anyhow::{Context, Result};
use clap::Args;
use metaworld::SawyerEnv;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Meta-World task.
    #[arg(long)]
    task: String,
    /// sac or ppo.
    #[arg(long, default_value = "sac")]
    algo: String,
    /// Env-step budget.
    #[arg(long, default_value_t = 300_000)]
    steps: u64,
    /// Seed of networks, exploration and (unless --goal is given) the task's fixed goal.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Fixed goal (Meta-World rand_vec, JSON); default: sampled from --seed.
    #[arg(long)]
    goal: Option<String>,
    /// Algorithm config as JSON (fields not given take the paper's defaults), e.g. '{"batch_size": 128}'.
    #[arg(long)]
    config: Option<String>,
    /// Output directory (metrics.jsonl, checkpoint/, policy.safetensors, run.json).
    #[arg(long)]
    out: PathBuf,
    /// Evaluate every this many env steps.
    #[arg(long, default_value_t = 25_000)]
    eval_every: u64,
    /// Deterministic episodes per evaluation (the paper uses 50).
    #[arg(long, default_value_t = 50)]
    eval_episodes: usize,
    /// Resume from OUT/checkpoint if present.
    #[arg(long)]
    resume: bool,
}

/// A Meta-World task with a fixed goal as an `rl::Env` (f32 at the learner's side).
#[derive(Debug)]
pub struct MetaWorldEnv {
    pub env: SawyerEnv,
}

impl rl::Env for MetaWorldEnv {
    fn obs_dim(&self) -> usize {
        metaworld::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        metaworld::ACT_DIM
    }
    fn reset(&mut self, _seed: u64) -> Result<Vec<f32>, rl::EnvError> {
        // The goal is fixed per task (the paper's protocol), so resets are deterministic.
        Ok(self.env.reset()?.iter().map(|&v| v as f32).collect())
    }
    fn step(&mut self, action: &[f32]) -> Result<rl::Step, rl::EnvError> {
        let a: Vec<f64> = action.iter().map(|&v| f64::from(v)).collect();
        let s = self.env.step(&a)?;
        Ok(rl::Step {
            obs: s.obs.iter().map(|&v| v as f32).collect(),
            reward: s.reward as f32,
            terminated: false,
            truncated: s.truncated,
            success: s.info.success,
        })
    }
}

pub fn run(a: TrainArgs) -> Result<()> {
    let mut env = metaworld::make(&a.task).with_context(|| format!("making task {}", a.task))?;
    let goal = match &a.goal {
        Some(json) => {
            let g: Vec<f64> = serde_json::from_str(json).context("--goal must be a JSON list")?;
            env.set_goal(&g)?;
            g
        }
        None => env.sample_goal(&mut ChaCha8Rng::seed_from_u64(a.seed)),
    };
    let mut algo: serde_json::Value = match &a.config {
        Some(c) => serde_json::from_str(c).context("--config must be a JSON object")?,
        None => serde_json::json!({}),
    };
    algo["algo"] = serde_json::Value::String(a.algo.clone());
    let algo: rl::AlgoConfig = serde_json::from_value(algo).context("invalid algorithm config")?;
    let opts = rl::TrainOptions {
        total_steps: a.steps,
        seed: a.seed,
        out_dir: a.out.clone(),
        eval_every_steps: a.eval_every,
        eval_episodes: a.eval_episodes,
        eval_max_steps: metaworld::MAX_PATH_LENGTH,
        resume: a.resume,
        ..Default::default()
    };
    std::fs::create_dir_all(&a.out)?;
    let run = serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "task": env.name(),
        "goal": goal,
        "algo": algo,
        "options": opts,
    });
    std::fs::write(a.out.join("run.json"), serde_json::to_string_pretty(&run)?)?;
    let mut env = MetaWorldEnv { env };
    let summary = rl::train(&mut env, &algo, &opts)?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
