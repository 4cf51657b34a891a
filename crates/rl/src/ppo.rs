//! PPO as in the paper's code (garage's PPO, FACTS.md section 1): separate
//! 128x128 tanh policy and value networks; ONE state-independent log-std
//! vector shared by every head and carried from task to task; clipped
//! surrogate, GAE, no entropy bonus, no gradient clipping; advantages
//! normalised once per iteration by their variance (vpg.py); a Gaussian value
//! function (learned std, negative log-likelihood) fitted on Monte-Carlo
//! returns with no bootstrap at the 500-step cut (garage treats the time
//! limit as the episode's end). All policy epochs run, then all value epochs.
//! [`PpoConfig::cleanrl`] gives the earlier CleanRL-style choices (per-head log
//! std, per-minibatch advantage normalisation, gradient clipping, MSE value
//! loss on GAE returns, bootstrap at truncation) as a named variant.

use std::collections::BTreeMap;

use crate::math::StandardNormal;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::{check_finite, check_len, Agent, Metrics, RngState, Transition};
use crate::buffer::Rollout;
use crate::candle_ppo::{self, CandlePpo};
use crate::candle_ref::OnDevice;
use crate::linalg::resize;
use crate::nn::{clip_grad_norm, infer_mse, InitScheme, Mlp, MlpConfig, ParamSpec, Tape};
use crate::optim::{Adam, AdamConfig};
use crate::policy::{GaussianPolicy, IndepGaussian, PolicyRegularizer};
use crate::weights::{self, vector_spec, Group, Loaded, NetPart};
use crate::{Result, RlError};

const HALF_LN_2PI: f32 = 0.918_938_5;

/// Whether `net` has InFeR heads with frozen initial parameters to regress.
fn infer_on<T>(init: &Option<T>, net: &Mlp) -> bool {
    init.is_some() && net.infer_heads() > 0
}

/// PPO hyperparameters (defaults: the paper's code, FACTS.md section 1; the
/// rest CleanRL's defaults, marked).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Policy trunk (paper: 128x128 tanh).
    pub policy: MlpConfig,
    /// Value trunk (paper: 128x128 tanh).
    pub value: MlpConfig,
    /// Number of policy heads, one per task.
    pub n_heads: usize,
    /// Policy learning rate (paper: 5e-4).
    pub policy_lr: f32,
    /// Value learning rate (paper: 5e-4).
    pub value_lr: f32,
    /// Env steps per iteration (paper: 15,000).
    pub steps_per_iteration: usize,
    /// Epochs over each rollout (paper: 32).
    pub epochs: usize,
    /// Minibatch size (paper: 128).
    pub minibatch_size: usize,
    /// Discount.
    pub gamma: f32,
    /// GAE lambda.
    pub gae_lambda: f32,
    /// Surrogate clip range.
    pub clip_coef: f32,
    /// Entropy bonus weight (paper: none).
    pub ent_coef: f32,
    /// Value loss weight on 0.5 * MSE (only for `value_loss: mse`; CleanRL 0.5).
    pub vf_coef: f32,
    /// How advantages are normalised (paper: once per iteration, by the variance).
    pub adv_norm: AdvNorm,
    /// Per-network gradient-norm clip (paper: none; CleanRL 0.5).
    pub max_grad_norm: Option<f32>,
    /// Initial log std of the Gaussian (paper: log 1.0 = 0).
    pub init_log_std: f32,
    /// One log-std vector for all heads (paper) or one per head.
    pub log_std: LogStdMode,
    /// Initial weights of the policy and value networks (paper: Xavier
    /// uniform, zero biases, garage's GaussianMLPPolicy and value function).
    pub init: InitScheme,
    /// Value loss (paper: Gaussian NLL with a learned std).
    pub value_loss: ValueLoss,
    /// Value targets (paper: Monte-Carlo discounted returns).
    pub value_target: ValueTarget,
    /// Bootstrap from V(final observation) when an episode is truncated by
    /// the time limit (paper: no, garage treats the cut as the end).
    pub bootstrap_truncated: bool,
    /// InFeR (when the policy or value trunk has InFeR heads): targets are
    /// this multiple of the initial network's head outputs (paper: 10).
    pub infer_scale: f32,
    /// InFeR: weight of the auxiliary MSE in each network's loss (paper: 1).
    pub infer_weight: f32,
}

/// Advantage normalisation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum AdvNorm {
    /// `(A - mean) / (variance + 1e-8)` over the whole iteration (garage's vpg.py).
    IterationVariance,
    /// `(A - mean) / (std + 1e-8)` per minibatch (CleanRL).
    MinibatchStd,
    /// None.
    Off,
}

/// Where the Gaussian's log std lives.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LogStdMode {
    /// One vector shared by every head (garage's GaussianMLPModule with an int output_dim).
    Shared,
    /// One vector per head.
    PerHead,
}

/// Value-function loss.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ValueLoss {
    /// `-log N(target; V(s), sigma^2)` with a learned scalar log sigma (garage's GaussianMLPValueFunction).
    GaussianNll,
    /// `vf_coef * 0.5 * (V(s) - target)^2` (CleanRL).
    Mse,
}

/// Value-function targets.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ValueTarget {
    /// Discounted sum of the episode's remaining rewards (garage).
    MonteCarlo,
    /// GAE advantage + V(s) (CleanRL).
    Gae,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            policy: MlpConfig::tanh(&[128, 128]),
            value: MlpConfig::tanh(&[128, 128]),
            n_heads: 1,
            policy_lr: 5e-4,
            value_lr: 5e-4,
            steps_per_iteration: 15_000,
            epochs: 32,
            minibatch_size: 128,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            adv_norm: AdvNorm::IterationVariance,
            max_grad_norm: None,
            init_log_std: 0.0,
            log_std: LogStdMode::Shared,
            init: InitScheme::XavierUniform,
            value_loss: ValueLoss::GaussianNll,
            value_target: ValueTarget::MonteCarlo,
            bootstrap_truncated: false,
            infer_scale: 10.0,
            infer_weight: 1.0,
        }
    }
}

impl PpoConfig {
    /// The CleanRL-style variant this crate used before matching the paper's
    /// code: per-head log std, per-minibatch advantage normalisation,
    /// gradient clipping at 0.5, 0.5 * MSE value loss on GAE returns,
    /// bootstrap from V(final observation) at truncation.
    pub fn cleanrl() -> Self {
        Self {
            adv_norm: AdvNorm::MinibatchStd,
            max_grad_norm: Some(0.5),
            log_std: LogStdMode::PerHead,
            value_loss: ValueLoss::Mse,
            value_target: ValueTarget::Gae,
            bootstrap_truncated: true,
            init: InitScheme::TorchDefault,
            ..Self::default()
        }
    }
    /// Number of log-std vectors stored after the policy network.
    pub fn log_std_groups(&self) -> usize {
        match self.log_std {
            LogStdMode::Shared => 1,
            LogStdMode::PerHead => self.n_heads,
        }
    }
}

/// What one clipped-surrogate minibatch gave ([`Ppo::surrogate_loss_grad`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurrogateStats {
    /// `-mean(min(r A, clip(r) A))`.
    pub loss: f32,
    /// Sum over the rows of `(r - 1) - log r` (an estimate of KL(old || new)).
    pub approx_kl_sum: f64,
    /// Rows whose ratio left the clip range.
    pub clipped: usize,
}

/// `log N(x; mean, exp(log_std))` of one row, summed over the action dims.
fn gaussian_logp(x: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let mut lp = 0.0f32;
    for j in 0..x.len() {
        let z = (x[j] - mean[j]) * crate::math::exp(-log_std[j]);
        lp += -0.5 * z * z - log_std[j] - HALF_LN_2PI;
    }
    lp
}

#[derive(Debug, Default)]
struct Pending {
    obs: Vec<f32>,
    raw: Vec<f32>,
    logp: f32,
    value: f32,
}

/// A PPO learner.
#[derive(Debug)]
pub struct Ppo {
    /// Hyperparameters.
    pub cfg: PpoConfig,
    obs_dim: usize,
    act_dim: usize,
    /// Policy mean network.
    pub pi_net: Mlp,
    /// Policy parameters, then the log stds at the end (`act_dim` of them,
    /// or `n_heads × act_dim` with `LogStdMode::PerHead`).
    pub pi: Vec<f32>,
    /// Value network.
    pub v_net: Mlp,
    /// Value parameters, then (with `ValueLoss::GaussianNll`) the value
    /// function's log std.
    pub v: Vec<f32>,
    pi_opt: Adam,
    v_opt: Adam,
    g_pi: Vec<f32>,
    g_v: Vec<f32>,
    /// Current rollout.
    pub rollout: Rollout,
    rng: ChaCha8Rng,
    /// Current task (policy head).
    pub task: usize,
    /// Env steps recorded.
    pub env_steps: u64,
    /// Policy iterations done.
    pub iterations: u64,
    /// What `act_batch` kept for each env slot's `observe_slot`.
    pending: Vec<Option<Pending>>,
    tp: Tape,
    tv: Tape,
    /// Frozen initial (policy, value) parameters for InFeR's targets.
    infer_init: Option<(Vec<f32>, Vec<f32>)>,
    t_init: Tape,
    d_mean: Vec<f32>,
    d_aux: Vec<f32>,
    d_v: Vec<f32>,
    /// Extra policy loss term of a continual-learning method (EWC, BC, ...),
    /// added at every policy step before gradient clipping; not checkpointed.
    pub regularizer: Option<Box<dyn PolicyRegularizer>>,
    reg_view: Option<IndepGaussian>,
    /// Where the gradient updates run when not on the fused CPU kernels
    /// ([`Ppo::set_device`]).
    candle: Option<OnDevice<CandlePpo>>,
}

impl Ppo {
    /// A fresh learner.
    pub fn new(cfg: PpoConfig, obs_dim: usize, act_dim: usize, seed: u64) -> Result<Self> {
        if cfg.minibatch_size == 0 || cfg.steps_per_iteration == 0 || cfg.n_heads == 0 {
            return Err(RlError::Config("ppo: minibatch_size, steps_per_iteration, n_heads must be > 0".into()));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pi_net = Mlp::new(obs_dim, act_dim, cfg.n_heads, &cfg.policy)?;
        let v_net = Mlp::new(obs_dim, 1, 1, &cfg.value)?;
        let mut pi = pi_net.init_with(&mut rng, cfg.init, 1);
        pi.extend(std::iter::repeat_n(cfg.init_log_std, cfg.log_std_groups() * act_dim));
        let mut v = v_net.init_with(&mut rng, cfg.init, 1);
        if cfg.value_loss == ValueLoss::GaussianNll {
            v.push(0.0); // log 1.0: garage's init_std
        }
        // vpg.py l.204-209: deep copies of the initial policy and value function.
        let infer_init = (cfg.policy.infer_heads > 0 || cfg.value.infer_heads > 0).then(|| (pi.clone(), v.clone()));
        Ok(Self {
            obs_dim,
            act_dim,
            pi_opt: Adam::with_heads(
                AdamConfig::with_lr(cfg.policy_lr),
                pi.len(),
                &crate::policy::indep_gaussian_head_ranges(&pi_net, pi.len()),
            ),
            v_opt: Adam::new(AdamConfig::with_lr(cfg.value_lr), v.len()),
            g_pi: vec![0.0; pi.len()],
            g_v: vec![0.0; v.len()],
            pi_net,
            pi,
            v_net,
            v,
            rollout: Rollout::default(),
            rng,
            task: 0,
            env_steps: 0,
            iterations: 0,
            pending: Vec::new(),
            tp: Tape::default(),
            tv: Tape::default(),
            infer_init,
            t_init: Tape::default(),
            d_mean: Vec::new(),
            d_aux: Vec::new(),
            d_v: Vec::new(),
            regularizer: None,
            reg_view: None,
            candle: None,
            cfg,
        })
    }

    fn n_net(&self) -> usize {
        self.pi_net.n_params()
    }
    /// Offset of head `head`'s log std in `pi`.
    fn log_std_at(&self, head: usize) -> usize {
        crate::policy::indep_gaussian_log_std_at(&self.pi_net, self.pi.len(), head)
    }
    /// The log std head `head` samples with.
    pub fn log_std(&self, head: usize) -> &[f32] {
        let o = self.log_std_at(head);
        &self.pi[o..o + self.act_dim]
    }
    fn n_value_net(&self) -> usize {
        self.v_net.n_params()
    }

    /// The policy (network + log stds) as a standalone [`IndepGaussian`].
    pub fn policy(&self) -> Result<IndepGaussian> {
        IndepGaussian::new(self.pi_net.clone(), self.pi.clone())
    }

    /// Switches the policy head.
    /// Loads the policy (its shared log std included) and the value function
    /// of a state file written by [`Agent::save_state`] and nothing else: the
    /// optimisers, counters, rollout and RNG stay this agent's own (the
    /// two-task study's second task, as the official `load_model`). Shapes
    /// must match; on an error nothing is changed.
    pub fn load_networks(&mut self, tensors: &[u8]) -> Result<()> {
        let l = Loaded::parse(tensors)?;
        let full = vector_spec("all", self.pi.len());
        let vfull = vector_spec("all", self.v.len());
        let mut groups: Vec<(&str, &[ParamSpec], &mut [f32])> =
            vec![("policy", &full, &mut self.pi), ("value", &vfull, &mut self.v)];
        l.fill(&mut groups, false)?;
        self.invalidate_device();
        Ok(())
    }

    /// The parameters of `part`, as slices of `pi` and `v` (a partial reset
    /// writes them back after [`Ppo::load_networks`]).
    pub fn part_mut(&mut self, part: NetPart) -> Result<Vec<&mut [f32]>> {
        let n = self.n_net();
        Ok(match part {
            NetPart::Actor => vec![&mut self.pi[..]],
            NetPart::Critic => vec![&mut self.v[..]],
            NetPart::LogStd => vec![&mut self.pi[n..]],
        })
    }

    pub fn set_task(&mut self, task: usize) -> Result<()> {
        if task >= self.cfg.n_heads {
            return Err(RlError::Config(format!("task {task} >= n_heads {}", self.cfg.n_heads)));
        }
        self.task = task;
        self.rollout.clear();
        self.pending.clear();
        Ok(())
    }

    /// Runs the iterations' gradient steps on a candle device (`Some`:
    /// candle's CPU backend, or a GPU with the `cuda` feature; see
    /// [`crate::candle_ppo`]) or on the fused CPU kernels (`None`, the
    /// default). Advantages, value targets, every minibatch order and the
    /// rollout stay on the host; after each iteration the host's networks and
    /// Adam moments hold the device's, so acting, checkpoints and weights work
    /// as before. Plain PPO only: InFeR heads and a regulariser are refused.
    pub fn set_device(&mut self, device: Option<candle_core::Device>) -> Result<()> {
        let supported = self.check_candle_supported();
        OnDevice::select(&mut self.candle, device, || supported)
    }

    /// The candle device of the updates, `None` on the fused CPU kernels.
    pub fn device(&self) -> Option<&candle_core::Device> {
        self.candle.as_ref().map(|c| &c.device)
    }

    /// Code that changes the host's networks or optimisers outside
    /// [`Ppo::update`] (its own loads do) calls this so the next iteration
    /// copies them to the device again.
    pub fn invalidate_device(&mut self) {
        OnDevice::invalidate_slot(&mut self.candle);
    }

    fn check_candle_supported(&self) -> Result<()> {
        if self.infer_init.is_some() || self.regularizer.is_some() {
            return Err(RlError::Config(
                "ppo: the candle update has plain PPO's losses only, not InFeR heads or a continual-learning \
                 regulariser; use the fused CPU kernels"
                    .into(),
            ));
        }
        Ok(())
    }

    /// [`Ppo::update`] on the candle device: the same permutations drawn from
    /// the host RNG, the same metrics.
    fn update_candle(&mut self, adv_all: &[f32], ret_all: &[f32]) -> Result<Metrics> {
        self.check_candle_supported()?;
        let n = self.rollout.len();
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut orders = Vec::with_capacity(2 * self.cfg.epochs);
        for _ in 0..2 * self.cfg.epochs {
            idx.shuffle(&mut self.rng);
            orders.push(idx.clone());
        }
        let log_std_at = self.log_std_at(self.task) - self.n_net();
        let it = candle_ppo::Iteration {
            obs: &self.rollout.obs,
            actions: &self.rollout.action,
            logp_old: &self.rollout.logp,
            adv: adv_all,
            ret: ret_all,
            head: self.task,
            log_std_at,
            orders: &orders,
        };
        let mut host = candle_ppo::HostPpo {
            pi_net: &self.pi_net,
            pi: &mut self.pi,
            pi_opt: &mut self.pi_opt,
            v_net: &self.v_net,
            v: &mut self.v,
            v_opt: &mut self.v_opt,
        };
        let act_dim = self.act_dim;
        let on = self.candle.as_mut().expect("update_candle without a device");
        let dev = on.get_or_build(|d| CandlePpo::from_host(&host, act_dim, d))?;
        let sums = dev.iterate(&self.cfg, &it)?;
        dev.to_host(&mut host)?;
        if !sums.policy_loss.is_finite() {
            return Err(RlError::Diverged { what: "ppo policy loss", update: self.iterations });
        }
        if !sums.value_loss.is_finite() {
            return Err(RlError::Diverged { what: "ppo value loss", update: self.iterations });
        }
        let (count_pi, count_v) = sums.minibatches;
        Ok(self.finish_iteration(IterationTotals {
            pg: sums.policy_loss,
            v: sums.value_loss,
            kl: sums.approx_kl,
            clip: sums.clipped,
            reg: 0.0,
            infer: 0.0,
            count_pi,
            count_v,
            samples: sums.samples,
        }))
    }

    /// Counts the iteration and turns its sums into the logged metrics (both paths).
    fn finish_iteration(&mut self, t: IterationTotals) -> Metrics {
        self.iterations += 1;
        let head = self.task;
        let a = self.act_dim;
        let mut m = BTreeMap::new();
        m.insert("losses/policy_loss".into(), t.pg / t.count_pi.max(1) as f64);
        m.insert("losses/value_loss".into(), t.v / t.count_v.max(1) as f64);
        m.insert("losses/reg_loss".into(), t.reg / t.count_pi.max(1) as f64);
        m.insert("losses/infer_loss".into(), t.infer / (t.count_pi + t.count_v).max(1) as f64);
        m.insert("losses/approx_kl".into(), t.kl / t.samples.max(1) as f64);
        m.insert("losses/clipfrac".into(), t.clip / t.samples.max(1) as f64);
        let ent: f32 = self.log_std(head).iter().map(|l| l + 0.5 + HALF_LN_2PI).sum();
        m.insert("losses/entropy".into(), ent as f64);
        m.insert("charts/mean_log_std".into(), self.log_std(head).iter().map(|&l| l as f64).sum::<f64>() / a as f64);
        m.insert("charts/iterations".into(), self.iterations as f64);
        m
    }

    /// One exploration action for `obs` (clipped to [-1, 1]) and what
    /// `observe` needs of it.
    fn sample(&mut self, obs: &[f32]) -> (Vec<f32>, Pending) {
        let nn = self.n_net();
        self.pi_net.forward(&self.pi[..nn], obs, 1, self.task, &mut self.tp);
        let ls = self.log_std(self.task).to_vec();
        let mut raw = vec![0.0f32; self.act_dim];
        let mut logp = 0.0f32;
        for j in 0..self.act_dim {
            let e: f32 = self.rng.sample(StandardNormal);
            raw[j] = self.tp.out[j] + crate::math::exp(ls[j]) * e;
            logp += -0.5 * e * e - ls[j] - HALF_LN_2PI;
        }
        let value = self.value_of(obs);
        let action = raw.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
        (action, Pending { obs: obs.to_vec(), raw, logp, value })
    }

    fn value_of(&mut self, obs: &[f32]) -> f32 {
        let nv = self.n_value_net();
        self.v_net.forward(&self.v[..nv], obs, 1, 0, &mut self.tv);
        self.tv.out[0]
    }

    /// Advantages of `rollout` (GAE, then the iteration-level normalisation of
    /// `adv_norm`) and the GAE returns (advantage + value, before normalising).
    pub fn advantages(&self, rollout: &Rollout) -> (Vec<f32>, Vec<f32>) {
        let n = rollout.len();
        let (mut adv, gae_ret) = rollout.gae(self.cfg.gamma, self.cfg.gae_lambda);
        if self.cfg.adv_norm == AdvNorm::IterationVariance && n > 1 {
            // garage vpg.py: (A - mean) / (var + 1e-8), torch's unbiased var.
            let m = adv.iter().map(|&x| x as f64).sum::<f64>() / n as f64;
            let var = adv.iter().map(|&x| (x as f64 - m) * (x as f64 - m)).sum::<f64>() / (n - 1) as f64;
            for x in adv.iter_mut() {
                *x = ((*x as f64 - m) / (var + 1e-8)) as f32;
            }
        }
        (adv, gae_ret)
    }

    /// V(s) of the value network's mean for `batch` observations.
    pub fn values(&mut self, obs: &[f32], batch: usize) -> Vec<f32> {
        let nv = self.n_value_net();
        self.v_net.forward(&self.v[..nv], obs, batch, 0, &mut self.tv);
        self.tv.out.clone()
    }

    /// `log pi(a | s)` of head `head` (the Gaussian before the clip) for `batch` rows.
    pub fn log_probs(&mut self, obs: &[f32], actions: &[f32], batch: usize, head: usize) -> Vec<f32> {
        let (nn, a) = (self.n_net(), self.act_dim);
        self.pi_net.forward(&self.pi[..nn], obs, batch, head, &mut self.tp);
        let ls = self.log_std(head);
        (0..batch).map(|r| gaussian_logp(&actions[r * a..(r + 1) * a], &self.tp.out[r * a..(r + 1) * a], ls)).collect()
    }

    /// The clipped-surrogate loss `-mean(min(r A, clip(r) A))` (minus the
    /// entropy bonus) of head `head` on one minibatch, `r = pi(a|s) /
    /// exp(logp_old)`, and its gradient, written (not added) into the policy
    /// gradient buffer ([`Ppo::policy_grads`]). `adv` is normalised in place
    /// under `AdvNorm::MinibatchStd`. This is the policy step's loss without
    /// InFeR or the method's regulariser (the official `_compute_loss_with_adv`,
    /// which EWC's PPO Fisher differentiates).
    pub fn surrogate_loss_grad(
        &mut self,
        obs: &[f32],
        actions: &[f32],
        logp_old: &[f32],
        adv: &mut [f32],
        head: usize,
    ) -> SurrogateStats {
        self.policy_loss_grad(obs, actions, logp_old, adv, head, false).0
    }

    /// Gradient buffer of the policy (network, then log stds) filled by the
    /// last [`Ppo::surrogate_loss_grad`] or policy step.
    pub fn policy_grads(&self) -> &[f32] {
        &self.g_pi
    }

    /// The surrogate's loss and gradient into `g_pi` (see
    /// [`Ppo::surrogate_loss_grad`]), plus InFeR's term when `with_infer`.
    /// Returns the surrogate's stats and the InFeR loss.
    fn policy_loss_grad(
        &mut self,
        obs: &[f32],
        act: &[f32],
        lp_old: &[f32],
        adv: &mut [f32],
        head: usize,
        with_infer: bool,
    ) -> (SurrogateStats, f32) {
        let b = lp_old.len();
        let a = self.act_dim;
        let nn = self.n_net();
        let ls_at = self.log_std_at(head);
        if self.cfg.adv_norm == AdvNorm::MinibatchStd && b > 1 {
            let m = adv.iter().sum::<f32>() / b as f32;
            let sd = (adv.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / (b - 1) as f32).sqrt();
            for x in adv.iter_mut() {
                *x = (*x - m) / (sd + 1e-8);
            }
        }
        self.pi_net.forward(&self.pi[..nn], obs, b, head, &mut self.tp);
        let ls: Vec<f32> = self.log_std(head).to_vec();
        resize(&mut self.d_mean, b * a);
        self.g_pi.fill(0.0);
        let inv_b = 1.0 / b as f32;
        let mut st = SurrogateStats::default();
        let mut pg = 0.0f32;
        for r in 0..b {
            let lp = gaussian_logp(&act[r * a..(r + 1) * a], &self.tp.out[r * a..(r + 1) * a], &ls);
            let log_ratio = lp - lp_old[r];
            let ratio = crate::math::exp(log_ratio);
            st.approx_kl_sum += ((ratio - 1.0) - log_ratio) as f64;
            let c = self.cfg.clip_coef;
            let unclipped = -adv[r] * ratio;
            let clipped = -adv[r] * ratio.clamp(1.0 - c, 1.0 + c);
            if (ratio - 1.0).abs() > c {
                st.clipped += 1;
            }
            pg += unclipped.max(clipped);
            // d loss / d logp: the max picks the unclipped branch, or the clipped one (constant).
            let dlp = if unclipped >= clipped { -adv[r] * ratio * inv_b } else { 0.0 };
            for j in 0..a {
                let isd = crate::math::exp(-ls[j]);
                let z = (act[r * a + j] - self.tp.out[r * a + j]) * isd;
                self.d_mean[r * a + j] = dlp * z * isd;
                self.g_pi[ls_at + j] += dlp * (z * z - 1.0);
            }
        }
        for j in 0..a {
            // Entropy bonus: -ent_coef * mean(sum(log_std + const)).
            self.g_pi[ls_at + j] -= self.cfg.ent_coef;
        }
        st.loss = pg * inv_b;
        let infer = if with_infer { self.infer_term(true, obs, b) } else { 0.0 };
        let d_aux = (infer_on(&self.infer_init, &self.pi_net) && with_infer).then_some(self.d_aux.as_slice());
        self.pi_net.backward(&self.pi[..nn], &mut self.tp, &self.d_mean, d_aux, Some(&mut self.g_pi[..nn]), None);
        (st, infer)
    }

    /// The value step's loss on one minibatch (`value_loss` of the value
    /// network on `obs` against `ret`, plus InFeR's term on the value
    /// network) and its gradient, written (not added) into the value
    /// gradient buffer. Returns (the value loss as logged, the InFeR loss);
    /// under `ValueLoss::Mse` the gradient is that of `vf_coef` times the
    /// logged loss.
    fn value_loss_grad(&mut self, obs: &[f32], ret: &[f32]) -> (f32, f32) {
        let b = ret.len();
        let nv = self.n_value_net();
        let inv_b = 1.0 / b as f32;
        self.v_net.forward(&self.v[..nv], obs, b, 0, &mut self.tv);
        let infer = self.infer_term(false, obs, b);
        let mut d_v = std::mem::take(&mut self.d_v);
        resize(&mut d_v, b);
        self.g_v.fill(0.0);
        let mut vl = 0.0f32;
        match self.cfg.value_loss {
            ValueLoss::Mse => {
                for r in 0..b {
                    let e = self.tv.out[r] - ret[r];
                    vl += 0.5 * e * e * inv_b;
                    d_v[r] = self.cfg.vf_coef * e * inv_b;
                }
            }
            ValueLoss::GaussianNll => {
                let log_sigma = self.v[nv];
                let inv_sigma = crate::math::exp(-log_sigma);
                let mut d_ls = 0.0f32;
                for r in 0..b {
                    let z = (ret[r] - self.tv.out[r]) * inv_sigma;
                    vl += (0.5 * z * z + log_sigma + HALF_LN_2PI) * inv_b;
                    d_v[r] = -z * inv_sigma * inv_b;
                    d_ls += (1.0 - z * z) * inv_b;
                }
                self.g_v[nv] = d_ls;
            }
        }
        let d_aux = infer_on(&self.infer_init, &self.v_net).then_some(self.d_aux.as_slice());
        self.v_net.backward(&self.v[..nv], &mut self.tv, &d_v, d_aux, Some(&mut self.g_v[..nv]), None);
        self.d_v = d_v;
        (vl, infer)
    }

    /// The objective the value step descends on `obs` and targets `ret`
    /// (`vf_coef` times the 0.5 MSE, or the Gaussian NLL; plus InFeR) and its
    /// gradient over the value parameters (used by tests and tools).
    pub fn value_loss_and_grad(&mut self, obs: &[f32], ret: &[f32]) -> (f32, &[f32]) {
        let (vl, infer) = self.value_loss_grad(obs, ret);
        let w = if self.cfg.value_loss == ValueLoss::Mse { self.cfg.vf_coef } else { 1.0 };
        (w * vl + infer, &self.g_v)
    }

    /// The policy step's loss on one minibatch before the method's
    /// regulariser: [`Ppo::surrogate_loss_grad`] plus InFeR's term on the
    /// policy network; the gradient goes to [`Ppo::policy_grads`]. Returns
    /// the surrogate's stats and the InFeR loss (used by tests and tools).
    pub fn policy_step_loss_grad(
        &mut self,
        obs: &[f32],
        actions: &[f32],
        logp_old: &[f32],
        adv: &mut [f32],
        head: usize,
    ) -> (SurrogateStats, f32) {
        self.policy_loss_grad(obs, actions, logp_old, adv, head, true)
    }

    /// InFeR on the last forward of the policy (`policy`) or the value
    /// network on `obs`: the MSE of its InFeR outputs to `infer_scale` times
    /// the initial network's (vpg.py l.472-475, 504-507, 530-533), weighted
    /// by `infer_weight`; dL/d(InFeR outputs) goes to `d_aux`. 0 when that
    /// network has no InFeR heads.
    fn infer_term(&mut self, policy: bool, obs: &[f32], b: usize) -> f32 {
        let Some((pi0, v0)) = &self.infer_init else { return 0.0 };
        let (net, p0, tape) = if policy {
            (&self.pi_net, &pi0[..self.pi_net.n_params()], &self.tp)
        } else {
            (&self.v_net, &v0[..self.v_net.n_params()], &self.tv)
        };
        if net.infer_heads() == 0 {
            return 0.0;
        }
        net.forward(p0, obs, b, 0, &mut self.t_init);
        infer_mse(self.cfg.infer_scale, self.cfg.infer_weight, &tape.aux, &self.t_init.aux, &mut self.d_aux)
    }

    /// One PPO iteration over the stored rollout: `epochs` passes of shuffled
    /// minibatches for the policy, then `epochs` for the value function
    /// (garage's order). Returns averaged diagnostics.
    pub fn update(&mut self) -> Result<Metrics> {
        let n = self.rollout.len();
        let (o, a) = (self.obs_dim, self.act_dim);
        let (adv_all, gae_ret) = self.advantages(&self.rollout);
        let ret_all = match self.cfg.value_target {
            ValueTarget::MonteCarlo => self.rollout.discounted_returns(self.cfg.gamma),
            ValueTarget::Gae => gae_ret,
        };
        if self.candle.is_some() {
            return self.update_candle(&adv_all, &ret_all);
        }
        let mut idx: Vec<usize> = (0..n).collect();
        let (mut obs, mut act, mut lp_old, mut adv, mut ret) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let head = self.task;
        // The heads this iteration's policy steps reach: the task's, and what
        // the regulariser reaches (PyTorch's Adam skips a head without a gradient).
        let mut reached = crate::Heads::none();
        let (mut sum_pg, mut sum_v, mut sum_kl, mut sum_clip) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut count_pi, mut count_v, mut samples) = (0usize, 0usize, 0usize);
        let (mut sum_reg, mut sum_infer) = (0.0f64, 0.0f64);
        for _ in 0..self.cfg.epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(self.cfg.minibatch_size) {
                let b = chunk.len();
                obs.clear();
                act.clear();
                lp_old.clear();
                adv.clear();
                for &i in chunk {
                    obs.extend_from_slice(&self.rollout.obs[i * o..(i + 1) * o]);
                    act.extend_from_slice(&self.rollout.action[i * a..(i + 1) * a]);
                    lp_old.push(self.rollout.logp[i]);
                    adv.push(adv_all[i]);
                }
                let (st, infer) = self.policy_loss_grad(&obs, &act, &lp_old, &mut adv, head, true);
                reached.clear();
                reached.add(head);
                let pg = st.loss;
                sum_kl += st.approx_kl_sum;
                sum_clip += st.clipped as f64;
                sum_infer += infer as f64;
                if let Some(reg) = self.regularizer.as_mut() {
                    let view = match &mut self.reg_view {
                        Some(v) => {
                            v.params.copy_from_slice(&self.pi);
                            v
                        }
                        None => self.reg_view.insert(IndepGaussian::new(self.pi_net.clone(), self.pi.clone())?),
                    };
                    sum_reg += reg.add_loss_grad(view, &mut self.g_pi, &mut reached, &mut self.rng)? as f64;
                }
                if let Some(mg) = self.cfg.max_grad_norm {
                    clip_grad_norm(&mut self.g_pi, mg);
                }
                self.pi_opt.step_heads(&mut self.pi, &self.g_pi, &reached);
                sum_pg += pg as f64;
                samples += b;
                count_pi += 1;
                if !pg.is_finite() {
                    return Err(RlError::Diverged { what: "ppo policy loss", update: self.iterations });
                }
            }
        }
        for _ in 0..self.cfg.epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(self.cfg.minibatch_size) {
                obs.clear();
                ret.clear();
                for &i in chunk {
                    obs.extend_from_slice(&self.rollout.obs[i * o..(i + 1) * o]);
                    ret.push(ret_all[i]);
                }
                let (vl, infer) = self.value_loss_grad(&obs, &ret);
                sum_infer += infer as f64;
                if let Some(mg) = self.cfg.max_grad_norm {
                    clip_grad_norm(&mut self.g_v, mg);
                }
                self.v_opt.step(&mut self.v, &self.g_v);
                sum_v += vl as f64;
                count_v += 1;
                if !vl.is_finite() {
                    return Err(RlError::Diverged { what: "ppo value loss", update: self.iterations });
                }
            }
        }
        Ok(self.finish_iteration(IterationTotals {
            pg: sum_pg,
            v: sum_v,
            kl: sum_kl,
            clip: sum_clip,
            reg: sum_reg,
            infer: sum_infer,
            count_pi,
            count_v,
            samples,
        }))
    }
}

/// One iteration's sums over its minibatches.
struct IterationTotals {
    pg: f64,
    v: f64,
    kl: f64,
    clip: f64,
    reg: f64,
    infer: f64,
    count_pi: usize,
    count_v: usize,
    samples: usize,
}

#[derive(Serialize, Deserialize)]
struct PpoState {
    env_steps: u64,
    iterations: u64,
    task: usize,
    adam_t: [u64; 2],
    /// The policy Adam's per-head step counts (absent in checkpoints from
    /// before them: every head had taken every step).
    #[serde(default)]
    policy_head_t: Option<Vec<u64>>,
    rng: RngState,
    /// Steps of the partly collected rollout saved with the state (0: none).
    #[serde(default)]
    rollout_len: usize,
    /// The rollout holds steps of several env slots ("rollout.slot" saved).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    rollout_slots: bool,
}

/// The rollout's columns as (name, values), in a fixed order.
fn rollout_columns(r: &Rollout) -> [(&'static str, &Vec<f32>); 7] {
    [
        ("rollout.obs", &r.obs),
        ("rollout.action", &r.action),
        ("rollout.logp", &r.logp),
        ("rollout.value", &r.value),
        ("rollout.reward", &r.reward),
        ("rollout.next_value", &r.next_value),
        ("rollout.episode_end", &r.episode_end),
    ]
}

impl Agent for Ppo {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn act_dim(&self) -> usize {
        self.act_dim
    }
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>> {
        self.act_batch(obs, 1)
    }
    fn act_batch(&mut self, obs: &[f32], n: usize) -> Result<Vec<f32>> {
        self.pending.clear();
        self.act_slots(obs, 0, n)
    }
    fn act_slots(&mut self, obs: &[f32], first: usize, n: usize) -> Result<Vec<f32>> {
        check_len(if n == 1 { "observation" } else { "observations" }, obs, n * self.obs_dim)?;
        check_finite("observation", obs, self.env_steps + 1)?;
        if self.pending.len() < first + n {
            self.pending.resize_with(first + n, || None);
        }
        let mut out = Vec::with_capacity(n * self.act_dim);
        for (j, row) in obs.chunks(self.obs_dim.max(1)).take(n).enumerate() {
            let (action, p) = self.sample(row);
            out.extend(action);
            self.pending[first + j] = Some(p);
        }
        Ok(out)
    }
    fn quiet_steps(&self) -> u64 {
        // Observes before the one that fills the rollout (and updates).
        (self.cfg.steps_per_iteration.saturating_sub(self.rollout.len() + 1)) as u64
    }
    fn act_deterministic(&mut self, obs: &[f32], action: &mut [f32]) {
        let nn = self.n_net();
        self.pi_net.forward(&self.pi[..nn], obs, 1, self.task, &mut self.tp);
        for (a, m) in action.iter_mut().zip(&self.tp.out) {
            *a = m.clamp(-1.0, 1.0);
        }
    }
    fn observe(&mut self, tr: &Transition<'_>) -> Result<Option<Metrics>> {
        self.observe_slot(0, tr)
    }
    fn observe_slot(&mut self, slot: usize, tr: &Transition<'_>) -> Result<Option<Metrics>> {
        tr.validate(self.obs_dim, self.act_dim, self.env_steps + 1)?;
        let p = self
            .pending
            .get_mut(slot)
            .and_then(Option::take)
            .filter(|p| p.obs == tr.obs)
            .ok_or_else(|| RlError::Config("ppo: observe() must follow act() on the same observation".into()))?;
        // garage treats the time limit as the episode's end (no bootstrap);
        // `bootstrap_truncated` restores V(final observation) there.
        let cut = tr.terminated || (tr.truncated && !self.cfg.bootstrap_truncated);
        let next_value = if cut { 0.0 } else { self.value_of(tr.next_obs) };
        let r = &mut self.rollout;
        r.obs.extend_from_slice(&p.obs);
        r.action.extend_from_slice(&p.raw);
        r.logp.push(p.logp);
        r.value.push(p.value);
        r.reward.push(tr.reward);
        r.next_value.push(next_value);
        r.episode_end.push(if tr.terminated || tr.truncated { 1.0 } else { 0.0 });
        r.slot.push(u32::try_from(slot).map_err(|_| RlError::Config("ppo: env slot".into()))?);
        self.env_steps += 1;
        if self.rollout.len() < self.cfg.steps_per_iteration {
            return Ok(None);
        }
        // Several env slots: each slot's steps as one stream for returns and advantages.
        self.rollout.group_by_slot();
        let m = self.update()?;
        self.rollout.clear();
        Ok(Some(m))
    }
    fn env_steps(&self) -> u64 {
        self.env_steps
    }
    fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }
    fn config_json(&self) -> Result<serde_json::Value> {
        Ok(serde_json::json!({"algo": "ppo", "ppo": self.cfg, "obs_dim": self.obs_dim, "act_dim": self.act_dim}))
    }
    fn save_state(&self) -> Result<(Vec<u8>, serde_json::Value)> {
        let full = vector_spec("all", self.pi.len());
        let vfull = vector_spec("all", self.v.len());
        let mut groups = vec![
            Group { prefix: "policy", specs: &full, values: &self.pi },
            Group { prefix: "value", specs: &vfull, values: &self.v },
            Group { prefix: "opt.policy.m", specs: &full, values: &self.pi_opt.m },
            Group { prefix: "opt.policy.v", specs: &full, values: &self.pi_opt.v },
            Group { prefix: "opt.value.m", specs: &vfull, values: &self.v_opt.m },
            Group { prefix: "opt.value.v", specs: &vfull, values: &self.v_opt.v },
        ];
        if let Some((pi0, v0)) = &self.infer_init {
            groups.push(Group { prefix: "infer_init.policy", specs: &full, values: pi0 });
            groups.push(Group { prefix: "infer_init.value", specs: &vfull, values: v0 });
        }
        // A partly collected rollout goes with the state, so a resume at any
        // episode boundary continues exactly.
        let cols = rollout_columns(&self.rollout);
        let col_specs: Vec<Vec<ParamSpec>> = cols.iter().map(|(_, v)| vector_spec("all", v.len())).collect();
        if !self.rollout.is_empty() {
            for ((name, v), spec) in cols.iter().zip(&col_specs) {
                groups.push(Group { prefix: name, specs: spec, values: v });
            }
        }
        let slots = self.rollout.has_slots();
        let slot_col: Vec<f32> = if slots { self.rollout.slot.iter().map(|&s| s as f32).collect() } else { Vec::new() };
        let slot_spec = vector_spec("all", slot_col.len());
        if slots {
            groups.push(Group { prefix: "rollout.slot", specs: &slot_spec, values: &slot_col });
        }
        let bytes = weights::to_bytes(&groups, BTreeMap::new())?;
        let st = PpoState {
            env_steps: self.env_steps,
            iterations: self.iterations,
            task: self.task,
            adam_t: [self.pi_opt.t, self.v_opt.t],
            policy_head_t: Some(self.pi_opt.head_t.clone()),
            rng: RngState::capture(&self.rng),
            rollout_len: self.rollout.len(),
            rollout_slots: slots,
        };
        Ok((bytes, serde_json::to_value(st)?))
    }
    fn load_state(&mut self, tensors: &[u8], state: &serde_json::Value) -> Result<()> {
        let st: PpoState = serde_json::from_value(state.clone())?;
        let l = Loaded::parse(tensors)?;
        let full = vector_spec("all", self.pi.len());
        let vfull = vector_spec("all", self.v.len());
        let n = st.rollout_len;
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut ro = Rollout {
            obs: vec![0.0; n * o],
            action: vec![0.0; n * a],
            logp: vec![0.0; n],
            value: vec![0.0; n],
            reward: vec![0.0; n],
            next_value: vec![0.0; n],
            episode_end: vec![0.0; n],
            ..Default::default()
        };
        let specs: Vec<Vec<ParamSpec>> = [n * o, n * a, n, n, n, n, n].iter().map(|&k| vector_spec("all", k)).collect();
        let mut groups: Vec<(&str, &[ParamSpec], &mut [f32])> = vec![
            ("policy", &full, &mut self.pi),
            ("value", &vfull, &mut self.v),
            ("opt.policy.m", &full, &mut self.pi_opt.m),
            ("opt.policy.v", &full, &mut self.pi_opt.v),
            ("opt.value.m", &vfull, &mut self.v_opt.m),
            ("opt.value.v", &vfull, &mut self.v_opt.v),
        ];
        if let Some((pi0, v0)) = &mut self.infer_init {
            groups.push(("infer_init.policy", &full, pi0.as_mut_slice()));
            groups.push(("infer_init.value", &vfull, v0.as_mut_slice()));
        }
        if n > 0 {
            let Rollout { obs, action, logp, value, reward, next_value, episode_end, .. } = &mut ro;
            let cols: [(&str, &mut Vec<f32>); 7] = [
                ("rollout.obs", obs),
                ("rollout.action", action),
                ("rollout.logp", logp),
                ("rollout.value", value),
                ("rollout.reward", reward),
                ("rollout.next_value", next_value),
                ("rollout.episode_end", episode_end),
            ];
            for ((name, v), spec) in cols.into_iter().zip(&specs) {
                groups.push((name, spec, v.as_mut_slice()));
            }
        }
        let mut slot_col = vec![0.0f32; if st.rollout_slots { n } else { 0 }];
        let slot_spec = vector_spec("all", slot_col.len());
        if st.rollout_slots {
            groups.push(("rollout.slot", &slot_spec, slot_col.as_mut_slice()));
        }
        l.fill(&mut groups, true)?;
        ro.slot = if st.rollout_slots { slot_col.iter().map(|&s| s as u32).collect() } else { vec![0; n] };
        self.env_steps = st.env_steps;
        self.iterations = st.iterations;
        self.task = st.task;
        [self.pi_opt.t, self.v_opt.t] = st.adam_t;
        self.pi_opt.set_head_steps_or_shared(st.policy_head_t)?;
        self.rng = st.rng.restore()?;
        self.rollout = ro;
        self.pending.clear();
        self.invalidate_device();
        Ok(())
    }
    fn set_device(&mut self, device: &candle_core::Device) -> Result<()> {
        Ppo::set_device(self, Some(device.clone()))
    }
    /// The deployable policy in the one policy format PPO's has
    /// ([`IndepGaussian`]'s, which `policy_from_safetensors` reads): what
    /// `crl train` writes, and what a run's policy file holds.
    fn policy_safetensors(&self) -> Result<Vec<u8>> {
        self.policy()?.to_safetensors()
    }
}
