//! The multi-head tanh-Gaussian actor (SAC, R&D's online and offline actors)
//! and the Q network spec.

use std::collections::BTreeMap;

use crate::math::StandardNormal;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::linalg::{resize, softplus};
use crate::nn::{Mlp, MlpConfig, Tape};
use crate::weights::{self, Group, Loaded};
use crate::{Result, RlError};

const HALF_LN_2PI: f32 = 0.918_938_5;
const LN_2: f32 = std::f32::consts::LN_2;

/// Architecture of a tanh-Gaussian actor; travels in the safetensors metadata
/// so a receiver can rebuild the network from the bytes alone.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActorSpec {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Number of task heads; each outputs (mean, log_std).
    pub n_heads: usize,
    /// Trunk.
    pub mlp: MlpConfig,
    /// Lower clip of log_std.
    pub log_std_min: f32,
    /// Upper clip of log_std.
    pub log_std_max: f32,
}

/// Multi-head tanh-Gaussian policy: trunk -> head `task` -> (mean, log_std),
/// log_std clipped, action = tanh(mean + std * eps).
#[derive(Clone, Debug)]
pub struct Actor {
    /// Architecture.
    pub spec: ActorSpec,
    /// Network layout.
    pub net: Mlp,
    /// Flat parameters (see `net.specs()`).
    pub params: Vec<f32>,
    /// Activations of the last forward.
    pub tape: Tape,
    /// Pre-tanh means of the last `gaussian` call, `[batch × act_dim]`.
    pub mean: Vec<f32>,
    /// Clipped log stds of the last `gaussian` call.
    pub log_std: Vec<f32>,
}

/// Result of sampling actions for a batch (kept for the backward pass).
#[derive(Clone, Debug, Default)]
pub struct Sampled {
    /// Standard-normal noise.
    pub eps: Vec<f32>,
    /// tanh-squashed actions.
    pub action: Vec<f32>,
    /// Log-probability of each row (with the tanh correction).
    pub logp: Vec<f32>,
}

impl Actor {
    /// A freshly initialised actor.
    pub fn new(spec: ActorSpec, rng: &mut impl Rng) -> Result<Self> {
        let net = Mlp::new(spec.obs_dim, 2 * spec.act_dim, spec.n_heads, &spec.mlp)?;
        let params = net.init(rng);
        Ok(Self { spec, net, params, tape: Tape::default(), mean: Vec::new(), log_std: Vec::new() })
    }

    /// Gaussian parameters (before the tanh) for `obs[batch × obs_dim]` on head
    /// `head`, into `self.mean` / `self.log_std`.
    pub fn gaussian(&mut self, obs: &[f32], batch: usize, head: usize) {
        self.gaussian_with(None, obs, batch, head);
    }

    /// As [`Actor::gaussian`] but with other parameter values (e.g. a frozen copy).
    pub fn gaussian_with(&mut self, params: Option<&[f32]>, obs: &[f32], batch: usize, head: usize) {
        let p = params.unwrap_or(&self.params);
        self.net.forward(p, obs, batch, head, &mut self.tape);
        self.split_gaussian(batch);
    }

    /// [`Actor::gaussian`] with lateral inputs added to the hidden layers'
    /// pre-activations ([`Mlp::forward_lateral`]; P&C's adaptors).
    pub fn gaussian_lateral(&mut self, obs: &[f32], batch: usize, head: usize, lateral: &[Option<Vec<f32>>]) {
        self.net.forward_lateral(&self.params, obs, batch, head, Some(lateral), &mut self.tape);
        self.split_gaussian(batch);
    }

    /// Mean and clipped log std out of the head output on the tape.
    fn split_gaussian(&mut self, batch: usize) {
        let a = self.spec.act_dim;
        resize(&mut self.mean, batch * a);
        resize(&mut self.log_std, batch * a);
        for r in 0..batch {
            let row = &self.tape.out[r * 2 * a..(r + 1) * 2 * a];
            self.mean[r * a..(r + 1) * a].copy_from_slice(&row[..a]);
            for j in 0..a {
                self.log_std[r * a + j] = row[a + j].clamp(self.spec.log_std_min, self.spec.log_std_max);
            }
        }
    }

    /// Backward from dL/d(mean) and dL/d(log_std) of the last `gaussian` call;
    /// the clip passes no gradient outside its range. `d_infer` is dL/d(InFeR
    /// head outputs). Gradients are added into `grads`.
    pub fn backward_gaussian(&mut self, d_mean: &[f32], d_log_std: &[f32], d_infer: Option<&[f32]>, grads: &mut [f32]) {
        self.backward_gaussian_lateral(d_mean, d_log_std, d_infer, grads, None);
    }

    /// [`Actor::backward_gaussian`] that also writes dL/d(pre-activation) of
    /// each hidden layer (the gradient a lateral input receives) to `d_pre`.
    pub fn backward_gaussian_lateral(
        &mut self,
        d_mean: &[f32],
        d_log_std: &[f32],
        d_infer: Option<&[f32]>,
        grads: &mut [f32],
        d_pre: Option<&mut Vec<Vec<f32>>>,
    ) {
        let a = self.spec.act_dim;
        let batch = self.tape.batch();
        let mut d_out = vec![0.0f32; batch * 2 * a];
        for r in 0..batch {
            for j in 0..a {
                d_out[r * 2 * a + j] = d_mean[r * a + j];
                let raw = self.tape.out[r * 2 * a + a + j];
                if raw >= self.spec.log_std_min && raw <= self.spec.log_std_max {
                    d_out[r * 2 * a + a + j] = d_log_std[r * a + j];
                }
            }
        }
        self.net.backward_lateral(&self.params, &mut self.tape, &d_out, d_infer, Some(grads), None, d_pre);
    }

    /// Reparameterised samples for the last `gaussian` call with noise `eps`.
    pub fn squash(&self, eps: &[f32], out: &mut Sampled) {
        let a = self.spec.act_dim;
        let batch = self.mean.len() / a;
        out.eps.clear();
        out.eps.extend_from_slice(eps);
        resize(&mut out.action, batch * a);
        resize(&mut out.logp, batch);
        for r in 0..batch {
            let mut lp = 0.0f32;
            for j in 0..a {
                let k = r * a + j;
                let ls = self.log_std[k];
                let u = self.mean[k] + crate::math::exp(ls) * eps[k];
                out.action[k] = crate::math::tanh(u);
                // log(1 - tanh(u)^2), stable form.
                let corr = 2.0 * (LN_2 - u - softplus(-2.0 * u));
                lp += -0.5 * eps[k] * eps[k] - ls - HALF_LN_2PI - corr;
            }
            out.logp[r] = lp;
        }
    }

    /// Samples actions for a batch of observations.
    pub fn sample(&mut self, obs: &[f32], batch: usize, head: usize, rng: &mut impl Rng, out: &mut Sampled) {
        self.gaussian(obs, batch, head);
        let eps: Vec<f32> = (0..batch * self.spec.act_dim).map(|_| rng.sample(StandardNormal)).collect();
        self.squash(&eps, out);
    }

    /// Deterministic action tanh(mean) for one observation.
    pub fn act_deterministic(&mut self, obs: &[f32], head: usize, action: &mut [f32]) {
        self.net.forward(&self.params, obs, 1, head, &mut self.tape);
        for (a, m) in action.iter_mut().zip(&self.tape.out[..self.spec.act_dim]) {
            *a = crate::math::tanh(*m);
        }
    }

    /// Weights as safetensors bytes; the metadata carries the architecture.
    pub fn to_safetensors(&self) -> Result<Vec<u8>> {
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), "crl-rl/actor/v1".to_string());
        meta.insert("actor_spec".to_string(), serde_json::to_string(&self.spec)?);
        weights::to_bytes(&[Group { prefix: "actor", specs: self.net.specs(), values: &self.params }], meta)
    }

    /// Replaces the weights from safetensors bytes, rejecting any name, shape
    /// or dtype mismatch (nothing changes on error).
    pub fn load_safetensors(&mut self, bytes: &[u8]) -> Result<()> {
        let l = Loaded::parse(bytes)?;
        let specs = self.net.specs().to_vec();
        l.fill(&mut [("actor", &specs, &mut self.params)], true)
    }

    /// Builds an actor from safetensors bytes written by [`Actor::to_safetensors`].
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let l = Loaded::parse(bytes)?;
        let spec: ActorSpec =
            serde_json::from_str(l.meta("actor_spec")?).map_err(|e| RlError::Metadata(format!("actor_spec: {e}")))?;
        let net = Mlp::new(spec.obs_dim, 2 * spec.act_dim, spec.n_heads, &spec.mlp)?;
        let mut params = vec![0.0; net.n_params()];
        let specs = net.specs().to_vec();
        l.fill(&mut [("actor", &specs, &mut params)], true)?;
        Ok(Self { spec, net, params, tape: Tape::default(), mean: Vec::new(), log_std: Vec::new() })
    }
}
