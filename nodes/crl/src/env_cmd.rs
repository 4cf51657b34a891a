//! `crl env ...`: tools to use and compare the Meta-World environment.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use metaworld::{SawyerEnv, ACT_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// List the known tasks.
    Tasks,
    /// Roll out a task for a goal and an action sequence; one JSON line per step.
    Rollout(RolloutArgs),
    /// Run a task's scripted expert policy and print its success rate over N goals.
    Scripted(ScriptedArgs),
    /// Env steps/s here vs Python Meta-World on uniform random actions (each side its own RNG), and the raw mj_step ceiling.
    Bench(BenchArgs),
    /// Render episodes of a task into an MP4 video (or PNG frames) offscreen: the
    /// scripted expert, or a trained policy's deterministic actions (--weights).
    Render(RenderArgs),
    /// What a trained policy does on a task, on the fixed goal a run of that
    /// seed trains on: success and return of its deterministic and sampled
    /// episodes, its log std, and how often its mean action sits at the action
    /// bounds (saturated) on the states its own exploration visits. One JSON object.
    Probe(ProbeArgs),
    /// List the named task sets (easy, hard, random, the 8 groups, cw10, cw20, mt50).
    Sets {
        /// Seed of the Random sequence's shuffle.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Per task: scripted success here vs Python (same 50 MT1 goals) and steps/s here vs
    /// Python; writes the table into a README between task-table markers.
    Report(ReportArgs),
}

#[derive(Debug, Args)]
pub struct ProbeArgs {
    /// Policy weights: a run's `policy.safetensors` (`crl train`, `crl sequence`, `crl experiment`).
    #[arg(long)]
    weights: PathBuf,
    /// Task to probe it on.
    #[arg(long)]
    task: String,
    /// Seed of the run whose goal to use (a run trains and evaluates on MT50(seed)'s goal).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The head to act with (multi-head actors: the task's place in its sequence).
    #[arg(long, default_value_t = 0)]
    head: usize,
    /// Sampled episodes (the policy's exploration; the deterministic one is always run).
    #[arg(long, default_value_t = 5)]
    episodes: usize,
    /// Seed of the sampling noise.
    #[arg(long, default_value_t = 0)]
    noise_seed: u64,
}

/// How often an action component sits at a bound of [-1, 1].
const AT_BOUND: f32 = 0.999;

/// What `crl env probe` prints.
#[derive(Debug, Serialize)]
pub struct Probe {
    pub task: String,
    pub seed: u64,
    pub weights: String,
    pub head: usize,
    /// The deterministic (mean) action's episode: success at any step, return.
    pub deterministic_success: bool,
    pub deterministic_return: f64,
    /// Sampled episodes: success rate and mean return.
    pub sampled_episodes: usize,
    pub sampled_success: f64,
    pub sampled_return: f64,
    /// Per action dimension, over the states of the sampled episodes: the
    /// policy's mean log std, mean |deterministic action|, the share of states
    /// where the deterministic action is at a bound (|a| >= 0.999), and the
    /// share of sampled actions at a bound; and the mean |Gaussian mean|
    /// before the squash or clip (PPO: how far past a bound a saturated mean
    /// sits, so a mean at 5 is told from one at 1.01).
    pub log_std: Vec<f64>,
    pub mean_abs_action: Vec<f64>,
    pub mean_at_bound: Vec<f64>,
    pub sampled_at_bound: Vec<f64>,
    pub mean_abs_pre_squash: Vec<f64>,
    /// Env steps the per-dimension figures average over.
    pub states: usize,
}

fn probe(a: ProbeArgs) -> Result<()> {
    use continual::TaskSet as _;
    let bytes = std::fs::read(&a.weights).with_context(|| format!("reading {}", a.weights.display()))?;
    let mut pol =
        rl::policy_from_safetensors(&bytes).with_context(|| format!("{}: policy weights", a.weights.display()))?;
    let mut env = continual::MetaWorldTasks.make(&a.task, a.seed)?;
    anyhow::ensure!(
        pol.obs_dim() == env.obs_dim() && pol.act_dim() == env.act_dim(),
        "{}: the policy maps {} observation values to {} actions; {} has {} and {}",
        a.weights.display(),
        pol.obs_dim(),
        pol.act_dim(),
        a.task,
        env.obs_dim(),
        env.act_dim()
    );
    anyhow::ensure!(a.head < pol.n_heads(), "--head {}: the policy has {} heads", a.head, pol.n_heads());
    anyhow::ensure!(a.episodes > 0, "--episodes must be > 0");
    let n = env.act_dim();
    let horizon = continual::MetaWorldTasks.max_episode_steps();
    let mut rng = ChaCha8Rng::seed_from_u64(a.noise_seed);
    let mut act = vec![0f32; n];
    let mut mean = vec![0f32; n];
    // Per dimension over the sampled episodes' states: log std, |mean action|, mean at a bound, sample at a bound,
    // |Gaussian mean| before the squash.
    let mut acc: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; n]);
    let mut episode = |sampled: bool| -> Result<(bool, f64, usize)> {
        let mut obs = env.reset(0).map_err(|e| anyhow::anyhow!("{}: reset: {e}", a.task))?;
        let (mut success, mut ret, mut steps) = (false, 0.0, 0usize);
        for _ in 0..horizon {
            steps += 1;
            pol.act_deterministic(&obs, a.head, &mut mean);
            if sampled {
                let (raw_mean, log_std) = pol.gaussian(&obs, 1, a.head);
                for j in 0..n {
                    acc[0][j] += f64::from(log_std[j]);
                    acc[4][j] += f64::from(raw_mean[j].abs());
                }
                pol.act_sampled(&obs, a.head, &mut rng, &mut act);
                for j in 0..n {
                    acc[1][j] += f64::from(mean[j].abs());
                    acc[2][j] += f64::from(u8::from(mean[j].abs() >= AT_BOUND));
                    acc[3][j] += f64::from(u8::from(act[j].abs() >= AT_BOUND));
                }
            } else {
                act.copy_from_slice(&mean);
            }
            let st = env.step(&act).map_err(|e| anyhow::anyhow!("{}: step: {e}", a.task))?;
            success |= st.success;
            ret += f64::from(st.reward);
            obs = st.obs;
            if st.terminated || st.truncated {
                break;
            }
        }
        Ok((success, ret, steps))
    };
    let (det_success, det_return, _) = episode(false)?;
    let (mut wins, mut total, mut states) = (0usize, 0.0, 0usize);
    for _ in 0..a.episodes {
        let (w, r, steps) = episode(true)?;
        wins += usize::from(w);
        total += r;
        states += steps;
    }
    let per_state = |v: &Vec<f64>| v.iter().map(|x| x / states as f64).collect::<Vec<f64>>();
    let out = Probe {
        task: a.task.clone(),
        seed: a.seed,
        weights: a.weights.display().to_string(),
        head: a.head,
        deterministic_success: det_success,
        deterministic_return: det_return,
        sampled_episodes: a.episodes,
        sampled_success: wins as f64 / a.episodes as f64,
        sampled_return: total / a.episodes as f64,
        log_std: per_state(&acc[0]),
        mean_abs_action: per_state(&acc[1]),
        mean_at_bound: per_state(&acc[2]),
        sampled_at_bound: per_state(&acc[3]),
        mean_abs_pre_squash: per_state(&acc[4]),
        states,
    };
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Task set to report (default: every implemented task).
    #[arg(long)]
    set: Option<String>,
    /// Goals per task for the scripted success rates.
    #[arg(long, default_value_t = 50)]
    goals: usize,
    /// Env steps per speed measurement.
    #[arg(long, default_value_t = 3000)]
    steps: usize,
    /// README to update (the table goes between `<!-- task-table:start -->` and `<!-- task-table:end -->`).
    #[arg(long, default_value = "crates/metaworld/README.md")]
    readme: PathBuf,
    /// Python interpreter with metaworld==3.1.1 (default: the reference venv).
    #[arg(long)]
    python: Option<String>,
}

#[derive(Debug, Args)]
pub struct GoalArgs {
    /// Task name (e.g. push, faucet-open; -v2/-v3 suffixes are accepted).
    #[arg(long)]
    task: String,
    /// Goal vector (Meta-World's rand_vec) as JSON, e.g. from MT1(name, seed).train_tasks[k].
    #[arg(long, conflicts_with = "goal_seed")]
    goal: Option<String>,
    /// Sample the goal from this seed instead.
    #[arg(long, default_value_t = 0)]
    goal_seed: u64,
    /// Meta-World asset directory (default: $CRL_METAWORLD_ASSETS or the setup cache).
    #[arg(long)]
    assets: Option<PathBuf>,
    /// Hide the goal in the observation (zeros), as a partially observable task.
    #[arg(long)]
    hide_goal: bool,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    goal: GoalArgs,
    /// Policy weights (`policy.safetensors` of `crl train`, or an offline actor);
    /// default: the task's scripted expert.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// The head to act with (multi-head actors: the task's place in its sequence).
    #[arg(long, default_value_t = 0)]
    head: usize,
    /// A camera of the model: corner, corner2, corner3, topview, behindGripper, gripperPOV.
    #[arg(long, default_value = "corner")]
    camera: String,
    /// Frame size WIDTHxHEIGHT (at most the model's offscreen buffer, 640x480).
    #[arg(long, default_value = "640x480")]
    size: String,
    /// Episodes, one after the other.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Frames per second of the video (80: real time, one env step is 12.5 ms).
    #[arg(long, default_value_t = 80.0)]
    fps: f64,
    /// Output: an .mp4 file, or a directory for PNG frames (frame_000000.png, ...).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
pub struct RolloutArgs {
    #[command(flatten)]
    goal: GoalArgs,
    /// File of actions, one JSON array of 4 numbers per line; `-` reads stdin.
    #[arg(long, default_value = "-")]
    actions: String,
    /// Also write the full simulator state on every line.
    #[arg(long)]
    with_state: bool,
}

#[derive(Debug, Args)]
pub struct ScriptedArgs {
    /// Task name.
    #[arg(long)]
    task: String,
    /// Number of goals (episodes).
    #[arg(long, default_value_t = 50)]
    goals: usize,
    /// Seed of the goal sampler.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Use these goal vectors instead (a JSON list of rand_vecs, e.g. from the Python oracle).
    #[arg(long)]
    goals_file: Option<PathBuf>,
    #[arg(long)]
    assets: Option<PathBuf>,
    /// Print one JSON object instead of a table line.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Tasks to benchmark (default: all implemented tasks).
    #[arg(long, value_delimiter = ',')]
    tasks: Vec<String>,
    /// Benchmark a named set instead (e.g. hard).
    #[arg(long, conflicts_with = "tasks")]
    set: Option<String>,
    /// Env steps per measurement.
    #[arg(long, default_value_t = 5000)]
    steps: usize,
    /// Python interpreter with metaworld==3.1.1 (default: the reference venv); `none` skips Python.
    #[arg(long)]
    python: Option<String>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    assets: Option<PathBuf>,
}

pub fn run(cmd: EnvCommand) -> Result<()> {
    match cmd {
        EnvCommand::Tasks => {
            for name in metaworld::task_names() {
                println!("{name}");
            }
            Ok(())
        }
        EnvCommand::Rollout(a) => rollout(a),
        EnvCommand::Scripted(a) => scripted(a),
        EnvCommand::Bench(a) => bench(a),
        EnvCommand::Render(a) => render_episodes(a),
        EnvCommand::Probe(a) => probe(a),
        EnvCommand::Sets { seed } => {
            for name in metaworld::sets::SET_NAMES.iter().chain(metaworld::sets::GROUPS.iter().map(|(g, _)| g)) {
                let tasks = metaworld::sets::resolve(name, seed)?;
                println!("{name:<8} {}", tasks.join(" "));
            }
            Ok(())
        }
        EnvCommand::Report(a) => report(a),
    }
}

fn make_env(task: &str, assets: Option<&PathBuf>, hide_goal: bool) -> Result<SawyerEnv> {
    let dir = assets.cloned().unwrap_or_else(metaworld::assets::assets_dir);
    let config = metaworld::EnvConfig { goal_visible: !hide_goal, ..Default::default() };
    metaworld::make_with(task, &dir, config).with_context(|| format!("making task {task}"))
}

fn env_for_goal(g: &GoalArgs) -> Result<SawyerEnv> {
    let mut env = make_env(&g.task, g.assets.as_ref(), g.hide_goal)?;
    match &g.goal {
        Some(json) => {
            let v: Vec<f64> = serde_json::from_str(json).context("--goal must be a JSON list of numbers")?;
            env.set_goal(&v)?;
        }
        None => {
            env.sample_goal(&mut ChaCha8Rng::seed_from_u64(g.goal_seed));
        }
    }
    Ok(env)
}

#[derive(Serialize)]
struct StepLine<'a> {
    step: usize,
    obs: &'a [f64],
    #[serde(skip_serializing_if = "Option::is_none")]
    reward: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    success: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    truncated: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    info: Option<&'a metaworld::Info>,
    #[serde(skip_serializing_if = "Option::is_none")]
    state: Option<metaworld::EnvState>,
}

fn rollout(a: RolloutArgs) -> Result<()> {
    let mut env = env_for_goal(&a.goal)?;
    let reader: Box<dyn BufRead> = if a.actions == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(std::io::BufReader::new(
            std::fs::File::open(&a.actions).with_context(|| format!("opening {}", a.actions))?,
        ))
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    let obs = env.reset()?;
    let state = a.with_state.then(|| env.state());
    let line = StepLine { step: 0, obs: &obs, reward: None, success: None, truncated: None, info: None, state };
    serde_json::to_writer(&mut out, &line)?;
    writeln!(out)?;
    for (i, text) in reader.lines().enumerate() {
        let text = text?;
        if text.trim().is_empty() {
            continue;
        }
        let action: Vec<f64> =
            serde_json::from_str(&text).with_context(|| format!("action line {}: expected a JSON list", i + 1))?;
        let step = env.step(&action).with_context(|| format!("action line {}", i + 1))?;
        let state = a.with_state.then(|| env.state());
        let line = StepLine {
            step: env.curr_path_length(),
            obs: &step.obs,
            reward: Some(step.reward),
            success: Some(step.info.success),
            truncated: Some(step.truncated),
            info: Some(&step.info),
            state,
        };
        serde_json::to_writer(&mut out, &line)?;
        writeln!(out)?;
        if step.truncated {
            break;
        }
    }
    out.flush()?;
    Ok(())
}

/// Where `crl env render` puts its frames.
enum FrameSink {
    Video(render::Video),
    Pngs(PathBuf, u64),
}

impl FrameSink {
    fn push(&mut self, frame: &render::Frame) -> Result<()> {
        match self {
            FrameSink::Video(v) => v.push(frame)?,
            FrameSink::Pngs(dir, n) => {
                render::write_png(frame, &dir.join(format!("frame_{n:06}.png")))?;
                *n += 1;
            }
        }
        Ok(())
    }
}

fn render_episodes(a: RenderArgs) -> Result<()> {
    let size = render::parse_size(&a.size)?;
    let mut env = env_for_goal(&a.goal)?;
    let policy = match &a.weights {
        Some(p) => VideoPolicy::from_weights(p, a.head)?,
        None => VideoPolicy::Scripted(metaworld::policies::scripted(env.name())?),
    };
    let camera = render::Camera::Named(a.camera.clone());
    let report = render_video(&mut env, policy, &camera, size, a.episodes, a.fps, &a.out)?;
    println!("{report}");
    Ok(())
}

/// Who acts in a video.
pub enum VideoPolicy<'a> {
    /// The task's scripted expert.
    Scripted(Box<dyn metaworld::policies::Policy>),
    /// A trained policy's deterministic action (tanh of its mean) with head `head`.
    Trained { actor: Box<dyn rl::GaussianPolicy>, head: usize, weights: PathBuf },
    /// A learner in training, its deterministic action (what its evaluation plays).
    Learner(&'a mut dyn rl::Agent),
}

impl VideoPolicy<'_> {
    /// A trained policy from its weights file, checked against Meta-World's sizes.
    pub fn from_weights(path: &std::path::Path, head: usize) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let actor =
            rl::policy_from_safetensors(&bytes).with_context(|| format!("{}: policy weights", path.display()))?;
        anyhow::ensure!(
            actor.obs_dim() == metaworld::OBS_DIM && actor.act_dim() == ACT_DIM,
            "{}: the policy maps {} observation values to {} actions; Meta-World has {} and {ACT_DIM}",
            path.display(),
            actor.obs_dim(),
            actor.act_dim(),
            metaworld::OBS_DIM
        );
        anyhow::ensure!(head < actor.n_heads(), "head {head}: the policy has {} heads", actor.n_heads());
        Ok(VideoPolicy::Trained { actor, head, weights: path.to_path_buf() })
    }

    fn act(&mut self, obs: &metaworld::Obs) -> [f64; ACT_DIM] {
        match self {
            VideoPolicy::Scripted(p) => p.act(obs),
            VideoPolicy::Trained { actor, head, .. } => {
                let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
                let mut out = [0f32; ACT_DIM];
                actor.act_deterministic(&o, *head, &mut out);
                out.map(f64::from)
            }
            VideoPolicy::Learner(agent) => {
                let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
                let mut out = [0f32; ACT_DIM];
                agent.act_deterministic(&o, &mut out);
                out.map(f64::from)
            }
        }
    }

    fn name(&self) -> String {
        match self {
            VideoPolicy::Scripted(_) => "scripted".into(),
            VideoPolicy::Trained { weights, .. } => weights.display().to_string(),
            VideoPolicy::Learner(_) => "learner".into(),
        }
    }
}

/// Plays `episodes` full episodes of `env` (from its goal) with `policy`,
/// rendering every state from `camera` into `out`: an `.mp4` file, else a
/// directory of PNG frames. What it wrote, as a JSON value (frames, first
/// success step and return per episode: the return summed as an evaluation
/// sums it, f32 rewards in f64, so a video of a learner's evaluation episode
/// has that episode's return to the bit).
pub fn render_video(
    env: &mut SawyerEnv,
    mut policy: VideoPolicy<'_>,
    camera: &render::Camera,
    (w, h): (u32, u32),
    episodes: usize,
    fps: f64,
    out: &std::path::Path,
) -> Result<serde_json::Value> {
    anyhow::ensure!(episodes > 0, "episodes must be at least 1");
    let mut renderer = render::Renderer::new(env.core().sim.model(), w, h)?;
    let mut sink = if out.extension().is_some_and(|e| e == "mp4") {
        FrameSink::Video(render::Video::create(out, w, h, fps)?)
    } else {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        FrameSink::Pngs(out.to_path_buf(), 0)
    };
    let (mut successes, mut returns) = (Vec::new(), Vec::new());
    for _ in 0..episodes {
        let mut obs = env.reset()?;
        sink.push(&renderer.render(&env.core().sim, camera)?)?;
        let (mut first_success, mut ret) = (None, 0.0f64);
        loop {
            let step = env.step(&policy.act(&obs))?;
            sink.push(&renderer.render(&env.core().sim, camera)?)?;
            ret += f64::from(step.reward as f32);
            if step.info.success && first_success.is_none() {
                first_success = Some(env.curr_path_length());
            }
            if step.truncated {
                break;
            }
            obs = step.obs;
        }
        successes.push(first_success);
        returns.push(ret);
    }
    let frames = match sink {
        FrameSink::Video(v) => v.finish()?,
        FrameSink::Pngs(_, n) => n,
    };
    Ok(serde_json::json!({
        "out": out,
        "frames": frames,
        "policy": policy.name(),
        "camera": format!("{camera:?}"),
        "first_success_step": successes,
        "return": returns,
    }))
}

/// Runs the scripted policy for one episode; the step of first success, if any.
pub fn scripted_episode(env: &mut SawyerEnv, policy: &dyn metaworld::policies::Policy) -> Result<Option<usize>> {
    let mut obs = env.reset()?;
    loop {
        let step = env.step(&policy.act(&obs))?;
        if step.info.success {
            return Ok(Some(env.curr_path_length()));
        }
        if step.truncated {
            return Ok(None);
        }
        obs = step.obs;
    }
}

fn scripted(a: ScriptedArgs) -> Result<()> {
    let mut env = make_env(&a.task, a.assets.as_ref(), false)?;
    let policy = metaworld::policies::scripted(&a.task)?;
    let goals: Vec<Vec<f64>> = match &a.goals_file {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text).context("goals file must be a JSON list of goal vectors")?
        }
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
            (0..a.goals).map(|_| env.sample_goal(&mut rng)).collect()
        }
    };
    if goals.is_empty() {
        bail!("no goals to run");
    }
    let mut firsts = Vec::with_capacity(goals.len());
    for g in &goals {
        env.set_goal(g)?;
        firsts.push(scripted_episode(&mut env, policy.as_ref())?);
    }
    let rate = firsts.iter().filter(|f| f.is_some()).count() as f64 / goals.len() as f64;
    if a.json {
        println!("{}", serde_json::json!({"task": env.name(), "success_rate": rate, "first_success": firsts}));
    } else {
        println!("{:<28} scripted success {:>5.1}% over {} goals", env.name(), 100.0 * rate, goals.len());
    }
    Ok(())
}

fn default_python() -> String {
    // Where scripts/setup.sh puts it.
    let venv = std::env::var("CRL_REF_VENV").map(PathBuf::from).unwrap_or_else(|_| {
        let cache = std::env::var("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .unwrap_or_else(|_| PathBuf::from(std::env::var("HOME").unwrap_or_else(|_| ".".into())).join(".cache"));
        cache.join("crl/ref-venv")
    });
    venv.join("bin/python").display().to_string()
}

fn oracle_script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/mw_oracle.py")
}

fn bench(a: BenchArgs) -> Result<()> {
    let tasks: Vec<String> = match (&a.set, a.tasks.is_empty()) {
        (Some(set), _) => metaworld::sets::resolve(set, a.seed)?.into_iter().map(String::from).collect(),
        (None, true) => metaworld::task_names().into_iter().map(String::from).collect(),
        (None, false) => a.tasks.clone(),
    };
    let python = a.python.clone().unwrap_or_else(default_python);
    let use_python = python != "none";
    if use_python && !std::path::Path::new(&python).exists() {
        bail!("{python} not found: run `scripts/setup.sh all` for the reference venv, or pass --python none");
    }
    println!(
        "{:<24} {:>11} {:>11} {:>7} {:>14} {:>11} {:>10}",
        "task", "rust st/s", "python st/s", "ratio", "rust step-only", "mj ceiling", "of ceiling"
    );
    for task in &tasks {
        let mut env = make_env(task, a.assets.as_ref(), false)?;
        env.sample_goal(&mut ChaCha8Rng::seed_from_u64(a.seed));
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
        let actions: Vec<[f64; ACT_DIM]> =
            (0..a.steps).map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0))).collect();
        let (rust, rust_steps_only) = rust_steps_per_sec(&mut env, &actions)?;
        let ceiling = ceiling_steps_per_sec(&mut env, &actions)?;
        let py = if use_python { Some(python_steps_per_sec(&python, task, a.steps, a.seed)?) } else { None };
        let (py_s, ratio) = match py {
            Some(p) => (format!("{p:.0}"), format!("{:.2}x", rust / p)),
            None => ("-".into(), "-".into()),
        };
        println!(
            "{:<24} {:>11.0} {:>11} {:>7} {:>14.0} {:>11.0} {:>9.0}%",
            env.name(),
            rust,
            py_s,
            ratio,
            rust_steps_only,
            ceiling,
            100.0 * rust_steps_only / ceiling
        );
    }
    println!(
        "steps/s on one core, uniform random actions (Rust: ChaCha8, Python: numpy). rust/python include resets (every 500 steps, \
         50 hand-settling steps each); step-only vs ceiling excludes them: the ceiling is the same \
         5 x mj_step + mj_forward with no Meta-World logic."
    );
    Ok(())
}

/// Steps/s including resets (as the Python figure is measured) and of the
/// steps alone (what the MuJoCo ceiling measures).
fn rust_steps_per_sec(env: &mut SawyerEnv, actions: &[[f64; ACT_DIM]]) -> Result<(f64, f64)> {
    env.reset()?;
    let mut stepping = 0.0;
    let t0 = Instant::now();
    for act in actions {
        let t = Instant::now();
        let truncated = env.step(act)?.truncated;
        stepping += t.elapsed().as_secs_f64();
        if truncated {
            env.reset()?;
        }
    }
    let n = actions.len() as f64;
    Ok((n / t0.elapsed().as_secs_f64(), n / stepping))
}

/// The raw MuJoCo cost of an env step on the same model and states: the mocap
/// moves by the action, then 5 x mj_step + mj_forward, with no Meta-World logic.
fn ceiling_steps_per_sec(env: &mut SawyerEnv, actions: &[[f64; ACT_DIM]]) -> Result<f64> {
    env.reset()?;
    let start = env.state();
    let mut elapsed = 0.0;
    for (i, act) in actions.iter().enumerate() {
        if i % metaworld::MAX_PATH_LENGTH == 0 {
            env.restore(&start)?; // not timed, like resets above
        }
        let t0 = Instant::now();
        env.physics_only_step(act);
        elapsed += t0.elapsed().as_secs_f64();
    }
    Ok(actions.len() as f64 / elapsed)
}

fn python_steps_per_sec(python: &str, task: &str, steps: usize, seed: u64) -> Result<f64> {
    let out = std::process::Command::new(python)
        .arg(oracle_script())
        .args(["bench", task, "--steps", &steps.to_string(), "--seed", &seed.to_string()])
        .output()
        .with_context(|| format!("running {python}"))?;
    if !out.status.success() {
        bail!("python bench failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    v["steps_per_sec"].as_f64().context("python bench printed no steps_per_sec")
}

fn run_oracle(python: &str, args: &[&str]) -> Result<serde_json::Value> {
    let out = std::process::Command::new(python)
        .arg(oracle_script())
        .args(args)
        .output()
        .with_context(|| format!("running {python}"))?;
    if !out.status.success() {
        bail!("oracle {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn report(a: ReportArgs) -> Result<()> {
    let python = a.python.clone().unwrap_or_else(default_python);
    let tasks: Vec<&str> = match &a.set {
        Some(set) => {
            let tasks = metaworld::sets::resolve(set, 0)?;
            tasks.into_iter().filter(|t| metaworld::entry(t).is_ok()).collect()
        }
        None => metaworld::task_names(),
    };
    let mut rows = vec![
        "| task | scripted success here | scripted success Python | steps/s here | steps/s Python | speed ratio |"
            .to_string(),
        "|---|---:|---:|---:|---:|---:|".to_string(),
    ];
    for task in tasks {
        eprintln!("[report] {task}");
        let py = run_oracle(&python, &["scripted", task, "--n", &a.goals.to_string()])?;
        let goals: Vec<Vec<f64>> = py["episodes"]
            .as_array()
            .context("oracle gave no episodes")?
            .iter()
            .map(|e| serde_json::from_value(e["rand_vec"].clone()))
            .collect::<std::result::Result<_, _>>()?;
        let mut env = make_env(task, None, false)?;
        let policy = metaworld::policies::scripted(task)?;
        let mut ours = 0usize;
        for g in &goals {
            env.set_goal(g)?;
            ours += usize::from(scripted_episode(&mut env, policy.as_ref())?.is_some());
        }
        let ours_rate = ours as f64 / goals.len() as f64;
        let py_rate = py["success_rate"].as_f64().context("no success_rate")?;
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let actions: Vec<[f64; ACT_DIM]> =
            (0..a.steps).map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0))).collect();
        env.set_goal(&goals[0])?;
        let (speed, _) = rust_steps_per_sec(&mut env, &actions)?;
        let py_speed = python_steps_per_sec(&python, task, a.steps, 0)?;
        rows.push(format!(
            "| {task} | {:.0}% | {:.0}% | {speed:.0} | {py_speed:.0} | {:.2}x |",
            100.0 * ours_rate,
            100.0 * py_rate,
            speed / py_speed
        ));
    }
    let table = rows.join("\n");
    let (start, end) = ("<!-- task-table:start -->", "<!-- task-table:end -->");
    let text = std::fs::read_to_string(&a.readme).with_context(|| format!("reading {}", a.readme.display()))?;
    let (Some(i), Some(j)) = (text.find(start), text.find(end)) else {
        bail!("{} has no {start} ... {end} markers", a.readme.display());
    };
    let command = format!(
        "Generated by `crl env report --goals {} --steps {}` on {} (one core per process).",
        a.goals,
        a.steps,
        std::env::consts::ARCH
    );
    let new = format!("{}{start}\n{command}\n\n{table}\n{}", &text[..i], &text[j..]);
    std::fs::write(&a.readme, new)?;
    println!("{table}");
    Ok(())
}
