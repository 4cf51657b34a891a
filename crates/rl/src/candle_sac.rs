//! SAC's gradient update on candle tensors: the same losses as the fused CPU
//! kernels in [`crate::sac`] (critic MSE against the soft target, the
//! reparameterised actor loss, Adam as [`crate::optim`], Polyak targets),
//! written on candle's autograd so it runs on any candle device. With the
//! `cuda` feature that is a GPU; on `Device::Cpu` it is the parity oracle the
//! tests hold the fused kernels to. [`crate::Sac::set_device`] switches a
//! learner's updates here; sampling, the replay buffer, the temperature and
//! every random draw stay on the host, so both paths see the same minibatches
//! and noise.

use candle_core::{backprop::GradStore, Device, Tensor, Var, D};

use crate::actor::Actor;
use crate::buffer::Batch;
use crate::candle_ref::{CandleActor, CandleMlp};
use crate::nn::Mlp;
use crate::optim::{Adam, AdamConfig};
use crate::Result;

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;
const LN_2: f64 = std::f64::consts::LN_2;

/// Adam on candle variables: PyTorch's bias-corrected update, written as
/// [`Adam::step`] (same operation order).
#[derive(Debug)]
struct TensorAdam {
    cfg: AdamConfig,
    t: u64,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl TensorAdam {
    /// Moments laid out as `net`'s variables, from a host optimiser's state.
    fn from_host(opt: &Adam, net: &CandleMlp) -> Result<Self> {
        let dev = net.vars()[0].device().clone();
        let to = |flat: &[f32]| -> Result<Vec<Tensor>> { net.unflatten(&Tensor::from_slice(flat, flat.len(), &dev)?) };
        Ok(Self { cfg: opt.cfg, t: opt.t, m: to(&opt.m)?, v: to(&opt.v)? })
    }

    fn step(&mut self, vars: &[Var], grads: &GradStore) -> Result<()> {
        self.t += 1;
        let AdamConfig { lr, beta1, beta2, eps } = self.cfg;
        let bc1 = 1.0 - beta1.powi(self.t.min(i32::MAX as u64) as i32);
        let bc2 = 1.0 - beta2.powi(self.t.min(i32::MAX as u64) as i32);
        let step = (lr / bc1) as f64;
        let bc2_sqrt = bc2.sqrt() as f64;
        for ((var, m), v) in vars.iter().zip(self.m.iter_mut()).zip(self.v.iter_mut()) {
            let g = match grads.get(var.as_tensor()) {
                Some(g) => g.clone(),
                None => var.as_tensor().zeros_like()?,
            };
            *m = ((&*m * beta1 as f64)? + (&g * (1.0 - beta1) as f64)?)?;
            *v = ((&*v * beta2 as f64)? + (g.sqr()? * (1.0 - beta2) as f64)?)?;
            let denom = ((v.sqrt()? / bc2_sqrt)? + eps as f64)?;
            var.set(&(var.as_tensor() - ((&*m * step)? / denom)?)?)?;
        }
        Ok(())
    }

    /// (first moments, second moments) as flat tensors.
    fn flat(&self) -> Result<(Tensor, Tensor)> {
        let f = |ts: &[Tensor]| -> Result<Tensor> {
            Ok(Tensor::cat(&ts.iter().map(|t| t.flatten_all()).collect::<std::result::Result<Vec<_>, _>>()?, 0)?)
        };
        Ok((f(&self.m)?, f(&self.v)?))
    }
}

/// One critic and its optimiser.
#[derive(Debug)]
struct Critic {
    net: CandleMlp,
    target: CandleMlp,
    opt: TensorAdam,
}

/// What one update computed (the host adds the temperature step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CandleSacStats {
    /// MSE of each critic.
    pub q_loss: [f32; 2],
    /// Mean Q of each critic on the batch.
    pub q_values: [f32; 2],
    /// Actor loss and mean log pi of the fresh actions, when the actor stepped.
    pub actor: Option<(f32, f32)>,
}

/// The SAC networks and optimisers on a candle device.
#[derive(Debug)]
pub struct CandleSac {
    device: Device,
    actor: CandleActor,
    actor_opt: TensorAdam,
    critics: [Critic; 2],
}

/// The host state [`CandleSac`] is built from and written back to.
#[derive(Debug)]
pub struct HostSac<'a> {
    /// The policy.
    pub actor: &'a mut Actor,
    /// Its optimiser.
    pub actor_opt: &'a mut Adam,
    /// The critics' layout.
    pub qnet: &'a Mlp,
    /// (parameters, target parameters, optimiser) of each critic.
    pub critics: [(&'a mut Vec<f32>, &'a mut Vec<f32>, &'a mut Adam); 2],
}

/// Inputs of one update besides the networks.
#[derive(Debug)]
pub struct UpdateInputs<'a> {
    /// The minibatch.
    pub batch: &'a Batch,
    /// Actor head (task).
    pub task: usize,
    /// Temperature.
    pub alpha: f32,
    /// Discount.
    pub gamma: f32,
    /// Noise for the next-state actions of the critic target, `[batch × act_dim]`.
    pub eps_next: &'a [f32],
    /// Noise for the actor step, when the actor steps this update.
    pub eps_actor: Option<&'a [f32]>,
    /// Polyak rate when the targets move this update.
    pub tau: Option<f32>,
}

impl CandleSac {
    /// Copies the host learner's networks and optimiser moments to `device`.
    pub fn from_host(host: &HostSac<'_>, device: &Device) -> Result<Self> {
        let actor = CandleActor::from_actor(host.actor, device)?;
        let actor_opt = TensorAdam::from_host(host.actor_opt, &actor.net)?;
        let critic = |i: usize| -> Result<Critic> {
            let (p, t, o) = &host.critics[i];
            let net = CandleMlp::new(host.qnet, p, device)?;
            let opt = TensorAdam::from_host(o, &net)?;
            Ok(Critic { target: CandleMlp::new(host.qnet, t, device)?, net, opt })
        };
        Ok(Self { device: device.clone(), actor, actor_opt, critics: [critic(0)?, critic(1)?] })
    }

    /// The device the update runs on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Sampled actions and their log-probabilities under head `task` for
    /// `obs` with reparameterisation noise `eps` (as [`Actor::squash`]).
    fn sample(&self, obs: &Tensor, task: usize, eps: &Tensor) -> Result<(Tensor, Tensor)> {
        let (mean, log_std) = self.actor.forward(obs, task)?;
        let u = (mean + (log_std.exp()? * eps)?)?;
        let action = u.tanh()?;
        // log(1 - tanh(u)^2) = 2 (ln 2 - u - softplus(-2u)), softplus in its stable form.
        let z = (&u * -2.0)?;
        let softplus = (z.relu()? + (z.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
        let corr = (((u.neg()? - softplus)? + LN_2)? * 2.0)?;
        let lp = ((((eps.sqr()? * -0.5)? - log_std)? - HALF_LN_2PI)? - corr)?;
        Ok((action, lp.sum(D::Minus1)?))
    }

    /// One SAC update: both critics step on the soft target, then the actor
    /// (when `eps_actor` is given) on the updated critics, then the targets
    /// (when `tau` is given). The order of [`crate::Sac::update`].
    pub fn update(&mut self, inp: &UpdateInputs<'_>) -> Result<CandleSacStats> {
        let bt = inp.batch;
        let b = bt.len;
        let dev = &self.device;
        let od = bt.obs.len() / b.max(1);
        let ad = bt.action.len() / b.max(1);
        let t = |v: &[f32], cols: usize| -> Result<Tensor> { Ok(Tensor::from_slice(v, (b, cols), dev)?) };
        let (obs, action, next_obs) = (t(&bt.obs, od)?, t(&bt.action, ad)?, t(&bt.next_obs, od)?);
        let reward = Tensor::from_slice(&bt.reward, b, dev)?;
        let not_done = (Tensor::from_slice(&bt.terminated, b, dev)?.neg()? + 1.0)?;

        // y = r + gamma (1 - done) (min Q_targ(s', a') - alpha log pi(a'|s')), no gradient.
        let (a_next, lp_next) = self.sample(&next_obs, inp.task, &t(inp.eps_next, ad)?)?;
        let x_next = Tensor::cat(&[&next_obs, &a_next], 1)?;
        let q_next = |c: &Critic| -> Result<Tensor> { Ok(c.target.forward(&x_next, 0)?.squeeze(1)?) };
        let next_v = (q_next(&self.critics[0])?.minimum(&q_next(&self.critics[1])?)? - (lp_next * inp.alpha as f64)?)?;
        let y = (reward + ((not_done * next_v)? * inp.gamma as f64)?)?.detach();

        let mut st = CandleSacStats::default();
        let x = Tensor::cat(&[&obs, &action], 1)?;
        for (i, c) in self.critics.iter_mut().enumerate() {
            let q = c.net.forward(&x, 0)?.squeeze(1)?;
            let loss = (&q - &y)?.sqr()?.mean_all()?;
            let grads = loss.backward()?;
            c.opt.step(c.net.vars(), &grads)?;
            st.q_loss[i] = loss.to_scalar()?;
            st.q_values[i] = q.mean_all()?.to_scalar()?;
        }

        if let Some(eps) = inp.eps_actor {
            // minimise E[alpha log pi(a|s) - min Q(s, a)], a ~ pi(s) reparameterised.
            let (a, lp) = self.sample(&obs, inp.task, &t(eps, ad)?)?;
            let xa = Tensor::cat(&[&obs, &a], 1)?;
            let q1 = self.critics[0].net.forward(&xa, 0)?.squeeze(1)?;
            let q2 = self.critics[1].net.forward(&xa, 0)?.squeeze(1)?;
            let loss = ((&lp * inp.alpha as f64)? - q1.minimum(&q2)?)?.mean_all()?;
            let mut grads = loss.backward()?;
            // Only the actor steps: the critics' gradients of this loss are dropped.
            for c in &self.critics {
                for v in c.net.vars() {
                    grads.remove(v.as_tensor());
                }
            }
            self.actor_opt.step(self.actor.net.vars(), &grads)?;
            st.actor = Some((loss.to_scalar()?, lp.mean_all()?.to_scalar()?));
        }

        if let Some(tau) = inp.tau {
            for c in &self.critics {
                c.target.polyak(&c.net, tau)?;
            }
        }
        Ok(st)
    }

    /// Writes every network and optimiser moment back to the host learner
    /// (one transfer off the device).
    pub fn to_host(&self, host: &mut HostSac<'_>) -> Result<()> {
        let (am, av) = self.actor_opt.flat()?;
        let mut parts = vec![self.actor.net.flat()?, am, av];
        for c in &self.critics {
            let (m, v) = c.opt.flat()?;
            parts.extend([c.net.flat()?, c.target.flat()?, m, v]);
        }
        let all: Vec<f32> = Tensor::cat(&parts, 0)?.to_vec1()?;
        let mut rest = all.as_slice();
        let mut take = |dst: &mut [f32]| {
            let (h, t) = rest.split_at(dst.len());
            dst.copy_from_slice(h);
            rest = t;
        };
        take(&mut host.actor.params);
        take(&mut host.actor_opt.m);
        take(&mut host.actor_opt.v);
        host.actor_opt.t = self.actor_opt.t;
        for (c, (p, t, o)) in self.critics.iter().zip(host.critics.iter_mut()) {
            take(p);
            take(t);
            take(&mut o.m);
            take(&mut o.v);
            o.t = c.opt.t;
        }
        debug_assert!(rest.is_empty());
        Ok(())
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
