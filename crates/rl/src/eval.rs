//! Evaluation: deterministic (mean) actions, an episode succeeds if the env's
//! success flag is true at ANY step (the paper's protocol).

use serde::{Deserialize, Serialize};

use crate::agent::check_finite;
use crate::env::Env;
use crate::{Result, RlError};

/// Outcome of an evaluation.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct EvalResult {
    /// Episodes run.
    pub episodes: usize,
    /// Fraction of episodes with success at any step.
    pub success_rate: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
    /// Mean episode length.
    pub mean_length: f64,
}

/// Runs `episodes` episodes with `policy(obs, action_out)`; episode `i` is
/// reset with seed `seed + i`. Episodes end on termination, truncation, or
/// after `max_steps` (a guard for envs that never truncate).
pub fn evaluate(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<EvalResult> {
    let mut action = vec![0.0f32; env.act_dim()];
    let (mut succ, mut ret, mut len) = (0usize, 0.0f64, 0usize);
    for ep in 0..episodes {
        let mut obs = env.reset(seed.wrapping_add(ep as u64)).map_err(RlError::Env)?;
        let mut success = false;
        for t in 0..max_steps {
            check_finite("eval observation", &obs, t as u64)?;
            policy(&obs, &mut action);
            let s = env.step(&action).map_err(RlError::Env)?;
            if !s.reward.is_finite() {
                return Err(RlError::NonFinite { what: "eval reward", step: t as u64 + 1 });
            }
            ret += s.reward as f64;
            len += 1;
            success |= s.success;
            obs = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
        succ += success as usize;
    }
    let n = episodes.max(1) as f64;
    Ok(EvalResult { episodes, success_rate: succ as f64 / n, mean_return: ret / n, mean_length: len as f64 / n })
}
