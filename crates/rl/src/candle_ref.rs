//! The actor on candle tensors: an independent implementation of the same
//! forward pass (used in tests as an oracle for the fused kernels) and the
//! way to run a trained policy on a GPU (`cuda` feature -> candle's CUDA).

use candle_core::{DType, Device, Tensor, D};

use crate::actor::Actor;
use crate::nn::{Activation, LayerNormMode};
use crate::Result;

/// One hidden layer: weight, bias, optional layer-norm (gain, bias).
type LayerTensors = (Tensor, Tensor, Option<(Tensor, Tensor)>);

/// An [`Actor`]'s weights as candle tensors on a device.
#[derive(Debug)]
pub struct CandleActor {
    layers: Vec<LayerTensors>,
    heads_w: Tensor,
    heads_b: Tensor,
    activation: Activation,
    act_dim: usize,
    log_std_min: f32,
    log_std_max: f32,
}

impl CandleActor {
    /// Copies `actor`'s weights to `device`.
    pub fn from_actor(actor: &Actor, device: &Device) -> Result<Self> {
        let t = |name: &str| -> Result<Tensor> {
            let s = actor
                .net
                .specs()
                .iter()
                .find(|s| s.name == name)
                .ok_or_else(|| crate::RlError::MissingTensor { name: name.to_string() })?;
            Ok(Tensor::from_slice(&actor.params[s.offset..s.offset + s.len()], s.shape.as_slice(), device)?)
        };
        let cfg = actor.net.config();
        let mut layers = Vec::new();
        for i in 0..cfg.hidden.len() {
            let has_ln = match cfg.layer_norm {
                LayerNormMode::None => false,
                LayerNormMode::First => i == 0,
                LayerNormMode::All => true,
            };
            let ln = if has_ln { Some((t(&format!("l{i}.ln_g"))?, t(&format!("l{i}.ln_b"))?)) } else { None };
            layers.push((t(&format!("l{i}.w"))?, t(&format!("l{i}.b"))?, ln));
        }
        Ok(Self {
            layers,
            heads_w: t("head.w")?,
            heads_b: t("head.b")?,
            activation: cfg.activation,
            act_dim: actor.spec.act_dim,
            log_std_min: actor.spec.log_std_min,
            log_std_max: actor.spec.log_std_max,
        })
    }

    /// (mean, clipped log_std) for `obs` `[batch, obs_dim]` on head `head`.
    pub fn forward(&self, obs: &Tensor, head: usize) -> Result<(Tensor, Tensor)> {
        let mut x = obs.to_dtype(DType::F32)?;
        for (w, b, ln) in &self.layers {
            let mut u = x.matmul(w)?.broadcast_add(b)?;
            if let Some((g, bb)) = ln {
                let mean = u.mean_keepdim(D::Minus1)?;
                let c = u.broadcast_sub(&mean)?;
                let var = c.sqr()?.mean_keepdim(D::Minus1)?;
                u = c.broadcast_div(&(var + 1e-5)?.sqrt()?)?.broadcast_mul(g)?.broadcast_add(bb)?;
            }
            x = match self.activation {
                Activation::Relu => u.relu()?,
                Activation::Tanh => u.tanh()?,
                Activation::LeakyRelu => u.maximum(&(&u * 0.01)?)?,
                Activation::CRelu => Tensor::cat(&[u.relu()?, u.neg()?.relu()?], 1)?,
            };
        }
        let out = x.matmul(&self.heads_w.get(head)?)?.broadcast_add(&self.heads_b.get(head)?)?;
        let mean = out.narrow(1, 0, self.act_dim)?;
        let log_std = out.narrow(1, self.act_dim, self.act_dim)?.clamp(self.log_std_min, self.log_std_max)?;
        Ok((mean, log_std))
    }
}
