//! Columnar replay buffer (one contiguous array per field) sampled into a
//! named [`Batch`], and PPO's rollout storage.

use rand::Rng;

/// A sampled minibatch, row-major per field.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Rows in the batch.
    pub len: usize,
    /// Observations `[len × obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions `[len × act_dim]`.
    pub action: Vec<f32>,
    /// Rewards `[len]`.
    pub reward: Vec<f32>,
    /// Next observations `[len × obs_dim]`.
    pub next_obs: Vec<f32>,
    /// 1.0 where the transition ended in a terminal state (truncation is 0).
    pub terminated: Vec<f32>,
}

/// Ring replay buffer with one `Vec<f32>` per field. Storage grows as it
/// fills, so a 1e6 capacity costs nothing up front.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    /// Maximum number of transitions kept.
    pub capacity: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Observations.
    pub obs: Vec<f32>,
    /// Actions.
    pub action: Vec<f32>,
    /// Rewards.
    pub reward: Vec<f32>,
    /// Next observations.
    pub next_obs: Vec<f32>,
    /// Terminal flags as 0/1.
    pub terminated: Vec<f32>,
    /// Next write position once full.
    pub cursor: usize,
}

impl ReplayBuffer {
    /// An empty buffer.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            capacity,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
            cursor: 0,
        }
    }
    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.reward.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }
    /// Drops everything (keeps the allocation).
    pub fn clear(&mut self) {
        self.obs.clear();
        self.action.clear();
        self.reward.clear();
        self.next_obs.clear();
        self.terminated.clear();
        self.cursor = 0;
    }
    /// Adds one transition (the caller has validated lengths and finiteness).
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], terminated: bool) {
        debug_assert_eq!(obs.len(), self.obs_dim);
        debug_assert_eq!(action.len(), self.act_dim);
        let t = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            self.obs.extend_from_slice(obs);
            self.action.extend_from_slice(action);
            self.reward.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.terminated.push(t);
        } else {
            let i = self.cursor;
            let (o, a) = (self.obs_dim, self.act_dim);
            self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
            self.action[i * a..(i + 1) * a].copy_from_slice(action);
            self.reward[i] = reward;
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
            self.terminated[i] = t;
            self.cursor = (i + 1) % self.capacity;
        }
    }
    /// Fills `batch` with `n` transitions drawn uniformly with replacement.
    pub fn sample_into(&self, n: usize, rng: &mut impl Rng, batch: &mut Batch) {
        assert!(!self.is_empty(), "replay buffer: sample from empty buffer");
        let (o, a) = (self.obs_dim, self.act_dim);
        batch.len = n;
        batch.obs.clear();
        batch.action.clear();
        batch.reward.clear();
        batch.next_obs.clear();
        batch.terminated.clear();
        let len = self.len();
        for _ in 0..n {
            let i = rng.random_range(0..len);
            batch.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            batch.action.extend_from_slice(&self.action[i * a..(i + 1) * a]);
            batch.reward.push(self.reward[i]);
            batch.next_obs.extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            batch.terminated.push(self.terminated[i]);
        }
    }
}

/// On-policy rollout storage for PPO: one array per field.
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    /// Observations `[n × obs_dim]`.
    pub obs: Vec<f32>,
    /// Raw (unclipped) Gaussian actions `[n × act_dim]`.
    pub action: Vec<f32>,
    /// Log-probabilities of the actions under the behaviour policy.
    pub logp: Vec<f32>,
    /// Value estimates V(obs).
    pub value: Vec<f32>,
    /// Rewards.
    pub reward: Vec<f32>,
    /// Value of the next state used for bootstrapping: V(next_obs) when the
    /// episode continues or was truncated, 0 when it terminated.
    pub next_value: Vec<f32>,
    /// 1.0 where the episode ended here (terminated or truncated): GAE stops.
    pub episode_end: Vec<f32>,
}

impl Rollout {
    /// Steps stored.
    pub fn len(&self) -> usize {
        self.reward.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }
    /// Drops all steps.
    pub fn clear(&mut self) {
        self.obs.clear();
        self.action.clear();
        self.logp.clear();
        self.value.clear();
        self.reward.clear();
        self.next_value.clear();
        self.episode_end.clear();
    }
    /// Monte-Carlo discounted returns: `R_t = r_t + gamma * R_{t+1}` inside an
    /// episode; at an episode's end (and at the rollout's last step, for an
    /// episode the rollout cut) `R_{t+1}` is `next_value[t]` (0 where the
    /// episode terminated, or ended without bootstrap).
    pub fn discounted_returns(&self, gamma: f32) -> Vec<f32> {
        let n = self.len();
        let mut ret = vec![0.0f32; n];
        let mut next = 0.0f32;
        for t in (0..n).rev() {
            let tail = if self.episode_end[t] > 0.0 || t + 1 == n { self.next_value[t] } else { next };
            next = self.reward[t] + gamma * tail;
            ret[t] = next;
        }
        ret
    }

    /// Generalised advantage estimates and returns (advantage + value).
    pub fn gae(&self, gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
        let n = self.len();
        let mut adv = vec![0.0f32; n];
        let mut last = 0.0f32;
        for t in (0..n).rev() {
            let cont = 1.0 - self.episode_end[t];
            let delta = self.reward[t] + gamma * self.next_value[t] - self.value[t];
            last = delta + gamma * lambda * cont * last;
            adv[t] = last;
        }
        let ret = adv.iter().zip(&self.value).map(|(a, v)| a + v).collect();
        (adv, ret)
    }
}
