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
