//! The networks on candle tensors: an independent implementation of the same
//! forward pass (used in tests as an oracle for the fused kernels), the way to
//! run a trained policy on a GPU, and the parameters SAC's candle update
//! ([`crate::candle_sac`]) trains (`cuda` feature -> candle's CUDA kernels).

use candle_core::{DType, Device, Tensor, Var, D};

use crate::actor::Actor;
use crate::nn::{Activation, LayerNormMode, Mlp, ParamSpec};
use crate::Result;

/// Indices into [`CandleMlp::vars`] of one hidden layer: weight, bias and the
/// layer norm's (gain, bias) when it has one.
type LayerIdx = (usize, usize, Option<(usize, usize)>);

/// An [`Mlp`]'s parameters as candle variables on one device, one per tensor
/// of `net.specs()` and in that order (so the flat vector is their
/// concatenation).
#[derive(Debug)]
pub struct CandleMlp {
    specs: Vec<ParamSpec>,
    vars: Vec<Var>,
    layers: Vec<LayerIdx>,
    head: (usize, usize),
    activation: Activation,
}

impl CandleMlp {
    /// Copies the flat parameters `params` of `net` to `device`.
    pub fn new(net: &Mlp, params: &[f32], device: &Device) -> Result<Self> {
        if params.len() != net.n_params() {
            return Err(crate::RlError::Config(format!(
                "candle: {} parameters for a network of {}",
                params.len(),
                net.n_params()
            )));
        }
        let specs = net.specs().to_vec();
        let vars = specs
            .iter()
            .map(|s| Var::from_slice(&params[s.offset..s.offset + s.len()], s.shape.as_slice(), device))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let idx = |name: &str| -> Result<usize> {
            specs
                .iter()
                .position(|s| s.name == name)
                .ok_or_else(|| crate::RlError::MissingTensor { name: name.to_string() })
        };
        let cfg = net.config();
        let mut layers = Vec::new();
        for i in 0..cfg.hidden.len() {
            let has_ln = match cfg.layer_norm {
                LayerNormMode::None => false,
                LayerNormMode::First => i == 0,
                LayerNormMode::All => true,
            };
            let ln = if has_ln { Some((idx(&format!("l{i}.ln_g"))?, idx(&format!("l{i}.ln_b"))?)) } else { None };
            layers.push((idx(&format!("l{i}.w"))?, idx(&format!("l{i}.b"))?, ln));
        }
        let head = (idx("head.w")?, idx("head.b")?);
        Ok(Self { specs, vars, layers, head, activation: cfg.activation })
    }

    /// The variables, in the order of the network's specs.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// Output of head `head` for `x` `[batch, in_dim]` (InFeR heads are not
    /// computed).
    pub fn forward(&self, x: &Tensor, head: usize) -> Result<Tensor> {
        let v = |i: usize| self.vars[i].as_tensor();
        let mut x = x.to_dtype(DType::F32)?;
        for &(w, b, ln) in &self.layers {
            let mut u = x.matmul(v(w))?.broadcast_add(v(b))?;
            if let Some((g, bb)) = ln {
                let mean = u.mean_keepdim(D::Minus1)?;
                let c = u.broadcast_sub(&mean)?;
                let var = c.sqr()?.mean_keepdim(D::Minus1)?;
                u = c.broadcast_div(&(var + 1e-5)?.sqrt()?)?.broadcast_mul(v(g))?.broadcast_add(v(bb))?;
            }
            x = match self.activation {
                Activation::Relu => u.relu()?,
                Activation::Tanh => u.tanh()?,
                Activation::LeakyRelu => u.maximum(&(&u * 0.01)?)?,
                Activation::CRelu => Tensor::cat(&[u.relu()?, u.neg()?.relu()?], 1)?,
            };
        }
        Ok(x.matmul(&v(self.head.0).get(head)?)?.broadcast_add(&v(self.head.1).get(head)?)?)
    }

    /// All parameters as one flat tensor (one transfer off the device).
    pub fn flat(&self) -> Result<Tensor> {
        let parts =
            self.vars.iter().map(|v| v.as_tensor().flatten_all()).collect::<std::result::Result<Vec<_>, _>>()?;
        Ok(Tensor::cat(&parts, 0)?)
    }

    /// Splits a flat tensor laid out like [`CandleMlp::flat`] into this
    /// network's tensor shapes.
    pub fn unflatten(&self, flat: &Tensor) -> Result<Vec<Tensor>> {
        self.specs.iter().map(|s| Ok(flat.narrow(0, s.offset, s.len())?.reshape(s.shape.as_slice())?)).collect()
    }

    /// Overwrites every parameter with `other`'s (same network).
    pub fn copy_from(&self, other: &CandleMlp) -> Result<()> {
        for (d, s) in self.vars.iter().zip(&other.vars) {
            d.set(&s.as_tensor().copy()?)?;
        }
        Ok(())
    }

    /// Polyak averaging towards `source`: `p += tau (s - p)` (as [`crate::nn::polyak`]).
    pub fn polyak(&self, source: &CandleMlp, tau: f32) -> Result<()> {
        for (d, s) in self.vars.iter().zip(&source.vars) {
            let p = d.as_tensor();
            d.set(&(p + ((s.as_tensor() - p)? * tau as f64)?)?)?;
        }
        Ok(())
    }
}

/// An [`Actor`]'s weights as candle tensors on a device.
#[derive(Debug)]
pub struct CandleActor {
    /// The trunk and heads.
    pub net: CandleMlp,
    act_dim: usize,
    log_std_min: f32,
    log_std_max: f32,
}

impl CandleActor {
    /// Copies `actor`'s weights to `device`.
    pub fn from_actor(actor: &Actor, device: &Device) -> Result<Self> {
        Ok(Self {
            net: CandleMlp::new(&actor.net, &actor.params, device)?,
            act_dim: actor.spec.act_dim,
            log_std_min: actor.spec.log_std_min,
            log_std_max: actor.spec.log_std_max,
        })
    }

    /// (mean, clipped log_std) for `obs` `[batch, obs_dim]` on head `head`.
    pub fn forward(&self, obs: &Tensor, head: usize) -> Result<(Tensor, Tensor)> {
        let out = self.net.forward(obs, head)?;
        let mean = out.narrow(1, 0, self.act_dim)?;
        let log_std = out.narrow(1, self.act_dim, self.act_dim)?.clamp(self.log_std_min, self.log_std_max)?;
        Ok((mean, log_std))
    }
}
