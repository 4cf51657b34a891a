//! SAC's gradient update on candle tensors: the same losses as the fused CPU
//! kernels in [`crate::sac`] (critic MSE against the soft target, the
//! reparameterised actor loss, Adam as [`crate::optim`], Polyak targets),
//! written on candle's autograd so it runs on any candle device. With the
//! `cuda` feature that is a GPU; on `Device::Cpu` it is the parity oracle the
//! tests hold the fused kernels to. [`crate::Sac::set_device`] switches a
//! learner's updates here; sampling, the replay buffer, the temperature and
//! every random draw stay on the host, so both paths see the same minibatches
//! and noise.

use candle_core::{Device, Tensor, D};

use crate::actor::Actor;
use crate::buffer::Batch;
use crate::candle_ref::{grads_of, split_into, CandleActor, CandleAdam, CandleMlp};
use crate::nn::Mlp;
use crate::optim::{Adam, Heads};
use crate::Result;

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;
const LN_2: f64 = std::f64::consts::LN_2;

/// One critic and its optimiser.
#[derive(Debug)]
struct Critic {
    net: CandleMlp,
    target: CandleMlp,
    opt: CandleAdam,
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
    actor_opt: CandleAdam,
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
        let actor_opt = CandleAdam::from_host(host.actor_opt, actor.net.vars())?;
        let critic = |i: usize| -> Result<Critic> {
            let (p, t, o) = &host.critics[i];
            let net = CandleMlp::new(host.qnet, p, device)?;
            let opt = CandleAdam::from_host(o, net.vars())?;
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
            let grads = grads_of(c.net.vars(), &loss.backward()?)?;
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
            // Only the actor steps: the critics' gradients of this loss are dropped.
            let grads = grads_of(self.actor.net.vars(), &loss.backward()?)?;
            // The loss reaches the task's head only (PyTorch's Adam skips the others).
            self.actor_opt.step_heads(self.actor.net.vars(), &grads, &Heads::only(inp.task))?;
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
        let mut rest = split_into(&all, &mut [&mut host.actor.params, &mut host.actor_opt.m, &mut host.actor_opt.v]);
        self.actor_opt.counts_to_host(host.actor_opt);
        for (c, (p, t, o)) in self.critics.iter().zip(host.critics.iter_mut()) {
            rest = split_into(rest, &mut [p, t, &mut o.m, &mut o.v]);
            c.opt.counts_to_host(o);
        }
        debug_assert!(rest.is_empty());
        Ok(())
    }
}
