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
    /// Videos of what the policy does (as CleanRL's --capture-video; offscreen,
    /// crates/render): the first episode of every periodic evaluation, as the
    /// evaluation played it, into OUT/videos/eval_<steps>.mp4 (listed in
    /// OUT/videos/videos.jsonl beside the evaluation's numbers), and after
    /// training the final policy's episodes into OUT/videos/final.mp4.
    #[arg(long)]
    capture_video: bool,
    /// Episodes in the final video.
    #[arg(long, default_value_t = 1)]
    video_episodes: usize,
    /// Camera of the video (corner, corner2, corner3, topview, behindGripper, gripperPOV).
    #[arg(long, default_value = "corner")]
    video_camera: String,
    /// Frame size of the video.
    #[arg(long, default_value = "640x480")]
    video_size: String,
    /// Where the gradient updates (SAC and PPO) run: the fused CPU kernels
    /// (default), or candle on `cpu` or `cuda` / `cuda:N` (a build with
    /// `--features cuda`); sampling, the buffer and acting stay on the host.
    #[arg(long)]
    device: Option<String>,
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
        device: a.device.clone(),
        ..Default::default()
    };
    if let Some(d) = &a.device {
        // Checked before training: a build without CUDA says so now, not after the env is up.
        rl::candle_ref::device(d)?;
    }
    std::fs::create_dir_all(&a.out)?;
    let run = serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "task": env.name(),
        "goal": goal,
        "algo": algo,
        "options": opts,
    });
    std::fs::write(a.out.join("run.json"), serde_json::to_string_pretty(&run)?)?;
    // The evaluations' videos play on a second env of the same task and goal,
    // so the training env is the same with and without them.
    let eval_videos = if a.capture_video {
        let mut video_env = metaworld::make(&a.task)?;
        video_env.set_goal(&goal)?;
        Some(EvalVideos::new(video_env, &a, size)?)
    } else {
        None
    };
    // The same adapter the continual runner uses.
    let mut env = continual::MetaWorldEnv { env };
    let mut hooks = Hooks { bar: crate::progress::steps(a.steps, &a.task), total: a.steps, videos: eval_videos };
    let summary = rl::train_with(&mut env, &algo, &opts, &mut hooks);
    hooks.bar.finish_and_clear();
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

/// What `crl train` does while training: the progress bar, the evaluations' videos.
struct Hooks {
    bar: indicatif::ProgressBar,
    total: u64,
    videos: Option<EvalVideos>,
}

impl rl::TrainHooks for Hooks {
    fn on_steps(&mut self, step: u64) {
        if step >= self.bar.position() + 1000 || step == self.total {
            self.bar.set_position(step);
        }
    }

    fn on_eval(&mut self, step: u64, agent: &mut dyn rl::Agent, result: &rl::EvalResult) -> rl::Result<()> {
        match &mut self.videos {
            // (Not inside the bar's `suspend`: the log lines already suspend it, and nesting deadlocks.)
            Some(v) => v.record(step, agent, result).map_err(|e| rl::RlError::Hook(e.into())),
            None => Ok(()),
        }
    }
}

/// One video per periodic evaluation: its first episode, played again by the
/// same deterministic policy from the same (fixed-goal) reset, so the video
/// shows what the evaluation scored (its return, to the bit, is written
/// beside the evaluation's mean return; with one evaluation episode the two
/// are equal).
struct EvalVideos {
    env: metaworld::SawyerEnv,
    camera: render::Camera,
    size: (u32, u32),
    dir: PathBuf,
    index: std::fs::File,
}

impl EvalVideos {
    fn new(env: metaworld::SawyerEnv, a: &TrainArgs, size: (u32, u32)) -> Result<Self> {
        let dir = a.out.join("videos");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("videos.jsonl");
        // A resumed run keeps the lines of the evaluations it already made.
        let index = std::fs::OpenOptions::new()
            .create(true)
            .append(a.resume)
            .write(true)
            .truncate(!a.resume)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(Self { env, camera: render::Camera::Named(a.video_camera.clone()), size, dir, index })
    }

    fn record(&mut self, step: u64, agent: &mut dyn rl::Agent, result: &rl::EvalResult) -> Result<()> {
        use std::io::Write;
        let file = self.dir.join(format!("eval_{step:09}.mp4"));
        let policy = crate::env_cmd::VideoPolicy::Learner(agent);
        let v = crate::env_cmd::render_video(&mut self.env, policy, &self.camera, self.size, 1, 80.0, &file)?;
        let line = serde_json::json!({
            "global_step": step,
            "file": file.file_name().map(|f| f.to_string_lossy().into_owned()),
            "frames": v["frames"],
            "first_success_step": v["first_success_step"][0],
            "return": v["return"][0],
            "eval/success_rate": result.success_rate,
            "eval/mean_return": result.mean_return,
            "eval/episodes": result.episodes,
        });
        writeln!(self.index, "{line}").context("writing videos.jsonl")?;
        tracing::info!(step, file = %file.display(), "evaluation video");
        Ok(())
    }
}
