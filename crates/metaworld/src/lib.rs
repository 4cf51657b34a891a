//! Meta-World's Sawyer manipulation tasks (reward v2) on MuJoCo 2.2.2, re-derived
//! from Python Meta-World 3.1.1, with its scripted expert policies.
//!
//! ```no_run
//! let mut env = metaworld::make("push")?;
//! let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
//! env.sample_goal(&mut rng);
//! let obs = env.reset()?;
//! let policy = metaworld::policies::scripted("push")?;
//! let step = env.step(&policy.act(&obs))?;
//! println!("reward {} success {}", step.reward, step.info.success);
//! # Ok::<(), metaworld::Error>(())
//! ```

pub mod assets;
pub mod env;
mod error;
pub mod goals;
pub mod policies;
pub mod reward;
pub mod sets;
pub mod tasks;

pub use env::{EnvConfig, EnvState, Info, Obs, SawyerEnv, Step, Task, TaskSpec, ACT_DIM, MAX_PATH_LENGTH, OBS_DIM};
pub use error::{Error, Result};

use std::path::Path;

/// Names of all tasks, in registry order.
pub fn task_names() -> Vec<&'static str> {
    tasks::REGISTRY.iter().map(|e| e.spec.name).collect()
}

/// Accepts `push`, `push-v2` and `push-v3` (Meta-World's versioned names).
pub fn canonical_name(name: &str) -> &str {
    name.strip_suffix("-v2").or_else(|| name.strip_suffix("-v3")).unwrap_or(name)
}

/// The registry entry of a task, or an error listing the known tasks.
pub fn entry(name: &str) -> Result<&'static tasks::Entry> {
    let wanted = canonical_name(name);
    tasks::REGISTRY
        .iter()
        .find(|e| e.spec.name == wanted)
        .ok_or_else(|| Error::UnknownTask { name: name.to_string(), known: task_names() })
}

/// Makes a task's environment with the default asset directory and options.
pub fn make(name: &str) -> Result<SawyerEnv> {
    make_with(name, &assets::assets_dir(), EnvConfig::default())
}

/// Makes a task's environment from the Meta-World assets at `assets_dir`.
pub fn make_with(name: &str, assets_dir: &Path, config: EnvConfig) -> Result<SawyerEnv> {
    let entry = entry(name)?;
    let path = assets::model_path(assets_dir, entry.spec.xml)?;
    let sim = mujoco::Simulation::from_xml(&path)?;
    let task = (entry.make)(sim.model())?;
    SawyerEnv::build(task, sim, config)
}
