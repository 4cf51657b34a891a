//! Checkpoints: a directory with `state.safetensors` (weights, optimiser
//! moments, replay buffer) and `checkpoint.json` (config + fingerprint,
//! counters, RNG state). A checkpoint written under another config is
//! rejected with the differing fields named.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::agent::Agent;
use crate::{Result, RlError};

/// File names inside a checkpoint directory.
pub const TENSORS_FILE: &str = "state.safetensors";
/// JSON part of a checkpoint.
pub const META_FILE: &str = "checkpoint.json";

#[derive(Serialize, Deserialize)]
struct Meta {
    fingerprint: String,
    config: serde_json::Value,
    agent: serde_json::Value,
    trainer: serde_json::Value,
}

/// 64-bit FNV-1a of the config's canonical JSON (keys sorted), as hex.
pub fn fingerprint(config: &serde_json::Value) -> String {
    let s = config.to_string();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Paths (dotted) where two JSON values differ, with both values.
pub fn config_diff(stored: &serde_json::Value, current: &serde_json::Value) -> Vec<String> {
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(x), Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    let null = serde_json::Value::Null;
                    walk(&p, x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null), out);
                }
            }
            _ if a != b => out.push(format!("{path}: checkpoint {a}, current {b}")),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk("", stored, current, &mut out);
    out
}

/// Writes `agent`'s full state plus trainer state to `dir`.
pub fn save(dir: &Path, agent: &dyn Agent, trainer: serde_json::Value) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| RlError::io(dir, e))?;
    let config = agent.config_json()?;
    let (bytes, state) = agent.save_state()?;
    let meta = Meta { fingerprint: fingerprint(&config), config, agent: state, trainer };
    let tp = dir.join(TENSORS_FILE);
    std::fs::write(&tp, bytes).map_err(|e| RlError::io(&tp, e))?;
    let mp = dir.join(META_FILE);
    std::fs::write(&mp, serde_json::to_vec_pretty(&meta)?).map_err(|e| RlError::io(&mp, e))?;
    Ok(())
}

/// True when `dir` holds a checkpoint.
pub fn exists(dir: &Path) -> bool {
    dir.join(META_FILE).is_file() && dir.join(TENSORS_FILE).is_file()
}

/// Restores `agent` from `dir` after checking the config matches; returns
/// the trainer state stored with it.
pub fn load(dir: &Path, agent: &mut dyn Agent) -> Result<serde_json::Value> {
    let mp = dir.join(META_FILE);
    let raw = std::fs::read(&mp).map_err(|e| RlError::io(&mp, e))?;
    let meta: Meta = serde_json::from_slice(&raw)?;
    let current = agent.config_json()?;
    if meta.fingerprint != fingerprint(&current) {
        let diff = config_diff(&meta.config, &current);
        let msg = if diff.is_empty() { "fingerprint differs".to_string() } else { diff.join("; ") };
        return Err(RlError::ConfigMismatch(msg));
    }
    let tp = dir.join(TENSORS_FILE);
    let bytes = std::fs::read(&tp).map_err(|e| RlError::io(&tp, e))?;
    agent.load_state(&bytes, &meta.agent)?;
    Ok(meta.trainer)
}
