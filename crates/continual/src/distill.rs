//! R&D's distiller: one offline multi-head actor that accumulates every
//! task. For task 0 it is a copy of the first expert; for each later task it
//! minimises, per minibatch,
//!
//! `KL(online(s) || offline_t(s))` on distillation states (forward KL)
//! `+ bc_weight * KL(offline_k(s') || stored_k(s'))` on expert-buffer states
//! drawn uniformly over earlier tasks k (reverse KL),
//!
//! all between the Gaussians before the tanh. Afterwards it stores
//! `expert_states_per_task` of task t's states with the offline actor's own
//! (mean, log std) in the expert buffer.

use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use rl::{Adam, AdamConfig, GaussianPolicy};

use crate::error::{Error, Result};
use crate::expert_buffer::{ExpertBuffer, HeadBatch, TaskStore};
use crate::kl::{kl_loss_grad, Direction};
use crate::regularizers::bc_step;

/// Where the distillation states come from.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DistillData {
    /// The online learner's replay buffer D_tau (the paper's text, SAC).
    ReplayBuffer,
    /// Deterministic rollouts of the online actor (the paper's code).
    ExpertRollouts,
    /// Episodes sampled from the online policy (the paper's text, PPO).
    SampledRollouts,
}

/// Distillation hyperparameters (defaults: the paper's code, FACTS.md §1).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DistillConfig {
    /// Source of the distillation states.
    pub data: DistillData,
    /// Distillation states per task (paper: 1e6; capped by what the source has).
    pub data_size: usize,
    /// Epochs over the distillation states (paper: 5).
    pub epochs: usize,
    /// Minibatch size; `None`: 128 for SAC, 512 for PPO (paper).
    pub batch_size: Option<usize>,
    /// Adam learning rate (paper: 3e-4).
    pub lr: f32,
    /// Weight of the behavioural-cloning KL on the expert buffer (paper: 1.0).
    pub bc_weight: f32,
    /// States per task kept in the expert buffer (paper: 10,000).
    pub expert_states_per_task: usize,
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            data: DistillData::ReplayBuffer,
            data_size: 1_000_000,
            epochs: 5,
            batch_size: None,
            lr: 3e-4,
            bc_weight: 1.0,
            expert_states_per_task: 10_000,
        }
    }
}

/// States with the online actor's Gaussian on them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DistillSet {
    /// `[n × obs_dim]`.
    pub obs: Vec<f32>,
    /// `[n × act_dim]` online means.
    pub mean: Vec<f32>,
    /// `[n × act_dim]` online log stds.
    pub log_std: Vec<f32>,
}

impl DistillSet {
    /// Labels `obs` with `policy`'s Gaussian on `head` (in batches).
    pub fn label(policy: &mut dyn GaussianPolicy, head: usize, obs: Vec<f32>) -> Self {
        let o = policy.obs_dim();
        let mut s = Self { obs, ..Default::default() };
        for chunk in s.obs.chunks(1024 * o) {
            let (m, ls) = policy.gaussian(chunk, chunk.len() / o, head);
            s.mean.extend_from_slice(m);
            s.log_std.extend_from_slice(ls);
        }
        s
    }
    /// Number of states.
    pub fn len(&self, obs_dim: usize) -> usize {
        self.obs.len() / obs_dim
    }
}

/// What one distillation did.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct DistillStats {
    /// Head distilled.
    pub head: usize,
    /// Distillation states used.
    pub states: usize,
    /// Gradient steps.
    pub steps: usize,
    /// Mean forward KL in the first and last epoch.
    pub kl_first_epoch: f64,
    /// Mean forward KL in the last epoch.
    pub kl_last_epoch: f64,
    /// Mean BC term in the last epoch (0 for the first task).
    pub bc_last_epoch: f64,
    /// True for task 0 (a copy of the expert, no gradient steps).
    pub copied: bool,
}

/// The offline actor and its expert buffer.
#[derive(Debug)]
pub struct Distiller {
    /// Hyperparameters.
    pub cfg: DistillConfig,
    /// Minibatch size in use.
    pub batch_size: usize,
    /// The offline multi-head actor (what the policy node serves).
    pub offline: Box<dyn GaussianPolicy>,
    /// States of finished tasks with the offline actor's own outputs.
    pub expert: ExpertBuffer,
    /// Tasks distilled so far, in order.
    pub heads_done: Vec<usize>,
}

impl Distiller {
    /// A distiller around a freshly initialised offline actor.
    pub fn new(cfg: DistillConfig, offline: Box<dyn GaussianPolicy>, default_batch: usize) -> Result<Self> {
        if cfg.epochs == 0 || cfg.expert_states_per_task == 0 || cfg.batch_size == Some(0) || cfg.data_size == 0 {
            return Err(Error::Config(
                "distill: epochs, data_size, batch_size, expert_states_per_task must be > 0".into(),
            ));
        }
        let expert = ExpertBuffer::new(offline.obs_dim(), offline.act_dim(), cfg.expert_states_per_task);
        Ok(Self { batch_size: cfg.batch_size.unwrap_or(default_batch), cfg, offline, expert, heads_done: Vec::new() })
    }

    /// Distils `online` (its head `online_head`) into the offline head `head`
    /// on `data`, then adds task `task`'s expert-buffer entry.
    #[allow(clippy::too_many_arguments)]
    pub fn distill(
        &mut self,
        online: &mut dyn GaussianPolicy,
        online_head: usize,
        task: usize,
        head: usize,
        data: &DistillSet,
        rng: &mut impl Rng,
    ) -> Result<DistillStats> {
        let o = self.offline.obs_dim();
        let a = self.offline.act_dim();
        let n = data.len(o);
        if n == 0 || data.mean.len() != n * a || data.log_std.len() != n * a {
            return Err(Error::State(format!("distill: {n} states with {} targets", data.mean.len() / a.max(1))));
        }
        if head >= self.offline.n_heads() {
            return Err(Error::Config(format!("distill: head {head} >= {} offline heads", self.offline.n_heads())));
        }
        let mut stats = DistillStats { head, states: n, ..Default::default() };
        if self.heads_done.is_empty() {
            // Task 0: the offline actor becomes a copy of the first expert.
            copy_policy(online, online_head, self.offline.as_mut(), head)?;
            stats.copied = true;
        } else {
            let b = self.batch_size;
            let mut opt = Adam::new(AdamConfig::with_lr(self.cfg.lr), self.offline.params().len());
            let mut grads = vec![0.0f32; self.offline.params().len()];
            let mut idx: Vec<usize> = (0..n).collect();
            let (mut obs, mut tm, mut tls) = (Vec::new(), Vec::new(), Vec::new());
            let (mut dm, mut dls) = (Vec::new(), Vec::new());
            let mut groups: Vec<HeadBatch> = Vec::new();
            for epoch in 0..self.cfg.epochs {
                idx.shuffle(rng);
                let (mut kl_sum, mut bc_sum, mut count) = (0.0f64, 0.0f64, 0usize);
                for chunk in idx.chunks(b) {
                    let nb = chunk.len();
                    obs.clear();
                    tm.clear();
                    tls.clear();
                    for &i in chunk {
                        obs.extend_from_slice(&data.obs[i * o..(i + 1) * o]);
                        tm.extend_from_slice(&data.mean[i * a..(i + 1) * a]);
                        tls.extend_from_slice(&data.log_std[i * a..(i + 1) * a]);
                    }
                    grads.fill(0.0);
                    let (m, ls) = self.offline.gaussian(&obs, nb, head);
                    let (m, ls) = (m.to_vec(), ls.to_vec());
                    dm.resize(m.len(), 0.0);
                    dls.resize(m.len(), 0.0);
                    // Forward KL: the online actor is the target distribution p, the offline head is q.
                    let kl = kl_loss_grad(Direction::Forward, &m, &ls, &tm, &tls, nb, 1.0, &mut dm, &mut dls);
                    self.offline.backward(&dm, &dls, &mut grads);
                    let mut bc = 0.0;
                    if self.cfg.bc_weight > 0.0 && !self.expert.is_empty() {
                        self.expert.sample(b, rng, &mut groups);
                        bc = bc_step(self.offline.as_mut(), &groups, self.cfg.bc_weight, &mut grads, &mut dm, &mut dls);
                    }
                    if !kl.is_finite() || !bc.is_finite() {
                        return Err(Error::State(format!(
                            "distill: non-finite loss (kl {kl}, bc {bc}) in epoch {epoch}"
                        )));
                    }
                    opt.step(self.offline.params_mut(), &grads);
                    kl_sum += f64::from(kl);
                    bc_sum += f64::from(bc);
                    count += 1;
                    stats.steps += 1;
                }
                let c = count.max(1) as f64;
                if epoch == 0 {
                    stats.kl_first_epoch = kl_sum / c;
                }
                stats.kl_last_epoch = kl_sum / c;
                stats.bc_last_epoch = bc_sum / c;
            }
        }
        // Expert buffer: a uniform subset of the task's states with the offline actor's own outputs.
        let rows = self.expert.choose_rows(n, rng);
        let mut sub = Vec::with_capacity(rows.len() * o);
        for &r in &rows {
            sub.extend_from_slice(&data.obs[r * o..(r + 1) * o]);
        }
        let labelled = DistillSet::label(self.offline.as_mut(), head, sub);
        self.expert.insert(TaskStore {
            task,
            head,
            obs: labelled.obs,
            mean: labelled.mean,
            log_std: labelled.log_std,
        })?;
        self.heads_done.push(task);
        Ok(stats)
    }
}

/// Copies `src`'s trunk and head `src_head` into `dst`'s head `dst_head`
/// (and, for state-independent policies, that head's log stds).
pub fn copy_policy(
    src: &dyn GaussianPolicy,
    src_head: usize,
    dst: &mut dyn GaussianPolicy,
    dst_head: usize,
) -> Result<()> {
    if src.obs_dim() != dst.obs_dim() || src.act_dim() != dst.act_dim() || src.squash() != dst.squash() {
        return Err(Error::Config("distill: online and offline actors differ in shape or kind".into()));
    }
    let (snet, dnet) = (src.mlp().clone(), dst.mlp().clone());
    let (sn, dn) = (snet.n_params(), dnet.n_params());
    let sp = src.params().to_vec();
    let dp = dst.params_mut();
    dnet.copy_from(&mut dp[..dn], &snet, &sp[..sn], src_head, dst_head)?;
    let a = src.act_dim();
    if sp.len() > sn {
        // State-independent log stds follow the network parameters.
        dp[dn + dst_head * a..dn + (dst_head + 1) * a].copy_from_slice(&sp[sn + src_head * a..sn + (src_head + 1) * a]);
    }
    Ok(())
}
