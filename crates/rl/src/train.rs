//! The `train` entry point: one task, one algorithm, a step budget, a seed.
//! Prints progress, writes CleanRL-named JSON-lines metrics
//! (`metrics.jsonl`), evaluates periodically, and leaves a resumable
//! checkpoint (`checkpoint/`) and the deployable policy (`policy.safetensors`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::agent::{Agent, Metrics};
use crate::checkpoint;
use crate::env::Env;
use crate::env::Envs;
use crate::eval::{evaluate, EvalResult};
use crate::ppo::{Ppo, PpoConfig};
use crate::rollout::{Flow, ResetSeeds, Stopped, TrainLoop};
use crate::sac::{Sac, SacConfig};
use crate::{Result, RlError};

/// The deployable policy's file in a results directory (`train` writes it at the end).
pub const POLICY_FILE: &str = "policy.safetensors";

/// Which algorithm, with its hyperparameters.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "algo", rename_all = "snake_case")]
pub enum AlgoConfig {
    /// Soft Actor-Critic.
    Sac(SacConfig),
    /// Proximal Policy Optimisation.
    Ppo(PpoConfig),
}

/// Options of a training run (not part of the algorithm's fingerprint).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TrainOptions {
    /// Env-step budget (total, including steps before a resume).
    pub total_steps: u64,
    /// Seed of networks, exploration noise and reset seeds.
    pub seed: u64,
    /// Output directory (metrics, checkpoint, policy).
    pub out_dir: PathBuf,
    /// Evaluate every this many env steps (at the next episode boundary); 0 = only at the end.
    pub eval_every_steps: u64,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Seed of the evaluation resets (fixed so evaluations are comparable).
    pub eval_seed: u64,
    /// Safety cap on evaluation episode length.
    pub eval_max_steps: usize,
    /// Print progress every this many env steps.
    pub log_every_steps: u64,
    /// Resume from `out_dir/checkpoint` if it exists.
    pub resume: bool,
    /// The candle device of the gradient updates (`cpu`, `cuda`, `cuda:N`);
    /// `None`: the fused CPU kernels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<String>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            total_steps: 100_000,
            seed: 0,
            out_dir: PathBuf::from("runs/rl"),
            eval_every_steps: 100_000,
            eval_episodes: 50,
            eval_seed: 1_000_000,
            eval_max_steps: 10_000,
            log_every_steps: 10_000,
            resume: false,
            device: None,
        }
    }
}

/// What a run ended with.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Env steps done in total.
    pub env_steps: u64,
    /// Final deterministic evaluation.
    pub final_eval: EvalResult,
    /// Wall-clock seconds of this invocation.
    pub elapsed_secs: f64,
    /// Env steps per second of this invocation.
    pub sps: f64,
    /// Where the checkpoint was written.
    pub checkpoint_dir: PathBuf,
}

/// Builds the learner for an env of these dimensions.
pub fn build_agent(algo: &AlgoConfig, obs_dim: usize, act_dim: usize, seed: u64) -> Result<Box<dyn Agent>> {
    Ok(match algo {
        AlgoConfig::Sac(c) => Box::new(Sac::new(c.clone(), obs_dim, act_dim, seed)?),
        AlgoConfig::Ppo(c) => Box::new(Ppo::new(c.clone(), obs_dim, act_dim, seed)?),
    })
}

/// Trains a fresh (or resumed) learner built from `algo` on `env`.
pub fn train(env: &mut dyn Env, algo: &AlgoConfig, opts: &TrainOptions) -> Result<TrainSummary> {
    train_with(env, algo, opts, &mut ())
}

/// What a caller of [`train_with`] sees while it runs; each default does nothing.
pub trait TrainHooks {
    /// The env steps done so far, after every step (a progress bar; it must be cheap).
    fn on_steps(&mut self, _step: u64) {}
    /// After each periodic evaluation (not the final one), at `step`, with
    /// the agent that was evaluated and its result: e.g. a video of what it
    /// does. It must leave the agent as it found it (act deterministically
    /// only), or the training would not be the same run with and without it.
    fn on_eval(&mut self, _step: u64, _agent: &mut dyn Agent, _result: &EvalResult) -> Result<()> {
        Ok(())
    }
}

/// No hooks.
impl TrainHooks for () {}

/// [`train`] with [`TrainHooks`].
pub fn train_with(
    env: &mut dyn Env,
    algo: &AlgoConfig,
    opts: &TrainOptions,
    hooks: &mut dyn TrainHooks,
) -> Result<TrainSummary> {
    let mut agent = build_agent(algo, env.obs_dim(), env.act_dim(), opts.seed)?;
    if let Some(name) = &opts.device {
        agent.set_device(&crate::candle_ref::device(name)?)?;
    }
    train_agent_with(env, agent.as_mut(), opts, hooks)
}

struct MetricsLog {
    file: std::fs::File,
    path: PathBuf,
}

impl MetricsLog {
    fn open(path: &Path, append: bool) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(append)
            .truncate(!append)
            .open(path)
            .map_err(|e| RlError::io(path, e))?;
        Ok(Self { file, path: path.to_path_buf() })
    }
    fn write(&mut self, step: u64, m: &Metrics) -> Result<()> {
        let mut obj = serde_json::Map::new();
        obj.insert("global_step".into(), step.into());
        for (k, v) in m {
            obj.insert(k.clone(), serde_json::json!(v));
        }
        let line = serde_json::Value::Object(obj).to_string();
        writeln!(self.file, "{line}").map_err(|e| RlError::io(&self.path, e))
    }
}

#[derive(Serialize, Deserialize, Default)]
struct TrainerState {
    episodes: u64,
}

fn eval_metrics(r: &EvalResult) -> Metrics {
    let mut m = Metrics::new();
    m.insert("eval/success_rate".into(), r.success_rate);
    m.insert("eval/mean_return".into(), r.mean_return);
    m.insert("eval/mean_length".into(), r.mean_length);
    m
}

/// Trains an existing learner (used by `train` and by callers that prepare
/// the learner themselves, e.g. continual-learning methods).
pub fn train_agent(env: &mut dyn Env, agent: &mut dyn Agent, opts: &TrainOptions) -> Result<TrainSummary> {
    train_agent_with(env, agent, opts, &mut ())
}

/// [`train_agent`] with [`TrainHooks`], as [`train_with`].
pub fn train_agent_with(
    env: &mut dyn Env,
    agent: &mut dyn Agent,
    opts: &TrainOptions,
    hooks: &mut dyn TrainHooks,
) -> Result<TrainSummary> {
    crate::rollout::check_dims(env.obs_dim(), env.act_dim(), agent)?;
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| RlError::io(&opts.out_dir, e))?;
    let ckpt_dir = opts.out_dir.join("checkpoint");
    let mut ts = TrainerState::default();
    let resumed = opts.resume && checkpoint::exists(&ckpt_dir);
    if resumed {
        let t = checkpoint::load(&ckpt_dir, agent)?;
        ts = serde_json::from_value(t)?;
        tracing::info!(env_steps = agent.env_steps(), "resumed from checkpoint");
    }
    let mut log = MetricsLog::open(&opts.out_dir.join("metrics.jsonl"), resumed)?;
    let start = Instant::now();
    let start_steps = agent.env_steps();
    let every = opts.eval_every_steps;
    let mut next_eval = agent.env_steps().checked_div(every).map_or(u64::MAX, |q| (q + 1) * every);
    let mut next_log = (agent.env_steps() / opts.log_every_steps.max(1) + 1) * opts.log_every_steps.max(1);
    let mut last_losses = Metrics::new();
    // The deterministic evaluation (at evaluation points and at the end).
    let eval = |env: &mut dyn Env, agent: &mut dyn Agent| {
        evaluate(
            env,
            &mut |o, a| agent.act_deterministic(o, a),
            opts.eval_episodes,
            opts.eval_seed,
            opts.eval_max_steps,
        )
    };
    let mut lp = TrainLoop::default();
    loop {
        let mut eval_due = false;
        let stopped = lp.run(
            &mut Envs::one(&mut *env),
            &mut *agent,
            opts.total_steps,
            &mut ResetSeeds::Agent,
            &mut |_, r| -> Result<Flow> {
                let step = r.env_steps;
                hooks.on_steps(step);
                let sps = (step - start_steps) as f64 / start.elapsed().as_secs_f64().max(1e-9);
                if let Some(m) = &r.metrics {
                    let mut m = m.clone();
                    m.insert("charts/SPS".into(), sps);
                    log.write(step, &m)?;
                    last_losses = m;
                }
                if let Some(ep) = r.episode {
                    ts.episodes += 1;
                    log.write(step, &ep.metrics())?;
                    eval_due = step >= next_eval;
                }
                if step >= next_log {
                    next_log += opts.log_every_steps.max(1);
                    let get = |k: &str| last_losses.get(k).copied().unwrap_or(f64::NAN);
                    tracing::info!(
                        step,
                        sps = format!("{sps:.0}"),
                        train_success = format!("{:.2}", r.window.rate()),
                        qf1_loss = format!("{:.4}", get("losses/qf1_loss")),
                        actor_loss = format!("{:.4}", get("losses/actor_loss")),
                        policy_loss = format!("{:.4}", get("losses/policy_loss")),
                        alpha = format!("{:.4}", get("losses/alpha")),
                        "progress"
                    );
                }
                // An evaluation is due at this episode end: done below, with the env at hand.
                Ok(if eval_due { Flow::Stop } else { Flow::Continue })
            },
        )?;
        if stopped == Stopped::Budget && !eval_due {
            break;
        }
        let step = agent.env_steps();
        let r = eval(env, agent)?;
        log.write(step, &eval_metrics(&r))?;
        tracing::info!(step, success_rate = r.success_rate, mean_return = r.mean_return, "eval");
        hooks.on_eval(step, agent, &r)?;
        // Checkpoint at every evaluation (an episode boundary, so a resumed
        // SAC run continues exactly): long runs survive being stopped.
        checkpoint::save(&ckpt_dir, agent, serde_json::to_value(&ts)?)?;
        while next_eval <= step {
            next_eval += every;
        }
        if stopped == Stopped::Budget {
            break;
        }
    }
    let final_eval = eval(env, agent)?;
    log.write(agent.env_steps(), &eval_metrics(&final_eval))?;
    checkpoint::save(&ckpt_dir, agent, serde_json::to_value(&ts)?)?;
    let pp = opts.out_dir.join(POLICY_FILE);
    std::fs::write(&pp, agent.policy_safetensors()?).map_err(|e| RlError::io(&pp, e))?;
    let elapsed = start.elapsed().as_secs_f64();
    let summary = TrainSummary {
        env_steps: agent.env_steps(),
        final_eval,
        elapsed_secs: elapsed,
        sps: (agent.env_steps() - start_steps) as f64 / elapsed.max(1e-9),
        checkpoint_dir: ckpt_dir,
    };
    tracing::info!(
        env_steps = summary.env_steps,
        success_rate = final_eval.success_rate,
        sps = format!("{:.0}", summary.sps),
        "done"
    );
    Ok(summary)
}
