//! The online learner of a run (SAC or PPO behind one type), built with the
//! run's network options, plus the state-collection helpers methods need
//! (replay states, policy rollouts, EWC's Fisher).

use rand::seq::index::sample;
use rand::seq::SliceRandom;
use rand::Rng;
use rl::math::StandardNormal;

use rl::{Activation, Agent, GaussianPolicy, MlpConfig, NetPart, PolicyRegularizer, Ppo, Sac, Squash};

use crate::config::{Algo, InferOutputs, NetworkOption, SequenceConfig};
use crate::error::{Error, Result};

/// SAC or PPO.
#[derive(Debug)]
pub enum Learner {
    /// Soft Actor-Critic.
    Sac(Box<Sac>),
    /// PPO.
    Ppo(Box<Ppo>),
}

fn apply_network(mlp: &mut MlpConfig, cfg: &SequenceConfig) {
    for n in &cfg.network {
        match n {
            NetworkOption::Crelu => mlp.activation = Activation::CRelu,
            NetworkOption::Infer => {
                mlp.infer_heads = match cfg.infer_outputs {
                    InferOutputs::HiddenWidth => mlp.hidden.last().copied().unwrap_or(1),
                    InferOutputs::Fixed(k) => k,
                }
            }
        }
    }
}

impl Learner {
    /// A fresh learner with `n_heads` actor heads.
    pub fn build(cfg: &SequenceConfig, obs_dim: usize, act_dim: usize, n_heads: usize, seed: u64) -> Result<Self> {
        Ok(match cfg.algo {
            Algo::Sac => {
                let mut c = cfg.sac.clone();
                c.n_heads = n_heads;
                apply_network(&mut c.actor, cfg);
                apply_network(&mut c.critic, cfg);
                Learner::Sac(Box::new(Sac::new(c, obs_dim, act_dim, seed)?))
            }
            Algo::Ppo => {
                let mut c = cfg.ppo.clone();
                c.n_heads = n_heads;
                apply_network(&mut c.policy, cfg);
                apply_network(&mut c.value, cfg);
                Learner::Ppo(Box::new(Ppo::new(c, obs_dim, act_dim, seed)?))
            }
        })
    }

    /// The learner as the trainer drives it.
    pub fn agent(&mut self) -> &mut dyn Agent {
        match self {
            Learner::Sac(s) => s.as_mut(),
            Learner::Ppo(p) => p.as_mut(),
        }
    }

    /// Read-only agent view.
    pub fn agent_ref(&self) -> &dyn Agent {
        match self {
            Learner::Sac(s) => s.as_ref(),
            Learner::Ppo(p) => p.as_ref(),
        }
    }

    /// Switches to head `head` (resets SAC's temperature and clears its buffer).
    pub fn set_task(&mut self, head: usize) -> Result<()> {
        match self {
            Learner::Sac(s) => s.set_task(head)?,
            Learner::Ppo(p) => p.set_task(head)?,
        }
        Ok(())
    }

    /// Loads another run's final networks (weights only: optimisers, SAC's
    /// temperature and buffer, counters and RNG stay fresh), from the
    /// `checkpoint/learner.safetensors` of its results directory.
    /// The parts in `reset` keep this learner's fresh initialisation (a
    /// partial reset; `SequenceConfig::init_reset`). On an error nothing is
    /// changed.
    pub fn load_networks(&mut self, tensors: &[u8], reset: &[NetPart]) -> Result<()> {
        let mut fresh: Vec<Vec<Vec<f32>>> = Vec::with_capacity(reset.len());
        for &part in reset {
            fresh.push(self.part_mut(part)?.iter().map(|s| s.to_vec()).collect());
        }
        match self {
            Learner::Sac(s) => s.load_networks(tensors)?,
            Learner::Ppo(p) => p.load_networks(tensors)?,
        }
        for (&part, values) in reset.iter().zip(fresh) {
            for (dst, src) in self.part_mut(part)?.into_iter().zip(values) {
                dst.copy_from_slice(&src);
            }
        }
        Ok(())
    }

    fn part_mut(&mut self, part: NetPart) -> Result<Vec<&mut [f32]>> {
        Ok(match self {
            Learner::Sac(s) => s.part_mut(part)?,
            Learner::Ppo(p) => p.part_mut(part)?,
        })
    }

    /// Current head.
    pub fn head(&self) -> usize {
        match self {
            Learner::Sac(s) => s.task,
            Learner::Ppo(p) => p.task,
        }
    }

    /// Installs (or removes) the method's loss term.
    pub fn set_regularizer(&mut self, r: Option<Box<dyn PolicyRegularizer>>) {
        match self {
            Learner::Sac(s) => s.regularizer = r,
            Learner::Ppo(p) => p.regularizer = r,
        }
    }

    /// Runs `f` on the learner's policy (SAC's actor in place; PPO's policy
    /// through a copy that is written back).
    pub fn with_policy<R>(&mut self, f: impl FnOnce(&mut dyn GaussianPolicy) -> R) -> Result<R> {
        match self {
            Learner::Sac(s) => Ok(f(&mut s.actor)),
            Learner::Ppo(p) => {
                let mut pol = p.policy()?;
                let r = f(&mut pol);
                p.pi.copy_from_slice(&pol.params);
                Ok(r)
            }
        }
    }

    /// A standalone copy of the policy.
    pub fn policy_snapshot(&self) -> Result<Box<dyn GaussianPolicy>> {
        Ok(match self {
            Learner::Sac(s) => Box::new(s.actor.clone()),
            Learner::Ppo(p) => Box::new(p.policy()?),
        })
    }

    /// Up to `n` distinct replay-buffer states (SAC), uniformly; `None` for PPO.
    pub fn replay_states(&self, n: usize, rng: &mut impl Rng) -> Option<Vec<f32>> {
        let Learner::Sac(s) = self else { return None };
        let len = s.buffer.len();
        let o = self.agent_ref().obs_dim();
        let rows: Vec<usize> = if n >= len { (0..len).collect() } else { sample(rng, len, n).into_vec() };
        let mut out = Vec::with_capacity(rows.len() * o);
        for r in rows {
            out.extend_from_slice(&s.buffer.obs[r * o..(r + 1) * o]);
        }
        Some(out)
    }

    /// EWC's diagonal Fisher from states: SAC as the paper's ewc.py (squared,
    /// batch-size scaled gradients of its actor loss on batches of replay
    /// states, summed and divided by the states); PPO the squared gradients
    /// of the policy's log-likelihood of its own samples
    /// (`PpoFisher::LogLikelihood`; the official PPO Fisher is
    /// [`Learner::ppo_surrogate_fisher`]).
    pub fn fisher(&mut self, states: &[f32], batch: usize, rng: &mut impl Rng) -> Result<Vec<f32>> {
        match self {
            Learner::Sac(s) => sac_actor_fisher(s, states, batch, rng),
            Learner::Ppo(p) => {
                let mut pol = p.policy()?;
                Ok(crate::regularizers::loglik_fisher(&mut pol, states, p.task, batch, rng))
            }
        }
    }
}

/// The squared-gradient Fisher of SAC's actor objective as the paper's
/// ewc.py l.74-89 (and pandc.py l.119-160 on the knowledge base): per batch
/// of `batch` states, `(batch * grad of the mean actor loss)^2`, summed and
/// divided by the number of states; the gradient of `s.actor` against its
/// critics and current temperature.
pub fn sac_actor_fisher(s: &mut Sac, states: &[f32], batch: usize, rng: &mut impl Rng) -> Result<Vec<f32>> {
    let o = s.actor.spec.obs_dim;
    let a = s.actor.spec.act_dim;
    let alpha = s.alpha();
    let mut fisher = vec![0.0f32; s.actor.params.len()];
    let n = states.len() / o;
    for chunk in states.chunks(batch * o) {
        let b = chunk.len() / o;
        let eps: Vec<f32> = (0..b * a).map(|_| rng.sample(StandardNormal)).collect();
        s.actor_loss_grad(chunk, b, &eps, alpha)?;
        let scale = batch as f32;
        for (f, g) in fisher.iter_mut().zip(s.actor_grads()) {
            *f += (scale * g) * (scale * g);
        }
    }
    fisher.iter_mut().for_each(|f| *f /= n.max(1) as f32);
    Ok(fisher)
}

impl Learner {
    /// EWC's PPO Fisher as the official ewc.py l.131-188, on `batches` of
    /// whole episodes of the policy: per batch, the actions are the policy's
    /// means (garage's deterministic rollouts store `agent_info['mean']`,
    /// unclipped), the old policy is the current one (ratio 1, as the
    /// official `_old_policy` is synced before `task_change`), and the
    /// advantages are GAE on the value function with no bootstrap at an
    /// episode's end (garage's `compute_advantages` pads with zeros),
    /// normalised over the batch; then `ppo.epochs` epochs of shuffled
    /// minibatches of `ppo.minibatch_size` add `(minibatch_size * g)^2`, g
    /// the gradient of the clipped surrogate. The sum is divided by
    /// `n_states`. Because the actions are the means, only the log-std
    /// entries come out non-zero, as in the official code.
    pub fn ppo_surrogate_fisher(
        &mut self,
        batches: &[Episodes],
        n_states: usize,
        rng: &mut impl Rng,
    ) -> Result<Vec<f32>> {
        let Learner::Ppo(p) = self else {
            return Err(Error::Config("ewc: the clipped-surrogate Fisher is PPO's".into()));
        };
        let (o, a, head) = (p.obs_dim(), p.act_dim(), p.task);
        let (mb, epochs) = (p.cfg.minibatch_size, p.cfg.epochs);
        let scale = mb as f32;
        let mut policy = p.policy()?;
        let mut fisher = vec![0.0f32; p.pi.len()];
        let (mut obs, mut act, mut lp_old, mut adv) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for ep in batches {
            let n = ep.reward.len();
            let action = policy.gaussian(&ep.obs, n, head).0.to_vec();
            let logp = p.log_probs(&ep.obs, &action, n, head);
            let value = p.values(&ep.obs, n);
            let mut episode_end = vec![0.0f32; n];
            let mut end = 0;
            for len in &ep.lengths {
                end += len;
                episode_end[end - 1] = 1.0;
            }
            let next_value = (0..n).map(|t| if episode_end[t] > 0.0 { 0.0 } else { value[t + 1] }).collect();
            let rollout = rl::Rollout {
                obs: ep.obs.clone(),
                action,
                logp,
                value,
                reward: ep.reward.clone(),
                next_value,
                episode_end,
                ..Default::default()
            };
            let (adv_all, _) = p.advantages(&rollout);
            let mut idx: Vec<usize> = (0..n).collect();
            for _ in 0..epochs {
                idx.shuffle(rng);
                for chunk in idx.chunks(mb) {
                    obs.clear();
                    act.clear();
                    lp_old.clear();
                    adv.clear();
                    for &i in chunk {
                        obs.extend_from_slice(&rollout.obs[i * o..(i + 1) * o]);
                        act.extend_from_slice(&rollout.action[i * a..(i + 1) * a]);
                        lp_old.push(rollout.logp[i]);
                        adv.push(adv_all[i]);
                    }
                    p.surrogate_loss_grad(&obs, &act, &lp_old, &mut adv, head);
                    for (f, g) in fisher.iter_mut().zip(p.policy_grads()) {
                        *f += (scale * g) * (scale * g);
                    }
                }
            }
        }
        fisher.iter_mut().for_each(|f| *f /= n_states.max(1) as f32);
        Ok(fisher)
    }
}

/// Bit-for-bit equality (`==` on floats would equate 0.0 and -0.0).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// States collected from a task, possibly as one repeated episode: row `r`
/// of the `rows` states is row `r % unique` of `obs` (what `rows` copies of
/// the episode laid end to end would give).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct States {
    /// The distinct rows, `[unique × obs_dim]`.
    pub obs: Vec<f32>,
    /// How many states they stand for.
    pub rows: usize,
}

impl States {
    /// Rows stored as they are (no repetition).
    pub fn plain(obs: Vec<f32>, obs_dim: usize) -> Self {
        let rows = obs.len() / obs_dim.max(1);
        Self { obs, rows }
    }
    /// Every row written out (for users that need them one by one).
    pub fn expanded(&self, obs_dim: usize) -> Vec<f32> {
        let unique = self.obs.len() / obs_dim.max(1);
        if unique == self.rows {
            return self.obs.clone();
        }
        (0..self.rows)
            .flat_map(|r| self.obs[(r % unique) * obs_dim..(r % unique + 1) * obs_dim].iter().copied())
            .collect()
    }
}

/// Plays one episode of `policy` (head `head`) from `env.reset(rng)`, for at
/// most `max_steps` steps and at most `limit`; deterministic actions or
/// samples from the Gaussian. `visit(obs, reward)` sees each step's
/// observation (the one the action was taken on) and reward. Returns whether
/// the episode ended (terminated or truncated).
#[allow(clippy::too_many_arguments)]
fn play_episode(
    env: &mut dyn rl::Env,
    policy: &mut dyn GaussianPolicy,
    head: usize,
    deterministic: bool,
    max_steps: usize,
    limit: usize,
    rng: &mut impl Rng,
    visit: &mut dyn FnMut(&[f32], f32),
) -> Result<bool> {
    let mut action = vec![0.0f32; env.act_dim()];
    let mut obs = env.reset(rng.random()).map_err(Error::Env)?;
    for t in 0..max_steps {
        if t >= limit {
            break;
        }
        if deterministic {
            policy.act_deterministic(&obs, head, &mut action);
        } else {
            let squash = policy.squash();
            let (m, ls) = policy.gaussian(&obs, 1, head);
            for j in 0..action.len() {
                let e: f32 = rng.sample(StandardNormal);
                let u = m[j] + rl::math::exp(ls[j]) * e;
                action[j] = match squash {
                    Squash::Tanh => rl::math::tanh(u),
                    Squash::Clip => u.clamp(-1.0, 1.0),
                };
            }
        }
        let s = env.step(&action).map_err(Error::Env)?;
        visit(&obs, s.reward);
        obs = s.obs;
        if s.terminated || s.truncated {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Whole episodes of a policy, laid end to end.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Episodes {
    /// Observations, `[rows × obs_dim]`.
    pub obs: Vec<f32>,
    /// Reward of each row's step.
    pub reward: Vec<f32>,
    /// Length of each episode, in order.
    pub lengths: Vec<usize>,
}

/// Whole episodes of `policy` (head `head`) on `env` until at least
/// `min_states` steps are collected (the official `while sample_count <
/// batch_size: obtain_evaluation_episodes(num_eps=1)`, ewc.py l.142-155).
pub fn rollout_episodes(
    env: &mut dyn rl::Env,
    policy: &mut dyn GaussianPolicy,
    head: usize,
    min_states: usize,
    deterministic: bool,
    max_steps: usize,
    rng: &mut impl Rng,
) -> Result<Episodes> {
    let mut ep = Episodes::default();
    while ep.reward.len() < min_states {
        let before = ep.reward.len();
        play_episode(env, policy, head, deterministic, max_steps, usize::MAX, rng, &mut |ob, r| {
            ep.obs.extend_from_slice(ob);
            ep.reward.push(r);
        })?;
        let len = ep.reward.len() - before;
        if len == 0 {
            return Err(Error::State("rollout: an episode of zero steps".into()));
        }
        ep.lengths.push(len);
    }
    Ok(ep)
}

/// Runs `policy` (head `head`) on `env` until `n` observations are
/// collected; deterministic actions or samples from the Gaussian.
///
/// Deterministic rollouts of a fixed-goal task repeat one episode (issue 18),
/// unless `fold` is false:
/// when the first two episodes are bit-identical and complete, the rest are
/// not played; the result holds that episode once with `rows = n`, which is
/// exactly what collecting all of them gives, and the RNG is advanced as if
/// every reset had been drawn, so everything after is unchanged too.
pub fn rollout_states(
    env: &mut dyn rl::Env,
    policy: &mut dyn GaussianPolicy,
    head: usize,
    n: usize,
    deterministic: bool,
    max_steps: usize,
    fold: bool,
    rng: &mut impl Rng,
) -> Result<States> {
    let o = env.obs_dim();
    let mut out = Vec::with_capacity(n.min(1 << 20) * o);
    let mut episodes = 0usize;
    let mut first_len = None::<usize>;
    let started = std::time::Instant::now();
    while out.len() < n * o {
        let ep_start = out.len();
        let limit = n - out.len() / o;
        let complete = play_episode(env, policy, head, deterministic, max_steps, limit, rng, &mut |ob, _| {
            out.extend_from_slice(ob)
        })?;
        episodes += 1;
        let len = (out.len() - ep_start) / o;
        if fold && deterministic && complete {
            match first_len {
                None if episodes == 1 => first_len = Some(len),
                Some(l) if episodes == 2 && l == len && l > 0 && same_bits(&out[..l * o], &out[l * o..2 * l * o]) => {
                    // The episode repeats: the full collection would have played
                    // ceil(n / l) episodes, each drawing one reset seed.
                    let total = n.div_ceil(l);
                    for _ in 2..total {
                        let _: u64 = rng.random();
                    }
                    out.truncate(l * o);
                    tracing::info!(
                        states = n,
                        unique = l,
                        episodes_skipped = total - 2,
                        "deterministic rollouts repeat one episode: played it once"
                    );
                    return Ok(States { obs: out, rows: n });
                }
                _ => {}
            }
        }
        if episodes % 200 == 0 {
            let done = out.len() / o;
            let secs = started.elapsed().as_secs_f64();
            let eta = secs / done.max(1) as f64 * n.saturating_sub(done) as f64;
            tracing::info!(states = done, of = n, episodes, eta_secs = eta.round(), "collecting rollout states");
        }
    }
    Ok(States::plain(out, o))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use crate::config::{Algo, Method, SequenceConfig};

    fn small(algo: Algo) -> SequenceConfig {
        let mut c = SequenceConfig::new("t", &["toy-a"], Method::Finetune, algo, 1000);
        let h = MlpConfig { hidden: vec![8, 8], ..c.ppo.policy.clone() };
        (c.ppo.policy, c.ppo.value) = (h.clone(), h.clone());
        c.sac.actor.hidden = vec![8, 8];
        c.sac.critic.hidden = vec![8, 8];
        c
    }

    /// (fresh learner, the state bytes of another one with other weights).
    fn two(algo: Algo) -> (Learner, Learner, Vec<u8>) {
        let c = small(algo);
        let fresh = Learner::build(&c, 4, 2, 1, 1).unwrap();
        let mut other = Learner::build(&c, 4, 2, 1, 2).unwrap();
        if let Learner::Ppo(p) = &mut other {
            let n = p.pi_net.n_params();
            p.pi[n..].iter_mut().for_each(|l| *l = -0.7);
        }
        let bytes = other.agent_ref().save_state().unwrap().0;
        (fresh, other, bytes)
    }

    fn parts(l: &mut Learner, p: NetPart) -> Vec<Vec<f32>> {
        l.part_mut(p).unwrap().iter().map(|s| s.to_vec()).collect()
    }

    #[test]
    fn a_partial_reset_keeps_the_fresh_parts_and_loads_the_rest() {
        use NetPart::*;
        for (algo, reset, kept_fresh, loaded) in [
            (Algo::Ppo, vec![Critic], vec![Critic], vec![Actor]),
            (Algo::Ppo, vec![Actor], vec![Actor], vec![Critic]),
            (Algo::Ppo, vec![LogStd], vec![LogStd], vec![Critic]),
            (Algo::Sac, vec![Critic], vec![Critic], vec![Actor]),
            (Algo::Sac, vec![Actor], vec![Actor], vec![Critic]),
            (Algo::Ppo, vec![], vec![], vec![Actor, Critic]),
        ] {
            let (mut l, mut other, bytes) = two(algo);
            let before: Vec<_> = kept_fresh.iter().map(|&p| parts(&mut l, p)).collect();
            l.load_networks(&bytes, &reset).unwrap();
            for (&p, b) in kept_fresh.iter().zip(&before) {
                assert_eq!(&parts(&mut l, p), b, "{algo:?} {reset:?}: {p:?} must stay fresh");
                assert_ne!(parts(&mut l, p), parts(&mut other, p), "{algo:?}: the two differ in {p:?}");
            }
            for &p in &loaded {
                assert_eq!(parts(&mut l, p)[..], parts(&mut other, p)[..], "{algo:?} {reset:?}: {p:?} loaded");
            }
            if let (Learner::Ppo(p), true) = (&l, reset == [LogStd]) {
                // The policy's mean network is the other's, its log std the fresh 0.
                let n = p.pi_net.n_params();
                let Learner::Ppo(o) = &other else { unreachable!() };
                assert_eq!(p.pi[..n], o.pi[..n]);
                assert!(p.pi[n..].iter().all(|&x| x == 0.0), "{:?}", &p.pi[n..]);
            }
        }
    }

    #[test]
    fn sac_has_no_log_std_to_reset_and_a_refused_reset_changes_nothing() {
        let (mut l, _, bytes) = two(Algo::Sac);
        let before = (parts(&mut l, NetPart::Actor), parts(&mut l, NetPart::Critic));
        let e = l.load_networks(&bytes, &[NetPart::Critic, NetPart::LogStd]).unwrap_err();
        assert!(e.to_string().contains("log-std"), "{e}");
        assert_eq!((parts(&mut l, NetPart::Actor), parts(&mut l, NetPart::Critic)), before);
    }
}
