//! Per-task stores of states with a policy's own Gaussian outputs on them:
//! R&D's expert buffer (targets: the offline actor's (mean, log std) after
//! distilling each task) and ClonEx's behavioural-cloning buffer (targets:
//! the learner's outputs at the end of each task). Columnar per task;
//! sampling picks a task uniformly, then a state uniformly within it.

use rand::seq::index::sample;
use rand::Rng;

use crate::error::{Error, Result};

/// The states and targets of one task.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TaskStore {
    /// Index of the task in the sequence.
    pub task: usize,
    /// Policy head of the task.
    pub head: usize,
    /// `[n × obs_dim]`.
    pub obs: Vec<f32>,
    /// `[n × act_dim]` target means (before the squash).
    pub mean: Vec<f32>,
    /// `[n × act_dim]` target log stds.
    pub log_std: Vec<f32>,
}

/// A minibatch drawn from the buffer, grouped by head so each group is one
/// forward pass.
#[derive(Clone, Debug, Default)]
pub struct HeadBatch {
    /// Head of this group.
    pub head: usize,
    /// Rows in the group.
    pub n: usize,
    /// `[n × obs_dim]`.
    pub obs: Vec<f32>,
    /// `[n × act_dim]`.
    pub mean: Vec<f32>,
    /// `[n × act_dim]`.
    pub log_std: Vec<f32>,
}

/// Per-task states with Gaussian targets.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpertBuffer {
    obs_dim: usize,
    act_dim: usize,
    /// States kept per task.
    pub per_task: usize,
    /// One store per task, in the order added.
    pub tasks: Vec<TaskStore>,
}

impl ExpertBuffer {
    /// An empty buffer keeping `per_task` states per task.
    pub fn new(obs_dim: usize, act_dim: usize, per_task: usize) -> Self {
        Self { obs_dim, act_dim, per_task, tasks: Vec::new() }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// True when no task has been added.
    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }
    /// States stored in total.
    pub fn len(&self) -> usize {
        self.tasks.iter().map(|t| t.obs.len() / self.obs_dim).sum()
    }

    /// Picks which of `n_states` candidate rows a new task keeps: all of them
    /// if there are at most `per_task`, else a uniform subset (sorted).
    pub fn choose_rows(&self, n_states: usize, rng: &mut impl Rng) -> Vec<usize> {
        if n_states <= self.per_task {
            (0..n_states).collect()
        } else {
            let mut v = sample(rng, n_states, self.per_task).into_vec();
            v.sort_unstable();
            v
        }
    }

    /// Adds (or replaces) the store of task `store.task`. The three arrays
    /// must describe the same rows.
    pub fn insert(&mut self, store: TaskStore) -> Result<()> {
        let n = store.obs.len() / self.obs_dim;
        if n == 0
            || store.obs.len() != n * self.obs_dim
            || store.mean.len() != n * self.act_dim
            || store.log_std.len() != n * self.act_dim
        {
            return Err(Error::State(format!(
                "expert buffer: head {} got obs {} / mean {} / log_std {} values for obs {} act {}",
                store.head,
                store.obs.len(),
                store.mean.len(),
                store.log_std.len(),
                self.obs_dim,
                self.act_dim
            )));
        }
        if n > self.per_task {
            return Err(Error::State(format!(
                "expert buffer: {n} states for head {} > per_task {}",
                store.head, self.per_task
            )));
        }
        if store.obs.iter().chain(&store.mean).chain(&store.log_std).any(|v| !v.is_finite()) {
            return Err(Error::State(format!("expert buffer: non-finite value for head {}", store.head)));
        }
        match self.tasks.iter_mut().find(|t| t.task == store.task) {
            Some(t) => *t = store,
            None => self.tasks.push(store),
        }
        Ok(())
    }

    /// Draws `n` rows: for each, a task uniformly, then a state uniformly.
    /// Groups (one per task) come out sorted by head, then task.
    pub fn sample(&self, n: usize, rng: &mut impl Rng, out: &mut Vec<HeadBatch>) {
        out.clear();
        if self.tasks.is_empty() || n == 0 {
            return;
        }
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut order: Vec<usize> = (0..self.tasks.len()).collect();
        order.sort_by_key(|&i| (self.tasks[i].head, self.tasks[i].task));
        let mut counts = vec![0usize; self.tasks.len()];
        for _ in 0..n {
            counts[rng.random_range(0..self.tasks.len())] += 1;
        }
        for &ti in &order {
            if counts[ti] == 0 {
                continue;
            }
            let t = &self.tasks[ti];
            let rows = t.obs.len() / o;
            let mut g = HeadBatch { head: t.head, n: counts[ti], ..Default::default() };
            for _ in 0..counts[ti] {
                let r = rng.random_range(0..rows);
                g.obs.extend_from_slice(&t.obs[r * o..(r + 1) * o]);
                g.mean.extend_from_slice(&t.mean[r * a..(r + 1) * a]);
                g.log_std.extend_from_slice(&t.log_std[r * a..(r + 1) * a]);
            }
            out.push(g);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn store(head: usize, n: usize, tag: f32) -> TaskStore {
        TaskStore {
            task: head,
            head,
            obs: (0..n * 3).map(|i| tag + i as f32 / 1000.0).collect(),
            mean: vec![tag; n * 2],
            log_std: vec![-tag; n * 2],
        }
    }

    #[test]
    fn bookkeeping_and_uniform_task_sampling() {
        let mut b = ExpertBuffer::new(3, 2, 100);
        b.insert(store(0, 100, 1.0)).unwrap();
        b.insert(store(2, 10, 2.0)).unwrap(); // a small task is sampled as often as a big one
        assert_eq!(b.len(), 110);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut out = Vec::new();
        let (mut n0, mut n2) = (0usize, 0usize);
        for _ in 0..200 {
            b.sample(64, &mut rng, &mut out);
            assert_eq!(out.iter().map(|g| g.n).sum::<usize>(), 64);
            for g in &out {
                assert_eq!(g.obs.len(), g.n * 3);
                // Each row's targets belong to its head's task.
                let tag = if g.head == 0 { 1.0 } else { 2.0 };
                assert!(g.mean.iter().all(|&m| m == tag) && g.log_std.iter().all(|&l| l == -tag));
                assert!(g.obs.chunks(3).all(|r| (r[0] - tag).abs() < 0.5));
                if g.head == 0 {
                    n0 += g.n
                } else {
                    n2 += g.n
                }
            }
            assert!(out.windows(2).all(|w| w[0].head < w[1].head));
        }
        let frac = n2 as f64 / (n0 + n2) as f64;
        assert!((frac - 0.5).abs() < 0.03, "task 2 fraction {frac}");
        // Replacing a head keeps one store per head.
        b.insert(store(2, 5, 3.0)).unwrap();
        assert_eq!(b.tasks.len(), 2);
        assert_eq!(b.len(), 105);
    }

    #[test]
    fn rejects_bad_stores_and_subsamples() {
        let mut b = ExpertBuffer::new(3, 2, 4);
        assert!(b.insert(store(0, 5, 1.0)).is_err(), "more than per_task");
        let mut s = store(0, 2, 1.0);
        s.mean.pop();
        assert!(b.insert(s).is_err(), "ragged");
        let mut s = store(0, 2, 1.0);
        s.log_std[0] = f32::NAN;
        assert!(b.insert(s).is_err(), "NaN");
        assert!(b.is_empty());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let rows = b.choose_rows(10, &mut rng);
        assert_eq!(rows.len(), 4);
        assert!(rows.windows(2).all(|w| w[0] < w[1]) && rows.iter().all(|&r| r < 10));
        assert_eq!(b.choose_rows(3, &mut rng), vec![0, 1, 2]);
        let mut out = Vec::new();
        b.sample(8, &mut rng, &mut out);
        assert!(out.is_empty());
    }
}
