//! The paper's fixed goals. The official code trains and evaluates each task
//! on ONE goal: the first train task of Meta-World's `MT50(seed)` for that
//! environment (task_sampler.py: `self._task_map[env_name][0]`). This is that
//! table for Meta-World 3.1.1, seeds 0-9, generated against the Python oracle
//! by `tests/python/mw_oracle.py mt50-goals --seeds 0-9` and shipped as data
//! (`data/mt50_goals.json`); `tests/goals.rs` regenerates a seed and compares.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use crate::error::{Error, Result};

const TABLE_JSON: &str = include_str!("../data/mt50_goals.json");

#[derive(serde::Deserialize)]
struct Table {
    seeds: BTreeMap<String, BTreeMap<String, Vec<f64>>>,
}

fn table() -> Result<&'static BTreeMap<u64, BTreeMap<String, Vec<f64>>>> {
    static T: OnceLock<std::result::Result<BTreeMap<u64, BTreeMap<String, Vec<f64>>>, String>> = OnceLock::new();
    T.get_or_init(|| {
        let t: Table = serde_json::from_str(TABLE_JSON).map_err(|e| e.to_string())?;
        t.seeds
            .into_iter()
            .map(|(k, v)| k.parse::<u64>().map(|s| (s, v)).map_err(|e| format!("seed {k:?}: {e}")))
            .collect()
    })
    .as_ref()
    .map_err(|e| Error::GoalTable(e.clone()))
}

/// The seeds the shipped table covers (inclusive range).
pub fn seeds() -> Result<(u64, u64)> {
    let t = table()?;
    match (t.keys().next(), t.keys().next_back()) {
        (Some(&lo), Some(&hi)) => Ok((lo, hi)),
        _ => Err(Error::GoalTable("empty".into())),
    }
}

/// The goal (`rand_vec`) of `task` in `MT50(seed)`: the paper's fixed goal.
pub fn mt50_goal(task: &str, seed: u64) -> Result<Vec<f64>> {
    let entry = crate::entry(task)?;
    let (lo, hi) = seeds()?;
    table()?.get(&seed).and_then(|m| m.get(entry.spec.name)).cloned().ok_or_else(|| Error::NoGoal {
        task: task.to_string(),
        seed,
        lo,
        hi,
    })
}

/// Freezes `env`'s goal to the paper's fixed goal for `seed` and returns it.
pub fn set_mt50_goal(env: &mut crate::SawyerEnv, seed: u64) -> Result<Vec<f64>> {
    let goal = mt50_goal(env.name(), seed)?;
    env.set_goal(&goal)?;
    Ok(goal)
}
