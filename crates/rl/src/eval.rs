//! Evaluation: deterministic (mean) actions, an episode succeeds if the env's
//! success flag is true at ANY step (the paper's protocol).
//!
//! Playing a repeated episode once: with a fixed goal Meta-World resets to
//! the same state, so a deterministic policy's 50 evaluation episodes are one
//! episode 50 times. [`evaluate`] plays two episodes and compares them bit for
//! bit (every observation, reward, success flag and the length); if they are
//! identical the remaining episodes are taken to be that episode and the
//! result follows exactly; otherwise (a stochastic policy, a start drawn from
//! the seed, a driver that is not a simulator) it plays every episode. The
//! result says which (`played`).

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
    /// Episodes actually played: `episodes`, or 2 when the first two were
    /// bit-identical and the rest were taken to repeat them.
    #[serde(default)]
    pub played: usize,
}

/// One played episode, kept to compare with the next.
#[derive(Debug, Default, PartialEq)]
struct Played {
    /// Observation bits of every step, the reset observation first.
    obs_bits: Vec<u32>,
    reward_bits: Vec<u32>,
    success: bool,
    ret: f64,
    len: usize,
}

/// Runs `episodes` episodes with `policy(obs, action_out)`; episode `i` is
/// reset with seed `seed + i`. Episodes end on termination, truncation, or
/// after `max_steps` (a guard for envs that never truncate). Repeated
/// deterministic episodes are played once (module doc); use
/// [`evaluate_all`] to play every episode regardless.
pub fn evaluate(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<EvalResult> {
    evaluate_with(env, policy, episodes, seed, max_steps, true)
}

/// [`evaluate`] playing every episode.
pub fn evaluate_all(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<EvalResult> {
    evaluate_with(env, policy, episodes, seed, max_steps, false)
}

fn play(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    seed: u64,
    max_steps: usize,
    record: bool,
) -> Result<Played> {
    let mut action = vec![0.0f32; env.act_dim()];
    let mut p = Played::default();
    let mut obs = env.reset(seed).map_err(RlError::Env)?;
    if record {
        p.obs_bits.extend(obs.iter().map(|v| v.to_bits()));
    }
    for t in 0..max_steps {
        check_finite("eval observation", &obs, t as u64)?;
        policy(&obs, &mut action);
        let s = env.step(&action).map_err(RlError::Env)?;
        if !s.reward.is_finite() {
            return Err(RlError::NonFinite { what: "eval reward", step: t as u64 + 1 });
        }
        p.ret += s.reward as f64;
        p.len += 1;
        p.success |= s.success;
        if record {
            p.obs_bits.extend(s.obs.iter().map(|v| v.to_bits()));
            p.reward_bits.push(s.reward.to_bits());
        }
        obs = s.obs;
        if s.terminated || s.truncated {
            break;
        }
    }
    Ok(p)
}

fn evaluate_with(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
    dedup: bool,
) -> Result<EvalResult> {
    let (mut succ, mut ret, mut len) = (0usize, 0.0f64, 0usize);
    let mut first: Option<Played> = None;
    let mut played = 0usize;
    for ep in 0..episodes {
        let record = dedup && ep < 2 && episodes > 2;
        let p = play(env, policy, seed.wrapping_add(ep as u64), max_steps, record)?;
        played += 1;
        succ += p.success as usize;
        ret += p.ret;
        len += p.len;
        if ep == 0 && record {
            first = Some(p);
        } else if ep == 1 && record && first.as_ref() == Some(&p) {
            // Identical to the bit: the remaining episodes repeat it.
            let rest = episodes - 2;
            succ += rest * p.success as usize;
            // Summed in episode order, as playing them would.
            for _ in 0..rest {
                ret += p.ret;
            }
            len += rest * p.len;
            break;
        }
    }
    let n = episodes.max(1) as f64;
    Ok(EvalResult {
        episodes,
        success_rate: succ as f64 / n,
        mean_return: ret / n,
        mean_length: len as f64 / n,
        played,
    })
}
