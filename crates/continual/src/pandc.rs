//! Progress & Compress (Schwarz et al. 2018) for SAC, as the paper's code
//! runs it (pandc.py, multi_headed_mlp_module.py; `PandcLateral::Adaptors`):
//!
//! - Progress: one active column (a SAC learner on raw observations, never
//!   re-initialised, one head per task) learns the current task. From task 1
//!   on, its actor's hidden layer l (l >= 1) receives, on the actor-loss path
//!   only, an adaptor `alpha * U relu(V f + c)` of the frozen knowledge
//!   base's hidden layer l-1 features f (pandc.py l.257-271: rollouts,
//!   critics and the compression target use the plain active actor).
//! - Compress: the knowledge base (a multi-head actor, initially a copy of
//!   the active actor; one Adam kept across tasks) is trained on the active
//!   column's replay states to minimise `KL(KB_t(s) || active_t(s))` plus an
//!   online-EWC penalty; then its Fisher (the SAC actor objective's, as EWC's)
//!   joins the running mean over tasks and the anchor moves to it
//!   (pandc.py l.119-209). Past tasks are evaluated with the KB.
//!
//! `PandcLateral::InputFeatures` keeps this repository's earlier reading: the
//! active column's input is the observation widened with the knowledge base's
//! last hidden features ([`LateralEnv`]), log-likelihood Fisher with decay.

use std::sync::{Arc, Mutex};

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use rl::linalg::{add_bias, add_col_sums, matmul};
use rl::{Actor, Adam, AdamConfig, PolicyRegularizer, Sac};

use crate::config::{PandcConfig, PandcLateral};
use crate::error::{Error, Result};
use crate::kl::{policy_kl_loss_grad, Direction, KlSpace};
use crate::regularizers::{loglik_fisher, Ewc};

/// Named vectors and named counters a checkpoint keeps.
pub type CheckpointState = (Vec<(String, Vec<f32>)>, Vec<(String, u64)>);

/// The knowledge base and its online-EWC state.
#[derive(Debug, Clone)]
pub struct KnowledgeBase {
    /// Multi-head actor on raw observations.
    pub kb: Actor,
    /// Accumulated Fisher and anchor (after the first compression).
    pub ewc: Option<Ewc>,
    /// How the KB feeds the active column.
    pub lateral: PandcLateral,
    /// The KB's Adam, kept across compressions (`Adaptors`; the official
    /// `_policy_kb_optimizer` is created once).
    pub opt: Option<Adam>,
    /// The active actor's adaptors (`Adaptors`), shared with the hook
    /// installed in the active column so checkpoints see the live values.
    pub adaptors: Option<Arc<Mutex<Adaptors>>>,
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
    /// The official knowledge base: a copy of the active column's initial
    /// actor (`deepcopy(self.policy)`, pandc.py l.112-116) with its Adam, and
    /// adaptors for every hidden layer after the first (`seed` draws them;
    /// `actor_lr` is the active actor's learning rate, which trains them).
    pub fn with_adaptors(active_actor: &Actor, cfg: &PandcConfig, actor_lr: f32, seed: u64) -> Result<Self> {
        let widths = &active_actor.spec.mlp.hidden;
        if active_actor.spec.mlp.activation != rl::Activation::Relu {
            return Err(Error::Config("pandc: the adaptors follow the official ReLU trunk".into()));
        }
        let dims: Vec<(usize, usize)> = widths.windows(2).map(|w| (w[0], w[1])).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let adaptors = Adaptors::new(dims, actor_lr, &mut rng);
        Ok(Self {
            kb: active_actor.clone(),
            ewc: None,
            lateral: PandcLateral::Adaptors,
            opt: Some(Adam::with_heads(
                AdamConfig::with_lr(cfg.lr),
                active_actor.params.len(),
                &active_actor.net.head_ranges(),
            )),
            adaptors: Some(Arc::new(Mutex::new(adaptors))),
        })
    }

    /// The earlier variant's knowledge base (`PandcLateral::InputFeatures`).
    pub fn input_features(kb: Actor) -> Self {
        Self { kb, ewc: None, lateral: PandcLateral::InputFeatures, opt: None, adaptors: None }
    }

    /// Width the active column's input grows by (`InputFeatures`: the KB's
    /// last hidden width; `Adaptors`: 0, the active column sees raw observations).
    pub fn feature_dim(&self) -> usize {
        match self.lateral {
            PandcLateral::Adaptors => 0,
            PandcLateral::InputFeatures => self.kb.spec.mlp.hidden.last().copied().unwrap_or(self.kb.spec.obs_dim),
        }
    }

    /// The KB's last hidden features for one raw observation.
    pub fn features(&mut self, obs: &[f32], out: &mut Vec<f32>) {
        Actor::gaussian(&mut self.kb, obs, 1, 0);
        out.clear();
        out.extend_from_slice(self.kb.tape.features());
    }

    /// The hook that feeds the adaptors into the active actor's loss path
    /// (`Adaptors`, tasks after the first), over a frozen copy of the KB.
    pub fn lateral_hook(&self) -> Option<Box<dyn rl::ActorLateral>> {
        let state = self.adaptors.clone()?;
        Some(Box::new(AdaptorHook { kb: self.kb.clone(), state, cache: Vec::new(), grads: Vec::new() }))
    }

    /// What a checkpoint keeps beyond the KB's weights and EWC state: the
    /// KB's Adam and the adaptors with theirs, as named vectors and counters.
    pub fn checkpoint_state(&self) -> Result<CheckpointState> {
        let (mut v, mut c) = (Vec::new(), Vec::new());
        if let Some(o) = &self.opt {
            v.push(("kb_opt.m".to_string(), o.m.clone()));
            v.push(("kb_opt.v".to_string(), o.v.clone()));
            c.push(("kb_opt.t".to_string(), o.t));
            for (k, t) in o.head_t.iter().enumerate() {
                c.push((format!("kb_opt.head_t.{k}"), *t));
            }
        }
        if let Some(a) = &self.adaptors {
            let a = a.lock().map_err(|_| Error::State("pandc: adaptor lock poisoned".into()))?;
            v.push(("adaptors.params".to_string(), a.params.clone()));
            v.push(("adaptors.opt.m".to_string(), a.opt.m.clone()));
            v.push(("adaptors.opt.v".to_string(), a.opt.v.clone()));
            c.push(("adaptors.opt.t".to_string(), a.opt.t));
        }
        Ok((v, c))
    }

    /// Restores [`KnowledgeBase::checkpoint_state`] (`vector` and `counter`
    /// look the names up; a missing one is an error).
    pub fn restore_state(
        &mut self,
        vector: impl Fn(&str) -> Option<Vec<f32>>,
        counter: impl Fn(&str) -> Option<u64>,
    ) -> Result<()> {
        let get = |name: &str, len: usize| -> Result<Vec<f32>> {
            let v = vector(name).ok_or_else(|| Error::State(format!("checkpoint: {name} missing")))?;
            if v.len() != len {
                return Err(Error::State(format!("checkpoint: {name} has {} values, expected {len}", v.len())));
            }
            Ok(v)
        };
        let count = |name: &str| counter(name).ok_or_else(|| Error::State(format!("checkpoint: {name} missing")));
        if let Some(o) = self.opt.as_mut() {
            o.m = get("kb_opt.m", o.m.len())?;
            o.v = get("kb_opt.v", o.v.len())?;
            o.t = count("kb_opt.t")?;
            // Checkpoints from before the per-head step counts: every head took every step.
            let head_t: Option<Vec<u64>> =
                (0..o.head_t.len()).map(|k| counter(&format!("kb_opt.head_t.{k}"))).collect();
            o.set_head_steps_or_shared(head_t)?;
        }
        if let Some(a) = &self.adaptors {
            let mut a = a.lock().map_err(|_| Error::State("pandc: adaptor lock poisoned".into()))?;
            a.params = get("adaptors.params", a.params.len())?;
            a.opt.m = get("adaptors.opt.m", a.opt.m.len())?;
            a.opt.v = get("adaptors.opt.v", a.opt.v.len())?;
            a.opt.t = count("adaptors.opt.t")?;
        }
        Ok(())
    }

    /// Compresses the active column's head `head` (task `task`) into the
    /// KB's head `head`, then updates the online-EWC Fisher and anchor.
    pub fn compress(
        &mut self,
        active: &mut Sac,
        task: usize,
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
        let mut fresh = Adam::with_heads(AdamConfig::with_lr(cfg.lr), self.kb.params.len(), &self.kb.net.head_ranges());
        let opt = match self.opt.as_mut() {
            Some(kept) => kept,
            None => &mut fresh,
        };
        let mut grads = vec![0.0f32; self.kb.params.len()];
        let b = cfg.batch_size;
        let (mut aug, mut raw) = (Vec::with_capacity(b * wide), Vec::with_capacity(b * o));
        let (mut dm, mut dls) = (vec![0.0f32; b * self.kb.spec.act_dim], vec![0.0f32; b * self.kb.spec.act_dim]);
        let mut st = CompressStats { head, steps: cfg.compression_steps, ..Default::default() };
        let window = (cfg.compression_steps / 10).max(1);
        let mut dummy_rng = rand_chacha::ChaCha8Rng::from_rng(&mut *rng);
        let mut reached = rl::Heads::none();
        for step in 0..cfg.compression_steps {
            aug.clear();
            raw.clear();
            for _ in 0..b {
                let r = rng.random_range(0..len);
                let row = &active.buffer.obs[r * wide..(r + 1) * wide];
                aug.extend_from_slice(row);
                raw.extend_from_slice(&row[..o]);
            }
            // The target is the plain active actor (no adaptor input, pandc.py l.76-79).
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
            reached.clear();
            reached.add(head);
            if let Some(ewc) = self.ewc.as_mut() {
                pen = ewc.add_loss_grad(&mut self.kb, &mut grads, &mut reached, &mut dummy_rng)?;
            }
            if !kl.is_finite() || !pen.is_finite() {
                return Err(Error::State(format!("pandc: non-finite compression loss at step {step}")));
            }
            opt.step_heads(&mut self.kb.params, &grads, &reached);
            if step < window {
                st.kl_start += f64::from(kl) / window as f64;
            }
            if step >= cfg.compression_steps.saturating_sub(window) {
                st.kl_end += f64::from(kl) / window as f64;
            }
            st.ewc_end = f64::from(pen);
        }
        // Online EWC: this task's Fisher on the KB, then re-anchor.
        let n = cfg.fisher_states.min(len);
        let mut states = Vec::with_capacity(n * o);
        for _ in 0..n {
            let r = rng.random_range(0..len);
            states.extend_from_slice(&active.buffer.obs[r * wide..r * wide + o]);
        }
        let fisher = match self.lateral {
            PandcLateral::Adaptors => {
                // pandc.py l.119-160: the SAC actor objective of the KB (with the
                // active column's critics and temperature), running mean over tasks.
                std::mem::swap(&mut active.actor, &mut self.kb);
                let hook = active.lateral.take();
                let f_new = crate::learner::sac_actor_fisher(active, &states, cfg.fisher_batch, rng);
                active.lateral = hook;
                std::mem::swap(&mut active.actor, &mut self.kb);
                let f_new = f_new?;
                match self.ewc.take() {
                    Some(e) => e
                        .fisher
                        .iter()
                        .zip(&f_new)
                        .map(|(old, new)| (new + old * task as f32) / (task + 1) as f32)
                        .collect(),
                    None => f_new,
                }
            }
            PandcLateral::InputFeatures => {
                let f_new = loglik_fisher(&mut self.kb, &states, head, cfg.fisher_batch, rng);
                match self.ewc.take() {
                    Some(e) => e.fisher.iter().zip(&f_new).map(|(old, new)| cfg.fisher_decay * old + new).collect(),
                    None => f_new,
                }
            }
        };
        self.ewc = Some(Ewc { fisher, anchor: self.kb.params.clone(), coefficient: cfg.ewc_coefficient });
        Ok(st)
    }
}

/// The active actor's adaptors (multi_headed_mlp_module.py `Adaptor`): for
/// each hidden layer l >= 1, `alpha ⊙ (relu(f V + c) U)` with f the KB's
/// hidden layer l-1 output; V `[in × in]`, c `[in]`, U `[in × out]` (no
/// bias), alpha `[out]`. The official first-layer adaptor is built but never
/// used (`h = 0` for idx 0), so it is left out.
#[derive(Debug, Clone)]
pub struct Adaptors {
    /// (in, out) widths of each adaptor, for hidden layers 1, 2, ...
    pub dims: Vec<(usize, usize)>,
    /// Every adaptor's V, c, U, alpha, in order.
    pub params: Vec<f32>,
    /// Their Adam (the official policy optimiser's state for them starts at
    /// their first gradient: task 1).
    pub opt: Adam,
}

impl Adaptors {
    /// Xavier-uniform V and U, zero c, alpha U(0, 0.1) (`Adaptor.reset_parameter`).
    fn new(dims: Vec<(usize, usize)>, lr: f32, rng: &mut impl Rng) -> Self {
        let mut params = Vec::new();
        let mut xavier = |params: &mut Vec<f32>, fan_in: usize, fan_out: usize, n: usize| {
            let bound = (6.0 / (fan_in + fan_out) as f32).sqrt();
            params.extend((0..n).map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound));
        };
        let mut alphas = Vec::new();
        for &(i, o) in &dims {
            xavier(&mut params, i, i, i * i);
            params.extend(std::iter::repeat_n(0.0, i));
            xavier(&mut params, i, o, i * o);
            alphas.push(params.len());
            params.extend(std::iter::repeat_n(0.0, o));
        }
        for (&at, &(_, o)) in alphas.iter().zip(&dims) {
            for v in &mut params[at..at + o] {
                *v = rng.random::<f32>() * 0.1;
            }
        }
        let opt = Adam::new(AdamConfig::with_lr(lr), params.len());
        Self { dims, params, opt }
    }

    /// Offsets of adaptor k's (V, c, U, alpha).
    fn offsets(&self, k: usize) -> (usize, usize, usize, usize) {
        let mut at = 0;
        for &(i, o) in &self.dims[..k] {
            at += i * i + i + i * o + o;
        }
        let (i, o) = self.dims[k];
        (at, at + i * i, at + i * i + i, at + i * i + i + i * o)
    }
}

/// What one adaptor's forward keeps for its backward.
#[derive(Debug, Default)]
struct AdaptorCache {
    f: Vec<f32>,
    a1: Vec<f32>,
    r: Vec<f32>,
    o: Vec<f32>,
}

/// [`rl::ActorLateral`] over a frozen copy of the KB and the shared adaptors.
#[derive(Debug)]
struct AdaptorHook {
    kb: Actor,
    state: Arc<Mutex<Adaptors>>,
    cache: Vec<AdaptorCache>,
    grads: Vec<f32>,
}

fn poisoned<T>(_: T) -> rl::RlError {
    rl::RlError::Config("pandc: adaptor lock poisoned".into())
}

impl rl::ActorLateral for AdaptorHook {
    fn forward(&mut self, obs: &[f32], b: usize) -> rl::Result<Vec<Option<Vec<f32>>>> {
        // The KB's hidden features, no gradient (pandc.py l.261-263).
        Actor::gaussian(&mut self.kb, obs, b, 0);
        let st = self.state.lock().map_err(poisoned)?;
        let p = &st.params;
        let mut out = vec![None];
        self.cache.resize_with(st.dims.len(), AdaptorCache::default);
        for (k, &(i, o)) in st.dims.iter().enumerate() {
            let (v, c, u, al) = st.offsets(k);
            let cache = &mut self.cache[k];
            cache.f.clear();
            cache.f.extend_from_slice(self.kb.tape.hidden(k));
            cache.a1.resize(b * i, 0.0);
            matmul(b, i, i, &cache.f, false, &p[v..v + i * i], false, &mut cache.a1, false);
            add_bias(&mut cache.a1, b, i, &p[c..c + i]);
            cache.r.clear();
            cache.r.extend(cache.a1.iter().map(|x| x.max(0.0)));
            cache.o.resize(b * o, 0.0);
            matmul(b, i, o, &cache.r, false, &p[u..u + i * o], false, &mut cache.o, false);
            let h = (0..b * o).map(|n| p[al + n % o] * cache.o[n]).collect();
            out.push(Some(h));
        }
        Ok(out)
    }

    fn backward(&mut self, d_pre: &[Vec<f32>]) -> rl::Result<()> {
        let st = self.state.lock().map_err(poisoned)?;
        let p = &st.params;
        self.grads.clear();
        self.grads.resize(p.len(), 0.0);
        for (k, &(i, o)) in st.dims.iter().enumerate() {
            let (v, c, u, al) = st.offsets(k);
            let cache = &self.cache[k];
            let dh = &d_pre[k + 1];
            let b = dh.len() / o;
            let g = &mut self.grads;
            let mut d_o = vec![0.0f32; b * o];
            for n in 0..b * o {
                g[al + n % o] += dh[n] * cache.o[n];
                d_o[n] = dh[n] * p[al + n % o];
            }
            matmul(i, b, o, &cache.r, true, &d_o, false, &mut g[u..u + i * o], true);
            let mut d_a1 = vec![0.0f32; b * i];
            matmul(b, o, i, &d_o, false, &p[u..u + i * o], true, &mut d_a1, false);
            for (d, a) in d_a1.iter_mut().zip(&cache.a1) {
                if *a <= 0.0 {
                    *d = 0.0;
                }
            }
            matmul(i, b, i, &cache.f, true, &d_a1, false, &mut g[v..v + i * i], true);
            add_col_sums(&d_a1, b, i, &mut g[c..c + i]);
        }
        Ok(())
    }

    fn step(&mut self) -> rl::Result<()> {
        let mut st = self.state.lock().map_err(poisoned)?;
        let Adaptors { params, opt, .. } = &mut *st;
        opt.step(params, &self.grads);
        Ok(())
    }
}

/// The active column's view of an env: with `InputFeatures`, observations
/// widened with the (frozen) knowledge base's features; with `Adaptors`, the
/// env as it is.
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
    fn widen(&mut self, obs: Vec<f32>) -> Vec<f32> {
        widen(self.kb, obs, &mut self.feat)
    }
}

/// `obs` as the active column sees it: widened with the knowledge base's
/// features (`InputFeatures`), or as it is (`Adaptors`).
fn widen(kb: &mut KnowledgeBase, mut obs: Vec<f32>, feat: &mut Vec<f32>) -> Vec<f32> {
    if kb.feature_dim() == 0 {
        return obs;
    }
    kb.features(&obs, feat);
    obs.extend_from_slice(feat);
    obs
}

/// [`LateralEnv`] for the several env slots of a training loop.
pub struct LateralVecEnv<'a> {
    /// The task's envs.
    pub inner: &'a mut dyn rl::VecEnv,
    /// The knowledge base.
    pub kb: &'a mut KnowledgeBase,
    feat: Vec<f32>,
}

impl std::fmt::Debug for LateralVecEnv<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LateralVecEnv").field("feature_dim", &self.kb.feature_dim()).finish()
    }
}

impl<'a> LateralVecEnv<'a> {
    /// Wraps `inner`.
    pub fn new(inner: &'a mut dyn rl::VecEnv, kb: &'a mut KnowledgeBase) -> Self {
        Self { inner, kb, feat: Vec::new() }
    }
}

impl rl::VecEnv for LateralVecEnv<'_> {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim() + self.kb.feature_dim()
    }
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }
    fn reset(&mut self, slots: &[usize], seeds: &[u64]) -> std::result::Result<Vec<Vec<f32>>, rl::EnvError> {
        let first = self.inner.reset(slots, seeds)?;
        Ok(first.into_iter().map(|o| widen(self.kb, o, &mut self.feat)).collect())
    }
    fn step(&mut self, slots: &[usize], actions: &[f32]) -> std::result::Result<Vec<rl::Step>, rl::EnvError> {
        let steps = self.inner.step(slots, actions)?;
        Ok(self.widen_steps(steps))
    }
    fn overlaps(&self) -> bool {
        self.inner.overlaps()
    }
    fn send(&mut self, slots: &[usize], actions: &[f32]) -> std::result::Result<(), rl::EnvError> {
        self.inner.send(slots, actions)
    }
    fn receive(&mut self, slots: &[usize]) -> std::result::Result<Vec<rl::Step>, rl::EnvError> {
        let steps = self.inner.receive(slots)?;
        Ok(self.widen_steps(steps))
    }
}

impl LateralVecEnv<'_> {
    fn widen_steps(&mut self, mut steps: Vec<rl::Step>) -> Vec<rl::Step> {
        for s in &mut steps {
            s.obs = widen(self.kb, std::mem::take(&mut s.obs), &mut self.feat);
        }
        steps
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

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use rl::{ActorLateral, ActorSpec, MlpConfig};

    /// The adaptors' gradient (through the active actor's pre-activations,
    /// `Mlp::backward_lateral`, and the adaptor's own backward) matches
    /// central finite differences of a fixed function of the actor's output.
    #[test]
    fn adaptor_gradient_matches_finite_differences() {
        let spec = ActorSpec {
            obs_dim: 3,
            act_dim: 2,
            n_heads: 1,
            mlp: MlpConfig::relu(&[6, 5, 4]),
            log_std_min: -20.0,
            log_std_max: 2.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut actor = Actor::new(spec, &mut rng).unwrap();
        let mut kb = KnowledgeBase::with_adaptors(&actor, &PandcConfig::default(), 3e-4, 7).unwrap();
        // A KB different from the active actor, so the features are its own.
        kb.kb.params.iter_mut().enumerate().for_each(|(i, p)| *p += 0.05 * ((i % 7) as f32 - 3.0));
        let b = 5;
        let obs: Vec<f32> = (0..b * 3).map(|i| ((i * 17) % 11) as f32 * 0.2 - 1.0).collect();
        let w: Vec<f32> = (0..b * 2).map(|i| ((i * 5) % 7) as f32 * 0.3 - 0.9).collect();
        let loss = |actor: &mut Actor, hook: &mut AdaptorHook| -> f32 {
            let add = hook.forward(&obs, b).unwrap();
            actor.gaussian_lateral(&obs, b, 0, &add);
            actor.mean.iter().chain(&actor.log_std).zip(w.iter().chain(&w)).map(|(m, w)| m * w).sum()
        };
        assert!(kb.lateral_hook().is_some());
        let mut hook = AdaptorHook {
            kb: kb.kb.clone(),
            state: kb.adaptors.clone().unwrap(),
            cache: Vec::new(),
            grads: Vec::new(),
        };
        let add = hook.forward(&obs, b).unwrap();
        actor.gaussian_lateral(&obs, b, 0, &add);
        let mut g = vec![0.0f32; actor.params.len()];
        let mut d_pre = Vec::new();
        actor.backward_gaussian_lateral(&w, &w, None, &mut g, Some(&mut d_pre));
        hook.backward(&d_pre).unwrap();
        let analytic = hook.grads.clone();
        let n = analytic.len();
        let mut checked = 0;
        for k in (0..n).step_by(3) {
            let orig = hook.state.lock().unwrap().params[k];
            let h = 1e-2;
            hook.state.lock().unwrap().params[k] = orig + h;
            let up = loss(&mut actor, &mut hook);
            hook.state.lock().unwrap().params[k] = orig - h;
            let down = loss(&mut actor, &mut hook);
            hook.state.lock().unwrap().params[k] = orig;
            let fd = (up - down) / (2.0 * h);
            assert!((fd - analytic[k]).abs() <= 2e-3 + 2e-2 * fd.abs(), "param {k}: fd {fd} vs {}", analytic[k]);
            checked += (fd.abs() > 1e-4) as usize;
        }
        assert!(checked > n / 10, "too few parameters with a gradient ({checked} of {n})");
        // One adaptor per hidden layer after the first, none into layer 0.
        assert_eq!(hook.state.lock().unwrap().dims, vec![(6, 5), (5, 4)]);
        assert!(add[0].is_none() && add[1].is_some() && add[2].is_some());
    }
}
