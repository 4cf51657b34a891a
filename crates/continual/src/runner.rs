//! The in-process sequence runner: a task sequence, a method, an online
//! algorithm, budgets and a seed -> a results directory. No DDS here; the
//! coordinator node reuses the same pieces over the node graph.
//!
//! For each task i: prepare the learner (fresh for R&D; carried over with a
//! new head otherwise; the method's loss term installed), train it for its
//! budget ([`SequenceConfig::budget`]) evaluating every `eval_every_steps`,
//! finish the task (distil / compress / store BC states / compute the
//! Fisher), fill row i of R by evaluating the deployable policy on every
//! task, then write the results ([`crate::results`]) and a checkpoint. A
//! checkpoint is also written at every evaluation (an episode boundary), so a
//! stopped run resumes there, bit for bit.
//!
//! Results directory:
//! - `config.json` (the run's config), `run.json` (command, task set, versions)
//! - `metrics.jsonl` (per-update losses and per-episode returns, CleanRL names,
//!   with `task` and `global_step`), `eval.jsonl` (every evaluation)
//! - what [`crate::results::write_results`] writes (R, summary, plots)
//! - `checkpoint/` (the state at the last evaluation or task end)

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use rl::rollout::{Flow, ResetSeeds, Stopped, SuccessWindow, TrainLoop, SUCCESS_WINDOW};
use rl::{Env, Envs, Metrics, RngState, VecEnv};

use crate::checkpoint;
use crate::config::{Method, SequenceConfig};
use crate::error::{Error, Result};
use crate::learner::Learner;
use crate::method::MethodState;
use crate::pandc::{LateralEnv, LateralVecEnv};
use crate::results::{write_results, EvalPoint, RunReport};
pub use crate::results::{InTask, RunnerState};
use crate::store;
use crate::tasks::TaskSet;

/// Options of one invocation (not part of the config's identity).
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Results directory.
    pub out_dir: PathBuf,
    /// Results directory of a run whose online learners trained each task from
    /// scratch (an R&D run), for R_single and the FT reference curves.
    pub reference: Option<PathBuf>,
    /// The command line, recorded in `run.json`.
    pub command: String,
    /// Print progress every this many env steps.
    pub log_every_steps: u64,
    /// Stop after this many tasks of this invocation (to test resuming).
    pub stop_after_tasks: Option<usize>,
    /// Stop after this many mid-task checkpoints of this invocation (to test
    /// resuming inside a task, as after a kill).
    pub stop_after_checkpoints: Option<usize>,
    /// Play every evaluation episode and every deterministic rollout episode
    /// even when they repeat (the results are the same; for timing the
    /// saving, issue 18).
    pub play_every_episode: bool,
    /// Called as training moves on (after every env step of all slots, so
    /// keep it cheap): e.g. a progress bar.
    pub on_progress: Option<ProgressFn>,
}

/// Where a run stands, for [`RunOptions::on_progress`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress<'a> {
    /// The task being trained (index into the sequence) and its name.
    pub task: usize,
    pub name: &'a str,
    /// Env steps of the whole sequence done, and its total.
    pub global_step: u64,
    pub total_steps: u64,
}

/// See [`RunOptions::on_progress`].
#[derive(Clone)]
pub struct ProgressFn(pub std::sync::Arc<dyn Fn(Progress<'_>) + Send + Sync>);

// A progress callback holds no state of the run: a panic that unwinds
// through a call leaves nothing of the runner half-changed.
impl std::panic::UnwindSafe for ProgressFn {}
impl std::panic::RefUnwindSafe for ProgressFn {}

impl std::fmt::Debug for ProgressFn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressFn")
    }
}

impl RunOptions {
    /// Defaults for `out_dir`.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            reference: None,
            command: std::env::args().collect::<Vec<_>>().join(" "),
            log_every_steps: 10_000,
            stop_after_tasks: None,
            stop_after_checkpoints: None,
            play_every_episode: false,
            on_progress: None,
        }
    }
}

struct Logs {
    metrics: std::fs::File,
    evals: std::fs::File,
    dir: PathBuf,
}

impl Logs {
    fn open(dir: &Path, truncate_to: Option<(u64, u64)>) -> Result<Self> {
        let open = |name: &str, len: Option<u64>| -> Result<std::fs::File> {
            let p = dir.join(name);
            let f = std::fs::OpenOptions::new().create(true).append(true).open(&p).map_err(|e| Error::io(&p, e))?;
            if let Some(l) = len {
                // Drop what was logged after the checkpoint (that work is redone).
                f.set_len(l).map_err(|e| Error::io(&p, e))?;
            }
            Ok(f)
        };
        let (m, e) = match truncate_to {
            Some((m, e)) => (Some(m), Some(e)),
            None => (Some(0), Some(0)),
        };
        Ok(Self { metrics: open("metrics.jsonl", m)?, evals: open("eval.jsonl", e)?, dir: dir.to_path_buf() })
    }
    fn line(&mut self, eval: bool, v: &serde_json::Value) -> Result<()> {
        let (f, name) = if eval { (&mut self.evals, "eval.jsonl") } else { (&mut self.metrics, "metrics.jsonl") };
        writeln!(f, "{v}").map_err(|e| Error::io(&self.dir.join(name), e))
    }
    fn lens(&self) -> Result<(u64, u64)> {
        let m = self.metrics.metadata().map_err(|e| Error::io(&self.dir, e))?.len();
        let e = self.evals.metadata().map_err(|e| Error::io(&self.dir, e))?.len();
        Ok((m, e))
    }
}

/// A run in progress.
struct Run<'a> {
    cfg: &'a SequenceConfig,
    opts: &'a RunOptions,
    envs: Vec<Box<dyn Env>>,
    /// Where the task's envs come from (`num_envs` > 1: the copies below).
    tasks: &'a dyn TaskSet,
    /// Envs of slots 1.. of the task being trained (slot 0 is `envs[i]`).
    extra_envs: Vec<Box<dyn Env>>,
    max_steps: usize,
    m: MethodState,
    rng: ChaCha8Rng,
    state: RunnerState,
    logs: Logs,
    start: Instant,
    /// Mid-task checkpoints written by this invocation.
    checkpoints_now: usize,
}

/// The run-level RNG stream at the start of a run: reset seeds, ClonEx's
/// exploration and every method step draw from it, in task order. The
/// learner node starts the same stream, so the graph draws what this runner
/// draws.
pub fn run_rng(cfg: &SequenceConfig) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(crate::seeds::stream(cfg.seed, crate::seeds::RUN_STREAM))
}

/// A `metrics.jsonl` line; `steps_now`: env steps of this invocation since `t0` (for SPS).
fn metrics_line(
    cfg: &SequenceConfig,
    global_step: u64,
    i: usize,
    m: Metrics,
    t0: Instant,
    steps_now: u64,
) -> serde_json::Value {
    let mut obj = serde_json::Map::new();
    obj.insert("global_step".into(), global_step.into());
    obj.insert("task".into(), cfg.tasks[i].clone().into());
    obj.insert("task_index".into(), i.into());
    obj.insert("charts/SPS".into(), serde_json::json!(steps_now as f64 / t0.elapsed().as_secs_f64().max(1e-9)));
    for (k, v) in m {
        obj.insert(k, serde_json::json!(v));
    }
    serde_json::Value::Object(obj)
}

/// Whether `out` may hold a run of `cfg`: its stored `config.json`, if any,
/// is `cfg` ([`Error::ResumeMismatch`] naming the fields that differ
/// otherwise). Returns whether a config was stored.
pub fn check_stored_config(cfg: &SequenceConfig, out: &std::path::Path) -> Result<bool> {
    let cfg_path = out.join("config.json");
    if !cfg_path.exists() {
        return Ok(false);
    }
    let current = serde_json::to_value(cfg)?;
    let stored: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&cfg_path).map_err(|e| Error::io(&cfg_path, e))?)?;
    let diff = rl::checkpoint::config_diff(&stored, &current);
    if !diff.is_empty() {
        return Err(Error::ResumeMismatch { dir: out.to_path_buf(), diff: diff.join("; ") });
    }
    Ok(true)
}

/// Runs (or resumes) a sequence. See the module docs for what it writes.
pub fn run_sequence(cfg: &SequenceConfig, tasks: &dyn TaskSet, opts: &RunOptions) -> Result<RunReport> {
    cfg.validate(tasks)?;
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    if !check_stored_config(cfg, out)? {
        let current = serde_json::to_value(cfg)?;
        store::write_atomic(&out.join("config.json"), serde_json::to_string_pretty(&current)?.as_bytes())?;
    }
    let run_json = serde_json::json!({
        "command": opts.command,
        "task_set": tasks.describe(),
        "crate": concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION")),
        "reference": opts.reference,
    });
    store::write_atomic(&out.join("run.json"), serde_json::to_string_pretty(&run_json)?.as_bytes())?;

    let mut envs = Vec::new();
    for t in &cfg.tasks {
        envs.push(tasks.make(t, cfg.seed)?);
    }
    let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].act_dim());
    let ckpt = out.join("checkpoint");
    let resumed = ckpt.join("runner.json").exists();
    let state: RunnerState = if resumed {
        let path = ckpt.join("runner.json");
        serde_json::from_slice(&store::read(&path)?).map_err(checkpoint::corrupt(&path))?
    } else {
        RunnerState::default()
    };
    let logs = Logs::open(out, resumed.then_some(state.log_bytes))?;
    let rng = match &state.rng {
        Some(r) => r.restore()?,
        None => run_rng(cfg),
    };
    let mut run = Run {
        cfg,
        opts,
        envs,
        tasks,
        extra_envs: Vec::new(),
        max_steps: tasks.max_episode_steps(),
        m: {
            let mut m = MethodState::new(cfg, obs_dim, act_dim)?;
            m.fold_repeats = !opts.play_every_episode;
            m
        },
        rng,
        state,
        logs,
        start: Instant::now(),
        checkpoints_now: 0,
    };
    if resumed {
        run.load_checkpoint(&ckpt)?;
        tracing::info!(completed = run.state.completed, "resumed from checkpoint");
    }
    let mut done_now = 0usize;
    while run.state.completed < cfg.tasks.len() {
        if opts.stop_after_tasks.is_some_and(|k| done_now >= k) {
            break;
        }
        let i = run.state.completed;
        if !run.task(i)? {
            return run.write_results();
        }
        run.state.completed += 1;
        done_now += 1;
        run.save_checkpoint(&ckpt)?;
        run.write_results()?;
    }
    run.write_results()
}

impl Run<'_> {
    fn write_results(&mut self) -> Result<RunReport> {
        let extra = self.start.elapsed().as_secs_f64();
        write_results(self.cfg, &self.opts.out_dir, self.opts.reference.as_deref(), &self.state, extra)
    }
}

/// An evaluation function: [`rl::evaluate`] or [`rl::evaluate_all`].
type EvalFn = fn(&mut dyn Env, &mut dyn FnMut(&[f32], &mut [f32]), usize, u64, usize) -> rl::Result<rl::EvalResult>;

impl Run<'_> {
    fn eval_fn(&self) -> EvalFn {
        if self.opts.play_every_episode {
            rl::evaluate_all
        } else {
            rl::evaluate
        }
    }

    /// Success of the deployable policy (offline actor, knowledge base, or the
    /// learner itself) on every task, head j for task j.
    fn eval_all(&mut self) -> Result<Vec<f64>> {
        let (eps, max_steps, seed) = (self.cfg.eval_episodes, self.max_steps, crate::seeds::evaluation(self.cfg.seed));
        let eval_fn = self.eval_fn();
        let (cfg, envs) = (self.cfg, &mut self.envs);
        self.m.with_deployable(|policy| -> Result<Vec<f64>> {
            let mut out = Vec::with_capacity(envs.len());
            for (j, env) in envs.iter_mut().enumerate() {
                let h = cfg.head(j);
                let r = eval_fn(env.as_mut(), &mut |o, a| policy.act_deterministic(o, h, a), eps, seed, max_steps)?;
                out.push(r.success_rate);
            }
            Ok(out)
        })?
    }

    /// Success of the online learner on task i (its current head).
    fn eval_online(&mut self, i: usize) -> Result<f64> {
        let (eps, max_steps, seed) = (self.cfg.eval_episodes, self.max_steps, crate::seeds::evaluation(self.cfg.seed));
        let eval_fn = self.eval_fn();
        let learner = self.m.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
        let agent = learner.agent();
        let env = self.envs[i].as_mut();
        let r = match self.m.kb.as_mut() {
            Some(kb) => {
                let mut lat = LateralEnv::new(env, kb);
                eval_fn(&mut lat, &mut |o, a| agent.act_deterministic(o, a), eps, seed, max_steps)?
            }
            None => eval_fn(env, &mut |o, a| agent.act_deterministic(o, a), eps, seed, max_steps)?,
        };
        Ok(r.success_rate)
    }

    fn evaluate_point(&mut self, i: usize, task_step: u64) -> Result<f64> {
        let success = self.eval_all()?;
        let online = self.eval_online(i)?;
        let p = EvalPoint { global_step: self.state.global_step, task_index: i, task_step, success, online };
        tracing::info!(task = %self.cfg.tasks[i], task_step, online, deployable = ?p.success, "eval");
        self.logs.line(true, &serde_json::to_value(&p)?)?;
        self.state.evals.push(p);
        Ok(online)
    }

    /// Trains task `i` and finishes it (method step, row i of R).
    /// Returns `false` when it stopped at a mid-task checkpoint
    /// (`RunOptions::stop_after_checkpoints`).
    fn task(&mut self, i: usize) -> Result<bool> {
        let name = self.cfg.tasks[i].clone();
        let budget = self.cfg.budget(i);
        let resume = self.state.in_task.take().filter(|t| t.index == i && self.m.learner.is_some());
        let (mut report, task_start, global_start, mut curve, mut next_eval, recent) = match resume {
            Some(t) => {
                // The learner came back from the checkpoint as it was; only the
                // method's term goes back on (no reset, no head switch).
                self.m.install_term(i)?;
                let step = self.state.global_step - t.global_start;
                tracing::info!(task = %name, index = i, step, "task resumes from a mid-task checkpoint");
                (t.report, t.task_start, t.global_start, t.curve, t.next_eval, t.recent)
            }
            None => {
                tracing::info!(task = %name, index = i, method = self.cfg.method.name(), "task start");
                self.m.prepare(i)?;
                let mut report = serde_json::Map::new();
                report.insert("task".into(), name.clone().into());
                if let (0, Some(src)) = (i, self.cfg.init_from.as_deref()) {
                    self.init_from_run(Path::new(src))?;
                    report.insert("init_from".into(), src.into());
                    if !self.cfg.init_reset.is_empty() {
                        report.insert("init_reset".into(), serde_json::to_value(&self.cfg.init_reset)?);
                    }
                }
                // ClonEx's exploration steps count in the task's budget (the official code).
                let task_start = self.m.learner.as_ref().map(|l| l.agent_ref().env_steps()).unwrap_or(0);
                if self.cfg.method == Method::Clonex {
                    let ex = self.m.explore_best_head(i, self.envs[i].as_mut(), &mut self.rng)?;
                    report.insert("exploration".into(), ex);
                }
                (report, task_start, self.state.global_step, Vec::new(), self.cfg.eval_every_steps, Vec::new())
            }
        };
        let log_every = self.opts.log_every_steps.max(1);
        let first_step = self.state.global_step - global_start;
        let mut next_log = (first_step / log_every + 1) * log_every;
        let t0 = Instant::now();
        let mut lp = TrainLoop::new(SuccessWindow::from_recent(SUCCESS_WINDOW, &recent));
        // Slots 1.. of the training loop: more envs of the task (`num_envs`).
        self.extra_envs =
            (1..self.cfg.num_envs).map(|_| self.tasks.make(&name, self.cfg.seed)).collect::<Result<Vec<_>>>()?;
        loop {
            let Run { cfg, envs, extra_envs, m, rng, state, logs, opts, .. } = &mut *self;
            let total_steps = cfg.total_steps();
            let learner = m.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
            let mut slots: Vec<&mut dyn Env> = vec![envs[i].as_mut()];
            slots.extend(extra_envs.iter_mut().map(|e| e.as_mut() as &mut dyn Env));
            let mut batch = Envs::new(slots).map_err(Error::Env)?;
            let mut lat;
            let env: &mut dyn VecEnv = match m.kb.as_mut() {
                Some(kb) => {
                    lat = LateralVecEnv::new(&mut batch, kb);
                    &mut lat
                }
                None => &mut batch,
            };
            let stopped = lp.run(
                env,
                learner.agent(),
                task_start + budget,
                &mut ResetSeeds::Rng(rng),
                &mut |_, r| -> Result<Flow> {
                    let step = r.env_steps - task_start;
                    state.global_step = global_start + step;
                    if let Some(f) = &opts.on_progress {
                        f.0(Progress { task: i, name: &name, global_step: state.global_step, total_steps });
                    }
                    let line = |m: Metrics| metrics_line(cfg, state.global_step, i, m, t0, step - first_step);
                    if let Some(m) = &r.metrics {
                        logs.line(false, &line(m.clone()))?;
                    }
                    if let Some(ep) = r.episode {
                        logs.line(false, &line(ep.metrics()))?;
                    }
                    // Where no training episode is open (an episode end with one env).
                    let eval_due = step >= next_eval && step < budget && r.batch_end && r.open_episodes == 0;
                    if step >= next_log {
                        next_log += log_every;
                        // Steps of this invocation: a resumed task started at `first_step`.
                        let sps = (step - first_step) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
                        tracing::info!(task = %name, step, of = budget, sps = format!("{sps:.0}"), train_success = format!("{:.2}", r.window.rate()), "progress");
                    }
                    // An evaluation is due at this episode boundary: done below, with the whole run at hand.
                    Ok(if eval_due { Flow::Stop } else { Flow::Continue })
                },
            )?;
            if stopped == Stopped::Budget {
                break;
            }
            let step = self.state.global_step - global_start;
            curve.push(self.evaluate_point(i, step)?);
            while next_eval <= step {
                next_eval += self.cfg.eval_every_steps;
            }
            // Mid-task checkpoint at this episode boundary.
            self.state.in_task = Some(InTask {
                index: i,
                task_start,
                global_start,
                curve: curve.clone(),
                next_eval,
                recent: lp.window().recent(),
                report: report.clone(),
            });
            let ckpt = self.opts.out_dir.join("checkpoint");
            self.save_checkpoint(&ckpt)?;
            self.state.in_task = None;
            self.checkpoints_now += 1;
            if self.opts.stop_after_checkpoints.is_some_and(|k| self.checkpoints_now >= k) {
                return Ok(false);
            }
        }
        // Training throughput (intermediate evaluations included), as the
        // graph's learner reports it: `crl bench graph` compares the two.
        let steps_now = budget.saturating_sub(first_step) as f64;
        report.insert("train_steps_per_sec".into(), (steps_now / t0.elapsed().as_secs_f64().max(1e-9)).into());
        // End of the task: the online learner's own success, then the method's step.
        let online = self.evaluate_point(i, budget)?;
        curve.push(online);
        self.state.online_final.push(online);
        self.state.online_curves.push(curve);
        let finish = self.m.finish_task(i, self.envs[i].as_mut(), self.max_steps, &mut self.rng)?;
        report.insert("finish".into(), finish);
        let row = self.eval_all()?;
        tracing::info!(task = %name, online, row = ?row, "row of R");
        let policy = self.m.with_deployable(|p| p.to_safetensors())??;
        store::write_atomic(&self.opts.out_dir.join(crate::results::POLICY_FILE), &policy)?;
        let mut p = self.state.evals.last().cloned().ok_or_else(|| Error::State("no eval".into()))?;
        p.success = row.clone();
        self.logs.line(true, &serde_json::json!({"row": i, "global_step": p.global_step, "success": row}))?;
        self.state.rows.push(row);
        report.insert("seconds".into(), t0.elapsed().as_secs_f64().into());
        self.state.task_reports.push(serde_json::Value::Object(report));
        if let Some(Learner::Sac(s)) = self.m.learner.as_mut() {
            // The next task starts with an empty buffer anyway; keep checkpoints small.
            s.buffer.clear();
        }
        if self.cfg.method == Method::Rnd {
            self.m.learner = None;
        }
        Ok(true)
    }

    /// Loads the final networks of the finished run in `src` into the fresh
    /// learner of task 0 (`SequenceConfig::init_from`).
    fn init_from_run(&mut self, src: &Path) -> Result<()> {
        let bad = |why: String| Error::Config(format!("init_from: {}: {why}", src.display()));
        if !src.join("R.json").exists() {
            return Err(bad("that run has no R.json (not run yet)".into()));
        }
        let r: serde_json::Value = serde_json::from_slice(&store::read(&src.join("R.json"))?)?;
        let (done, n) = (r["completed"].as_u64().unwrap_or(0), r["tasks"].as_array().map_or(0, |t| t.len()));
        if n == 0 || done < n as u64 {
            return Err(bad(format!("that run has not finished ({done} of {n} tasks)")));
        }
        let theirs: SequenceConfig = serde_json::from_slice(&store::read(&src.join("config.json"))?)?;
        if theirs.algo != self.cfg.algo || theirs.network != self.cfg.network {
            return Err(bad(format!(
                "that run used {:?} {:?}, this one {:?} {:?}",
                theirs.algo, theirs.network, self.cfg.algo, self.cfg.network
            )));
        }
        let bytes = store::read(&src.join("checkpoint").join("learner.safetensors"))?;
        let learner = self.m.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
        learner.load_networks(&bytes, &self.cfg.init_reset).map_err(|e| bad(e.to_string()))?;
        let reset: Vec<&str> = self.cfg.init_reset.iter().map(|p| p.name()).collect();
        tracing::info!(from = %src.display(), reset = ?reset, "task 0 starts from that run's final networks");
        Ok(())
    }

    fn save_checkpoint(&mut self, dir: &Path) -> Result<()> {
        let tmp = checkpoint::partial(dir)?;
        checkpoint::save_method(&self.m, &tmp)?;
        self.state.rng = Some(RngState::capture(&self.rng));
        self.state.log_bytes = self.logs.lens()?;
        self.state.elapsed_secs += self.start.elapsed().as_secs_f64();
        self.start = Instant::now();
        store::write_atomic(&tmp.join("runner.json"), serde_json::to_string(&self.state)?.as_bytes())?;
        checkpoint::swap_in(&tmp, dir)
    }

    fn load_checkpoint(&mut self, dir: &Path) -> Result<()> {
        let mid_task = self.state.in_task.as_ref().map(|t| t.index);
        checkpoint::load_method(&mut self.m, dir, self.state.completed, mid_task)
    }
}
