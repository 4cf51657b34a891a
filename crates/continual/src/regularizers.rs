//! Loss terms continual-learning methods add to the online actor's loss
//! ([`rl::PolicyRegularizer`]): behavioural cloning on stored states
//! (ClonEx, PPO's BC) and EWC's quadratic penalty.

use rand_chacha::ChaCha8Rng;
use rl::GaussianPolicy;

use crate::expert_buffer::{ExpertBuffer, HeadBatch};
use crate::kl::{policy_kl_loss_grad, Direction, KlSpace};

/// Behavioural cloning: `weight * KL(pi_theta(head_k | s) || stored_k(s))`
/// (reverse KL, before the squash) on a minibatch drawn uniformly over the
/// stored tasks.
#[derive(Debug)]
pub struct BcRegularizer {
    /// States and targets of earlier tasks.
    pub buffer: ExpertBuffer,
    /// Minibatch size of the BC term (ClonEx: 64).
    pub batch_size: usize,
    /// Coefficient of the term.
    pub weight: f32,
    /// Which Gaussians the KL compares (paper: the squashed mean).
    pub space: KlSpace,
    groups: Vec<HeadBatch>,
    dm: Vec<f32>,
    dls: Vec<f32>,
}

impl BcRegularizer {
    /// A BC term on `buffer`.
    pub fn new(buffer: ExpertBuffer, batch_size: usize, weight: f32, space: KlSpace) -> Self {
        Self { buffer, batch_size, weight, space, groups: Vec::new(), dm: Vec::new(), dls: Vec::new() }
    }
}

/// Adds `weight * mean reverse-KL` over `groups` (total rows `total`) into
/// `grads`; returns the loss. Shared by the BC regulariser and the distiller.
pub fn bc_step(
    policy: &mut dyn GaussianPolicy,
    groups: &[HeadBatch],
    weight: f32,
    space: KlSpace,
    grads: &mut [f32],
    dm: &mut Vec<f32>,
    dls: &mut Vec<f32>,
) -> f32 {
    let total: usize = groups.iter().map(|g| g.n).sum();
    let mut loss = 0.0f32;
    for g in groups {
        let share = g.n as f32 / total.max(1) as f32;
        let (m, ls) = policy.gaussian(&g.obs, g.n, g.head);
        let (m, ls) = (m.to_vec(), ls.to_vec());
        dm.resize(m.len(), 0.0);
        dls.resize(m.len(), 0.0);
        let squash = policy.squash();
        let l = policy_kl_loss_grad(
            space,
            squash,
            Direction::Reverse,
            &m,
            &ls,
            &g.mean,
            &g.log_std,
            g.n,
            weight * share,
            dm,
            dls,
        );
        policy.backward(dm, dls, grads);
        loss += share * l;
    }
    weight * loss
}

impl rl::PolicyRegularizer for BcRegularizer {
    fn add_loss_grad(
        &mut self,
        policy: &mut dyn GaussianPolicy,
        grads: &mut [f32],
        reached: &mut rl::Heads,
        rng: &mut ChaCha8Rng,
    ) -> rl::Result<f32> {
        if self.buffer.is_empty() || self.weight == 0.0 {
            return Ok(0.0);
        }
        self.buffer.sample(self.batch_size, rng, &mut self.groups);
        bc_reaches(policy.n_heads(), reached);
        Ok(bc_step(policy, &self.groups, self.weight, self.space, grads, &mut self.dm, &mut self.dls))
    }
}

/// The heads a BC minibatch reaches: EVERY head. On Meta-World the official
/// code draws one batch over all stored tasks (`multi_input: False`,
/// `algo_factory.py`; `bc.py` l.47-49, `rnd.py` l.169-172) and picks each
/// row's head with a tensor index over `torch.stack` of every head's output
/// (`gaussian_mlp_module.py` l.193-202), so every head's parameters get a
/// gradient (zero for a head no row picked) and Adam steps them all, the
/// heads of tasks not seen yet included.
pub fn bc_reaches(n_heads: usize, reached: &mut rl::Heads) {
    reached.add_all(n_heads);
}

/// EWC: `coefficient * sum_i F_i (theta_i - theta*_i)^2`, without the usual
/// 1/2 (the paper's ewc.py l.30-31 and pandc.py's online EWC).
#[derive(Clone, Debug, PartialEq)]
pub struct Ewc {
    /// Diagonal Fisher information (averaged over the tasks so far).
    pub fisher: Vec<f32>,
    /// Parameters at the end of the last task.
    pub anchor: Vec<f32>,
    /// Penalty coefficient (paper's code: 1.0).
    pub coefficient: f32,
}

impl Ewc {
    /// The penalty's value at `params`.
    pub fn penalty(&self, params: &[f32]) -> f32 {
        let s: f64 = self
            .fisher
            .iter()
            .zip(params)
            .zip(&self.anchor)
            .map(|((f, p), a)| f64::from(*f) * f64::from(p - a).powi(2))
            .sum();
        self.coefficient * s as f32
    }
}

impl rl::PolicyRegularizer for Ewc {
    fn add_loss_grad(
        &mut self,
        policy: &mut dyn GaussianPolicy,
        grads: &mut [f32],
        reached: &mut rl::Heads,
        _rng: &mut ChaCha8Rng,
    ) -> rl::Result<f32> {
        // The penalty sums over every parameter (ewc.py l.26-31:
        // `named_parameters()`), so every head gets a gradient.
        reached.add_all(policy.n_heads());
        let p = policy.params();
        if p.len() != self.fisher.len() || grads.len() != p.len() {
            return Err(rl::RlError::Config(format!("ewc: {} parameters, Fisher has {}", p.len(), self.fisher.len())));
        }
        for ((g, (f, a)), x) in grads.iter_mut().zip(self.fisher.iter().zip(&self.anchor)).zip(p) {
            *g += 2.0 * self.coefficient * f * (x - a);
        }
        Ok(self.penalty(p))
    }
}

/// Several terms added together.
#[derive(Debug, Default)]
pub struct Sum(pub Vec<Box<dyn rl::PolicyRegularizer>>);

impl rl::PolicyRegularizer for Sum {
    fn add_loss_grad(
        &mut self,
        policy: &mut dyn GaussianPolicy,
        grads: &mut [f32],
        reached: &mut rl::Heads,
        rng: &mut ChaCha8Rng,
    ) -> rl::Result<f32> {
        let mut total = 0.0;
        for r in &mut self.0 {
            total += r.add_loss_grad(policy, grads, reached, rng)?;
        }
        Ok(total)
    }
}

/// Squared-gradient diagonal Fisher of a policy: the mean over `n_batches`
/// of `(d/dtheta [-mean_b log pi(a_b | s_b)])^2`, with `a` drawn from the
/// policy itself (the pre-squash Gaussian) on the given states. Used for PPO
/// (SAC's Fisher uses the actor loss, see `methods`) and P&C's knowledge base.
pub fn loglik_fisher(
    policy: &mut dyn GaussianPolicy,
    states: &[f32],
    head: usize,
    batch: usize,
    rng: &mut impl rand::Rng,
) -> Vec<f32> {
    let o = policy.obs_dim();
    let n = states.len() / o;
    let mut fisher = vec![0.0f32; policy.params().len()];
    let mut g = vec![0.0f32; fisher.len()];
    let mut nb = 0usize;
    for chunk in states.chunks(batch * o) {
        let b = chunk.len() / o;
        if b == 0 {
            continue;
        }
        let (m, ls) = policy.gaussian(chunk, b, head);
        let (m, ls) = (m.to_vec(), ls.to_vec());
        // -log N(a; m, s) = 0.5 z^2 + ls + c, a = m + s eps, so z = eps:
        // d/dm = -z/s, d/dls = 1 - z^2 (for the sampled a held fixed).
        let mut dm = vec![0.0f32; m.len()];
        let mut dls = vec![0.0f32; m.len()];
        for k in 0..m.len() {
            let z: f32 = rng.sample(rl::math::StandardNormal);
            dm[k] = -z * rl::math::exp(-ls[k]) / b as f32;
            dls[k] = (1.0 - z * z) / b as f32;
        }
        g.fill(0.0);
        policy.backward(&dm, &dls, &mut g);
        for (f, x) in fisher.iter_mut().zip(&g) {
            *f += x * x;
        }
        nb += 1;
    }
    let _ = n;
    for f in fisher.iter_mut() {
        *f /= nb.max(1) as f32;
    }
    fisher
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rl::{Actor, ActorSpec, MlpConfig, PolicyRegularizer};

    /// EWC on a toy model: for a Gaussian with mean = theta (no network), the
    /// Fisher of the mean is 1/sigma^2 per dimension; the squared-gradient
    /// estimate with batch 1 converges to it.
    #[test]
    fn ewc_fisher_on_a_toy_model() {
        // Zero hidden layers: mean = x W + b with x = 0, so mean = b (the head bias).
        let spec = ActorSpec {
            obs_dim: 1,
            act_dim: 2,
            n_heads: 1,
            mlp: MlpConfig::relu(&[]),
            log_std_min: -20.0,
            log_std_max: 2.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut actor = Actor::new(spec, &mut rng).unwrap();
        actor.params.fill(0.0);
        // head.b = [mean0, mean1, log_std0, log_std1]; set log_std = ln 0.5 -> sigma^2 = 0.25.
        let nb = actor.params.len();
        actor.params[nb - 2] = rl::math::ln(0.5);
        actor.params[nb - 1] = rl::math::ln(0.5);
        let states = vec![0.0f32; 40_000];
        let f = loglik_fisher(&mut actor, &states, 0, 1, &mut rng);
        // Mean entries: E[(z/s)^2] = 1/s^2 = 4. Log-std entries: E[(1 - z^2)^2] = 2.
        assert!((f[nb - 4] - 4.0).abs() < 0.15, "fisher of mean0 {}", f[nb - 4]);
        assert!((f[nb - 3] - 4.0).abs() < 0.15, "fisher of mean1 {}", f[nb - 3]);
        assert!((f[nb - 2] - 2.0).abs() < 0.15, "fisher of log_std0 {}", f[nb - 2]);
        // The penalty pulls each parameter back toward the anchor, weighted by F.
        let mut ewc = Ewc { fisher: f.clone(), anchor: actor.params.clone(), coefficient: 1.0 };
        actor.params[nb - 4] += 0.1;
        let mut g = vec![0.0f32; nb];
        let loss = ewc.add_loss_grad(&mut actor, &mut g, &mut rl::Heads::none(), &mut rng).unwrap();
        // No 1/2 (the paper's code): loss F d^2, gradient 2 F d.
        assert!((loss - f[nb - 4] * 0.01).abs() < 1e-5);
        assert!((g[nb - 4] - 2.0 * f[nb - 4] * 0.1).abs() < 1e-5);
        assert!(g.iter().enumerate().all(|(i, v)| i == nb - 4 || *v == 0.0));
        let wrong = Ewc { fisher: vec![0.0; 3], anchor: vec![0.0; 3], coefficient: 1.0 };
        assert!(Sum(vec![Box::new(wrong)])
            .add_loss_grad(&mut actor, &mut g, &mut rl::Heads::none(), &mut rng)
            .is_err());
    }

    /// The BC term is a reverse KL: its gradient moves the policy's mean and
    /// log std to the stored targets.
    #[test]
    fn bc_term_pulls_policy_to_targets() {
        let spec = ActorSpec {
            obs_dim: 3,
            act_dim: 2,
            n_heads: 2,
            mlp: MlpConfig::relu(&[16]),
            log_std_min: -20.0,
            log_std_max: 2.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut actor = Actor::new(spec, &mut rng).unwrap();
        let mut buf = ExpertBuffer::new(3, 2, 256);
        let obs: Vec<f32> = (0..256 * 3).map(|i| ((i * 7919) % 100) as f32 / 100.0).collect();
        buf.insert(crate::expert_buffer::TaskStore {
            task: 0,
            head: 1,
            obs: obs.clone(),
            mean: vec![0.5; 512],
            log_std: vec![-1.0; 512],
        })
        .unwrap();
        let mut bc = BcRegularizer::new(buf, 64, 1.0, KlSpace::SquashedMean);
        let mut opt = rl::Adam::new(rl::AdamConfig::with_lr(1e-2), actor.params.len());
        let mut g = vec![0.0f32; actor.params.len()];
        let mut reached = rl::Heads::only(0);
        let first = bc.add_loss_grad(&mut actor, &mut g, &mut reached, &mut rng).unwrap();
        // One batch over the stored tasks reaches EVERY head (the official
        // code picks rows' heads from a stack of all heads), not only head 1.
        assert_eq!(reached, rl::Heads::all(2));
        // EWC's penalty is over every parameter (ewc.py l.26-31): every head too.
        let n = actor.params.len();
        let mut ewc = Ewc { fisher: vec![0.0; n], anchor: actor.params.clone(), coefficient: 1.0 };
        let mut by_ewc = rl::Heads::none();
        ewc.add_loss_grad(&mut actor, &mut vec![0.0; n], &mut by_ewc, &mut rng).unwrap();
        assert_eq!(by_ewc, rl::Heads::all(2));
        for _ in 0..300 {
            g.fill(0.0);
            bc.add_loss_grad(&mut actor, &mut g, &mut rl::Heads::none(), &mut rng).unwrap();
            opt.step(&mut actor.params, &g);
        }
        g.fill(0.0);
        let last = bc.add_loss_grad(&mut actor, &mut g, &mut rl::Heads::none(), &mut rng).unwrap();
        assert!(last < 0.05 * first && last < 0.02, "BC loss {first} -> {last}");
        Actor::gaussian(&mut actor, &obs[..3], 1, 1);
        assert!((actor.mean[0] - 0.5).abs() < 0.1 && (actor.log_std[0] + 1.0).abs() < 0.1);
    }
}
