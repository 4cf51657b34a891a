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
    /// Env slot of each step (a [`crate::VecEnv`]'s); empty: every step is
    /// slot 0's. Steps of several slots arrive interleaved;
    /// [`Rollout::group_by_slot`] orders them slot after slot before an update.
    pub slot: Vec<u32>,
    /// Where each slot's run of steps ends after [`Rollout::group_by_slot`]
    /// (exclusive indices, increasing); empty: one run, the whole rollout.
    /// Returns and advantages never flow across a run's end.
    pub segment_ends: Vec<usize>,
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
        self.slot.clear();
        self.segment_ends.clear();
    }
    /// Whether steps of more than one env slot are stored.
    pub fn has_slots(&self) -> bool {
        self.slot.iter().any(|&s| s != self.slot[0])
    }
    /// Orders the steps slot by slot (stable: each slot's steps keep their
    /// order) and records where each slot's run ends, so [`Rollout::gae`]
    /// and [`Rollout::discounted_returns`] see each env's steps as one
    /// contiguous stream, cut (with bootstrap) at its last stored step.
    /// Nothing changes for a one-slot rollout.
    pub fn group_by_slot(&mut self) {
        self.segment_ends.clear();
        if !self.has_slots() {
            return;
        }
        let n = self.len();
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by_key(|&i| self.slot[i]);
        let (o, a) = (self.obs.len() / n.max(1), self.action.len() / n.max(1));
        let rows = |v: &[f32], w: usize| idx.iter().flat_map(|&i| v[i * w..(i + 1) * w].iter().copied()).collect();
        self.obs = rows(&self.obs, o);
        self.action = rows(&self.action, a);
        self.logp = rows(&self.logp, 1);
        self.value = rows(&self.value, 1);
        self.reward = rows(&self.reward, 1);
        self.next_value = rows(&self.next_value, 1);
        self.episode_end = rows(&self.episode_end, 1);
        self.slot = idx.iter().map(|&i| self.slot[i]).collect();
        for t in 1..n {
            if self.slot[t] != self.slot[t - 1] {
                self.segment_ends.push(t);
            }
        }
        self.segment_ends.push(n);
    }
    /// `last[t]`: step t is the last of its run (the rollout's last step, or
    /// the end of a slot's run after [`Rollout::group_by_slot`]).
    fn run_last(&self) -> Vec<bool> {
        let n = self.len();
        let mut last = vec![false; n];
        if n > 0 {
            last[n - 1] = true;
        }
        for &e in &self.segment_ends {
            if (1..=n).contains(&e) {
                last[e - 1] = true;
            }
        }
        last
    }
    /// Monte-Carlo discounted returns: `R_t = r_t + gamma * R_{t+1}` inside an
    /// episode; at an episode's end (and at the last step of a run, the
    /// rollout's or a slot's, for an episode it cut) `R_{t+1}` is `next_value[t]` (0 where the
    /// episode terminated, or ended without bootstrap).
    pub fn discounted_returns(&self, gamma: f32) -> Vec<f32> {
        let n = self.len();
        let last = self.run_last();
        let mut ret = vec![0.0f32; n];
        let mut next = 0.0f32;
        for t in (0..n).rev() {
            let tail = if self.episode_end[t] > 0.0 || last[t] { self.next_value[t] } else { next };
            next = self.reward[t] + gamma * tail;
            ret[t] = next;
        }
        ret
    }

    /// Generalised advantage estimates and returns (advantage + value).
    pub fn gae(&self, gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
        let n = self.len();
        let run_last = self.run_last();
        let mut adv = vec![0.0f32; n];
        let mut last = 0.0f32;
        for t in (0..n).rev() {
            let cont = if run_last[t] { 0.0 } else { 1.0 - self.episode_end[t] };
            let delta = self.reward[t] + gamma * self.next_value[t] - self.value[t];
            last = delta + gamma * lambda * cont * last;
            adv[t] = last;
        }
        let ret = adv.iter().zip(&self.value).map(|(a, v)| a + v).collect();
        (adv, ret)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    /// A rollout of `n` steps of one env: made-up values, episodes of 3 steps.
    fn stream(n: usize, base: f32) -> Rollout {
        let mut r = Rollout::default();
        for t in 0..n {
            let x = base + t as f32;
            r.obs.extend_from_slice(&[x, -x]);
            r.action.push(0.1 * x);
            r.logp.push(-x);
            r.value.push(0.5 * x);
            r.reward.push(1.0 + 0.01 * x);
            r.next_value.push(0.5 * (x + 1.0));
            r.episode_end.push(if t % 3 == 2 { 1.0 } else { 0.0 });
        }
        r
    }

    /// Two envs' steps stored interleaved, grouped by slot: the returns and
    /// advantages are those of each env's stream on its own (nothing flows
    /// from one env's cut into the other's steps).
    #[test]
    fn grouped_slots_are_separate_streams() {
        let (a, b) = (stream(5, 0.0), stream(4, 100.0));
        let mut mixed = Rollout::default();
        let (mut ia, mut ib) = (0, 0);
        for k in 0..9 {
            let (src, i, slot) = if k % 2 == 0 && ia < 5 || ib >= 4 { (&a, &mut ia, 0) } else { (&b, &mut ib, 1) };
            let t = *i;
            *i += 1;
            mixed.obs.extend_from_slice(&src.obs[2 * t..2 * t + 2]);
            mixed.action.push(src.action[t]);
            mixed.logp.push(src.logp[t]);
            mixed.value.push(src.value[t]);
            mixed.reward.push(src.reward[t]);
            mixed.next_value.push(src.next_value[t]);
            mixed.episode_end.push(src.episode_end[t]);
            mixed.slot.push(slot);
        }
        assert!(mixed.has_slots());
        mixed.group_by_slot();
        assert_eq!(mixed.segment_ends, vec![5, 9]);
        let cat = |x: Vec<f32>, y: Vec<f32>| x.into_iter().chain(y).collect::<Vec<_>>();
        assert_eq!(mixed.obs, cat(a.obs.clone(), b.obs.clone()));
        assert_eq!(mixed.discounted_returns(0.9), cat(a.discounted_returns(0.9), b.discounted_returns(0.9)));
        let (ga, gb, gm) = (a.gae(0.9, 0.95), b.gae(0.9, 0.95), mixed.gae(0.9, 0.95));
        assert_eq!(gm.0, cat(ga.0, gb.0));
        assert_eq!(gm.1, cat(ga.1, gb.1));
        // Without grouping the streams would leak into each other.
        let mut flat = mixed.clone();
        flat.segment_ends.clear();
        assert_ne!(flat.discounted_returns(0.9), mixed.discounted_returns(0.9));
    }

    #[test]
    fn one_slot_is_left_as_it_is() {
        let mut r = stream(4, 0.0);
        r.slot = vec![0; 4];
        let before = r.clone();
        r.group_by_slot();
        assert!(r.segment_ends.is_empty());
        assert_eq!(r.discounted_returns(0.9), before.discounted_returns(0.9));
        assert_eq!(r.obs, before.obs);
    }
}
