//! What the training loop (and a learner node) needs from an algorithm.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{Result, RlError};

/// Metrics of one update round, keyed by CleanRL-style names (sorted).
pub type Metrics = BTreeMap<String, f64>;

/// One environment transition as the learner sees it.
#[derive(Clone, Copy, Debug)]
pub struct Transition<'a> {
    /// Observation the action was chosen on.
    pub obs: &'a [f32],
    /// Action sent to the env.
    pub action: &'a [f32],
    /// Reward received.
    pub reward: f32,
    /// Observation after the step.
    pub next_obs: &'a [f32],
    /// Terminal state: no bootstrapping.
    pub terminated: bool,
    /// Cut at the horizon: bootstrap through it.
    pub truncated: bool,
}

impl Transition<'_> {
    /// Checks lengths and finiteness; `step` names the offending env step.
    pub fn validate(&self, obs_dim: usize, act_dim: usize, step: u64) -> Result<()> {
        check_len("observation", self.obs, obs_dim)?;
        check_len("next observation", self.next_obs, obs_dim)?;
        check_len("action", self.action, act_dim)?;
        check_finite("observation", self.obs, step)?;
        check_finite("next observation", self.next_obs, step)?;
        check_finite("action", self.action, step)?;
        if !self.reward.is_finite() {
            return Err(RlError::NonFinite { what: "reward", step });
        }
        Ok(())
    }
}

pub(crate) fn check_len(what: &'static str, v: &[f32], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(RlError::BadLength { what, expected, found: v.len() });
    }
    Ok(())
}

pub(crate) fn check_finite(what: &'static str, v: &[f32], step: u64) -> Result<()> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(RlError::NonFinite { what, step });
    }
    Ok(())
}

/// An RL algorithm driven one env step at a time.
pub trait Agent {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Exploration action for `obs` (what to send to the env).
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>>;
    /// Exploration actions for `n` observations, row j of `obs` being env
    /// slot j's (a [`crate::VecEnv`]'s): `n × act_dim` values, row j for
    /// slot j. Each slot's transition then goes to [`Agent::observe_slot`].
    /// The default calls [`Agent::act`] row by row (so `n` = 1 is `act`);
    /// an agent whose `observe` needs what `act` kept (PPO: the log-prob and
    /// value) overrides both.
    fn act_batch(&mut self, obs: &[f32], n: usize) -> Result<Vec<f32>> {
        let o = self.obs_dim();
        check_len("observations", obs, n * o)?;
        let mut out = Vec::with_capacity(n * self.act_dim());
        for row in obs.chunks(o.max(1)).take(n) {
            out.extend(self.act(row)?);
        }
        Ok(out)
    }
    /// [`Agent::act_batch`] for the `n` slots `first..first + n` only: row j
    /// of `obs` is slot `first + j`'s. What the agent keeps for other slots'
    /// coming [`Agent::observe_slot`] stays (the overlapped training loop
    /// acts for one group of slots while the other group's step is out). The
    /// default is [`Agent::act_batch`], right for an agent that keeps nothing
    /// between `act` and `observe`; one that does (PPO) overrides it.
    fn act_slots(&mut self, obs: &[f32], first: usize, n: usize) -> Result<Vec<f32>> {
        let _ = first;
        self.act_batch(obs, n)
    }
    /// How many of the next [`Agent::observe_slot`] calls are sure to change
    /// neither the policy, nor the agent's RNG, nor what `act` does (no update
    /// is due, no schedule boundary is crossed): the overlapped training loop
    /// acts that far ahead of the transitions it has not observed yet, and
    /// does only what the one-step-at-a-time loop would do. The default, 0,
    /// never lets it.
    fn quiet_steps(&self) -> u64 {
        0
    }
    /// Records env slot `slot`'s transition (following [`Agent::act_batch`]
    /// on its observation), training when an update is due. The default is
    /// [`Agent::observe`].
    fn observe_slot(&mut self, slot: usize, tr: &Transition<'_>) -> Result<Option<Metrics>> {
        let _ = slot;
        self.observe(tr)
    }
    /// Deterministic (mean) action for evaluation.
    fn act_deterministic(&mut self, obs: &[f32], action: &mut [f32]);
    /// Records a transition (following `act` on its `obs`), training when an
    /// update is due; returns that round's metrics.
    fn observe(&mut self, tr: &Transition<'_>) -> Result<Option<Metrics>>;
    /// Env steps recorded so far.
    fn env_steps(&self) -> u64;
    /// The agent's random stream (also used by the trainer for reset seeds,
    /// so a checkpoint captures it).
    fn rng(&mut self) -> &mut ChaCha8Rng;
    /// Configuration as JSON (what a checkpoint's fingerprint covers).
    fn config_json(&self) -> Result<serde_json::Value>;
    /// Full state: tensors as safetensors bytes plus JSON (counters, RNG).
    fn save_state(&self) -> Result<(Vec<u8>, serde_json::Value)>;
    /// Restores [`Agent::save_state`] output.
    fn load_state(&mut self, tensors: &[u8], state: &serde_json::Value) -> Result<()>;
    /// The deployable policy as safetensors bytes.
    fn policy_safetensors(&self) -> Result<Vec<u8>>;
    /// Runs the gradient updates on a candle device (`crate::candle_ref::device`
    /// names them: `cpu`, `cuda[:N]`): SAC and PPO have candle updates; the
    /// default refuses.
    fn set_device(&mut self, device: &candle_core::Device) -> Result<()> {
        Err(crate::RlError::Config(format!("this learner has no candle update (device {device:?})")))
    }
}

/// Serialisable position of a ChaCha8 stream.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct RngState {
    /// Seed bytes.
    pub seed: [u8; 32],
    /// Stream id.
    pub stream: u64,
    /// Word position, as a decimal string (u128 does not fit JSON numbers).
    pub word_pos: String,
}

impl RngState {
    /// Captures `rng`'s position.
    pub fn capture(rng: &ChaCha8Rng) -> Self {
        Self { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }
    /// Rebuilds the stream at the captured position.
    pub fn restore(&self) -> Result<ChaCha8Rng> {
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        let pos: u128 = self.word_pos.parse().map_err(|_| RlError::Metadata("rng word_pos".into()))?;
        rng.set_word_pos(pos);
        Ok(rng)
    }
}
