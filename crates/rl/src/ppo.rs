//! PPO as in the paper's code: separate 128x128 tanh policy and value
//! networks, a state-independent log std per head, clipped surrogate, GAE,
//! no entropy bonus. Truncated episodes bootstrap from V(final observation).

use std::collections::BTreeMap;

use crate::math::StandardNormal;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::{check_finite, check_len, Agent, Metrics, RngState, Transition};
use crate::buffer::Rollout;
use crate::linalg::resize;
use crate::nn::{clip_grad_norm, Mlp, MlpConfig, ParamSpec, Tape};
use crate::optim::{Adam, AdamConfig};
use crate::policy::{IndepGaussian, PolicyRegularizer};
use crate::weights::{self, vector_spec, Group, Loaded};
use crate::{Result, RlError};

const HALF_LN_2PI: f32 = 0.918_938_5;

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
    /// Value loss weight on 0.5 * MSE (CleanRL default).
    pub vf_coef: f32,
    /// Normalise advantages per minibatch (CleanRL default).
    pub norm_adv: bool,
    /// Per-network gradient-norm clip (CleanRL default 0.5; None = off).
    pub max_grad_norm: Option<f32>,
    /// Initial log std of the Gaussian.
    pub init_log_std: f32,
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
            norm_adv: true,
            max_grad_norm: Some(0.5),
            init_log_std: 0.0,
        }
    }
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
    /// Policy parameters, then `n_heads × act_dim` log stds at the end.
    pub pi: Vec<f32>,
    /// Value network.
    pub v_net: Mlp,
    /// Value parameters.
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
    pending: Option<Pending>,
    tp: Tape,
    tv: Tape,
    /// Extra policy loss term of a continual-learning method (EWC, BC, ...),
    /// added at every policy step before gradient clipping; not checkpointed.
    pub regularizer: Option<Box<dyn PolicyRegularizer>>,
    reg_view: Option<IndepGaussian>,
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
        let mut pi = pi_net.init(&mut rng);
        pi.extend(std::iter::repeat_n(cfg.init_log_std, cfg.n_heads * act_dim));
        let v = v_net.init(&mut rng);
        Ok(Self {
            obs_dim,
            act_dim,
            pi_opt: Adam::new(AdamConfig::with_lr(cfg.policy_lr), pi.len()),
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
            pending: None,
            tp: Tape::default(),
            tv: Tape::default(),
            regularizer: None,
            reg_view: None,
            cfg,
        })
    }

    fn n_net(&self) -> usize {
        self.pi_net.n_params()
    }
    fn log_std(&self, head: usize) -> &[f32] {
        let o = self.n_net() + head * self.act_dim;
        &self.pi[o..o + self.act_dim]
    }

    /// The policy (network + log stds) as a standalone [`IndepGaussian`].
    pub fn policy(&self) -> Result<IndepGaussian> {
        IndepGaussian::new(self.pi_net.clone(), self.pi.clone())
    }

    /// Switches the policy head.
    pub fn set_task(&mut self, task: usize) -> Result<()> {
        if task >= self.cfg.n_heads {
            return Err(RlError::Config(format!("task {task} >= n_heads {}", self.cfg.n_heads)));
        }
        self.task = task;
        self.rollout.clear();
        self.pending = None;
        Ok(())
    }

    fn value_of(&mut self, obs: &[f32]) -> f32 {
        self.v_net.forward(&self.v, obs, 1, 0, &mut self.tv);
        self.tv.out[0]
    }

    /// One PPO iteration over the stored rollout: `epochs` passes of shuffled
    /// minibatches. Returns averaged diagnostics.
    pub fn update(&mut self) -> Result<Metrics> {
        let n = self.rollout.len();
        let (o, a) = (self.obs_dim, self.act_dim);
        let (adv_all, ret_all) = self.rollout.gae(self.cfg.gamma, self.cfg.gae_lambda);
        let mut idx: Vec<usize> = (0..n).collect();
        let (mut obs, mut act, mut lp_old, mut adv, mut ret) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut d_mean, mut d_v) = (Vec::new(), Vec::new());
        let nn = self.n_net();
        let head = self.task;
        let (mut sum_pg, mut sum_v, mut sum_kl, mut sum_clip, mut count) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
        let mut sum_reg = 0.0f64;
        for _ in 0..self.cfg.epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(self.cfg.minibatch_size) {
                let b = chunk.len();
                obs.clear();
                act.clear();
                lp_old.clear();
                adv.clear();
                ret.clear();
                for &i in chunk {
                    obs.extend_from_slice(&self.rollout.obs[i * o..(i + 1) * o]);
                    act.extend_from_slice(&self.rollout.action[i * a..(i + 1) * a]);
                    lp_old.push(self.rollout.logp[i]);
                    adv.push(adv_all[i]);
                    ret.push(ret_all[i]);
                }
                if self.cfg.norm_adv && b > 1 {
                    let m = adv.iter().sum::<f32>() / b as f32;
                    let sd = (adv.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / (b - 1) as f32).sqrt();
                    for x in adv.iter_mut() {
                        *x = (*x - m) / (sd + 1e-8);
                    }
                }
                // Policy: clipped surrogate.
                self.pi_net.forward(&self.pi[..nn], &obs, b, head, &mut self.tp);
                let ls: Vec<f32> = self.log_std(head).to_vec();
                resize(&mut d_mean, b * a);
                self.g_pi.fill(0.0);
                let inv_b = 1.0 / b as f32;
                let mut pg = 0.0f32;
                for r in 0..b {
                    let mut lp = 0.0f32;
                    for j in 0..a {
                        let z = (act[r * a + j] - self.tp.out[r * a + j]) * crate::math::exp(-ls[j]);
                        lp += -0.5 * z * z - ls[j] - HALF_LN_2PI;
                    }
                    let log_ratio = lp - lp_old[r];
                    let ratio = crate::math::exp(log_ratio);
                    sum_kl += ((ratio - 1.0) - log_ratio) as f64;
                    let c = self.cfg.clip_coef;
                    let unclipped = -adv[r] * ratio;
                    let clipped = -adv[r] * ratio.clamp(1.0 - c, 1.0 + c);
                    if (ratio - 1.0).abs() > c {
                        sum_clip += 1.0;
                    }
                    pg += unclipped.max(clipped);
                    // d loss / d logp: the max picks the unclipped branch, or the clipped one (constant).
                    let dlp = if unclipped >= clipped { -adv[r] * ratio * inv_b } else { 0.0 };
                    for j in 0..a {
                        let isd = crate::math::exp(-ls[j]);
                        let z = (act[r * a + j] - self.tp.out[r * a + j]) * isd;
                        d_mean[r * a + j] = dlp * z * isd;
                        self.g_pi[nn + head * a + j] += dlp * (z * z - 1.0);
                    }
                }
                for j in 0..a {
                    // Entropy bonus: -ent_coef * mean(sum(log_std + const)).
                    self.g_pi[nn + head * a + j] -= self.cfg.ent_coef;
                }
                pg *= inv_b;
                self.pi_net.backward(&self.pi[..nn], &mut self.tp, &d_mean, None, Some(&mut self.g_pi[..nn]), None);
                if let Some(reg) = self.regularizer.as_mut() {
                    let view = match &mut self.reg_view {
                        Some(v) => {
                            v.params.copy_from_slice(&self.pi);
                            v
                        }
                        None => self.reg_view.insert(IndepGaussian::new(self.pi_net.clone(), self.pi.clone())?),
                    };
                    sum_reg += reg.add_loss_grad(view, &mut self.g_pi, &mut self.rng)? as f64;
                }
                if let Some(mg) = self.cfg.max_grad_norm {
                    clip_grad_norm(&mut self.g_pi, mg);
                }
                self.pi_opt.step(&mut self.pi, &self.g_pi);
                // Value: vf_coef * 0.5 * MSE against the GAE returns.
                self.v_net.forward(&self.v, &obs, b, 0, &mut self.tv);
                resize(&mut d_v, b);
                let mut vl = 0.0f32;
                for r in 0..b {
                    let e = self.tv.out[r] - ret[r];
                    vl += 0.5 * e * e * inv_b;
                    d_v[r] = self.cfg.vf_coef * e * inv_b;
                }
                self.g_v.fill(0.0);
                self.v_net.backward(&self.v, &mut self.tv, &d_v, None, Some(&mut self.g_v), None);
                if let Some(mg) = self.cfg.max_grad_norm {
                    clip_grad_norm(&mut self.g_v, mg);
                }
                self.v_opt.step(&mut self.v, &self.g_v);
                sum_pg += pg as f64;
                sum_v += vl as f64;
                count += 1;
                if !pg.is_finite() || !vl.is_finite() {
                    return Err(RlError::Diverged { what: "ppo loss", update: self.iterations });
                }
            }
        }
        self.iterations += 1;
        let mut m = BTreeMap::new();
        let c = count.max(1) as f64;
        m.insert("losses/policy_loss".into(), sum_pg / c);
        m.insert("losses/value_loss".into(), sum_v / c);
        m.insert("losses/reg_loss".into(), sum_reg / c);
        m.insert("losses/approx_kl".into(), sum_kl / (c * self.cfg.minibatch_size as f64));
        m.insert("losses/clipfrac".into(), sum_clip / (c * self.cfg.minibatch_size as f64));
        let ent: f32 = self.log_std(head).iter().map(|l| l + 0.5 + HALF_LN_2PI).sum();
        m.insert("losses/entropy".into(), ent as f64);
        m.insert("charts/iterations".into(), self.iterations as f64);
        Ok(m)
    }
}

#[derive(Serialize, Deserialize)]
struct PpoState {
    env_steps: u64,
    iterations: u64,
    task: usize,
    adam_t: [u64; 2],
    rng: RngState,
}

impl Agent for Ppo {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn act_dim(&self) -> usize {
        self.act_dim
    }
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>> {
        check_len("observation", obs, self.obs_dim)?;
        check_finite("observation", obs, self.env_steps + 1)?;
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
        self.pending = Some(Pending { obs: obs.to_vec(), raw, logp, value });
        Ok(action)
    }
    fn act_deterministic(&mut self, obs: &[f32], action: &mut [f32]) {
        let nn = self.n_net();
        self.pi_net.forward(&self.pi[..nn], obs, 1, self.task, &mut self.tp);
        for (a, m) in action.iter_mut().zip(&self.tp.out) {
            *a = m.clamp(-1.0, 1.0);
        }
    }
    fn observe(&mut self, tr: &Transition<'_>) -> Result<Option<Metrics>> {
        tr.validate(self.obs_dim, self.act_dim, self.env_steps + 1)?;
        let p = self
            .pending
            .take()
            .filter(|p| p.obs == tr.obs)
            .ok_or_else(|| RlError::Config("ppo: observe() must follow act() on the same observation".into()))?;
        let next_value = if tr.terminated { 0.0 } else { self.value_of(tr.next_obs) };
        let r = &mut self.rollout;
        r.obs.extend_from_slice(&p.obs);
        r.action.extend_from_slice(&p.raw);
        r.logp.push(p.logp);
        r.value.push(p.value);
        r.reward.push(tr.reward);
        r.next_value.push(next_value);
        r.episode_end.push(if tr.terminated || tr.truncated { 1.0 } else { 0.0 });
        self.env_steps += 1;
        if self.rollout.len() < self.cfg.steps_per_iteration {
            return Ok(None);
        }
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
        let groups = [
            Group { prefix: "policy", specs: &full, values: &self.pi },
            Group { prefix: "value", specs: &vfull, values: &self.v },
            Group { prefix: "opt.policy.m", specs: &full, values: &self.pi_opt.m },
            Group { prefix: "opt.policy.v", specs: &full, values: &self.pi_opt.v },
            Group { prefix: "opt.value.m", specs: &vfull, values: &self.v_opt.m },
            Group { prefix: "opt.value.v", specs: &vfull, values: &self.v_opt.v },
        ];
        let bytes = weights::to_bytes(&groups, BTreeMap::new())?;
        let st = PpoState {
            env_steps: self.env_steps,
            iterations: self.iterations,
            task: self.task,
            adam_t: [self.pi_opt.t, self.v_opt.t],
            rng: RngState::capture(&self.rng),
        };
        Ok((bytes, serde_json::to_value(st)?))
    }
    fn load_state(&mut self, tensors: &[u8], state: &serde_json::Value) -> Result<()> {
        let st: PpoState = serde_json::from_value(state.clone())?;
        let l = Loaded::parse(tensors)?;
        let full = vector_spec("all", self.pi.len());
        let vfull = vector_spec("all", self.v.len());
        l.fill(
            &mut [
                ("policy", &full, &mut self.pi),
                ("value", &vfull, &mut self.v),
                ("opt.policy.m", &full, &mut self.pi_opt.m),
                ("opt.policy.v", &full, &mut self.pi_opt.v),
                ("opt.value.m", &vfull, &mut self.v_opt.m),
                ("opt.value.v", &vfull, &mut self.v_opt.v),
            ],
            true,
        )?;
        self.env_steps = st.env_steps;
        self.iterations = st.iterations;
        self.task = st.task;
        [self.pi_opt.t, self.v_opt.t] = st.adam_t;
        self.rng = st.rng.restore()?;
        self.rollout.clear();
        self.pending = None;
        Ok(())
    }
    fn policy_safetensors(&self) -> Result<Vec<u8>> {
        let nn = self.n_net();
        let ls = vector_spec("log_std", self.cfg.n_heads * self.act_dim);
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), "crl-rl/ppo-policy/v1".to_string());
        meta.insert("ppo_config".to_string(), serde_json::to_string(&self.cfg)?);
        let specs: Vec<ParamSpec> = self.pi_net.specs().to_vec();
        weights::to_bytes(
            &[
                Group { prefix: "policy", specs: &specs, values: &self.pi[..nn] },
                Group { prefix: "policy", specs: &ls, values: &self.pi[nn..] },
            ],
            meta,
        )
    }
}
