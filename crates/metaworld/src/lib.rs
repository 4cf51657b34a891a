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
    let sim = mujoco::Simulation::new(compiled_model(&path)?)?;
    let task = (entry.make)(sim.model())?;
    SawyerEnv::build(task, sim, config)
}

/// A fresh copy of the model compiled from `path`: each file is compiled once
/// per process (meshes, convex hulls: the bulk of making an env) and every
/// env gets its own deep copy of that pristine model (`mj_copyModel`, the same
/// bytes as compiling it again), which its task may then change (goal
/// positions). A file changed on disk since it was compiled is compiled again.
fn compiled_model(path: &Path) -> Result<mujoco::Model> {
    type Cache = std::collections::HashMap<std::path::PathBuf, (Option<std::time::SystemTime>, mujoco::Model)>;
    static CACHE: std::sync::Mutex<Option<Cache>> = std::sync::Mutex::new(None);
    let modified = std::fs::metadata(path).and_then(|m| m.modified()).ok();
    let mut guard = CACHE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let cache = guard.get_or_insert_with(Cache::new);
    if let Some((when, model)) = cache.get(path) {
        if *when == modified && modified.is_some() {
            return Ok(model.try_clone()?);
        }
    }
    let model = mujoco::Model::from_xml(path)?;
    let copy = model.try_clone()?;
    cache.insert(path.to_path_buf(), (modified, model));
    Ok(copy)
}
