//! The one env <-> learner training loop. `crl train` ([`crate::train`]),
//! the in-process continual runner and the learner node (on the engaged
//! driver of the node graph) all step through [`TrainLoop::run`]; what
//! differs between them (logging, evaluation, checkpoints, feedback,
//! cancel) is the hook they pass, called after every transition.
//!
//! One step of the loop, on a [`VecEnv`] of `num_envs` slots (1: the
//! paper's one env): reset every slot with no running episode (seeds from
//! [`ResetSeeds`], drawn in slot order), `act_batch` on the slots'
//! observations, `step` them all at once, then slot by slot `observe_slot`,
//! the episode's reward and success, and the hook. At an episode end the
//! episode's totals go to the hook and into the success window of the last
//! [`SUCCESS_WINDOW`] training episodes. Resets are lazy: a slot's next
//! episode starts at the next step, so a loop that stops where no episode is
//! open ([`StepReport::open_episodes`] = 0 at a [`StepReport::batch_end`])
//! leaves nothing behind, and [`TrainLoop::run`] called again (after the
//! caller evaluated or checkpointed) continues exactly where it stopped.
//! The last step before the budget steps only as many slots as the budget
//! has steps left (slots from 0). On an env whose steps run elsewhere (the
//! node graph's driver, [`VecEnv::overlaps`]) the loop overlaps two groups
//! of slots, acting for one while the other steps, with the same calls to
//! the agent in an order that changes nothing ([`TrainLoop::run`]).

use std::collections::VecDeque;

use rand::RngCore;

use crate::agent::{Agent, Metrics, Transition};
use crate::env::{Step, VecEnv};
use crate::RlError;

/// Training episodes in the success window (the progress lines' and the
/// learner node's `train_success`), unless a caller says otherwise.
pub const SUCCESS_WINDOW: usize = 20;

/// An error unless an env of `obs_dim` x `act_dim` and `agent` have the same
/// observation and action sizes.
pub fn check_dims(obs_dim: usize, act_dim: usize, agent: &dyn Agent) -> Result<(), RlError> {
    if obs_dim != agent.obs_dim() || act_dim != agent.act_dim() {
        return Err(RlError::Config(format!(
            "env is obs {obs_dim} act {act_dim}, learner is obs {} act {}",
            agent.obs_dim(),
            agent.act_dim()
        )));
    }
    Ok(())
}

/// One training episode's totals.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Episode {
    /// Sum of rewards.
    pub ret: f64,
    /// Steps.
    pub len: u64,
    /// Whether any step reported success.
    pub success: bool,
}

impl Episode {
    /// CleanRL's per-episode chart values.
    pub fn metrics(&self) -> Metrics {
        let mut m = Metrics::new();
        m.insert("charts/episodic_return".into(), self.ret);
        m.insert("charts/episodic_length".into(), self.len as f64);
        m.insert("charts/success".into(), self.success as u8 as f64);
        m
    }
}

/// Success of the last `capacity` training episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct SuccessWindow {
    capacity: usize,
    recent: VecDeque<bool>,
}

impl SuccessWindow {
    /// An empty window of `capacity` (at least 1) episodes.
    pub fn new(capacity: usize) -> Self {
        Self { capacity: capacity.max(1), recent: VecDeque::new() }
    }
    /// A window holding `recent` (oldest first; only the last `capacity` kept).
    pub fn from_recent(capacity: usize, recent: &[bool]) -> Self {
        let mut w = Self::new(capacity);
        for &s in recent {
            w.push(s);
        }
        w
    }
    /// Adds an episode's success.
    pub fn push(&mut self, success: bool) {
        if self.recent.len() == self.capacity {
            self.recent.pop_front();
        }
        self.recent.push_back(success);
    }
    /// The window's successes, oldest first.
    pub fn recent(&self) -> Vec<bool> {
        self.recent.iter().copied().collect()
    }
    /// Fraction of successful episodes in the window (0 when empty).
    pub fn rate(&self) -> f64 {
        self.recent.iter().filter(|s| **s).count() as f64 / self.recent.len().max(1) as f64
    }
}

/// Where reset seeds come from.
pub enum ResetSeeds<'a> {
    /// The learner's own RNG (`crl train`).
    Agent,
    /// The caller's RNG (the continual runner's run-level stream; the learner
    /// node draws the same stream, so both paths stay in step).
    Rng(&'a mut dyn RngCore),
}

impl std::fmt::Debug for ResetSeeds<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ResetSeeds::Agent => "ResetSeeds::Agent",
            ResetSeeds::Rng(_) => "ResetSeeds::Rng",
        })
    }
}

/// What one transition produced, for the hook.
#[derive(Debug)]
pub struct StepReport<'a> {
    /// The learner's env-step counter after the transition.
    pub env_steps: u64,
    /// The env slot it came from.
    pub slot: usize,
    /// The last transition of this step of the loop (every slot stepped):
    /// the loop returns here when the hook said stop at any of them.
    pub batch_end: bool,
    /// Slots with an episode running now (slots not yet observed in this
    /// step count as running); at a `batch_end`, 0 means none is open.
    pub open_episodes: usize,
    /// The learner's update metrics, when this transition triggered an update.
    pub metrics: Option<Metrics>,
    /// The episode's totals, when this transition ended it.
    pub episode: Option<Episode>,
    /// The return of the slot's running episode so far (0 right after an end).
    pub running_return: f64,
    /// The training episodes' success window.
    pub window: &'a SuccessWindow,
}

/// What the hook wants next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Return at the end of this step of the loop ([`Stopped::Hook`]);
    /// [`TrainLoop::run`] may be called again.
    Stop,
}

/// Why [`TrainLoop::run`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stopped {
    /// The learner's env-step counter reached `until`.
    Budget,
    /// The hook returned [`Flow::Stop`].
    Hook,
}

/// The loop's state between steps (and between calls of [`TrainLoop::run`]).
#[derive(Clone, Debug)]
pub struct TrainLoop {
    /// Each slot's current observation (`None`: no episode running).
    obs: Vec<Option<Vec<f32>>>,
    episodes: Vec<Episode>,
    window: SuccessWindow,
    /// The overlapped schedule's step of the first group, sent ahead.
    ahead: Option<Ahead>,
}

/// A step of slots `0..n` sent to an overlapping env before the rest of the
/// previous step was observed, not observed yet.
#[derive(Clone, Debug)]
struct Ahead {
    n: usize,
    actions: Vec<f32>,
    /// Its steps once received (a loop stopped with the step out keeps them).
    steps: Option<Vec<Step>>,
}

impl Default for TrainLoop {
    fn default() -> Self {
        Self::new(SuccessWindow::new(SUCCESS_WINDOW))
    }
}

impl TrainLoop {
    /// A loop with no episode running.
    pub fn new(window: SuccessWindow) -> Self {
        Self { obs: Vec::new(), episodes: Vec::new(), window, ahead: None }
    }

    /// The training episodes' success window.
    pub fn window(&self) -> &SuccessWindow {
        &self.window
    }

    /// Whether an episode is running in any slot.
    pub fn in_episode(&self) -> bool {
        self.obs.iter().any(Option::is_some)
    }

    /// Steps `agent` on `envs` until its env-step counter reaches `until` or
    /// the hook, called after every transition with the learner, says stop
    /// (the loop then returns at the end of that step, every slot observed).
    ///
    /// On an env that [`VecEnv::overlaps`] (the node graph's driver) with
    /// two or more slots and the caller's reset seeds, the loop overlaps: the
    /// slots form two groups (`0..h`, `h..k`, `h` = ⌈k/2⌉), each sent as
    /// its own step, and while the second group steps the loop observes the
    /// first and sends the first group's next step. The agent sees the same
    /// calls with the same arguments, in an order that changes nothing: the
    /// first group is sent ahead only when the next step is a whole one, none
    /// of its episodes ended (resets come first, with nothing out) and the
    /// agent is [`Agent::quiet_steps`] over the second group's transitions
    /// (no update comes between). A stop with a step out keeps that step's
    /// answer in the loop for the next call, which must pass the same env
    /// and `until`; where no episode is open nothing is ever out.
    pub fn run<E: From<RlError>>(
        &mut self,
        envs: &mut dyn VecEnv,
        agent: &mut dyn Agent,
        until: u64,
        seeds: &mut ResetSeeds<'_>,
        hook: &mut dyn FnMut(&mut dyn Agent, &StepReport<'_>) -> Result<Flow, E>,
    ) -> Result<Stopped, E> {
        let (od, ad, k) = (envs.obs_dim(), envs.act_dim(), envs.num_envs());
        check_dims(od, ad, agent)?;
        if k == 0 {
            return Err(RlError::Config("training loop: the env has no slots".into()).into());
        }
        if self.obs.len() != k {
            if self.in_episode() {
                let msg = format!("training loop: episodes of {} env slots are open, the env has {k}", self.obs.len());
                return Err(RlError::Config(msg).into());
            }
            self.obs = vec![None; k];
            self.episodes = vec![Episode::default(); k];
        }
        let overlap = envs.overlaps() && k >= 2 && matches!(seeds, ResetSeeds::Rng(_));
        if self.ahead.is_some() && !overlap {
            let msg = "training loop: a step is out on an overlapping env; continue on that env";
            return Err(RlError::Config(msg.into()).into());
        }
        let h = k.div_ceil(2);
        let all: Vec<usize> = (0..k).collect();
        let mut stop = false;
        while !stop && agent.env_steps() < until {
            let n = usize::try_from(until - agent.env_steps()).map_or(k, |left| left.min(k));
            if let Some(mut ahead) = self.ahead.take() {
                // Slots 0..h of this (whole) step are out.
                let need: Vec<usize> = (h..k).filter(|&j| self.obs[j].is_none()).collect();
                if !need.is_empty() && ahead.steps.is_none() {
                    // Resets only with nothing out.
                    ahead.steps = Some(envs.receive(&all[..h]).map_err(RlError::Env)?);
                }
                self.reset(envs, agent, seeds, &need)?;
                let later = self.act(agent, h, k)?;
                envs.send(&all[h..k], &later).map_err(RlError::Env)?;
                stop |= self.halves(envs, agent, until, &all[..k], h, (ahead.actions, ahead.steps), later, hook)?;
            } else {
                let need: Vec<usize> = (0..n).filter(|&j| self.obs[j].is_none()).collect();
                self.reset(envs, agent, seeds, &need)?;
                let mut actions = self.act(agent, 0, n)?;
                if overlap && n > h {
                    let later = actions.split_off(h * ad);
                    envs.send(&all[..h], &actions).map_err(RlError::Env)?;
                    envs.send(&all[h..n], &later).map_err(RlError::Env)?;
                    stop |= self.halves(envs, agent, until, &all[..n], h, (actions, None), later, hook)?;
                } else {
                    let steps = envs.step(&all[..n], &actions).map_err(RlError::Env)?;
                    stop |= self.observe(agent, 0, n, &actions, steps, hook)?;
                }
            }
            if stop {
                if let Some(a) = self.ahead.as_mut().filter(|a| a.steps.is_none()) {
                    a.steps = Some(envs.receive(&all[..a.n]).map_err(RlError::Env)?);
                }
            }
        }
        Ok(if stop { Stopped::Hook } else { Stopped::Budget })
    }

    /// The rest of an overlapped step of `slots` (both halves out, or the
    /// first one's steps `first.1` already received): the first half
    /// (`0..h`, its actions `first.0`) observed, the first half's next step
    /// sent ahead where it may be (a whole step only), the second half
    /// (`h..`, its actions `later`) observed. Whether the hook said stop.
    #[allow(clippy::too_many_arguments)]
    fn halves<E: From<RlError>>(
        &mut self,
        envs: &mut dyn VecEnv,
        agent: &mut dyn Agent,
        until: u64,
        slots: &[usize],
        h: usize,
        first: (Vec<f32>, Option<Vec<Step>>),
        later: Vec<f32>,
        hook: &mut dyn FnMut(&mut dyn Agent, &StepReport<'_>) -> Result<Flow, E>,
    ) -> Result<bool, E> {
        let n = slots.len();
        let steps = match first.1 {
            Some(s) => s,
            None => envs.receive(&slots[..h]).map_err(RlError::Env)?,
        };
        let mut stop = self.observe(agent, 0, n, &first.0, steps, hook)?;
        if n == self.obs.len() {
            self.send_ahead(envs, agent, until, &slots[..h], stop)?;
        }
        let steps = envs.receive(&slots[h..]).map_err(RlError::Env)?;
        stop |= self.observe(agent, h, n, &later, steps, hook)?;
        Ok(stop)
    }

    /// Starts an episode in each slot of `need` (seeds drawn in slot order).
    fn reset(
        &mut self,
        envs: &mut dyn VecEnv,
        agent: &mut dyn Agent,
        seeds: &mut ResetSeeds<'_>,
        need: &[usize],
    ) -> Result<(), RlError> {
        if need.is_empty() {
            return Ok(());
        }
        let s: Vec<u64> = need
            .iter()
            .map(|_| match seeds {
                ResetSeeds::Agent => agent.rng().next_u64(),
                ResetSeeds::Rng(r) => r.next_u64(),
            })
            .collect();
        let first = envs.reset(need, &s).map_err(RlError::Env)?;
        if first.len() != need.len() {
            let msg = format!("reset of {} slots returned {} observations", need.len(), first.len());
            return Err(RlError::Env(msg.into()));
        }
        for (&j, o) in need.iter().zip(first) {
            self.obs[j] = Some(o);
        }
        Ok(())
    }

    /// The agent's actions for slots `from..to` (episodes running in all).
    fn act(&self, agent: &mut dyn Agent, from: usize, to: usize) -> Result<Vec<f32>, RlError> {
        let mut flat = Vec::with_capacity((to - from) * agent.obs_dim());
        for (j, o) in self.obs[from..to].iter().enumerate() {
            let o = o.as_ref().ok_or_else(|| RlError::Env(format!("slot {} has no observation", from + j).into()))?;
            flat.extend_from_slice(o);
        }
        agent.act_slots(&flat, from, to - from)
    }

    /// Sends the first group's slots (`0..h`) of the next step ahead where
    /// that changes nothing (see [`TrainLoop::run`]); the slots `h..` of this
    /// step are still out.
    fn send_ahead(
        &mut self,
        envs: &mut dyn VecEnv,
        agent: &mut dyn Agent,
        until: u64,
        group: &[usize],
        stop: bool,
    ) -> Result<(), RlError> {
        let h = group.len();
        let (k, later) = (self.obs.len(), (self.obs.len() - h) as u64);
        let whole_next = until.saturating_sub(agent.env_steps() + later) >= k as u64;
        if stop || !whole_next || self.obs[..h].iter().any(Option::is_none) || agent.quiet_steps() < later {
            return Ok(());
        }
        let actions = self.act(agent, 0, h)?;
        envs.send(group, &actions).map_err(RlError::Env)?;
        self.ahead = Some(Ahead { n: h, actions, steps: None });
        Ok(())
    }

    /// Slot by slot from `first`: the transition to the agent, the episode's
    /// totals, the hook (`n`: slots in this step). Whether the hook said stop.
    fn observe<E: From<RlError>>(
        &mut self,
        agent: &mut dyn Agent,
        first: usize,
        n: usize,
        actions: &[f32],
        steps: Vec<Step>,
        hook: &mut dyn FnMut(&mut dyn Agent, &StepReport<'_>) -> Result<Flow, E>,
    ) -> Result<bool, E> {
        let ad = agent.act_dim();
        let bad = |what: String| RlError::Env(what.into());
        if steps.len() * ad != actions.len() {
            let msg = format!("step of {} slots returned {} steps", actions.len() / ad.max(1), steps.len());
            return Err(bad(msg).into());
        }
        let mut stop = false;
        for (i, s) in steps.into_iter().enumerate() {
            let j = first + i;
            let o = self.obs[j].take().ok_or_else(|| bad(format!("slot {j} has no observation")))?;
            let metrics = agent.observe_slot(
                j,
                &Transition {
                    obs: &o,
                    action: &actions[i * ad..(i + 1) * ad],
                    reward: s.reward,
                    next_obs: &s.obs,
                    terminated: s.terminated,
                    truncated: s.truncated,
                },
            )?;
            let ep = &mut self.episodes[j];
            ep.ret += s.reward as f64;
            ep.len += 1;
            ep.success |= s.success;
            let episode = if s.terminated || s.truncated {
                let done = std::mem::take(ep);
                self.window.push(done.success);
                Some(done)
            } else {
                self.obs[j] = Some(s.obs);
                None
            };
            let report = StepReport {
                env_steps: agent.env_steps(),
                slot: j,
                batch_end: j + 1 == n,
                open_episodes: self.obs.iter().filter(|o| o.is_some()).count(),
                metrics,
                episode,
                running_return: self.episodes[j].ret,
                window: &self.window,
            };
            if hook(agent, &report)? == Flow::Stop {
                stop = true;
            }
        }
        Ok(stop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Env, Envs, PointMass, PointMassConfig};
    use crate::ppo::{Ppo, PpoConfig};

    fn agent() -> Ppo {
        let cfg = PpoConfig { steps_per_iteration: 64, minibatch_size: 32, epochs: 1, ..PpoConfig::default() };
        Ppo::new(cfg, 4, 2, 7).unwrap()
    }

    #[test]
    fn window_keeps_the_last_episodes() {
        let mut w = SuccessWindow::from_recent(3, &[true, true, false, true]);
        assert_eq!(w.recent(), vec![true, false, true]);
        w.push(false);
        assert_eq!(w.recent(), vec![false, true, false]);
        assert!((w.rate() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(SuccessWindow::new(5).rate(), 0.0);
    }

    /// Stopping at every episode end and calling `run` again gives the same
    /// learner, step for step, as one uninterrupted call: callers may
    /// evaluate or checkpoint between calls without changing training.
    #[test]
    fn stopping_and_continuing_changes_nothing() {
        let cfg = PointMassConfig { horizon: 25, ..PointMassConfig::default() };
        let run = |stop_at_ends: bool| {
            let (mut env, mut a) = (PointMass::new(cfg.clone()), agent());
            let mut l = TrainLoop::default();
            let (mut episodes, mut updates) = (Vec::new(), 0usize);
            let mut stops = 0;
            loop {
                let r = l
                    .run::<RlError>(&mut Envs::one(&mut env), &mut a, 300, &mut ResetSeeds::Agent, &mut |_, r| {
                        updates += r.metrics.is_some() as usize;
                        if let Some(ep) = r.episode {
                            episodes.push((ep.len, ep.ret));
                            if stop_at_ends {
                                return Ok(Flow::Stop);
                            }
                        }
                        Ok(Flow::Continue)
                    })
                    .unwrap();
                if r == Stopped::Budget {
                    break;
                }
                stops += 1;
                assert!(!l.in_episode());
            }
            (episodes, updates, a.policy_safetensors().unwrap(), stops)
        };
        let (e1, u1, w1, s1) = run(false);
        let (e2, u2, w2, s2) = run(true);
        assert_eq!((s1, s2), (0, 12), "300 steps of 25-step episodes");
        assert_eq!(e1.len(), 12);
        assert_eq!((e1, u1), (e2, u2));
        assert_eq!(u1, 300 / 64);
        assert!(w1 == w2, "same weights");
    }

    /// Two env slots: each slot runs whole episodes of its own, the success
    /// window sees every episode, and stopping where no episode is open,
    /// checkpointing the learner (a partly collected rollout of two slots)
    /// and restoring it into a fresh one continues exactly.
    #[test]
    fn two_slots_stop_checkpoint_and_continue_exactly() {
        let cfg = PointMassConfig { horizon: 25, ..PointMassConfig::default() };
        let run = |checkpoint_at_stops: bool| {
            let (mut e0, mut e1) = (PointMass::new(cfg.clone()), PointMass::new(cfg.clone()));
            let mut a = agent();
            let mut l = TrainLoop::default();
            let (mut episodes, mut stops) = (Vec::new(), 0);
            loop {
                let mut envs = Envs::new(vec![&mut e0, &mut e1]).unwrap();
                let r = l
                    .run::<RlError>(&mut envs, &mut a, 400, &mut ResetSeeds::Agent, &mut |_, r| {
                        if let Some(ep) = r.episode {
                            episodes.push((r.slot, ep.len));
                        }
                        let stop = checkpoint_at_stops && r.batch_end && r.open_episodes == 0 && r.env_steps < 400;
                        Ok(if stop { Flow::Stop } else { Flow::Continue })
                    })
                    .unwrap();
                if r == Stopped::Budget {
                    break;
                }
                stops += 1;
                assert!(!l.in_episode());
                let (t, st) = a.save_state().unwrap();
                a = agent();
                a.load_state(&t, &st).unwrap();
            }
            (episodes, a.policy_safetensors().unwrap(), stops, l.window().recent().len())
        };
        let (e1, w1, s1, n1) = run(false);
        let (e2, w2, s2, _) = run(true);
        assert_eq!(
            (s1, s2),
            (0, 7),
            "400 steps of two slots: 8 rounds of 25-step episodes, the last ends at the budget"
        );
        assert_eq!(e1.len(), 16);
        assert!(e1.iter().all(|&(_, len)| len == 25));
        assert_eq!(e1.iter().filter(|&&(s, _)| s == 1).count(), 8);
        assert_eq!(n1, SUCCESS_WINDOW.min(16));
        assert_eq!(e1, e2);
        assert!(w1 == w2, "same weights after checkpoints of two-slot rollouts");
    }

    /// The last step before the budget steps only the slots the budget has room for.
    #[test]
    fn the_budget_is_never_overrun() {
        let cfg = PointMassConfig { horizon: 10, ..PointMassConfig::default() };
        let (mut e0, mut e1, mut e2) =
            (PointMass::new(cfg.clone()), PointMass::new(cfg.clone()), PointMass::new(cfg.clone()));
        let mut a = agent();
        let mut envs = Envs::new(vec![&mut e0, &mut e1, &mut e2]).unwrap();
        let mut slots = Vec::new();
        TrainLoop::default()
            .run::<RlError>(&mut envs, &mut a, 50, &mut ResetSeeds::Agent, &mut |_, r| {
                slots.push(r.slot);
                Ok(Flow::Continue)
            })
            .unwrap();
        assert_eq!(a.env_steps(), 50);
        assert_eq!(&slots[45..], &[0, 1, 2, 0, 1]);
    }

    #[test]
    fn seeds_come_from_the_callers_rng() {
        use rand::SeedableRng;
        struct Seeds(Vec<u64>, PointMass);
        impl Env for Seeds {
            fn obs_dim(&self) -> usize {
                self.1.obs_dim()
            }
            fn act_dim(&self) -> usize {
                self.1.act_dim()
            }
            fn reset(&mut self, seed: u64) -> Result<Vec<f32>, crate::EnvError> {
                self.0.push(seed);
                self.1.reset(seed)
            }
            fn step(&mut self, a: &[f32]) -> Result<crate::Step, crate::EnvError> {
                self.1.step(a)
            }
        }
        let cfg = PointMassConfig { horizon: 10, ..PointMassConfig::default() };
        let mut env = Seeds(Vec::new(), PointMass::new(cfg));
        let mut a = agent();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut l = TrainLoop::default();
        let r = l
            .run::<RlError>(&mut Envs::one(&mut env), &mut a, 30, &mut ResetSeeds::Rng(&mut rng), &mut |_, _| {
                Ok(Flow::Continue)
            })
            .unwrap();
        assert_eq!(r, Stopped::Budget);
        let mut expect = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        assert_eq!(env.0, (0..3).map(|_| expect.next_u64()).collect::<Vec<_>>());
        assert_eq!(l.window().recent().len(), 3);
    }

    /// In-process envs that overlap: `send` keeps the actions, `receive`
    /// steps them (answers in send order); counts sends and steps out.
    struct Overlapping<'a> {
        inner: Envs<'a>,
        out: VecDeque<(Vec<usize>, Vec<f32>)>,
        sends: usize,
        most_out: usize,
    }

    impl VecEnv for Overlapping<'_> {
        fn num_envs(&self) -> usize {
            self.inner.num_envs()
        }
        fn obs_dim(&self) -> usize {
            self.inner.obs_dim()
        }
        fn act_dim(&self) -> usize {
            self.inner.act_dim()
        }
        fn reset(&mut self, slots: &[usize], seeds: &[u64]) -> Result<Vec<Vec<f32>>, crate::EnvError> {
            assert!(self.out.is_empty(), "a reset with a step out");
            self.inner.reset(slots, seeds)
        }
        fn step(&mut self, slots: &[usize], actions: &[f32]) -> Result<Vec<crate::Step>, crate::EnvError> {
            assert!(self.out.is_empty(), "a step with a step out");
            self.inner.step(slots, actions)
        }
        fn overlaps(&self) -> bool {
            true
        }
        fn send(&mut self, slots: &[usize], actions: &[f32]) -> Result<(), crate::EnvError> {
            self.out.push_back((slots.to_vec(), actions.to_vec()));
            self.sends += 1;
            self.most_out = self.most_out.max(self.out.len());
            Ok(())
        }
        fn receive(&mut self, slots: &[usize]) -> Result<Vec<crate::Step>, crate::EnvError> {
            let (s, a) = self.out.pop_front().expect("a step out");
            assert_eq!(s, slots, "answers in send order");
            self.inner.step(&s, &a)
        }
    }

    /// The overlapped schedule (an env that overlaps) gives exactly what the
    /// one-step-at-a-time loop gives: PPO with updates in the middle of a
    /// step, SAC across its warm-up (random actions) and update boundaries,
    /// episodes that end at different times in different slots, a last step
    /// cut by the budget, and stops in the middle of episodes (the step sent
    /// ahead is kept for the next call).
    #[test]
    fn overlapping_changes_nothing() {
        use crate::nn::MlpConfig;
        use crate::sac::{Sac, SacConfig};
        use rand::SeedableRng;
        let env_cfg = PointMassConfig { horizon: 25, terminate_on_success: true, ..PointMassConfig::default() };
        let ppo = || -> Box<dyn Agent> {
            let cfg = PpoConfig { steps_per_iteration: 30, minibatch_size: 16, epochs: 2, ..PpoConfig::default() };
            Box::new(Ppo::new(cfg, 4, 2, 3).unwrap())
        };
        let sac = || -> Box<dyn Agent> {
            let d = SacConfig::default();
            let small = |m: MlpConfig| MlpConfig { hidden: vec![16, 16], ..m };
            let cfg = SacConfig {
                actor: small(d.actor.clone()),
                critic: small(d.critic.clone()),
                warmup_steps: 37,
                warmup_random_actions: true,
                update_every_steps: 9,
                batch_size: 16,
                buffer_size: 1000,
                ..d
            };
            Box::new(Sac::new(cfg, 4, 2, 5).unwrap())
        };
        let agents: [(&str, &dyn Fn() -> Box<dyn Agent>); 2] = [("ppo", &ppo), ("sac", &sac)];
        for (name, make) in agents {
            for k in [2usize, 3, 4] {
                let run = |overlap: bool, stop_every: u64| {
                    // Episodes of different lengths per slot: slots end at different steps.
                    let mut es: Vec<PointMass> = (0..k)
                        .map(|i| PointMass::new(PointMassConfig { horizon: 20 + 7 * i, ..env_cfg.clone() }))
                        .collect();
                    let mut a = make();
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
                    let mut l = TrainLoop::default();
                    let (mut trace, mut stops, mut sends, mut most_out) = (Vec::new(), 0, 0, 0);
                    loop {
                        let inner = Envs::new(es.iter_mut().map(|e| e as &mut dyn Env).collect()).unwrap();
                        let mut ov = Overlapping { inner, out: VecDeque::new(), sends: 0, most_out: 0 };
                        let env: &mut dyn VecEnv = if overlap { &mut ov } else { &mut ov.inner };
                        let r = l
                            .run::<RlError>(env, a.as_mut(), 301, &mut ResetSeeds::Rng(&mut rng), &mut |_, r| {
                                trace.push((r.slot, r.env_steps, r.batch_end, r.open_episodes, r.metrics.is_some()));
                                if let Some(ep) = &r.episode {
                                    trace.push((r.slot, ep.len as u64, ep.success, usize::MAX, true));
                                }
                                let stop = stop_every > 0 && r.env_steps % stop_every == 0;
                                Ok(if stop { Flow::Stop } else { Flow::Continue })
                            })
                            .unwrap();
                        if overlap {
                            sends += ov.sends;
                            most_out = most_out.max(ov.most_out);
                        }
                        if r == Stopped::Budget {
                            break;
                        }
                        stops += 1;
                    }
                    assert_eq!(a.env_steps(), 301);
                    (trace, a.policy_safetensors().unwrap(), a.rng().next_u64(), stops, sends, most_out)
                };
                for stop_every in [0u64, 23] {
                    let (t1, w1, r1, s1, _, _) = run(false, stop_every);
                    let (t2, w2, r2, s2, sends, most_out) = run(true, stop_every);
                    let what = format!("{name}, {k} slots, stops every {stop_every} steps");
                    let ends: Vec<u64> = t1.iter().filter(|t| t.3 == usize::MAX).map(|t| t.1).collect();
                    assert!(
                        ends.len() >= 301 / 34 && ends.iter().any(|&l| l != ends[0]),
                        "{what}: episodes end, at different times"
                    );
                    assert_eq!(s1, s2, "{what}: stops");
                    assert_eq!(t1, t2, "{what}: every transition's report");
                    assert!(w1 == w2, "{what}: the same policy");
                    assert_eq!(r1, r2, "{what}: the same RNG state");
                    // Steps went out as two groups, the first one ahead of the rest (two out).
                    assert!(sends > 301 / k + 1, "{what}: {sends} sends");
                    assert_eq!(most_out, 2, "{what}: sent ahead");
                }
            }
        }
    }
}
