//! Adam over a flat parameter vector: PyTorch's `torch.optim.Adam` update
//! (1.13.1, bias-corrected, no weight decay), with PyTorch's per-parameter
//! state for the output heads of a multi-head network.
//!
//! PyTorch keeps a step count and moments per parameter tensor and skips a
//! tensor whose gradient is `None`. The official code sets every gradient to
//! `None` before each minibatch (`garage/torch/_functions.py`
//! `zero_optim_grads`) and a loss reaches only the heads it uses, so a head's
//! Adam state starts at its first gradient (when its task starts) and an
//! earlier head stays where its task left it. [`Adam::with_heads`] models
//! that: the parameters of each head form a group with its own step count,
//! everything else (the trunk, shared log stds, InFeR heads) one group that
//! every loss reaches, and [`Adam::step_heads`] updates the shared group and
//! only the heads the loss reached ([`Heads`]).

use std::ops::Range;

use serde::{Deserialize, Serialize};

/// Adam hyperparameters.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator epsilon.
    pub eps: f32,
}

impl AdamConfig {
    /// PyTorch's defaults with learning rate `lr`.
    pub fn with_lr(lr: f32) -> Self {
        Self { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

/// The output heads one loss reached (in PyTorch: the heads whose parameters
/// got a gradient): the current task's head, plus whatever a regulariser
/// reaches (BC: the heads of the stored tasks it sampled; EWC: every head).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Heads(Vec<bool>);

impl Heads {
    /// No head.
    pub fn none() -> Self {
        Self(Vec::new())
    }

    /// Only head `head`.
    pub fn only(head: usize) -> Self {
        let mut h = Self::none();
        h.add(head);
        h
    }

    /// Every one of `n` heads.
    pub fn all(n: usize) -> Self {
        Self(vec![true; n])
    }

    /// Forgets every head (keeps the allocation).
    pub fn clear(&mut self) {
        self.0.fill(false);
    }

    /// Marks head `head` as reached.
    pub fn add(&mut self, head: usize) {
        if self.0.len() <= head {
            self.0.resize(head + 1, false);
        }
        self.0[head] = true;
    }

    /// Marks every one of `n` heads as reached.
    pub fn add_all(&mut self, n: usize) {
        if self.0.len() < n {
            self.0.resize(n, false);
        }
        self.0[..n].fill(true);
    }

    /// Whether head `head` was reached.
    pub fn contains(&self, head: usize) -> bool {
        self.0.get(head).copied().unwrap_or(false)
    }
}

/// What a range of the parameter vector belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// Reached by every loss (a single-head network is all `Shared`).
    Shared,
    /// Output head `k` of a multi-head network.
    Head(usize),
}

/// Adam state for one parameter vector.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Hyperparameters.
    pub cfg: AdamConfig,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken by the shared group (every step; for a network without
    /// head groups, the step count).
    pub t: u64,
    /// Steps taken by each head's group (PyTorch's per-parameter `step`);
    /// empty without head groups.
    pub head_t: Vec<u64>,
    /// The vector split into groups: consecutive ranges covering `0..n`.
    segments: Vec<(Range<usize>, Group)>,
}

impl Adam {
    /// Fresh state for `n` parameters, all in one group.
    pub fn new(cfg: AdamConfig, n: usize) -> Self {
        Self { cfg, m: vec![0.0; n], v: vec![0.0; n], t: 0, head_t: Vec::new(), segments: vec![(0..n, Group::Shared)] }
    }

    /// Fresh state for `n` parameters where `heads[k]` are the ranges only
    /// head `k` uses (disjoint, inside `0..n`); the rest is shared.
    pub fn with_heads(cfg: AdamConfig, n: usize, heads: &[Vec<Range<usize>>]) -> Self {
        let mut owned: Vec<(Range<usize>, Group)> = heads
            .iter()
            .enumerate()
            .flat_map(|(k, rs)| rs.iter().filter(|r| !r.is_empty()).map(move |r| (r.clone(), Group::Head(k))))
            .collect();
        owned.sort_by_key(|(r, _)| r.start);
        let mut segments = Vec::with_capacity(2 * owned.len() + 1);
        let mut at = 0;
        for (r, g) in owned {
            assert!(r.start >= at && r.end <= n, "adam: head ranges overlap or leave 0..{n}");
            if r.start > at {
                segments.push((at..r.start, Group::Shared));
            }
            at = r.end;
            segments.push((r, g));
        }
        if at < n || segments.is_empty() {
            segments.push((at..n, Group::Shared));
        }
        Self { cfg, m: vec![0.0; n], v: vec![0.0; n], t: 0, head_t: vec![0; heads.len()], segments }
    }

    /// The groups, as consecutive ranges covering the vector.
    pub fn segments(&self) -> &[(Range<usize>, Group)] {
        &self.segments
    }

    /// The step count of group `g`.
    pub fn steps(&self, g: Group) -> u64 {
        match g {
            Group::Shared => self.t,
            Group::Head(k) => self.head_t[k],
        }
    }

    /// Zeroes the moments and step counts (a fresh optimiser).
    pub fn reset(&mut self) {
        self.m.fill(0.0);
        self.v.fill(0.0);
        self.t = 0;
        self.head_t.fill(0);
    }

    /// Restores step counts saved without head groups' own (checkpoints
    /// from before them): every head had taken every step, `t`.
    pub fn set_head_steps_or_shared(&mut self, head_t: Option<Vec<u64>>) -> crate::Result<()> {
        match head_t {
            Some(h) if h.len() == self.head_t.len() => self.head_t = h,
            Some(h) => {
                return Err(crate::RlError::Config(format!(
                    "adam: {} head step counts for {} heads",
                    h.len(),
                    self.head_t.len()
                )))
            }
            None => self.head_t.fill(self.t),
        }
        Ok(())
    }

    /// One update of every group with `grads` (a loss that reaches every
    /// parameter, or a network without head groups).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        self.step_where(params, grads, |_| true);
    }

    /// One update of the shared group and of the heads in `heads`; the
    /// other heads' parameters, moments and step counts stay as they are.
    pub fn step_heads(&mut self, params: &mut [f32], grads: &[f32], heads: &Heads) {
        self.step_where(params, grads, |k| heads.contains(k));
    }

    fn step_where(&mut self, params: &mut [f32], grads: &[f32], reached: impl Fn(usize) -> bool) {
        assert_eq!(params.len(), self.m.len(), "adam: parameter length");
        assert_eq!(grads.len(), self.m.len(), "adam: gradient length");
        self.t += 1;
        for (k, t) in self.head_t.iter_mut().enumerate() {
            if reached(k) {
                *t += 1;
            }
        }
        let cfg = self.cfg;
        for (r, g) in &self.segments {
            let t = match *g {
                Group::Shared => self.t,
                Group::Head(k) if reached(k) => self.head_t[k],
                Group::Head(_) => continue,
            };
            let r = r.clone();
            update(cfg, t, &mut params[r.clone()], &grads[r.clone()], &mut self.m[r.clone()], &mut self.v[r]);
        }
    }
}

/// The bias-corrected factors of step `t`: (`lr / (1 - beta1^t)`, `sqrt(1 - beta2^t)`).
pub(crate) fn corrections(cfg: AdamConfig, t: u64) -> (f32, f32) {
    let bc1 = 1.0 - cfg.beta1.powi(t.min(i32::MAX as u64) as i32);
    let bc2 = 1.0 - cfg.beta2.powi(t.min(i32::MAX as u64) as i32);
    (cfg.lr / bc1, bc2.sqrt())
}

/// PyTorch's Adam update of one group at its step `t`.
fn update(cfg: AdamConfig, t: u64, params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32]) {
    let AdamConfig { beta1, beta2, eps, .. } = cfg;
    let (step, bc2_sqrt) = corrections(cfg, t);
    for (((p, g), m), v) in params.iter_mut().zip(grads).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m = beta1 * *m + (1.0 - beta1) * g;
        *v = beta2 * *v + (1.0 - beta2) * g * g;
        *p -= step * *m / ((*v).sqrt() / bc2_sqrt + eps);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    /// PyTorch 1.13.1's Adam on one tensor, written from its documentation
    /// (`torch/optim/adam.py`, `_single_tensor_adam`), in f64.
    fn torch_adam(lr: f64, grads: &[Vec<f64>], p0: &[f64]) -> Vec<f64> {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
        let mut p = p0.to_vec();
        let (mut m, mut v) = (vec![0.0; p.len()], vec![0.0; p.len()]);
        for (t, g) in grads.iter().enumerate() {
            let t = (t + 1) as i32;
            for i in 0..p.len() {
                m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                let denom = v[i].sqrt() / (1.0 - b2.powi(t)).sqrt() + eps;
                p[i] -= lr / (1.0 - b1.powi(t)) * m[i] / denom;
            }
        }
        p
    }

    #[test]
    fn a_head_starts_its_state_at_its_first_gradient_and_others_stay() {
        // A trunk of 2 parameters and two heads of 2: head 0 is trained for
        // 50 steps, then head 1 for 50 (the trunk every step).
        let heads = vec![vec![2..4], vec![4..6]];
        let mut opt = Adam::with_heads(AdamConfig::with_lr(0.01), 6, &heads);
        let mut p = vec![0.5f32, -0.5, 1.0, 2.0, -1.0, 0.25];
        let g = |s: usize, i: usize| ((s * 7 + i * 3) % 5) as f64 * 0.1 - 0.2;
        let mut trunk_g = Vec::new();
        let (mut h0_g, mut h1_g) = (Vec::new(), Vec::new());
        let mut head0_after_task = Vec::new();
        for s in 0..100 {
            let task = s / 50;
            let mut grads = vec![0.0f32; 6];
            for (i, gi) in grads.iter_mut().enumerate() {
                let on = i < 2 || (2 + 2 * task..4 + 2 * task).contains(&i);
                if on {
                    *gi = g(s, i) as f32;
                }
            }
            trunk_g.push(vec![g(s, 0), g(s, 1)]);
            if task == 0 {
                h0_g.push(vec![g(s, 2), g(s, 3)]);
            } else {
                h1_g.push(vec![g(s, 4), g(s, 5)]);
            }
            opt.step_heads(&mut p, &grads, &Heads::only(task));
            if s == 49 {
                head0_after_task = p[2..4].to_vec();
            }
        }
        assert_eq!((opt.t, opt.head_t.clone()), (100, vec![50, 50]));
        let close = |ours: &[f32], want: &[f64]| {
            for (a, b) in ours.iter().zip(want) {
                assert!((f64::from(*a) - b).abs() < 1e-5, "{ours:?} vs {want:?}");
            }
        };
        close(&p[..2], &torch_adam(0.01, &trunk_g, &[0.5, -0.5]));
        close(&p[2..4], &torch_adam(0.01, &h0_g, &[1.0, 2.0]));
        // Head 1's first step is PyTorch's FIRST step (lr times the sign), not the 51st.
        close(&p[4..6], &torch_adam(0.01, &h1_g, &[-1.0, 0.25]));
        assert_eq!(p[2..4], head0_after_task[..], "head 0 does not move after its task");
    }

    #[test]
    fn without_heads_and_with_every_head_reached_it_is_one_adam() {
        let heads = vec![vec![1..3], vec![3..5]];
        let (mut a, mut b) =
            (Adam::new(AdamConfig::with_lr(0.003), 6), Adam::with_heads(AdamConfig::with_lr(0.003), 6, &heads));
        let (mut pa, mut pb) = (vec![0.1f32; 6], vec![0.1f32; 6]);
        for s in 0..20 {
            let g: Vec<f32> = (0..6).map(|i| ((s + i) % 4) as f32 - 1.5).collect();
            a.step(&mut pa, &g);
            if s % 2 == 0 {
                b.step(&mut pb, &g);
            } else {
                b.step_heads(&mut pb, &g, &Heads::all(2));
            }
        }
        assert_eq!(pa, pb, "bit-identical when every head is reached");
        assert_eq!(b.head_t, vec![20, 20]);
        assert_eq!(b.segments().len(), 4);
        b.reset();
        assert_eq!((b.t, b.head_t.clone()), (0, vec![0, 0]));
        b.set_head_steps_or_shared(None).unwrap();
        assert!(b.set_head_steps_or_shared(Some(vec![1])).is_err());
    }
}
