//! The environment interface the learners drive, and a tiny built-in control
//! task used by the tests and `rl-train`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Error type environments return (the learner wraps it in [`crate::RlError::Env`]).
pub type EnvError = Box<dyn std::error::Error + Send + Sync>;

/// What one env step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f32>,
    /// Reward for the step.
    pub reward: f32,
    /// The episode ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// The episode was cut at the horizon (NOT terminal: learners bootstrap).
    pub truncated: bool,
    /// The task's success flag at this step.
    pub success: bool,
}

/// A continuous-control environment with actions in [-1, 1]^act_dim.
pub trait Env {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Starts an episode; `seed` makes the initial state reproducible.
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError>;
    /// Applies one action.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;
}

/// Several environments of one task stepped together: what the training loop
/// ([`crate::rollout::TrainLoop`]) drives. `num_envs` = 1 is the paper's one
/// env. Slots are numbered `0..num_envs`; every call names the slots it
/// touches, in increasing order, so an implementation may serve them in one
/// exchange (the node graph's batched driver contract) or one by one
/// ([`Envs`], in-process).
pub trait VecEnv {
    /// Environments (slots).
    fn num_envs(&self) -> usize;
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Starts an episode in each slot of `slots` (seed `seeds[j]` for slot
    /// `slots[j]`); returns their first observations in the same order.
    fn reset(&mut self, slots: &[usize], seeds: &[u64]) -> Result<Vec<Vec<f32>>, EnvError>;
    /// Applies `actions` (row j, `act_dim` wide, for slot `slots[j]`) to the
    /// running episodes of those slots; returns their steps in the same order.
    fn step(&mut self, slots: &[usize], actions: &[f32]) -> Result<Vec<Step>, EnvError>;
    /// Whether [`VecEnv::send`] returns while the step runs elsewhere (the
    /// node graph's driver, in another process): the training loop then acts
    /// for one group of slots while the other group steps
    /// ([`crate::rollout::TrainLoop`], with the same result). Default: no.
    fn overlaps(&self) -> bool {
        false
    }
    /// Starts [`VecEnv::step`] of `slots` with `actions` and returns; its
    /// steps come from [`VecEnv::receive`] of the same slots, sends being
    /// answered in the order they went out. Only where [`VecEnv::overlaps`].
    fn send(&mut self, slots: &[usize], actions: &[f32]) -> Result<(), EnvError> {
        let _ = (slots, actions);
        Err("this env steps only with `step` (it does not overlap)".into())
    }
    /// The steps of the oldest [`VecEnv::send`], which was for `slots`.
    fn receive(&mut self, slots: &[usize]) -> Result<Vec<Step>, EnvError> {
        let _ = slots;
        Err("this env steps only with `step` (it does not overlap)".into())
    }
}

/// [`VecEnv`] over single environments of the same task, stepped one after
/// the other in slot order.
pub struct Envs<'a> {
    envs: Vec<&'a mut dyn Env>,
}

impl std::fmt::Debug for Envs<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Envs").field("num_envs", &self.envs.len()).finish()
    }
}

impl<'a> Envs<'a> {
    /// One environment (the paper's setting).
    pub fn one(env: &'a mut dyn Env) -> Self {
        Self { envs: vec![env] }
    }
    /// Several environments; an error unless there is at least one and all
    /// have the same observation and action widths.
    pub fn new(envs: Vec<&'a mut dyn Env>) -> Result<Self, EnvError> {
        let first = envs.first().ok_or("envs: at least one environment")?;
        let (o, a) = (first.obs_dim(), first.act_dim());
        if envs.iter().any(|e| e.obs_dim() != o || e.act_dim() != a) {
            return Err("envs: the environments differ in observation or action width".into());
        }
        Ok(Self { envs })
    }
    /// Slot 0's environment (evaluation and the methods' single-env rollouts use it).
    pub fn first(&mut self) -> &mut dyn Env {
        &mut *self.envs[0]
    }
}

fn slot<'e, 'a>(envs: &'e mut [&'a mut dyn Env], i: usize) -> Result<&'e mut &'a mut dyn Env, EnvError> {
    let n = envs.len();
    envs.get_mut(i).ok_or_else(|| format!("envs: slot {i} of {n}").into())
}

impl VecEnv for Envs<'_> {
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
    fn obs_dim(&self) -> usize {
        self.envs[0].obs_dim()
    }
    fn act_dim(&self) -> usize {
        self.envs[0].act_dim()
    }
    fn reset(&mut self, slots: &[usize], seeds: &[u64]) -> Result<Vec<Vec<f32>>, EnvError> {
        if slots.len() != seeds.len() {
            return Err(format!("envs: {} slots, {} seeds", slots.len(), seeds.len()).into());
        }
        slots.iter().zip(seeds).map(|(&i, &s)| slot(&mut self.envs, i)?.reset(s)).collect()
    }
    fn step(&mut self, slots: &[usize], actions: &[f32]) -> Result<Vec<Step>, EnvError> {
        let a = self.act_dim();
        if actions.len() != slots.len() * a {
            return Err(format!("envs: {} actions for {} slots of width {a}", actions.len(), slots.len()).into());
        }
        slots.iter().zip(actions.chunks(a)).map(|(&i, act)| slot(&mut self.envs, i)?.step(act)).collect()
    }
}

/// Configuration of [`PointMass`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointMassConfig {
    /// Episode length (truncation, not termination).
    pub horizon: usize,
    /// Goal position (fixed per task, like the paper's fixed Meta-World goals).
    pub goal: [f32; 2],
    /// Distance to the goal that counts as success.
    pub success_radius: f32,
    /// Position change per step for a full action.
    pub max_step: f32,
    /// Half-width of the square the start position is drawn from.
    pub start_range: f32,
    /// End the episode (terminated) on success, to exercise terminal handling.
    pub terminate_on_success: bool,
    /// Observe the goal offset (`[x, y, gx - x, gy - y]`); without it the
    /// observation is `[x, y, task_cue, 0]`, so tasks with different goals
    /// conflict (the continual-learning toy problem).
    #[serde(default = "yes")]
    pub observe_goal: bool,
    /// Written into the third observation slot when the goal is not observed:
    /// a task cue, so one policy can tell tasks apart without seeing the goal.
    #[serde(default)]
    pub task_cue: f32,
}

fn yes() -> bool {
    true
}

impl Default for PointMassConfig {
    fn default() -> Self {
        Self {
            horizon: 50,
            goal: [0.5, -0.3],
            success_radius: 0.1,
            max_step: 0.1,
            start_range: 1.0,
            terminate_on_success: false,
            observe_goal: true,
            task_cue: 0.0,
        }
    }
}

/// A 2-D point mass that must reach a fixed goal. Observation
/// `[x, y, goal_x - x, goal_y - y]`, action = velocity in [-1, 1]^2 scaled by
/// `max_step`, reward `-distance`, success within `success_radius`,
/// truncated at `horizon`.
#[derive(Clone, Debug)]
pub struct PointMass {
    /// Task configuration.
    pub cfg: PointMassConfig,
    pos: [f32; 2],
    t: usize,
}

impl PointMass {
    /// A new env (call `reset` before `step`).
    pub fn new(cfg: PointMassConfig) -> Self {
        Self { cfg, pos: [0.0; 2], t: 0 }
    }
    fn obs(&self) -> Vec<f32> {
        let g = self.cfg.goal;
        if self.cfg.observe_goal {
            vec![self.pos[0], self.pos[1], g[0] - self.pos[0], g[1] - self.pos[1]]
        } else {
            vec![self.pos[0], self.pos[1], self.cfg.task_cue, 0.0]
        }
    }
    fn dist(&self) -> f32 {
        let g = self.cfg.goal;
        ((g[0] - self.pos[0]).powi(2) + (g[1] - self.pos[1]).powi(2)).sqrt()
    }
}

impl Env for PointMass {
    fn obs_dim(&self) -> usize {
        4
    }
    fn act_dim(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = self.cfg.start_range;
        self.pos = [rng.random_range(-r..=r), rng.random_range(-r..=r)];
        self.t = 0;
        Ok(self.obs())
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        if action.len() != 2 {
            return Err(format!("point mass: action length {}, expected 2", action.len()).into());
        }
        for (p, a) in self.pos.iter_mut().zip(action) {
            *p = (*p + self.cfg.max_step * a.clamp(-1.0, 1.0)).clamp(-1.5, 1.5);
        }
        self.t += 1;
        let d = self.dist();
        let success = d < self.cfg.success_radius;
        Ok(Step {
            obs: self.obs(),
            reward: -d,
            terminated: success && self.cfg.terminate_on_success,
            truncated: self.t >= self.cfg.horizon,
            success,
        })
    }
}
