//! Progress & Compress (Schwarz et al. 2018) for SAC, as the paper runs it.
//!
//! - Progress: one active column (a SAC learner, never re-initialised, one
//!   head per task) learns the current task. Its lateral adaptor: the active
//!   column's input is the observation concatenated with the knowledge
//!   base's last hidden features on it (the KB is frozen during progress).
//! - Compress: the knowledge base (a multi-head actor on raw observations)
//!   is trained on the active column's replay states to minimise
//!   `KL(KB_t(s) || active_t(s))` (before the tanh) plus an online-EWC
//!   penalty that protects earlier tasks. Past tasks are evaluated with the KB.
//!
//! Simplification (documented in the README): the lateral connection enters
//! the active column's first layer only (from the KB's last hidden layer),
//! not every layer as in the original progressive-network adaptors.

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use rl::{Actor, Adam, AdamConfig, PolicyRegularizer, Sac};

use crate::config::PandcConfig;
use crate::error::{Error, Result};
use crate::kl::{policy_kl_loss_grad, Direction, KlSpace};
use crate::regularizers::{loglik_fisher, Ewc};

/// The knowledge base and its online-EWC state.
#[derive(Debug, Clone)]
pub struct KnowledgeBase {
    /// Multi-head actor on raw observations.
    pub kb: Actor,
    /// Accumulated Fisher and anchor (after the first compression).
    pub ewc: Option<Ewc>,
}

/// What one compression did.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CompressStats {
    /// Head compressed.
    pub head: usize,
    /// Gradient steps.
    pub steps: usize,
    /// Mean KL over the first 10% of steps.
    pub kl_start: f64,
    /// Mean KL over the last 10% of steps.
    pub kl_end: f64,
    /// EWC penalty at the end.
    pub ewc_end: f64,
}

impl KnowledgeBase {
    /// Width of the features the active column receives.
    pub fn feature_dim(&self) -> usize {
        self.kb.spec.mlp.hidden.last().copied().unwrap_or(self.kb.spec.obs_dim)
    }

    /// The KB's last hidden features for one raw observation.
    pub fn features(&mut self, obs: &[f32], out: &mut Vec<f32>) {
        Actor::gaussian(&mut self.kb, obs, 1, 0);
        out.clear();
        out.extend_from_slice(self.kb.tape.features());
    }

    /// Compresses the active column's head `head` into the KB's head `head`.
    pub fn compress(
        &mut self,
        active: &mut Sac,
        head: usize,
        cfg: &PandcConfig,
        space: KlSpace,
        rng: &mut impl Rng,
    ) -> Result<CompressStats> {
        let o = self.kb.spec.obs_dim;
        let wide = o + self.feature_dim();
        let len = active.buffer.len();
        if len == 0 {
            return Err(Error::State("pandc: the active column's buffer is empty".into()));
        }
        let mut opt = Adam::new(AdamConfig::with_lr(cfg.lr), self.kb.params.len());
        let mut grads = vec![0.0f32; self.kb.params.len()];
        let b = cfg.batch_size;
        let (mut aug, mut raw) = (Vec::with_capacity(b * wide), Vec::with_capacity(b * o));
        let (mut dm, mut dls) = (vec![0.0f32; b * self.kb.spec.act_dim], vec![0.0f32; b * self.kb.spec.act_dim]);
        let mut st = CompressStats { head, steps: cfg.compression_steps, ..Default::default() };
        let window = (cfg.compression_steps / 10).max(1);
        let mut dummy_rng = rand_chacha::ChaCha8Rng::from_rng(&mut *rng);
        for step in 0..cfg.compression_steps {
            aug.clear();
            raw.clear();
            for _ in 0..b {
                let r = rng.random_range(0..len);
                let row = &active.buffer.obs[r * wide..(r + 1) * wide];
                aug.extend_from_slice(row);
                raw.extend_from_slice(&row[..o]);
            }
            Actor::gaussian(&mut active.actor, &aug, b, head);
            let (tm, tls) = (active.actor.mean.clone(), active.actor.log_std.clone());
            Actor::gaussian(&mut self.kb, &raw, b, head);
            let (m, ls) = (self.kb.mean.clone(), self.kb.log_std.clone());
            let kl = policy_kl_loss_grad(
                space,
                rl::Squash::Tanh,
                Direction::Reverse,
                &m,
                &ls,
                &tm,
                &tls,
                b,
                1.0,
                &mut dm,
                &mut dls,
            );
            grads.fill(0.0);
            self.kb.backward_gaussian(&dm, &dls, None, &mut grads);
            let mut pen = 0.0;
            if let Some(ewc) = self.ewc.as_mut() {
                pen = ewc.add_loss_grad(&mut self.kb, &mut grads, &mut dummy_rng)?;
            }
            if !kl.is_finite() || !pen.is_finite() {
                return Err(Error::State(format!("pandc: non-finite compression loss at step {step}")));
            }
            opt.step(&mut self.kb.params, &grads);
            if step < window {
                st.kl_start += f64::from(kl) / window as f64;
            }
            if step >= cfg.compression_steps.saturating_sub(window) {
                st.kl_end += f64::from(kl) / window as f64;
            }
            st.ewc_end = f64::from(pen);
        }
        // Online EWC: accumulate this task's Fisher on the KB and re-anchor.
        let n = cfg.fisher_states.min(len);
        let mut states = Vec::with_capacity(n * o);
        for _ in 0..n {
            let r = rng.random_range(0..len);
            states.extend_from_slice(&active.buffer.obs[r * wide..r * wide + o]);
        }
        let f_new = loglik_fisher(&mut self.kb, &states, head, cfg.fisher_batch, rng);
        let fisher = match self.ewc.take() {
            Some(e) => e.fisher.iter().zip(&f_new).map(|(old, new)| cfg.fisher_decay * old + new).collect(),
            None => f_new,
        };
        self.ewc = Some(Ewc { fisher, anchor: self.kb.params.clone(), coefficient: cfg.ewc_coefficient });
        Ok(st)
    }
}

/// The active column's view of an env: observations widened with the
/// (frozen) knowledge base's features, the lateral adaptor's input.
pub struct LateralEnv<'a> {
    /// The task's env.
    pub inner: &'a mut dyn rl::Env,
    /// The knowledge base.
    pub kb: &'a mut KnowledgeBase,
    feat: Vec<f32>,
}

impl std::fmt::Debug for LateralEnv<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LateralEnv").field("feature_dim", &self.kb.feature_dim()).finish()
    }
}

impl<'a> LateralEnv<'a> {
    /// Wraps `inner`.
    pub fn new(inner: &'a mut dyn rl::Env, kb: &'a mut KnowledgeBase) -> Self {
        Self { inner, kb, feat: Vec::new() }
    }
    fn widen(&mut self, mut obs: Vec<f32>) -> Vec<f32> {
        self.kb.features(&obs, &mut self.feat);
        obs.extend_from_slice(&self.feat);
        obs
    }
}

impl rl::Env for LateralEnv<'_> {
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim() + self.kb.feature_dim()
    }
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }
    fn reset(&mut self, seed: u64) -> std::result::Result<Vec<f32>, rl::EnvError> {
        let o = self.inner.reset(seed)?;
        Ok(self.widen(o))
    }
    fn step(&mut self, action: &[f32]) -> std::result::Result<rl::Step, rl::EnvError> {
        let mut s = self.inner.step(action)?;
        s.obs = self.widen(std::mem::take(&mut s.obs));
        Ok(s)
    }
}
