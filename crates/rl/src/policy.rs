//! Policies seen as diagonal Gaussians before any squashing, and the hook
//! continual-learning methods use to add a term to an actor's loss.
//!
//! SAC's actor (`Actor`: state-dependent log std, tanh squash) and PPO's
//! policy (`IndepGaussian`: state-independent log std per head, clipped
//! actions) both expose `(mean, log_std)` of the pre-squash Gaussian and the
//! backward pass from gradients on them. KL-based distillation and
//! behavioural cloning (R&D, ClonEx, P&C) and EWC are written once against
//! [`GaussianPolicy`] and plugged into SAC or PPO as a [`PolicyRegularizer`].

use std::collections::BTreeMap;

use rand_chacha::ChaCha8Rng;

use crate::actor::Actor;
use crate::linalg::resize;
use crate::nn::{Mlp, MlpConfig, Tape};
use crate::weights::{self, vector_spec, Group, Loaded};
use crate::{Result, RlError};

/// How a policy turns the Gaussian mean into its deterministic action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Squash {
    /// `tanh(mean)` (SAC).
    Tanh,
    /// `clamp(mean, -1, 1)` (PPO).
    Clip,
}

/// A multi-head diagonal-Gaussian policy with a flat parameter vector.
pub trait GaussianPolicy: std::fmt::Debug + Send {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Number of heads.
    fn n_heads(&self) -> usize;
    /// The mean network (its parameters are the first `n_params()` of `params()`).
    fn mlp(&self) -> &Mlp;
    /// All parameters (the vector gradients refer to).
    fn params(&self) -> &[f32];
    /// Mutable parameters (for an optimiser).
    fn params_mut(&mut self) -> &mut [f32];
    /// `(mean, log_std)` before the squash for `obs[batch × obs_dim]` on `head`,
    /// each `[batch × act_dim]`; kept for [`GaussianPolicy::backward`].
    fn gaussian(&mut self, obs: &[f32], batch: usize, head: usize) -> (&[f32], &[f32]);
    /// Adds d loss / d params into `grads` from gradients on the last
    /// `gaussian` call's mean and log std.
    fn backward(&mut self, d_mean: &[f32], d_log_std: &[f32], grads: &mut [f32]);
    /// How the deterministic action is formed.
    fn squash(&self) -> Squash;
    /// Weights as safetensors bytes (architecture in the metadata).
    fn to_safetensors(&self) -> Result<Vec<u8>>;
    /// Replaces the weights (validated; nothing changes on error).
    fn load_safetensors(&mut self, bytes: &[u8]) -> Result<()>;
    /// Deterministic action for one observation on `head`.
    fn act_deterministic(&mut self, obs: &[f32], head: usize, out: &mut [f32]) {
        let squash = self.squash();
        let (mean, _) = self.gaussian(obs, 1, head);
        for (a, m) in out.iter_mut().zip(mean) {
            *a = match squash {
                Squash::Tanh => crate::math::tanh(*m),
                Squash::Clip => m.clamp(-1.0, 1.0),
            };
        }
    }
    /// An action drawn from the Gaussian for one observation on `head` (the
    /// policy's exploration), squashed as the deterministic action is.
    fn act_sampled(&mut self, obs: &[f32], head: usize, rng: &mut ChaCha8Rng, out: &mut [f32]) {
        use rand::Rng as _;
        let squash = self.squash();
        let (mean, log_std) = self.gaussian(obs, 1, head);
        for ((a, m), l) in out.iter_mut().zip(mean).zip(log_std) {
            let x = m + crate::math::exp(*l) * rng.sample::<f32, _>(crate::math::StandardNormal);
            *a = match squash {
                Squash::Tanh => crate::math::tanh(x),
                Squash::Clip => x.clamp(-1.0, 1.0),
            };
        }
    }
    /// Copies head `from`'s parameters onto head `to`.
    fn copy_head(&mut self, from: usize, to: usize);
    /// The ranges of [`GaussianPolicy::params`] only head `k` uses, per head
    /// (the groups of [`crate::Adam::with_heads`]).
    fn head_ranges(&self) -> Vec<Vec<std::ops::Range<usize>>> {
        self.mlp().head_ranges()
    }
    /// A boxed copy.
    fn clone_box(&self) -> Box<dyn GaussianPolicy>;
}

/// Inputs added to the SAC actor's hidden pre-activations on its loss path
/// only (the actor and temperature steps), with parameters of their own:
/// P&C's lateral adaptors from a frozen knowledge base (the official
/// `_get_policy_output` passes the knowledge base's features only there).
/// Not part of the learner's checkpoint: its owner keeps and restores it.
pub trait ActorLateral: std::fmt::Debug + Send {
    /// The additions for `batch` observations, one entry per hidden layer of
    /// the actor (`[batch × width]`, or `None` for none).
    fn forward(&mut self, obs: &[f32], batch: usize) -> Result<Vec<Option<Vec<f32>>>>;
    /// Takes dL/d(pre-activation) of each hidden layer for the last
    /// [`ActorLateral::forward`] and keeps the parameters' gradient.
    fn backward(&mut self, d_pre: &[Vec<f32>]) -> Result<()>;
    /// One optimiser step on the kept gradient (when the actor steps).
    fn step(&mut self) -> Result<()>;
}

/// A term added to an actor's loss by a continual-learning method (EWC's
/// penalty, a behavioural-cloning KL, ...). Called in every actor update
/// after the algorithm's own gradient is in `grads` and before the step.
pub trait PolicyRegularizer: std::fmt::Debug + Send {
    /// Adds this term's gradient into `grads` and marks in `reached` the
    /// policy heads the term reached (those whose parameters get a gradient
    /// in PyTorch, so Adam steps them: [`crate::Adam::step_heads`]); returns
    /// its loss value.
    fn add_loss_grad(
        &mut self,
        policy: &mut dyn GaussianPolicy,
        grads: &mut [f32],
        reached: &mut crate::Heads,
        rng: &mut ChaCha8Rng,
    ) -> Result<f32>;
}

impl GaussianPolicy for Actor {
    fn obs_dim(&self) -> usize {
        self.spec.obs_dim
    }
    fn act_dim(&self) -> usize {
        self.spec.act_dim
    }
    fn n_heads(&self) -> usize {
        self.spec.n_heads
    }
    fn mlp(&self) -> &Mlp {
        &self.net
    }
    fn params(&self) -> &[f32] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    fn gaussian(&mut self, obs: &[f32], batch: usize, head: usize) -> (&[f32], &[f32]) {
        Actor::gaussian(self, obs, batch, head);
        (&self.mean, &self.log_std)
    }
    fn backward(&mut self, d_mean: &[f32], d_log_std: &[f32], grads: &mut [f32]) {
        self.backward_gaussian(d_mean, d_log_std, None, grads);
    }
    fn squash(&self) -> Squash {
        Squash::Tanh
    }
    fn to_safetensors(&self) -> Result<Vec<u8>> {
        Actor::to_safetensors(self)
    }
    fn load_safetensors(&mut self, bytes: &[u8]) -> Result<()> {
        Actor::load_safetensors(self, bytes)
    }
    fn copy_head(&mut self, from: usize, to: usize) {
        self.net.copy_head(&mut self.params, from, to);
    }
    fn clone_box(&self) -> Box<dyn GaussianPolicy> {
        Box::new(self.clone())
    }
}

/// PPO's policy: an MLP mean per head and a state-independent log std per
/// head, stored after the network's parameters (`[net | n_heads × act_dim]`).
#[derive(Clone, Debug)]
pub struct IndepGaussian {
    /// Mean network.
    pub net: Mlp,
    /// Network parameters followed by the log stds.
    pub params: Vec<f32>,
    act_dim: usize,
    tape: Tape,
    mean: Vec<f32>,
    log_std: Vec<f32>,
    head: usize,
}

impl IndepGaussian {
    /// Builds a policy from bytes written by its `to_safetensors`
    /// (architecture from the metadata; names, shapes and dtypes checked).
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let l = Loaded::parse(bytes)?;
        let cfg: MlpConfig =
            serde_json::from_str(l.meta("mlp_config")?).map_err(|e| RlError::Metadata(format!("mlp_config: {e}")))?;
        let dims: [usize; 3] =
            serde_json::from_str(l.meta("dims")?).map_err(|e| RlError::Metadata(format!("dims: {e}")))?;
        let net = Mlp::new(dims[0], dims[1], dims[2], &cfg)?;
        let groups = match l.meta("log_std_shared") {
            Ok("true") => 1,
            _ => dims[2],
        };
        let n = net.n_params() + groups * dims[1];
        let mut p = Self::new(net, vec![0.0; n])?;
        GaussianPolicy::load_safetensors(&mut p, bytes)?;
        Ok(p)
    }

    /// Wraps a network and its parameter vector: the network's parameters,
    /// then either one log-std vector per head or ONE shared by every head
    /// (the paper's PPO), told apart by the length.
    pub fn new(net: Mlp, params: Vec<f32>) -> Result<Self> {
        let act_dim = net.out_dim();
        let extra = params.len().checked_sub(net.n_params());
        if extra != Some(net.n_heads() * act_dim) && extra != Some(act_dim) {
            return Err(RlError::Config(format!(
                "policy: {} parameters, expected {} (network) + {} (log stds per head) or {} (shared)",
                params.len(),
                net.n_params(),
                net.n_heads() * act_dim,
                act_dim
            )));
        }
        Ok(Self { net, params, act_dim, tape: Tape::default(), mean: Vec::new(), log_std: Vec::new(), head: 0 })
    }

    /// True when every head samples with the same log-std vector.
    pub fn shared_log_std(&self) -> bool {
        self.net.n_heads() > 1 && self.params.len() == self.net.n_params() + self.act_dim
    }

    /// Offset of head `head`'s log std in `params`.
    fn log_std_at(&self, head: usize) -> usize {
        indep_gaussian_log_std_at(&self.net, self.params.len(), head)
    }

    /// A freshly initialised policy (log stds at `init_log_std`).
    pub fn init(
        obs_dim: usize,
        act_dim: usize,
        n_heads: usize,
        cfg: &MlpConfig,
        init_log_std: f32,
        rng: &mut impl rand::Rng,
    ) -> Result<Self> {
        let net = Mlp::new(obs_dim, act_dim, n_heads, cfg)?;
        let mut p = net.init(rng);
        p.extend(std::iter::repeat_n(init_log_std, n_heads * act_dim));
        Self::new(net, p)
    }
}

impl GaussianPolicy for IndepGaussian {
    fn obs_dim(&self) -> usize {
        self.net.in_dim()
    }
    fn act_dim(&self) -> usize {
        self.act_dim
    }
    fn n_heads(&self) -> usize {
        self.net.n_heads()
    }
    fn mlp(&self) -> &Mlp {
        &self.net
    }
    fn params(&self) -> &[f32] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    fn gaussian(&mut self, obs: &[f32], batch: usize, head: usize) -> (&[f32], &[f32]) {
        let nn = self.net.n_params();
        let a = self.act_dim;
        self.net.forward(&self.params[..nn], obs, batch, head, &mut self.tape);
        resize(&mut self.mean, batch * a);
        self.mean.copy_from_slice(&self.tape.out[..batch * a]);
        resize(&mut self.log_std, batch * a);
        let o = self.log_std_at(head);
        let ls = &self.params[o..o + a];
        for r in 0..batch {
            self.log_std[r * a..(r + 1) * a].copy_from_slice(ls);
        }
        self.head = head;
        (&self.mean, &self.log_std)
    }
    fn backward(&mut self, d_mean: &[f32], d_log_std: &[f32], grads: &mut [f32]) {
        let nn = self.net.n_params();
        let a = self.act_dim;
        let o = self.log_std_at(self.head) - nn;
        let (g_net, g_ls) = grads.split_at_mut(nn);
        self.net.backward(&self.params[..nn], &mut self.tape, d_mean, None, Some(g_net), None);
        for (k, d) in d_log_std.iter().enumerate() {
            g_ls[o + k % a] += d;
        }
    }
    fn squash(&self) -> Squash {
        Squash::Clip
    }
    fn to_safetensors(&self) -> Result<Vec<u8>> {
        let nn = self.net.n_params();
        let ls = vector_spec("log_std", self.params.len() - nn);
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), "crl-rl/indep-gaussian/v1".to_string());
        if self.shared_log_std() {
            meta.insert("log_std_shared".to_string(), "true".to_string());
        }
        meta.insert("mlp_config".to_string(), serde_json::to_string(self.net.config())?);
        meta.insert("dims".to_string(), serde_json::to_string(&[self.net.in_dim(), self.act_dim, self.net.n_heads()])?);
        weights::to_bytes(
            &[
                Group { prefix: "policy", specs: self.net.specs(), values: &self.params[..nn] },
                Group { prefix: "policy", specs: &ls, values: &self.params[nn..] },
            ],
            meta,
        )
    }
    fn load_safetensors(&mut self, bytes: &[u8]) -> Result<()> {
        let l = Loaded::parse(bytes)?;
        let nn = self.net.n_params();
        let specs = self.net.specs().to_vec();
        let ls = vector_spec("log_std", self.params.len() - nn);
        let mut p = self.params.clone();
        let (a, b) = p.split_at_mut(nn);
        l.fill(&mut [("policy", &specs, a), ("policy", &ls, b)], true)?;
        self.params = p;
        Ok(())
    }
    fn head_ranges(&self) -> Vec<Vec<std::ops::Range<usize>>> {
        indep_gaussian_head_ranges(&self.net, self.params.len())
    }
    fn copy_head(&mut self, from: usize, to: usize) {
        let nn = self.net.n_params();
        let a = self.act_dim;
        self.net.copy_head(&mut self.params[..nn], from, to);
        let (f, t) = (self.log_std_at(from), self.log_std_at(to));
        self.params.copy_within(f..f + a, t);
    }
    fn clone_box(&self) -> Box<dyn GaussianPolicy> {
        Box::new(self.clone())
    }
}

/// The per-head ranges of an [`IndepGaussian`] layout of `len` parameters
/// (network, then log stds): the network's head ranges, plus each head's own
/// log std when there is one per head (a shared log std is reached by every
/// loss). PPO's policy vector has this layout.
pub fn indep_gaussian_head_ranges(net: &Mlp, len: usize) -> Vec<Vec<std::ops::Range<usize>>> {
    let a = net.out_dim();
    let mut r = net.head_ranges();
    if log_std_per_head(net, len) {
        for (k, h) in r.iter_mut().enumerate() {
            let o = indep_gaussian_log_std_at(net, len, k);
            h.push(o..o + a);
        }
    }
    r
}

/// Whether an [`IndepGaussian`] layout of `len` parameters over `net` has
/// one log-std vector per head (and more than one head); otherwise every head
/// samples with the one after the network's parameters. The one copy of the
/// layout rule: [`IndepGaussian`], its head ranges and PPO's policy vector
/// all read it.
fn log_std_per_head(net: &Mlp, len: usize) -> bool {
    net.n_heads() > 1 && len == net.n_params() + net.n_heads() * net.out_dim()
}

/// Offset of head `head`'s log std in an [`IndepGaussian`] layout of `len`
/// parameters over `net` (see [`log_std_per_head`]).
pub(crate) fn indep_gaussian_log_std_at(net: &Mlp, len: usize, head: usize) -> usize {
    net.n_params() + if log_std_per_head(net, len) { head * net.out_dim() } else { 0 }
}

/// A deployable policy from safetensors bytes of either kind, by the
/// `format` metadata: SAC's [`Actor`] (`crl-rl/actor/v1`) or PPO's
/// [`IndepGaussian`] (`crl-rl/indep-gaussian/v1`).
pub fn policy_from_safetensors(bytes: &[u8]) -> Result<Box<dyn GaussianPolicy>> {
    let l = Loaded::parse(bytes)?;
    match l.meta("format")? {
        "crl-rl/actor/v1" => Ok(Box::new(Actor::from_safetensors(bytes)?)),
        "crl-rl/indep-gaussian/v1" => Ok(Box::new(IndepGaussian::from_safetensors(bytes)?)),
        other => Err(RlError::Metadata(format!("unknown policy format {other:?}"))),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use crate::actor::ActorSpec;
    use rand::SeedableRng;

    #[test]
    fn log_std_layout_is_read_the_same_by_sampling_and_by_the_head_ranges() {
        let net = Mlp::new(4, 3, 2, &MlpConfig::relu(&[6])).unwrap();
        let (nn, a) = (net.n_params(), 3);
        // One log std per head: head k's sits at nn + k*a, and only head k's range holds it.
        let per = nn + 2 * a;
        assert_eq!([0, 1].map(|k| indep_gaussian_log_std_at(&net, per, k)), [nn, nn + a]);
        let r = indep_gaussian_head_ranges(&net, per);
        assert_eq!(r[0].last(), Some(&(nn..nn + a)));
        assert_eq!(r[1].last(), Some(&(nn + a..nn + 2 * a)));
        // One shared by every head (the paper's PPO): every head samples at nn, and no
        // head range holds it (every loss reaches it, so it is in the shared group).
        let shared = nn + a;
        assert_eq!([0, 1].map(|k| indep_gaussian_log_std_at(&net, shared, k)), [nn, nn]);
        assert_eq!(indep_gaussian_head_ranges(&net, shared), net.head_ranges());
        let mut p = IndepGaussian::new(net.clone(), (0..shared).map(|i| i as f32).collect()).unwrap();
        assert!(p.shared_log_std());
        p.copy_head(0, 1);
        assert_eq!(&p.params[nn..], &(nn..shared).map(|i| i as f32).collect::<Vec<_>>()[..]);
    }

    #[test]
    fn either_format_loads_back_with_the_same_actions() {
        let rng = &mut ChaCha8Rng::seed_from_u64(3);
        let spec = ActorSpec {
            obs_dim: 5,
            act_dim: 2,
            n_heads: 2,
            mlp: MlpConfig::relu(&[8]),
            log_std_min: -5.0,
            log_std_max: 2.0,
        };
        let mut sac: Box<dyn GaussianPolicy> = Box::new(Actor::new(spec, rng).unwrap());
        let mut ppo: Box<dyn GaussianPolicy> =
            Box::new(IndepGaussian::init(5, 2, 2, &MlpConfig::relu(&[8]), -0.3, rng).unwrap());
        let obs = [0.3, -0.2, 0.9, 0.0, 0.5];
        for p in [&mut sac, &mut ppo] {
            let mut back = policy_from_safetensors(&p.to_safetensors().unwrap()).unwrap();
            assert_eq!((back.obs_dim(), back.act_dim(), back.n_heads()), (5, 2, 2));
            assert_eq!(back.squash(), p.squash());
            for head in 0..2 {
                let (mut a, mut b) = ([0.0f32; 2], [0.0f32; 2]);
                p.act_deterministic(&obs, head, &mut a);
                back.act_deterministic(&obs, head, &mut b);
                assert_eq!(a, b);
            }
        }
        // A file of another kind, or a truncated one, is an error, not a policy.
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), "crl-rl/critic/v1".to_string());
        let other = weights::to_bytes(&[], meta).unwrap();
        assert!(policy_from_safetensors(&other).unwrap_err().to_string().contains("critic"));
        let bytes = ppo.to_safetensors().unwrap();
        assert!(policy_from_safetensors(&bytes[..bytes.len() - 4]).is_err());
    }
}
