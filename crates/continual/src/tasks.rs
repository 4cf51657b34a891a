//! Where a run's environments come from: a [`TaskSet`] turns a task name
//! into an `rl::Env` with that task's fixed goal. Meta-World for real runs;
//! a tiny built-in two-task problem for tests.

use crate::error::{Error, Result};

/// A family of tasks addressed by name.
pub trait TaskSet: std::fmt::Debug {
    /// Every task name this set knows (for error messages).
    fn known_tasks(&self) -> Vec<String>;
    /// The env of task `name`; `seed` fixes its goal (the paper trains and
    /// evaluates each task on one fixed goal: Meta-World's MT50(seed) one).
    fn make(&self, name: &str, seed: u64) -> Result<Box<dyn rl::Env>>;
    /// Episode length cap for evaluations.
    fn max_episode_steps(&self) -> usize;
    /// Short description for results files.
    fn describe(&self) -> String;
    /// Checks a name without building the env.
    fn check(&self, name: &str) -> Result<()> {
        let known = self.known_tasks();
        if known.iter().any(|k| k == name) {
            Ok(())
        } else {
            Err(Error::UnknownTask { name: name.to_string(), known: known.join(", ") })
        }
    }
}

/// Meta-World v3 tasks on MuJoCo 2.2 (`crates/metaworld`), 39-D observations.
#[derive(Debug, Default, Clone, Copy)]
pub struct MetaWorldTasks;

/// A Meta-World task with a fixed goal as an `rl::Env`.
#[derive(Debug)]
pub struct MetaWorldEnv {
    /// The simulator.
    pub env: metaworld::SawyerEnv,
}

impl rl::Env for MetaWorldEnv {
    fn obs_dim(&self) -> usize {
        metaworld::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        metaworld::ACT_DIM
    }
    fn reset(&mut self, _seed: u64) -> std::result::Result<Vec<f32>, rl::EnvError> {
        // The goal is fixed per task (the paper's protocol), so resets are deterministic.
        Ok(self.env.reset()?.iter().map(|&v| v as f32).collect())
    }
    fn step(&mut self, action: &[f32]) -> std::result::Result<rl::Step, rl::EnvError> {
        let a: Vec<f64> = action.iter().map(|&v| f64::from(v)).collect();
        let s = self.env.step(&a)?;
        Ok(rl::Step {
            obs: s.obs.iter().map(|&v| v as f32).collect(),
            reward: s.reward as f32,
            terminated: false,
            truncated: s.truncated,
            success: s.info.success,
        })
    }
}

impl TaskSet for MetaWorldTasks {
    fn known_tasks(&self) -> Vec<String> {
        metaworld::task_names().into_iter().map(String::from).collect()
    }
    fn make(&self, name: &str, seed: u64) -> Result<Box<dyn rl::Env>> {
        self.check(name)?;
        let mut env = metaworld::make(name).map_err(|e| Error::Env(Box::new(e)))?;
        metaworld::goals::set_mt50_goal(&mut env, seed).map_err(|e| Error::Env(Box::new(e)))?;
        Ok(Box::new(MetaWorldEnv { env }))
    }
    fn max_episode_steps(&self) -> usize {
        metaworld::MAX_PATH_LENGTH
    }
    fn describe(&self) -> String {
        "Meta-World v3 (crates/metaworld, MuJoCo 2.2.2), fixed goal: the task's first train task in MT50(seed)".into()
    }
}

/// The built-in toy tasks for tests and smoke runs, on a 2-D point mass
/// that does not observe its goal.
///
/// - `toy-a` (goal (0.6, 0.6), cue +1), `toy-b` (goal (-0.6, -0.6), cue -1),
///   `toy-c` (goal (0.6, -0.6), cue 0): the observation is `[x, y, cue, 0]`,
///   so one policy can solve all of them by reading the cue.
/// - `conflict-a` (goal (0.6, 0.6)) and `conflict-b` (goal (-0.6, -0.6)):
///   the SAME observation `[x, y, 0, 0]` in both, and a horizon (12 steps,
///   start in [-0.2, 0.2]^2, at most 0.1 per axis per step) too short to pass
///   both goals in one episode (that needs at least 3 + 10 steps). A policy
///   of the observation alone (one shared head) therefore succeeds on at most
///   one of the two from any start: after learning `conflict-b` it fails
///   `conflict-a` by construction, not by chance. Telling them apart needs
///   the task identity (a head per task).
#[derive(Debug, Default, Clone, Copy)]
pub struct ToyTasks;

/// Goal, cue, horizon and start range of a toy task.
struct ToySpec {
    goal: [f32; 2],
    cue: f32,
    horizon: usize,
    start_range: f32,
}

impl ToyTasks {
    fn spec(name: &str) -> Option<ToySpec> {
        let cued = |goal, cue| ToySpec { goal, cue, horizon: 30, start_range: 0.3 };
        let conflict = |goal| ToySpec { goal, cue: 0.0, horizon: 12, start_range: 0.2 };
        match name {
            "toy-a" => Some(cued([0.6, 0.6], 1.0)),
            "toy-b" => Some(cued([-0.6, -0.6], -1.0)),
            "toy-c" => Some(cued([0.6, -0.6], 0.0)),
            "conflict-a" => Some(conflict([0.6, 0.6])),
            "conflict-b" => Some(conflict([-0.6, -0.6])),
            _ => None,
        }
    }
}

impl TaskSet for ToyTasks {
    fn known_tasks(&self) -> Vec<String> {
        ["toy-a", "toy-b", "toy-c", "conflict-a", "conflict-b"].iter().map(|s| s.to_string()).collect()
    }
    fn make(&self, name: &str, _seed: u64) -> Result<Box<dyn rl::Env>> {
        self.check(name)?;
        let t = Self::spec(name).ok_or_else(|| Error::Config(format!("toy task {name}")))?;
        Ok(Box::new(rl::PointMass::new(rl::PointMassConfig {
            goal: t.goal,
            horizon: t.horizon,
            success_radius: 0.15,
            max_step: 0.1,
            start_range: t.start_range,
            terminate_on_success: false,
            observe_goal: false,
            task_cue: t.cue,
        })))
    }
    fn max_episode_steps(&self) -> usize {
        30
    }
    fn describe(&self) -> String {
        "built-in toy tasks (point mass, goal not observed)".into()
    }
}
