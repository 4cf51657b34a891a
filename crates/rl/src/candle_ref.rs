//! The networks on candle tensors: an independent implementation of the same
//! forward pass (used in tests as an oracle for the fused kernels), the way to
//! run a trained policy on a GPU, and the parameters SAC's candle update
//! ([`crate::candle_sac`]) trains (`cuda` feature -> candle's CUDA kernels).

use candle_core::{backprop::GradStore, DType, Device, Tensor, Var, D};

use crate::actor::Actor;
use crate::nn::{Activation, LayerNormMode, Mlp};
use crate::optim::{corrections, Adam, AdamConfig, Group, Heads};
use crate::Result;

/// Indices into [`CandleMlp::vars`] of one hidden layer: weight, bias and the
/// layer norm's (gain, bias) when it has one.
type LayerIdx = (usize, usize, Option<(usize, usize)>);

/// An [`Mlp`]'s parameters as candle variables on one device, one per tensor
/// of `net.specs()` and in that order (so the flat vector is their
/// concatenation).
#[derive(Debug)]
pub struct CandleMlp {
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
        Ok(Self { vars, layers, head, activation: cfg.activation })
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

    /// All parameters as one flat tensor, in the layout of the host's vector.
    pub fn flat(&self) -> Result<Tensor> {
        flat(&self.vars)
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

/// The variables' values concatenated into one flat tensor (one transfer off
/// the device): the layout of the host's flat parameter vectors.
pub(crate) fn flat(vars: &[Var]) -> Result<Tensor> {
    let parts = vars.iter().map(|v| v.as_tensor().flatten_all()).collect::<std::result::Result<Vec<_>, _>>()?;
    Ok(Tensor::cat(&parts, 0)?)
}

/// Copies consecutive pieces of `src` into each of `dst` (the inverse of one
/// [`flat`] per destination); returns what is left.
pub(crate) fn split_into<'a>(mut src: &'a [f32], dst: &mut [&mut [f32]]) -> &'a [f32] {
    for d in dst.iter_mut() {
        let (h, t) = src.split_at(d.len());
        d.copy_from_slice(h);
        src = t;
    }
    src
}

/// Each variable's gradient in `grads`, zeros where it has none.
pub(crate) fn grads_of(vars: &[Var], grads: &GradStore) -> Result<Vec<Tensor>> {
    vars.iter()
        .map(|v| match grads.get(v.as_tensor()) {
            Some(g) => Ok(g.clone()),
            None => Ok(v.as_tensor().zeros_like()?),
        })
        .collect()
}

/// Adam on candle variables whose concatenation is one host parameter vector:
/// PyTorch's bias-corrected update, written as [`Adam::step`] (same
/// operation order), moments on the device, and the host's groups (a
/// multi-head network's heads keep their own step counts and are skipped
/// when a loss does not reach them: [`Adam::step_heads`]).
#[derive(Debug)]
pub(crate) struct CandleAdam {
    cfg: AdamConfig,
    /// Steps taken by the shared group.
    pub(crate) t: u64,
    /// Steps taken by each head's group.
    pub(crate) head_t: Vec<u64>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    /// Per variable: its groups as ranges of its flattened elements.
    segments: Vec<Vec<(std::ops::Range<usize>, Group)>>,
}

impl CandleAdam {
    /// The host optimiser's state laid out as `vars`.
    pub(crate) fn from_host(opt: &Adam, vars: &[Var]) -> Result<Self> {
        let n: usize = vars.iter().map(|v| v.elem_count()).sum();
        if n != opt.m.len() {
            return Err(crate::RlError::Config(format!("candle: Adam state of {} for {n} parameters", opt.m.len())));
        }
        let split = |flat: &[f32]| -> Result<Vec<Tensor>> {
            let mut off = 0;
            vars.iter()
                .map(|v| {
                    let k = v.elem_count();
                    off += k;
                    Ok(Tensor::from_slice(&flat[off - k..off], v.shape(), v.device())?)
                })
                .collect()
        };
        let mut segments = Vec::with_capacity(vars.len());
        let mut off = 0;
        for var in vars {
            let r = off..off + var.elem_count();
            off = r.end;
            let local = opt
                .segments()
                .iter()
                .filter(|(s, _)| s.start < r.end && s.end > r.start)
                .map(|(s, g)| (s.start.max(r.start) - r.start..s.end.min(r.end) - r.start, *g))
                .collect();
            segments.push(local);
        }
        Ok(Self { cfg: opt.cfg, t: opt.t, head_t: opt.head_t.clone(), m: split(&opt.m)?, v: split(&opt.v)?, segments })
    }

    /// One update of every group of `vars` with `grads` (one per variable).
    pub(crate) fn step(&mut self, vars: &[Var], grads: &[Tensor]) -> Result<()> {
        let all = Heads::all(self.head_t.len());
        self.step_heads(vars, grads, &all)
    }

    /// One update of the shared group and of the heads in `heads`.
    pub(crate) fn step_heads(&mut self, vars: &[Var], grads: &[Tensor], heads: &Heads) -> Result<()> {
        self.t += 1;
        for (k, t) in self.head_t.iter_mut().enumerate() {
            if heads.contains(k) {
                *t += 1;
            }
        }
        let steps = |g: Group| -> Option<u64> {
            match g {
                Group::Shared => Some(self.t),
                Group::Head(k) if heads.contains(k) => Some(self.head_t[k]),
                Group::Head(_) => None,
            }
        };
        let cfg = self.cfg;
        for ((((var, g), m), v), segs) in
            vars.iter().zip(grads).zip(self.m.iter_mut()).zip(self.v.iter_mut()).zip(&self.segments)
        {
            if let [(_, group)] = segs.as_slice() {
                // One group: the whole variable, as PyTorch's per-tensor update.
                if let Some(t) = steps(*group) {
                    let (p, nm, nv) = adam_update(cfg, t, var.as_tensor(), g, m, v)?;
                    (*m, *v) = (nm, nv);
                    var.set(&p)?;
                }
                continue;
            }
            // Several groups in one variable (the heads of a stacked head
            // tensor): each reached range updated at its own step, the rest kept.
            let shape = var.shape().clone();
            let (pf, gf, mf, vf) =
                (var.as_tensor().flatten_all()?, g.flatten_all()?, m.flatten_all()?, v.flatten_all()?);
            let (mut ps, mut ms, mut vs) = (Vec::new(), Vec::new(), Vec::new());
            for (r, group) in segs {
                let cut = |x: &Tensor| x.narrow(0, r.start, r.len());
                let (p, mm, vv) = (cut(&pf)?, cut(&mf)?, cut(&vf)?);
                let (p, mm, vv) = match steps(*group) {
                    Some(t) => adam_update(cfg, t, &p, &cut(&gf)?, &mm, &vv)?,
                    None => (p, mm, vv),
                };
                ps.push(p);
                ms.push(mm);
                vs.push(vv);
            }
            *m = Tensor::cat(&ms, 0)?.reshape(&shape)?;
            *v = Tensor::cat(&vs, 0)?.reshape(&shape)?;
            var.set(&Tensor::cat(&ps, 0)?.reshape(&shape)?)?;
        }
        Ok(())
    }

    /// (first moments, second moments) as flat tensors.
    pub(crate) fn flat(&self) -> Result<(Tensor, Tensor)> {
        let f = |ts: &[Tensor]| -> Result<Tensor> {
            Ok(Tensor::cat(&ts.iter().map(|t| t.flatten_all()).collect::<std::result::Result<Vec<_>, _>>()?, 0)?)
        };
        Ok((f(&self.m)?, f(&self.v)?))
    }

    /// Writes the step counts back to the host optimiser (the moments go with
    /// [`CandleAdam::flat`]).
    pub(crate) fn counts_to_host(&self, opt: &mut Adam) {
        opt.t = self.t;
        opt.head_t.clone_from(&self.head_t);
    }
}

/// PyTorch's Adam update of one tensor at its step `t`: (parameters, first
/// moments, second moments) after the step.
fn adam_update(
    cfg: AdamConfig,
    t: u64,
    p: &Tensor,
    g: &Tensor,
    m: &Tensor,
    v: &Tensor,
) -> Result<(Tensor, Tensor, Tensor)> {
    let AdamConfig { beta1, beta2, eps, .. } = cfg;
    let (step, bc2_sqrt) = corrections(cfg, t);
    let m = ((m * beta1 as f64)? + (g * (1.0 - beta1) as f64)?)?;
    let v = ((v * beta2 as f64)? + (g.sqr()? * (1.0 - beta2) as f64)?)?;
    let denom = ((v.sqrt()? / bc2_sqrt as f64)? + eps as f64)?;
    let p = (p - ((&m * step as f64)? / denom)?)?;
    Ok((p, m, v))
}

/// A learner's candle device and what its updates keep there (networks,
/// optimiser moments): `None` until the next update copies the host's up,
/// which it does first and again after every change on the host (a task
/// switch, a load: [`OnDevice::invalidate`]).
#[derive(Debug)]
pub(crate) struct OnDevice<T> {
    /// The device.
    pub(crate) device: Device,
    state: Option<T>,
}

impl<T> OnDevice<T> {
    pub(crate) fn new(device: Device) -> Self {
        Self { device, state: None }
    }

    /// The host changed: the next update copies it up again.
    pub(crate) fn invalidate(&mut self) {
        self.state = None;
    }

    /// A learner's `set_device`: `supported` is checked before a device is
    /// taken; `None` goes back to the fused kernels.
    pub(crate) fn select(
        slot: &mut Option<Self>,
        device: Option<Device>,
        supported: impl FnOnce() -> Result<()>,
    ) -> Result<()> {
        if device.is_some() {
            supported()?;
        }
        *slot = device.map(Self::new);
        Ok(())
    }

    /// A learner's `invalidate_device`: nothing to do on the fused kernels.
    pub(crate) fn invalidate_slot(slot: &mut Option<Self>) {
        if let Some(c) = slot.as_mut() {
            c.invalidate();
        }
    }

    /// What is on the device, copied up by `build` first if nothing is.
    pub(crate) fn get_or_build(&mut self, build: impl FnOnce(&Device) -> Result<T>) -> Result<&mut T> {
        if self.state.is_none() {
            self.state = Some(build(&self.device)?);
        }
        Ok(self.state.as_mut().expect("built above"))
    }
}

/// The candle device named `name`: `cpu`, or `cuda` / `cuda:N` (needs the
/// `cuda` feature and a GPU).
pub fn device(name: &str) -> Result<Device> {
    match name {
        "cpu" => Ok(Device::Cpu),
        n if n == "cuda" || n.starts_with("cuda:") => {
            let ordinal = match n.strip_prefix("cuda:") {
                Some(o) => {
                    o.parse::<usize>().map_err(|_| crate::RlError::Config(format!("device {n:?}: expected cuda:N")))?
                }
                None => 0,
            };
            if !candle_core::utils::cuda_is_available() {
                return Err(crate::RlError::Config(format!(
                    "device {n:?}: this build has no CUDA (build with --features cuda on a machine with the CUDA toolkit)"
                )));
            }
            Ok(Device::new_cuda(ordinal)?)
        }
        n => Err(crate::RlError::Config(format!("unknown device {n:?}: expected cpu, cuda or cuda:N"))),
    }
}
