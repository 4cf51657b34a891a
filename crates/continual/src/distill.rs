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
use crate::kl::{policy_kl_loss_grad, Direction};
use crate::regularizers::bc_step;

pub use crate::config::{DistillConfig, DistillData};

/// States with the online actor's Gaussian on them. The `u` stored rows
/// stand for `rows` states (row `r` is stored row `r % u`): a repeated
/// deterministic episode is kept once (issue 18).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DistillSet {
    /// `[u × obs_dim]`.
    pub obs: Vec<f32>,
    /// `[u × act_dim]` online means.
    pub mean: Vec<f32>,
    /// `[u × act_dim]` online log stds.
    pub log_std: Vec<f32>,
    /// States the set stands for (`>= u`).
    pub rows: usize,
}

impl DistillSet {
    /// Labels `obs` with `policy`'s Gaussian on `head` (in batches).
    pub fn label(policy: &mut dyn GaussianPolicy, head: usize, obs: Vec<f32>) -> Self {
        let o = policy.obs_dim();
        let rows = obs.len() / o.max(1);
        Self::label_states(policy, head, crate::learner::States { obs, rows })
    }
    /// Labels collected states (a repeated episode is labelled once).
    pub fn label_states(policy: &mut dyn GaussianPolicy, head: usize, states: crate::learner::States) -> Self {
        let o = policy.obs_dim();
        let mut s = Self { obs: states.obs, rows: states.rows, ..Default::default() };
        for chunk in s.obs.chunks(1024 * o) {
            let (m, ls) = policy.gaussian(chunk, chunk.len() / o, head);
            s.mean.extend_from_slice(m);
            s.log_std.extend_from_slice(ls);
        }
        s
    }
    /// Number of states the set stands for.
    pub fn len(&self, _obs_dim: usize) -> usize {
        self.rows
    }
    /// Stored (distinct) rows.
    pub fn stored(&self, obs_dim: usize) -> usize {
        self.obs.len() / obs_dim.max(1)
    }
    /// The set as tensors (`obs`, `mean`, `log_std`, and `rows` in the
    /// metadata): the one wire and file form, for the learner and distiller nodes.
    pub fn to_tensor_file(&self, obs_dim: usize, act_dim: usize) -> crate::store::TensorFile {
        let u = self.stored(obs_dim);
        let mut f = crate::store::TensorFile::default();
        f.add("obs", vec![u, obs_dim], &self.obs);
        f.add("mean", vec![u, act_dim], &self.mean);
        f.add("log_std", vec![u, act_dim], &self.log_std);
        f.meta.insert("rows".into(), self.rows.to_string());
        f
    }
    /// Reads [`DistillSet::to_tensor_file`]'s bytes back; shapes checked.
    pub fn from_bytes(bytes: &[u8], obs_dim: usize, act_dim: usize) -> Result<Self> {
        let l = rl::weights::Loaded::parse(bytes)?;
        let obs = crate::store::vector_2d(&l, "obs", obs_dim)?;
        let u = obs.len() / obs_dim;
        let rows = match l.meta("rows") {
            Ok(r) => r.parse::<usize>().map_err(|_| Error::State(format!("distill data: rows {r:?}")))?,
            Err(_) => u,
        };
        if rows < u || (u == 0 && rows > 0) {
            return Err(Error::State(format!("distill data: {rows} rows from {u} stored")));
        }
        Ok(Self { obs, mean: l.tensor("mean", &[u, act_dim])?, log_std: l.tensor("log_std", &[u, act_dim])?, rows })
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
    /// The offline actor's Adam, kept from task to task (the paper's rnd.py
    /// reuses the policy optimiser; `reset_optimizer_per_task` starts fresh).
    pub opt: Adam,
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
        let opt = Adam::with_heads(AdamConfig::with_lr(cfg.lr), offline.params().len(), &offline.head_ranges());
        Ok(Self {
            batch_size: cfg.batch_size.unwrap_or(default_batch),
            cfg,
            offline,
            expert,
            heads_done: Vec::new(),
            opt,
        })
    }

    /// THE distiller of a sequence config, for the in-process runner and the
    /// distiller node alike (one constructor, so the two cannot drift): the
    /// offline actor has the online actor's architecture with one head per
    /// task; the minibatch defaults to 128 for SAC and 512 for PPO (the
    /// paper's rnd.py).
    pub fn for_sequence(seq: &crate::config::SequenceConfig, obs_dim: usize, act_dim: usize) -> Result<Self> {
        let offline = crate::learner::Learner::build(
            seq,
            obs_dim,
            act_dim,
            seq.n_heads(),
            crate::seeds::stream(seq.seed, crate::seeds::OFFLINE_ACTOR_INIT),
        )?
        .policy_snapshot()?;
        Self::new(seq.distill.clone(), offline, Self::default_batch(seq.algo))
    }

    /// The paper's distillation minibatch for `algo`.
    pub fn default_batch(algo: crate::config::Algo) -> usize {
        match algo {
            crate::config::Algo::Sac => 128,
            crate::config::Algo::Ppo => 512,
        }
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
        let u = data.stored(o);
        if n == 0 || u == 0 || n < u || data.mean.len() != u * a || data.log_std.len() != u * a {
            return Err(Error::State(format!(
                "distill: {n} states ({u} stored) with {} targets",
                data.mean.len() / a.max(1)
            )));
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
            if self.cfg.reset_optimizer_per_task {
                self.opt.reset();
            }
            let mut grads = vec![0.0f32; self.offline.params().len()];
            let mut idx: Vec<usize> = (0..n).collect();
            let (mut obs, mut tm, mut tls) = (Vec::new(), Vec::new(), Vec::new());
            let (mut dm, mut dls) = (Vec::new(), Vec::new());
            let mut groups: Vec<HeadBatch> = Vec::new();
            let mut reached = rl::Heads::none();
            let started = std::time::Instant::now();
            for epoch in 0..self.cfg.epochs {
                if epoch > 0 {
                    let secs = started.elapsed().as_secs_f64();
                    tracing::info!(
                        task,
                        epoch,
                        of = self.cfg.epochs,
                        kl = stats.kl_last_epoch,
                        eta_secs = (secs / epoch as f64 * (self.cfg.epochs - epoch) as f64).round(),
                        "distilling"
                    );
                }
                idx.shuffle(rng);
                let (mut kl_sum, mut bc_sum, mut count) = (0.0f64, 0.0f64, 0usize);
                for chunk in idx.chunks(b) {
                    let nb = chunk.len();
                    obs.clear();
                    tm.clear();
                    tls.clear();
                    for &v in chunk {
                        let i = v % u;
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
                    let squash = self.offline.squash();
                    let space = self.cfg.kl_space;
                    let kl = policy_kl_loss_grad(
                        space,
                        squash,
                        Direction::Forward,
                        &m,
                        &ls,
                        &tm,
                        &tls,
                        nb,
                        1.0,
                        &mut dm,
                        &mut dls,
                    );
                    self.offline.backward(&dm, &dls, &mut grads);
                    let mut bc = 0.0;
                    reached.clear();
                    reached.add(head);
                    if self.cfg.bc_weight > 0.0 && !self.expert.is_empty() {
                        crate::regularizers::bc_reaches(self.offline.n_heads(), &mut reached);
                        self.expert.sample(b, rng, &mut groups);
                        bc = bc_step(
                            self.offline.as_mut(),
                            &groups,
                            self.cfg.bc_weight,
                            space,
                            &mut grads,
                            &mut dm,
                            &mut dls,
                        );
                    }
                    if !kl.is_finite() || !bc.is_finite() {
                        return Err(Error::State(format!(
                            "distill: non-finite loss (kl {kl}, bc {bc}) in epoch {epoch}"
                        )));
                    }
                    self.opt.step_heads(self.offline.params_mut(), &grads, &reached);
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
            let r = r % u;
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
        // State-independent log stds follow the network parameters: one
        // vector per head, or one shared by all heads (the paper's PPO).
        let s0 = if sp.len() == sn + a { sn } else { sn + src_head * a };
        let d0 = if dp.len() == dn + a { dn } else { dn + dst_head * a };
        dp[d0..d0 + a].copy_from_slice(&sp[s0..s0 + a]);
    }
    Ok(())
}
