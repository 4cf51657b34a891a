//! PPO's iteration on candle tensors: the same clipped surrogate, entropy
//! bonus, value loss (Gaussian NLL or MSE), gradient-norm clip and Adam as
//! the fused CPU kernels in [`crate::ppo`], on candle's autograd, so it runs on
//! any candle device (a GPU with the `cuda` feature). [`crate::Ppo::set_device`]
//! switches a learner's updates here. The host computes the advantages and
//! value targets and draws every minibatch permutation from its RNG in the
//! same order as the fused path; the rollout goes to the device once per
//! iteration, the networks and Adam moments come back once.

use candle_core::{DType, Device, Tensor, Var, D};

use crate::candle_ref::{flat, grads_of, split_into, CandleAdam, CandleMlp};
use crate::optim::{Adam, Heads};
use crate::ppo::{AdvNorm, PpoConfig, ValueLoss};
use crate::Result;

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// The host state [`CandlePpo`] is built from and written back to.
#[derive(Debug)]
pub struct HostPpo<'a> {
    /// Policy mean network.
    pub pi_net: &'a crate::Mlp,
    /// Policy parameters, then the log stds.
    pub pi: &'a mut Vec<f32>,
    /// Policy optimiser.
    pub pi_opt: &'a mut Adam,
    /// Value network.
    pub v_net: &'a crate::Mlp,
    /// Value parameters, then (Gaussian NLL) the value function's log std.
    pub v: &'a mut Vec<f32>,
    /// Value optimiser.
    pub v_opt: &'a mut Adam,
}

/// One iteration's data, on the host.
#[derive(Debug)]
pub struct Iteration<'a> {
    /// Observations, `[n × obs_dim]`.
    pub obs: &'a [f32],
    /// Actions as stored in the rollout, `[n × act_dim]`.
    pub actions: &'a [f32],
    /// Their log-probabilities under the policy that collected them.
    pub logp_old: &'a [f32],
    /// Advantages (already normalised per iteration when the config says so).
    pub adv: &'a [f32],
    /// Value targets.
    pub ret: &'a [f32],
    /// Policy head.
    pub head: usize,
    /// Offset of the head's log std in the log-std vector.
    pub log_std_at: usize,
    /// The minibatch order of every policy epoch, then every value epoch.
    pub orders: &'a [Vec<u32>],
}

/// Sums over one iteration's minibatches (the host turns them into metrics).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IterationSums {
    /// Surrogate losses, summed over the policy minibatches.
    pub policy_loss: f64,
    /// Value losses (as logged), summed over the value minibatches.
    pub value_loss: f64,
    /// `(r - 1) - log r` over every policy row.
    pub approx_kl: f64,
    /// Policy rows whose ratio left the clip range.
    pub clipped: f64,
    /// Policy and value minibatches.
    pub minibatches: (usize, usize),
    /// Policy rows.
    pub samples: usize,
}

/// The PPO networks and optimisers on a candle device.
#[derive(Debug)]
pub struct CandlePpo {
    device: Device,
    pi_net: CandleMlp,
    /// `pi_net`'s variables, then the log stds.
    pi_vars: Vec<Var>,
    v_net: CandleMlp,
    /// `v_net`'s variables, then the value log std when there is one.
    v_vars: Vec<Var>,
    pi_opt: CandleAdam,
    v_opt: CandleAdam,
    act_dim: usize,
}

impl CandlePpo {
    /// Copies the host learner's networks and optimiser moments to `device`.
    pub fn from_host(host: &HostPpo<'_>, act_dim: usize, device: &Device) -> Result<Self> {
        let (nn, nv) = (host.pi_net.n_params(), host.v_net.n_params());
        let pi_net = CandleMlp::new(host.pi_net, &host.pi[..nn], device)?;
        let mut pi_vars = pi_net.vars().to_vec();
        pi_vars.push(Var::from_slice(&host.pi[nn..], host.pi.len() - nn, device)?);
        let v_net = CandleMlp::new(host.v_net, &host.v[..nv], device)?;
        let mut v_vars = v_net.vars().to_vec();
        if host.v.len() > nv {
            v_vars.push(Var::from_slice(&host.v[nv..], host.v.len() - nv, device)?);
        }
        Ok(Self {
            device: device.clone(),
            pi_opt: CandleAdam::from_host(host.pi_opt, &pi_vars)?,
            v_opt: CandleAdam::from_host(host.v_opt, &v_vars)?,
            pi_net,
            pi_vars,
            v_net,
            v_vars,
            act_dim,
        })
    }

    /// One PPO iteration ([`crate::Ppo::update`]'s order): every policy epoch's
    /// minibatches, then every value epoch's.
    pub fn iterate(&mut self, cfg: &PpoConfig, it: &Iteration<'_>) -> Result<IterationSums> {
        let dev = &self.device;
        let n = it.logp_old.len();
        let a = self.act_dim;
        let o = it.obs.len() / n.max(1);
        let obs = Tensor::from_slice(it.obs, (n, o), dev)?;
        let act = Tensor::from_slice(it.actions, (n, a), dev)?;
        let lp_old = Tensor::from_slice(it.logp_old, n, dev)?;
        let adv_all = Tensor::from_slice(it.adv, n, dev)?;
        let ret_all = Tensor::from_slice(it.ret, n, dev)?;
        let zero = || Tensor::zeros((), DType::F32, dev);
        let (mut pg_sum, mut v_sum, mut kl_sum, mut clip_sum) = (zero()?, zero()?, zero()?, zero()?);
        let mut sums = IterationSums::default();
        let c = cfg.clip_coef as f64;
        let (policy_orders, value_orders) = it.orders.split_at(cfg.epochs.min(it.orders.len()));
        for order in policy_orders {
            for chunk in order.chunks(cfg.minibatch_size) {
                let b = chunk.len();
                let ids = Tensor::from_slice(chunk, b, dev)?;
                let mut adv = adv_all.index_select(&ids, 0)?;
                if cfg.adv_norm == AdvNorm::MinibatchStd && b > 1 {
                    let m = adv.mean_all()?;
                    let cen = adv.broadcast_sub(&m)?;
                    let sd = (cen.sqr()?.sum_all()? / (b - 1) as f64)?.sqrt()?;
                    adv = cen.broadcast_div(&(sd + 1e-8)?)?;
                }
                let mean = self.pi_net.forward(&obs.index_select(&ids, 0)?, it.head)?;
                let ls = self.pi_vars[self.pi_vars.len() - 1].as_tensor().narrow(0, it.log_std_at, a)?;
                let z = act.index_select(&ids, 0)?.sub(&mean)?.broadcast_mul(&ls.neg()?.exp()?)?;
                let lp = ((z.sqr()? * -0.5)?.broadcast_sub(&ls)? - HALF_LN_2PI)?.sum(D::Minus1)?;
                let log_ratio = (lp - lp_old.index_select(&ids, 0)?)?;
                let ratio = log_ratio.exp()?;
                let unclipped = (adv.neg()? * &ratio)?;
                let clipped = (adv.neg()? * ratio.clamp(1.0 - c, 1.0 + c)?)?;
                let pg = unclipped.maximum(&clipped)?.mean_all()?;
                // Entropy bonus: -ent_coef * sum(log_std + const).
                let loss = (&pg - (ls.sum_all()? * cfg.ent_coef as f64)?)?;
                let mut grads = grads_of(&self.pi_vars, &loss.backward()?)?;
                if let Some(mg) = cfg.max_grad_norm {
                    clip_norm(&mut grads, mg)?;
                }
                // The loss reaches the task's head only (PyTorch's Adam skips the others).
                self.pi_opt.step_heads(&self.pi_vars, &grads, &Heads::only(it.head))?;
                let r = ratio.detach();
                kl_sum = (kl_sum + ((&r - 1.0)? - log_ratio.detach())?.sum_all()?)?;
                clip_sum = (clip_sum + (&r - 1.0)?.abs()?.gt(c)?.to_dtype(DType::F32)?.sum_all()?)?;
                pg_sum = (pg_sum + pg.detach())?;
                sums.minibatches.0 += 1;
                sums.samples += b;
            }
        }
        for order in value_orders {
            for chunk in order.chunks(cfg.minibatch_size) {
                let b = chunk.len();
                let ids = Tensor::from_slice(chunk, b, dev)?;
                let v = self.v_net.forward(&obs.index_select(&ids, 0)?, 0)?.squeeze(1)?;
                let ret = ret_all.index_select(&ids, 0)?;
                let (logged, loss) = match cfg.value_loss {
                    ValueLoss::Mse => {
                        let l = ((&v - &ret)?.sqr()?.mean_all()? * 0.5)?;
                        (l.clone(), (l * cfg.vf_coef as f64)?)
                    }
                    ValueLoss::GaussianNll => {
                        let log_sigma = self.v_vars[self.v_vars.len() - 1].as_tensor().reshape(())?;
                        let z = (&ret - &v)?.broadcast_mul(&log_sigma.neg()?.exp()?)?;
                        let l = ((z.sqr()? * 0.5)?.broadcast_add(&log_sigma)? + HALF_LN_2PI)?.mean_all()?;
                        (l.clone(), l)
                    }
                };
                let mut grads = grads_of(&self.v_vars, &loss.backward()?)?;
                if let Some(mg) = cfg.max_grad_norm {
                    clip_norm(&mut grads, mg)?;
                }
                self.v_opt.step(&self.v_vars, &grads)?;
                v_sum = (v_sum + logged.detach())?;
                sums.minibatches.1 += 1;
            }
        }
        let all: Vec<f32> = Tensor::stack(&[pg_sum, v_sum, kl_sum, clip_sum], 0)?.to_vec1()?;
        (sums.policy_loss, sums.value_loss, sums.approx_kl, sums.clipped) =
            (all[0] as f64, all[1] as f64, all[2] as f64, all[3] as f64);
        Ok(sums)
    }

    /// Writes the networks and optimiser moments back to the host learner
    /// (one transfer off the device).
    pub fn to_host(&self, host: &mut HostPpo<'_>) -> Result<()> {
        let (pm, pv) = self.pi_opt.flat()?;
        let (vm, vv) = self.v_opt.flat()?;
        let parts = [flat(&self.pi_vars)?, pm, pv, flat(&self.v_vars)?, vm, vv];
        let all: Vec<f32> = Tensor::cat(&parts, 0)?.to_vec1()?;
        let rest = split_into(
            &all,
            &mut [host.pi, &mut host.pi_opt.m, &mut host.pi_opt.v, host.v, &mut host.v_opt.m, &mut host.v_opt.v],
        );
        debug_assert!(rest.is_empty());
        self.pi_opt.counts_to_host(host.pi_opt);
        self.v_opt.counts_to_host(host.v_opt);
        Ok(())
    }
}

/// [`crate::nn::clip_grad_norm`] on the device: scales the gradients by
/// `max / (norm + 1e-6)` when their global norm exceeds `max` (a factor of
/// at most 1, so no host round trip decides it).
fn clip_norm(grads: &mut [Tensor], max: f32) -> Result<()> {
    let mut sq = Vec::with_capacity(grads.len());
    for g in grads.iter() {
        sq.push(g.sqr()?.sum_all()?);
    }
    let norm = Tensor::stack(&sq, 0)?.sum_all()?.sqrt()?;
    let scale = ((&norm + 1e-6)?.recip()? * max as f64)?.clamp(0.0f32, 1.0f32)?;
    // An infinite norm leaves the gradients as they are on the host (no
    // scaling): here it makes them NaN, so the iteration fails as diverged either way.
    let scale = (scale + (&norm * 0.0)?)?;
    for g in grads.iter_mut() {
        *g = g.broadcast_mul(&scale)?;
    }
    Ok(())
}
