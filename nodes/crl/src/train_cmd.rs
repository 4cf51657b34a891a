//! `crl train`: one task, one algorithm, a step budget, a seed.

use anyhow::{Context, Result};
use clap::Args;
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
    /// Fixed goal (Meta-World rand_vec, JSON); default: the task's first train task in MT50(--seed).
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
    /// After training, render episodes of the final deterministic policy into
    /// OUT/videos/final.mp4 (as CleanRL's --capture-video; offscreen, crates/render).
    #[arg(long)]
    capture_video: bool,
    /// Episodes in the video.
    #[arg(long, default_value_t = 1)]
    video_episodes: usize,
    /// Camera of the video (corner, corner2, corner3, topview, behindGripper, gripperPOV).
    #[arg(long, default_value = "corner")]
    video_camera: String,
    /// Frame size of the video.
    #[arg(long, default_value = "640x480")]
    video_size: String,
}

pub fn run(a: TrainArgs) -> Result<()> {
    // Checked before training: a bad size would otherwise fail after hours.
    let size = render::parse_size(&a.video_size)?;
    let mut env = metaworld::make(&a.task).with_context(|| format!("making task {}", a.task))?;
    let goal = match &a.goal {
        Some(json) => {
            let g: Vec<f64> = serde_json::from_str(json).context("--goal must be a JSON list")?;
            env.set_goal(&g)?;
            g
        }
        // The paper's fixed goal: the task's first train task in MT50(seed).
        None => metaworld::goals::set_mt50_goal(&mut env, a.seed)?,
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
    // The same adapter the continual runner uses.
    let mut env = continual::MetaWorldEnv { env };
    let bar = crate::progress::steps(a.steps, &a.task);
    let summary = rl::train_with(&mut env, &algo, &opts, &mut |step| {
        if step >= bar.position() + 1000 || step == a.steps {
            bar.set_position(step);
        }
    });
    bar.finish_and_clear();
    println!("{}", serde_json::to_string(&summary?)?);
    if a.capture_video {
        let video = capture_video(&a, env.env, size)?;
        println!("{video}");
    }
    Ok(())
}

/// The final policy's episodes from the training goal, in OUT/videos/final.mp4.
fn capture_video(a: &TrainArgs, mut env: metaworld::SawyerEnv, size: (u32, u32)) -> Result<serde_json::Value> {
    let policy = crate::env_cmd::VideoPolicy::from_weights(&a.out.join(rl::POLICY_FILE), 0)?;
    let dir = a.out.join("videos");
    std::fs::create_dir_all(&dir)?;
    let camera = render::Camera::Named(a.video_camera.clone());
    crate::env_cmd::render_video(&mut env, policy, &camera, size, a.video_episodes, 80.0, &dir.join("final.mp4"))
}
