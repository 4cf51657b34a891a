//! The one env <-> learner training loop. `crl train` ([`crate::train`]),
//! the in-process continual runner and the learner node (on the engaged
//! driver of the node graph) all step through [`TrainLoop::run`]; what
//! differs between them (logging, evaluation, checkpoints, feedback,
//! cancel) is the hook they pass, called after every step.
//!
//! One step: reset the env if no episode is running (seed from
//! [`ResetSeeds`]), `act`, `step`, `observe`, add the reward and success to
//! the episode; at an episode end the episode's totals go to the hook and
//! into the success window of the last [`SUCCESS_WINDOW`] training episodes.
//! Resets are lazy: the next episode starts at the next step, so a loop that
//! stops at an episode end leaves no episode open, and [`TrainLoop::run`]
//! called again (after the caller evaluated or checkpointed) continues
//! exactly where it stopped.

use std::collections::VecDeque;

use rand::RngCore;

use crate::agent::{Agent, Metrics, Transition};
use crate::env::Env;
use crate::RlError;

/// Training episodes in the success window (the progress lines' and the
/// learner node's `train_success`), unless a caller says otherwise.
pub const SUCCESS_WINDOW: usize = 20;

/// An error unless `env` and `agent` have the same observation and action sizes.
pub fn check_dims(env: &dyn Env, agent: &dyn Agent) -> Result<(), RlError> {
    if env.obs_dim() != agent.obs_dim() || env.act_dim() != agent.act_dim() {
        return Err(RlError::Config(format!(
            "env is obs {} act {}, learner is obs {} act {}",
            env.obs_dim(),
            env.act_dim(),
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

/// What one step produced, for the hook.
#[derive(Debug)]
pub struct StepReport<'a> {
    /// The learner's env-step counter after the step.
    pub env_steps: u64,
    /// The learner's update metrics, when this step triggered an update.
    pub metrics: Option<Metrics>,
    /// The episode's totals, when this step ended it.
    pub episode: Option<Episode>,
    /// The return of the running episode so far (0 right after an end).
    pub running_return: f64,
    /// The training episodes' success window.
    pub window: &'a SuccessWindow,
}

/// What the hook wants next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Take the next step.
    Continue,
    /// Return now ([`Stopped::Hook`]); [`TrainLoop::run`] may be called again.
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
    obs: Option<Vec<f32>>,
    episode: Episode,
    window: SuccessWindow,
}

impl Default for TrainLoop {
    fn default() -> Self {
        Self::new(SuccessWindow::new(SUCCESS_WINDOW))
    }
}

impl TrainLoop {
    /// A loop with no episode running.
    pub fn new(window: SuccessWindow) -> Self {
        Self { obs: None, episode: Episode::default(), window }
    }

    /// The training episodes' success window.
    pub fn window(&self) -> &SuccessWindow {
        &self.window
    }

    /// Whether an episode is running (a stop at an episode end leaves none).
    pub fn in_episode(&self) -> bool {
        self.obs.is_some()
    }

    /// Steps `agent` on `env` until its env-step counter reaches `until` or
    /// the hook, called after every step with the env and the learner (free
    /// for evaluation or a checkpoint at an episode end), says stop.
    pub fn run<E: From<RlError>>(
        &mut self,
        env: &mut dyn Env,
        agent: &mut dyn Agent,
        until: u64,
        seeds: &mut ResetSeeds<'_>,
        hook: &mut dyn FnMut(&mut dyn Env, &mut dyn Agent, &StepReport<'_>) -> Result<Flow, E>,
    ) -> Result<Stopped, E> {
        check_dims(env, agent)?;
        while agent.env_steps() < until {
            let o = match self.obs.take() {
                Some(o) => o,
                None => {
                    let seed = match seeds {
                        ResetSeeds::Agent => agent.rng().next_u64(),
                        ResetSeeds::Rng(r) => r.next_u64(),
                    };
                    env.reset(seed).map_err(RlError::Env)?
                }
            };
            let action = agent.act(&o)?;
            let s = env.step(&action).map_err(RlError::Env)?;
            let metrics = agent.observe(&Transition {
                obs: &o,
                action: &action,
                reward: s.reward,
                next_obs: &s.obs,
                terminated: s.terminated,
                truncated: s.truncated,
            })?;
            self.episode.ret += s.reward as f64;
            self.episode.len += 1;
            self.episode.success |= s.success;
            let episode = if s.terminated || s.truncated {
                let ep = std::mem::take(&mut self.episode);
                self.window.push(ep.success);
                Some(ep)
            } else {
                self.obs = Some(s.obs);
                None
            };
            let report = StepReport {
                env_steps: agent.env_steps(),
                metrics,
                episode,
                running_return: self.episode.ret,
                window: &self.window,
            };
            if hook(env, agent, &report)? == Flow::Stop {
                return Ok(Stopped::Hook);
            }
        }
        Ok(Stopped::Budget)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{PointMass, PointMassConfig};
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
                    .run::<RlError>(&mut env, &mut a, 300, &mut ResetSeeds::Agent, &mut |_, _, r| {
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
            .run::<RlError>(&mut env, &mut a, 30, &mut ResetSeeds::Rng(&mut rng), &mut |_, _, _| Ok(Flow::Continue))
            .unwrap();
        assert_eq!(r, Stopped::Budget);
        let mut expect = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        assert_eq!(env.0, (0..3).map(|_| expect.next_u64()).collect::<Vec<_>>());
        assert_eq!(l.window().recent().len(), 3);
    }
}
