//! Where a run's environments come from: a [`TaskSet`] turns a task name
//! into an `rl::Env` with that task's fixed goal. Meta-World for real runs;
//! a tiny built-in two-task problem for tests.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};

/// A family of tasks addressed by name.
pub trait TaskSet: std::fmt::Debug {
    /// Every task name this set knows (for error messages).
    fn known_tasks(&self) -> Vec<String>;
    /// The env of task `name`; `seed` fixes its goal (the paper trains and
    /// evaluates each task on one fixed goal).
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
        env.sample_goal(&mut ChaCha8Rng::seed_from_u64(seed));
        Ok(Box::new(MetaWorldEnv { env }))
    }
    fn max_episode_steps(&self) -> usize {
        metaworld::MAX_PATH_LENGTH
    }
    fn describe(&self) -> String {
        "Meta-World v3 (crates/metaworld, MuJoCo 2.2.2), goal sampled from the run seed".into()
    }
}

/// The built-in toy tasks for tests and smoke runs: a 2-D point mass that
/// does not observe its goal but a task cue (`[x, y, cue, 0]`): `toy-a`
/// (goal (0.6, 0.6), cue +1), `toy-b` (goal (-0.6, -0.6), cue -1), `toy-c`
/// (goal (0.6, -0.6), cue 0). One policy can solve all of them by reading the
/// cue, but positions alone call for opposite actions, so a policy trained on
/// toy-b alone (fine-tuning with a shared head) overwrites toy-a.
#[derive(Debug, Default, Clone, Copy)]
pub struct ToyTasks;

impl ToyTasks {
    fn goal(name: &str) -> Option<([f32; 2], f32)> {
        match name {
            "toy-a" => Some(([0.6, 0.6], 1.0)),
            "toy-b" => Some(([-0.6, -0.6], -1.0)),
            "toy-c" => Some(([0.6, -0.6], 0.0)),
            _ => None,
        }
    }
}

impl TaskSet for ToyTasks {
    fn known_tasks(&self) -> Vec<String> {
        vec!["toy-a".into(), "toy-b".into(), "toy-c".into()]
    }
    fn make(&self, name: &str, _seed: u64) -> Result<Box<dyn rl::Env>> {
        self.check(name)?;
        let (goal, task_cue) = Self::goal(name).ok_or_else(|| Error::Config(format!("toy task {name}")))?;
        Ok(Box::new(rl::PointMass::new(rl::PointMassConfig {
            goal,
            horizon: 30,
            success_radius: 0.15,
            max_step: 0.1,
            start_range: 0.3,
            terminate_on_success: false,
            observe_goal: false,
            task_cue,
        })))
    }
    fn max_episode_steps(&self) -> usize {
        30
    }
    fn describe(&self) -> String {
        "built-in toy tasks (point mass, goal not observed)".into()
    }
}
