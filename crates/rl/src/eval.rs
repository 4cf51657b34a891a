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
use crate::env::{Env, Envs, VecEnv};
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
    evaluate_with(&mut Envs::one(env), policy, episodes, seed, max_steps, true)
}

/// [`evaluate`] playing every episode.
pub fn evaluate_all(
    env: &mut dyn Env,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<EvalResult> {
    evaluate_with(&mut Envs::one(env), policy, episodes, seed, max_steps, false)
}

/// [`evaluate`] on several environments of the task: episodes are played
/// `num_envs` at a time (a batched driver then pays one exchange per step of
/// all of them). The result is the one [`evaluate`] gives on one environment
/// whenever an episode depends only on its reset seed and the policy (a
/// simulator and deterministic actions): episode `i` is reset with seed
/// `seed + i` on whichever slot plays it, and the sums run in episode order.
pub fn evaluate_vec(
    env: &mut dyn VecEnv,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<EvalResult> {
    evaluate_with(env, policy, episodes, seed, max_steps, true)
}

/// Plays episodes `eps` (up to `num_envs` at a time; episode `i` reset with
/// seed `seed + i`), returned in episode order.
fn play_many(
    env: &mut dyn VecEnv,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    eps: std::ops::Range<usize>,
    seed: u64,
    max_steps: usize,
    record: bool,
) -> Result<Vec<Played>> {
    let k = env.num_envs().max(1);
    let a = env.act_dim();
    let mut out = Vec::with_capacity(eps.len());
    let mut first = eps.start;
    while first < eps.end {
        let n = k.min(eps.end - first);
        let slots: Vec<usize> = (0..n).collect();
        let seeds: Vec<u64> = (first..first + n).map(|e| seed.wrapping_add(e as u64)).collect();
        let mut obs = env.reset(&slots, &seeds).map_err(RlError::Env)?;
        let mut played: Vec<Played> = (0..n).map(|_| Played::default()).collect();
        if record {
            for (p, o) in played.iter_mut().zip(&obs) {
                p.obs_bits.extend(o.iter().map(|v| v.to_bits()));
            }
        }
        let mut active = slots;
        let mut actions = Vec::new();
        for t in 0..max_steps {
            if active.is_empty() {
                break;
            }
            actions.clear();
            actions.resize(active.len() * a, 0.0);
            for (&s, act) in active.iter().zip(actions.chunks_mut(a)) {
                check_finite("eval observation", &obs[s], t as u64)?;
                policy(&obs[s], act);
            }
            let steps = env.step(&active, &actions).map_err(RlError::Env)?;
            let mut running = Vec::with_capacity(active.len());
            for (&s, st) in active.iter().zip(steps) {
                if !st.reward.is_finite() {
                    return Err(RlError::NonFinite { what: "eval reward", step: t as u64 + 1 });
                }
                let p = &mut played[s];
                p.ret += st.reward as f64;
                p.len += 1;
                p.success |= st.success;
                if record {
                    p.obs_bits.extend(st.obs.iter().map(|v| v.to_bits()));
                    p.reward_bits.push(st.reward.to_bits());
                }
                if !(st.terminated || st.truncated) {
                    running.push(s);
                }
                obs[s] = st.obs;
            }
            active = running;
        }
        out.extend(played);
        first += n;
    }
    Ok(out)
}

fn evaluate_with(
    env: &mut dyn VecEnv,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    episodes: usize,
    seed: u64,
    max_steps: usize,
    dedup: bool,
) -> Result<EvalResult> {
    let (mut succ, mut ret, mut len) = (0usize, 0.0f64, 0usize);
    let mut add = |p: &Played| {
        succ += p.success as usize;
        ret += p.ret;
        len += p.len;
    };
    let mut played = 0usize;
    let mut next = 0usize;
    if dedup && episodes > 2 {
        let two = play_many(env, policy, 0..2, seed, max_steps, true)?;
        played = 2;
        two.iter().for_each(&mut add);
        next = 2;
        if two[0] == two[1] {
            // Identical to the bit: the remaining episodes repeat it
            // (summed in episode order, as playing them would).
            for _ in 2..episodes {
                add(&two[1]);
            }
            next = episodes;
        }
    }
    if next < episodes {
        let rest = play_many(env, policy, next..episodes, seed, max_steps, false)?;
        played += rest.len();
        rest.iter().for_each(&mut add);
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
