//! Soft Actor-Critic as in the paper's code: multi-head tanh-Gaussian actor,
//! twin Q critics with Polyak targets, auto-tuned entropy temperature, UTD 1
//! in rounds (collect N steps, then N updates). Reads in the paper's order:
//! critic targets, critic step, actor step, temperature step, target update.

use std::collections::BTreeMap;

use crate::math::StandardNormal;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::actor::{Actor, ActorSpec, Sampled};
use crate::agent::{Agent, Metrics, RngState, Transition};
use crate::buffer::{Batch, ReplayBuffer};
use crate::candle_ref::OnDevice;
use crate::candle_sac::{self, CandleSac};
use crate::linalg::{concat_cols, resize};
use crate::nn::{infer_mse, polyak, InitScheme, Mlp, MlpConfig, ParamSpec, Tape};
use crate::optim::{Adam, AdamConfig};
use crate::policy::{ActorLateral, PolicyRegularizer};
use crate::weights::{self, vector_spec, Group, Loaded, NetPart};
use crate::{Result, RlError};

/// SAC hyperparameters (defaults: the paper's code, FACTS.md section 1).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Actor trunk (paper: 256x256 ReLU).
    pub actor: MlpConfig,
    /// Critic trunk (paper: 256x256 ReLU).
    pub critic: MlpConfig,
    /// Number of actor heads, one per task (multi-head actor).
    pub n_heads: usize,
    /// Actor learning rate (Adam).
    pub actor_lr: f32,
    /// Critic learning rate (Adam).
    pub critic_lr: f32,
    /// Temperature learning rate (Adam on log alpha).
    pub alpha_lr: f32,
    /// Discount.
    pub gamma: f32,
    /// Polyak coefficient for the target critics.
    pub tau: f32,
    /// Minibatch size.
    pub batch_size: usize,
    /// Replay capacity (cleared at each task in the paper's protocol).
    pub buffer_size: usize,
    /// Env steps collected before the first update.
    pub warmup_steps: u64,
    /// Warm-up actions uniform in [-1, 1] instead of from the policy (paper: policy).
    pub warmup_random_actions: bool,
    /// Env steps per collect/update round (paper: 500 steps then 500 updates).
    pub update_every_steps: u64,
    /// Gradient updates per env step (update-to-data ratio).
    pub utd_ratio: f32,
    /// Actor (and temperature) step every this many critic steps.
    pub policy_frequency: u64,
    /// Target-network Polyak update every this many critic steps.
    pub target_frequency: u64,
    /// Learn the entropy temperature.
    pub autotune_alpha: bool,
    /// Initial log alpha (also the value it is reset to per task).
    pub initial_log_alpha: f32,
    /// Target entropy; `None` means `-act_dim` (= -4 on Meta-World).
    pub target_entropy: Option<f32>,
    /// Lower clip of the actor's log std.
    pub log_std_min: f32,
    /// Upper clip of the actor's log std.
    pub log_std_max: f32,
    /// InFeR: targets are this multiple of the initial network's aux outputs.
    pub infer_scale: f32,
    /// InFeR: weight of the auxiliary MSE loss.
    pub infer_weight: f32,
    /// Initial actor weights (paper: Xavier uniform, zero biases).
    pub actor_init: InitScheme,
    /// Initial critic weights (paper: Xavier normal, zero biases: garage's
    /// MLPModule default, which the paper's critics get).
    pub critic_init: InitScheme,
    /// At a task change, copy the online critics into the target critics
    /// (paper: yes, sac.py task_change).
    pub resync_targets_on_task: bool,
    /// Include the replay buffer in checkpoints (needed for exact resume and
    /// for distillation from the buffer).
    pub checkpoint_buffer: bool,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            actor: MlpConfig::relu(&[256, 256]),
            critic: MlpConfig::relu(&[256, 256]),
            n_heads: 1,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            gamma: 0.99,
            tau: 5e-3,
            batch_size: 64,
            buffer_size: 1_000_000,
            warmup_steps: 10_000,
            warmup_random_actions: false,
            update_every_steps: 500,
            utd_ratio: 1.0,
            policy_frequency: 1,
            target_frequency: 1,
            autotune_alpha: true,
            initial_log_alpha: 0.0,
            target_entropy: Some(-4.0),
            log_std_min: -20.0,
            log_std_max: 2.0,
            infer_scale: 10.0,
            infer_weight: 1.0,
            actor_init: InitScheme::XavierUniform,
            critic_init: InitScheme::XavierNormal,
            resync_targets_on_task: true,
            checkpoint_buffer: true,
        }
    }
}

/// Losses and diagnostics of one SAC update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacStats {
    /// MSE of critic 1.
    pub qf1_loss: f32,
    /// MSE of critic 2.
    pub qf2_loss: f32,
    /// Mean Q1 on the batch.
    pub qf1_values: f32,
    /// Mean Q2 on the batch.
    pub qf2_values: f32,
    /// Actor loss (NaN-free 0 when the actor did not step).
    pub actor_loss: f32,
    /// Temperature.
    pub alpha: f32,
    /// Temperature loss.
    pub alpha_loss: f32,
    /// Mean log pi of the fresh actions.
    pub log_pi: f32,
    /// InFeR losses (actor + critics), 0 when off.
    pub infer_loss: f32,
    /// Loss of the continual-learning regulariser on the actor, 0 when none.
    pub reg_loss: f32,
}

#[derive(Debug, Default)]
struct Scratch {
    batch: Batch,
    x: Vec<f32>,
    y: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
    dx1: Vec<f32>,
    dx2: Vec<f32>,
    d_mean: Vec<f32>,
    d_ls: Vec<f32>,
    d_aux: Vec<f32>,
    d_pre: Vec<Vec<f32>>,
    eps: Vec<f32>,
    s: Sampled,
    t1: Tape,
    t2: Tape,
    t_init: Tape,
    /// The heads the last actor step reached.
    reached: crate::Heads,
}

/// A SAC learner.
#[derive(Debug)]
pub struct Sac {
    /// Hyperparameters.
    pub cfg: SacConfig,
    obs_dim: usize,
    act_dim: usize,
    /// The policy.
    pub actor: Actor,
    /// Q network layout (shared by both critics and their targets).
    pub qnet: Mlp,
    /// Critic 1 parameters.
    pub q1: Vec<f32>,
    /// Critic 2 parameters.
    pub q2: Vec<f32>,
    /// Target critic 1.
    pub q1_targ: Vec<f32>,
    /// Target critic 2.
    pub q2_targ: Vec<f32>,
    /// Frozen initial parameters for InFeR targets (actor, q1, q2).
    infer_init: Option<(Vec<f32>, Vec<f32>, Vec<f32>)>,
    /// log of the entropy temperature.
    pub log_alpha: Vec<f32>,
    actor_opt: Adam,
    q1_opt: Adam,
    q2_opt: Adam,
    alpha_opt: Adam,
    g_actor: Vec<f32>,
    g_q1: Vec<f32>,
    g_q2: Vec<f32>,
    /// Replay buffer.
    pub buffer: ReplayBuffer,
    rng: ChaCha8Rng,
    /// Current task (actor head).
    pub task: usize,
    /// Env steps recorded.
    pub env_steps: u64,
    /// Gradient updates done.
    pub updates: u64,
    /// Env-step count when the current task started (warm-up is per task).
    pub task_start_steps: u64,
    /// Extra actor loss term of a continual-learning method (EWC, BC, ...),
    /// added at every actor step; not part of checkpoints (its owner rebuilds it).
    pub regularizer: Option<Box<dyn PolicyRegularizer>>,
    /// Lateral inputs on the actor-loss path (P&C's adaptors); not
    /// checkpointed (its owner keeps it).
    pub lateral: Option<Box<dyn ActorLateral>>,
    /// Where the gradient updates run when not on the fused CPU kernels
    /// ([`Sac::set_device`]).
    candle: Option<OnDevice<CandleSac>>,
    sc: Scratch,
}

impl Sac {
    /// A fresh learner for an env with these dimensions.
    pub fn new(cfg: SacConfig, obs_dim: usize, act_dim: usize, seed: u64) -> Result<Self> {
        if cfg.batch_size == 0 || cfg.update_every_steps == 0 || cfg.policy_frequency == 0 || cfg.target_frequency == 0
        {
            return Err(RlError::Config(
                "sac: batch_size, update_every_steps, policy/target frequency must be > 0".into(),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let spec = ActorSpec {
            obs_dim,
            act_dim,
            n_heads: cfg.n_heads,
            mlp: cfg.actor.clone(),
            log_std_min: cfg.log_std_min,
            log_std_max: cfg.log_std_max,
        };
        let mut actor = Actor::new(spec, &mut rng)?;
        // The head is [mean | log std]: garage's two linear layers (fan-out act_dim each).
        actor.params = actor.net.init_with(&mut rng, cfg.actor_init, 2);
        let qnet = Mlp::new(obs_dim + act_dim, 1, 1, &cfg.critic)?;
        let q1 = qnet.init_with(&mut rng, cfg.critic_init, 1);
        let q2 = qnet.init_with(&mut rng, cfg.critic_init, 1);
        let infer_init = (cfg.actor.infer_heads > 0 || cfg.critic.infer_heads > 0)
            .then(|| (actor.params.clone(), q1.clone(), q2.clone()));
        let na = actor.net.n_params();
        let nq = qnet.n_params();
        Ok(Self {
            obs_dim,
            act_dim,
            actor_opt: Adam::with_heads(AdamConfig::with_lr(cfg.actor_lr), na, &actor.net.head_ranges()),
            q1_opt: Adam::new(AdamConfig::with_lr(cfg.critic_lr), nq),
            q2_opt: Adam::new(AdamConfig::with_lr(cfg.critic_lr), nq),
            alpha_opt: Adam::new(AdamConfig::with_lr(cfg.alpha_lr), 1),
            g_actor: vec![0.0; na],
            g_q1: vec![0.0; nq],
            g_q2: vec![0.0; nq],
            buffer: ReplayBuffer::new(cfg.buffer_size, obs_dim, act_dim),
            log_alpha: vec![cfg.initial_log_alpha],
            q1_targ: q1.clone(),
            q2_targ: q2.clone(),
            actor,
            qnet,
            q1,
            q2,
            infer_init,
            rng,
            task: 0,
            env_steps: 0,
            updates: 0,
            task_start_steps: 0,
            regularizer: None,
            lateral: None,
            candle: None,
            sc: Scratch::default(),
            cfg,
        })
    }

    /// Current temperature.
    pub fn alpha(&self) -> f32 {
        crate::math::exp(self.log_alpha[0])
    }

    fn target_entropy(&self) -> f32 {
        self.cfg.target_entropy.unwrap_or(-(self.act_dim as f32))
    }

    /// Adam step counts of (actor, critic 1, critic 2, temperature): the
    /// first three carry across tasks, the last restarts at every task.
    pub fn optimizer_steps(&self) -> [u64; 4] {
        [self.actor_opt.t, self.q1_opt.t, self.q2_opt.t, self.alpha_opt.t]
    }

    /// Switches to task `task` (the paper's sac.py task_change): head, alpha and
    /// its Adam reset, buffer cleared, target critics re-synced to the online
    /// critics; actor and critic Adam state kept. Networks are kept
    /// (fine-tuning) unless the caller rebuilds.
    pub fn set_task(&mut self, task: usize) -> Result<()> {
        if task >= self.cfg.n_heads {
            return Err(RlError::Config(format!("task {task} >= n_heads {}", self.cfg.n_heads)));
        }
        self.task = task;
        self.task_start_steps = self.env_steps;
        self.log_alpha[0] = self.cfg.initial_log_alpha;
        self.alpha_opt.reset();
        self.buffer.clear();
        if self.cfg.resync_targets_on_task {
            self.q1_targ.copy_from_slice(&self.q1);
            self.q2_targ.copy_from_slice(&self.q2);
        }
        self.invalidate_device();
        Ok(())
    }

    /// Runs the gradient updates on a candle device (`Some`: candle's CPU
    /// backend, or a GPU with the `cuda` feature; see [`crate::candle_sac`])
    /// or on the fused CPU kernels (`None`, the default). Minibatches, noise,
    /// the temperature and the replay buffer stay on the host, and after every
    /// [`Sac::update`] and every round of updates in `observe` the host's
    /// networks and optimiser moments hold the device's (one transfer), so
    /// acting, checkpoints and weights work as before. The candle path has
    /// plain SAC's losses only: InFeR heads, a regulariser or lateral inputs
    /// are refused.
    pub fn set_device(&mut self, device: Option<candle_core::Device>) -> Result<()> {
        let supported = self.check_candle_supported();
        OnDevice::select(&mut self.candle, device, || supported)
    }

    /// The candle device of the updates, `None` on the fused CPU kernels.
    pub fn device(&self) -> Option<&candle_core::Device> {
        self.candle.as_ref().map(|c| &c.device)
    }

    /// Code that changes the host's networks or optimisers outside
    /// [`Sac::update`] (its own loads and task switches do) calls this so the
    /// next update copies them to the device again.
    pub fn invalidate_device(&mut self) {
        OnDevice::invalidate_slot(&mut self.candle);
    }

    fn check_candle_supported(&self) -> Result<()> {
        let unsupported = [
            (self.infer_init.is_some(), "InFeR heads"),
            (self.regularizer.is_some(), "a continual-learning regulariser"),
            (self.lateral.is_some(), "lateral inputs (P&C)"),
        ];
        match unsupported.iter().find(|(on, _)| *on) {
            Some((_, what)) => Err(RlError::Config(format!(
                "sac: the candle update has plain SAC's losses only, not {what}; use the fused CPU kernels"
            ))),
            None => Ok(()),
        }
    }

    /// [`Sac::update`] on the candle device: the same draws from the host RNG
    /// in the same order, the same temperature step on the host.
    fn update_candle(&mut self, sync_host: bool) -> Result<SacStats> {
        self.check_candle_supported()?;
        let b = self.cfg.batch_size;
        let a = self.act_dim;
        let mut sc = std::mem::take(&mut self.sc);
        self.buffer.sample_into(b, &mut self.rng, &mut sc.batch);
        fill_normal(&mut self.rng, &mut sc.eps, b * a);
        let actor_step = (self.updates + 1) % self.cfg.policy_frequency == 0;
        let mut eps_actor = std::mem::take(&mut sc.s.eps);
        if actor_step {
            fill_normal(&mut self.rng, &mut eps_actor, b * a);
        }
        let alpha = self.alpha();
        let inputs = candle_sac::UpdateInputs {
            batch: &sc.batch,
            task: self.task,
            alpha,
            gamma: self.cfg.gamma,
            eps_next: &sc.eps,
            eps_actor: actor_step.then_some(eps_actor.as_slice()),
            tau: ((self.updates + 1) % self.cfg.target_frequency == 0).then_some(self.cfg.tau),
        };
        let mut host = candle_sac::HostSac {
            actor: &mut self.actor,
            actor_opt: &mut self.actor_opt,
            qnet: &self.qnet,
            critics: [
                (&mut self.q1, &mut self.q1_targ, &mut self.q1_opt),
                (&mut self.q2, &mut self.q2_targ, &mut self.q2_opt),
            ],
        };
        let on = self.candle.as_mut().expect("update_candle without a device");
        let r = on.get_or_build(|d| CandleSac::from_host(&host, d)).and_then(|dev| {
            let r = dev.update(&inputs)?;
            if sync_host {
                dev.to_host(&mut host)?;
            }
            Ok(r)
        });
        sc.s.eps = eps_actor;
        self.sc = sc;
        let r = r?;
        self.updates += 1;
        let mut st = SacStats {
            alpha,
            qf1_loss: r.q_loss[0],
            qf2_loss: r.q_loss[1],
            qf1_values: r.q_values[0],
            qf2_values: r.q_values[1],
            ..Default::default()
        };
        if let Some((loss, log_pi)) = r.actor {
            (st.actor_loss, st.log_pi) = (loss, log_pi);
            if self.cfg.autotune_alpha {
                self.alpha_step(&mut st);
            }
        }
        self.check_finite(&st)?;
        Ok(st)
    }

    /// Temperature step: minimise -log_alpha * (log pi + target_entropy).
    fn alpha_step(&mut self, st: &mut SacStats) {
        let m = st.log_pi + self.target_entropy();
        st.alpha_loss = -self.log_alpha[0] * m;
        self.alpha_opt.step(&mut self.log_alpha, &[-m]);
    }

    /// Loads the networks (actor, both critics and both target critics) of a
    /// state file written by [`Agent::save_state`] and nothing else: the
    /// optimisers, temperature, buffer, counters and RNG stay this agent's own.
    /// This is how the two-task study starts its second task from the first
    /// task's run (the official `load_model` into a new process). Shapes must
    /// match; on an error nothing is changed.
    pub fn load_networks(&mut self, tensors: &[u8]) -> Result<()> {
        let l = Loaded::parse(tensors)?;
        let a = self.actor.net.specs().to_vec();
        let q = self.qnet.specs().to_vec();
        l.fill(&mut self.load_groups(&a, &q, false), false)?;
        self.invalidate_device();
        Ok(())
    }

    /// The parameters of `part` (a partial reset writes them back after
    /// [`Sac::load_networks`]); SAC has no log-std parameters of its own.
    pub fn part_mut(&mut self, part: NetPart) -> Result<Vec<&mut [f32]>> {
        Ok(match part {
            NetPart::Actor => vec![&mut self.actor.params[..]],
            NetPart::Critic => vec![&mut self.q1[..], &mut self.q2[..], &mut self.q1_targ[..], &mut self.q2_targ[..]],
            NetPart::LogStd => {
                return Err(RlError::Config(
                    "sac: no log-std parameters (the actor's heads output it); reset the actor instead".into(),
                ))
            }
        })
    }

    /// The tensor groups a state file is loaded into, as (prefix, specs,
    /// destination): the five networks (actor, both critics, both target
    /// critics), then with `everything` the optimiser moments and InFeR's
    /// frozen initial networks. One list for [`Sac::load_networks`] and
    /// [`Agent::load_state`]; `Loaded::fill` checks every group before it
    /// writes any. `a` and `q` are the actor's and the critics' specs.
    fn load_groups<'a>(
        &'a mut self,
        a: &'a [ParamSpec],
        q: &'a [ParamSpec],
        everything: bool,
    ) -> Vec<(&'static str, &'a [ParamSpec], &'a mut [f32])> {
        let mut groups: Vec<(&str, &[ParamSpec], &mut [f32])> = vec![
            ("actor", a, &mut self.actor.params),
            ("qf1", q, &mut self.q1),
            ("qf2", q, &mut self.q2),
            ("qf1_target", q, &mut self.q1_targ),
            ("qf2_target", q, &mut self.q2_targ),
        ];
        if everything {
            groups.extend([
                ("opt.actor.m", a, self.actor_opt.m.as_mut_slice()),
                ("opt.actor.v", a, &mut self.actor_opt.v),
                ("opt.qf1.m", q, &mut self.q1_opt.m),
                ("opt.qf1.v", q, &mut self.q1_opt.v),
                ("opt.qf2.m", q, &mut self.q2_opt.m),
                ("opt.qf2.v", q, &mut self.q2_opt.v),
            ]);
            if let Some((a0, q10, q20)) = &mut self.infer_init {
                groups.push(("infer_init.actor", a, a0));
                groups.push(("infer_init.qf1", q, q10));
                groups.push(("infer_init.qf2", q, q20));
            }
        }
        groups
    }

    /// One gradient update on a minibatch from the buffer.
    pub fn update(&mut self) -> Result<SacStats> {
        self.update_then(true)
    }

    /// [`Sac::update`]; on a candle device the host's copy of the networks is
    /// brought up to date only with `sync_host` (a round of updates copies
    /// once, after its last).
    fn update_then(&mut self, sync_host: bool) -> Result<SacStats> {
        if self.candle.is_some() {
            return self.update_candle(sync_host);
        }
        let b = self.cfg.batch_size;
        let (o, a) = (self.obs_dim, self.act_dim);
        let task = self.task;
        let gamma = self.cfg.gamma;
        let mut sc = std::mem::take(&mut self.sc);
        self.buffer.sample_into(b, &mut self.rng, &mut sc.batch);
        let mut st = SacStats { alpha: self.alpha(), ..Default::default() };
        let alpha = st.alpha;

        // Critic targets: y = r + gamma (1 - done) (min Q_targ(s', a') - alpha log pi(a'|s')).
        self.actor.gaussian(&sc.batch.next_obs, b, task);
        fill_normal(&mut self.rng, &mut sc.eps, b * a);
        self.actor.squash(&sc.eps, &mut sc.s);
        concat_cols(&sc.batch.next_obs, o, &sc.s.action, a, b, &mut sc.x);
        self.qnet.forward(&self.q1_targ, &sc.x, b, 0, &mut sc.t1);
        self.qnet.forward(&self.q2_targ, &sc.x, b, 0, &mut sc.t2);
        resize(&mut sc.y, b);
        for i in 0..b {
            let next_v = sc.t1.out[i].min(sc.t2.out[i]) - alpha * sc.s.logp[i];
            sc.y[i] = sc.batch.reward[i] + gamma * (1.0 - sc.batch.terminated[i]) * next_v;
        }

        // Critic step: MSE of each critic against y.
        concat_cols(&sc.batch.obs, o, &sc.batch.action, a, b, &mut sc.x);
        self.sc = sc;
        for which in 0..2 {
            let (loss, mean_q, infer) = self.critic_loss_grad(which)?;
            st.infer_loss += infer;
            if which == 0 {
                self.q1_opt.step(&mut self.q1, &self.g_q1);
                (st.qf1_loss, st.qf1_values) = (loss - infer, mean_q);
            } else {
                self.q2_opt.step(&mut self.q2, &self.g_q2);
                (st.qf2_loss, st.qf2_values) = (loss - infer, mean_q);
            }
        }

        self.updates += 1;
        if self.updates % self.cfg.policy_frequency == 0 {
            // Actor step: minimise E[alpha log pi(a|s) - min Q(s, a)], a ~ pi(s) reparameterised.
            let mut eps = std::mem::take(&mut self.sc.eps);
            fill_normal(&mut self.rng, &mut eps, b * a);
            let obs = std::mem::take(&mut self.sc.batch.obs);
            let r = self.actor_loss_grad(&obs, b, &eps, alpha);
            self.sc.batch.obs = obs;
            self.sc.eps = eps;
            let (loss, log_pi, infer) = r?;
            st.actor_loss = loss - infer;
            st.log_pi = log_pi;
            st.infer_loss += infer;
            // The actor loss reaches the task's head (and the InFeR heads, which
            // are shared); a regulariser may reach more.
            let mut reached = std::mem::take(&mut self.sc.reached);
            reached.clear();
            reached.add(self.task);
            if let Some(reg) = self.regularizer.as_mut() {
                st.reg_loss = reg.add_loss_grad(&mut self.actor, &mut self.g_actor, &mut reached, &mut self.rng)?;
            }
            self.actor_opt.step_heads(&mut self.actor.params, &self.g_actor, &reached);
            self.sc.reached = reached;
            if let Some(l) = self.lateral.as_mut() {
                l.step()?;
            }

            if self.cfg.autotune_alpha {
                self.alpha_step(&mut st);
            }
        }

        if self.updates % self.cfg.target_frequency == 0 {
            polyak(&mut self.q1_targ, &self.q1, self.cfg.tau);
            polyak(&mut self.q2_targ, &self.q2, self.cfg.tau);
        }
        self.check_finite(&st)?;
        Ok(st)
    }

    /// A diverged update (a NaN or infinite loss or temperature) is an error.
    fn check_finite(&self, st: &SacStats) -> Result<()> {
        for (what, v) in [
            ("qf1_loss", st.qf1_loss),
            ("qf2_loss", st.qf2_loss),
            ("actor_loss", st.actor_loss),
            ("reg_loss", st.reg_loss),
            ("alpha", self.alpha()),
        ] {
            if !v.is_finite() {
                return Err(RlError::Diverged { what, update: self.updates });
            }
        }
        Ok(())
    }

    /// Critic `which` (0 or 1): MSE against the targets in the scratch
    /// (`sc.y`) on inputs `sc.x`; gradients into `g_q1`/`g_q2`. Returns
    /// (loss, mean Q, InFeR loss).
    fn critic_loss_grad(&mut self, which: usize) -> Result<(f32, f32, f32)> {
        let sc = &mut self.sc;
        let b = sc.y.len();
        let (params, grads) = if which == 0 { (&self.q1, &mut self.g_q1) } else { (&self.q2, &mut self.g_q2) };
        self.qnet.forward(params, &sc.x, b, 0, &mut sc.t1);
        resize(&mut sc.d1, b);
        let (mut loss, mut mean_q) = (0.0f32, 0.0f32);
        for i in 0..b {
            let e = sc.t1.out[i] - sc.y[i];
            loss += e * e;
            mean_q += sc.t1.out[i];
            sc.d1[i] = 2.0 * e / b as f32;
        }
        loss /= b as f32;
        mean_q /= b as f32;
        let mut infer = 0.0;
        let mut d_aux = None;
        if let Some((_, q1i, q2i)) = &self.infer_init {
            if self.qnet.infer_heads() > 0 {
                let init = if which == 0 { q1i } else { q2i };
                self.qnet.forward(init, &sc.x, b, 0, &mut sc.t_init);
                infer =
                    infer_mse(self.cfg.infer_scale, self.cfg.infer_weight, &sc.t1.aux, &sc.t_init.aux, &mut sc.d_aux);
                d_aux = Some(sc.d_aux.as_slice());
            }
        }
        grads.fill(0.0);
        self.qnet.backward(params, &mut sc.t1, &sc.d1, d_aux, Some(grads), None);
        Ok((loss + infer, mean_q, infer))
    }

    /// Critic loss and gradient of critic `which` for explicit inputs
    /// (`obs`, `action`) and targets `y` (used by tests and tools).
    pub fn critic_loss_and_grad(
        &mut self,
        which: usize,
        obs: &[f32],
        action: &[f32],
        y: &[f32],
    ) -> Result<(f32, &[f32])> {
        let b = y.len();
        concat_cols(obs, self.obs_dim, action, self.act_dim, b, &mut self.sc.x);
        self.sc.y.clear();
        self.sc.y.extend_from_slice(y);
        let (loss, _, _) = self.critic_loss_grad(which)?;
        Ok((loss, if which == 0 { &self.g_q1 } else { &self.g_q2 }))
    }

    /// Actor loss `mean(alpha log pi(a|s) - min(Q1, Q2)(s, a))` (+ InFeR) with
    /// a = tanh(mean + std * eps), and its gradient into the actor gradient
    /// buffer (see [`Sac::actor_grads`]). Returns (loss, mean log pi, InFeR loss).
    pub fn actor_loss_grad(&mut self, obs: &[f32], b: usize, eps: &[f32], alpha: f32) -> Result<(f32, f32, f32)> {
        let (o, a) = (self.obs_dim, self.act_dim);
        let task = self.task;
        let sc = &mut self.sc;
        let lateral = match self.lateral.as_mut() {
            Some(l) => Some(l.forward(obs, b)?),
            None => None,
        };
        match &lateral {
            Some(add) => self.actor.gaussian_lateral(obs, b, task, add),
            None => self.actor.gaussian(obs, b, task),
        }
        self.actor.squash(eps, &mut sc.s);
        concat_cols(obs, o, &sc.s.action, a, b, &mut sc.x);
        self.qnet.forward(&self.q1, &sc.x, b, 0, &mut sc.t1);
        self.qnet.forward(&self.q2, &sc.x, b, 0, &mut sc.t2);
        resize(&mut sc.d1, b);
        resize(&mut sc.d2, b);
        let inv_b = 1.0 / b as f32;
        let mut loss = 0.0f32;
        for i in 0..b {
            let (q1, q2) = (sc.t1.out[i], sc.t2.out[i]);
            let use1 = q1 <= q2;
            sc.d1[i] = if use1 { -inv_b } else { 0.0 };
            sc.d2[i] = if use1 { 0.0 } else { -inv_b };
            loss += alpha * sc.s.logp[i] - q1.min(q2);
        }
        loss *= inv_b;
        let w = o + a;
        resize(&mut sc.dx1, b * w);
        resize(&mut sc.dx2, b * w);
        self.qnet.backward(&self.q1, &mut sc.t1, &sc.d1, None, None, Some(&mut sc.dx1));
        self.qnet.backward(&self.q2, &mut sc.t2, &sc.d2, None, None, Some(&mut sc.dx2));
        resize(&mut sc.d_mean, b * a);
        resize(&mut sc.d_ls, b * a);
        let mut sum_logp = 0.0f32;
        for i in 0..b {
            sum_logp += sc.s.logp[i];
            for j in 0..a {
                let k = i * a + j;
                let da = sc.dx1[i * w + o + j] + sc.dx2[i * w + o + j];
                let act = sc.s.action[k];
                // d/du of [alpha/b * log pi] is alpha/b * 2 tanh(u) (the tanh correction).
                let du = da * (1.0 - act * act) + alpha * inv_b * 2.0 * act;
                sc.d_mean[k] = du;
                sc.d_ls[k] = du * crate::math::exp(self.actor.log_std[k]) * eps[k] - alpha * inv_b;
            }
        }
        let mut infer = 0.0;
        let mut d_aux = None;
        if let Some((a0, _, _)) = &self.infer_init {
            if self.actor.net.infer_heads() > 0 {
                self.actor.net.forward(a0, obs, b, task, &mut sc.t_init);
                infer = infer_mse(
                    self.cfg.infer_scale,
                    self.cfg.infer_weight,
                    &self.actor.tape.aux,
                    &sc.t_init.aux,
                    &mut sc.d_aux,
                );
                d_aux = Some(sc.d_aux.as_slice());
            }
        }
        self.g_actor.fill(0.0);
        let d_pre = lateral.is_some().then_some(&mut sc.d_pre);
        self.actor.backward_gaussian_lateral(&sc.d_mean, &sc.d_ls, d_aux, &mut self.g_actor, d_pre);
        if let Some(l) = self.lateral.as_mut() {
            l.backward(&sc.d_pre)?;
        }
        Ok((loss + infer, sum_logp * inv_b, infer))
    }

    /// Gradient buffer filled by the last [`Sac::actor_loss_grad`].
    pub fn actor_grads(&self) -> &[f32] {
        &self.g_actor
    }

    fn groups(&self) -> Vec<(String, &[ParamSpec], &[f32])> {
        let a = self.actor.net.specs();
        let q = self.qnet.specs();
        let mut g: Vec<(String, &[ParamSpec], &[f32])> = vec![
            ("actor".into(), a, &self.actor.params),
            ("qf1".into(), q, &self.q1),
            ("qf2".into(), q, &self.q2),
            ("qf1_target".into(), q, &self.q1_targ),
            ("qf2_target".into(), q, &self.q2_targ),
            ("opt.actor.m".into(), a, &self.actor_opt.m),
            ("opt.actor.v".into(), a, &self.actor_opt.v),
            ("opt.qf1.m".into(), q, &self.q1_opt.m),
            ("opt.qf1.v".into(), q, &self.q1_opt.v),
            ("opt.qf2.m".into(), q, &self.q2_opt.m),
            ("opt.qf2.v".into(), q, &self.q2_opt.v),
        ];
        if let Some((a0, q10, q20)) = &self.infer_init {
            g.push(("infer_init.actor".into(), a, a0));
            g.push(("infer_init.qf1".into(), q, q10));
            g.push(("infer_init.qf2".into(), q, q20));
        }
        g
    }
}

fn fill_normal(rng: &mut ChaCha8Rng, v: &mut Vec<f32>, n: usize) {
    v.clear();
    v.extend((0..n).map(|_| rng.sample::<f32, _>(StandardNormal)));
}

#[derive(Serialize, Deserialize)]
struct SacState {
    env_steps: u64,
    updates: u64,
    task: usize,
    adam_t: [u64; 4],
    /// The actor Adam's per-head step counts (absent in checkpoints from
    /// before them: every head had taken every step).
    #[serde(default)]
    actor_head_t: Option<Vec<u64>>,
    alpha_m: f32,
    alpha_v: f32,
    rng: RngState,
    buffer_len: Option<usize>,
    buffer_cursor: usize,
    #[serde(default)]
    task_start_steps: u64,
}

impl Agent for Sac {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn act_dim(&self) -> usize {
        self.act_dim
    }
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>> {
        crate::agent::check_len("observation", obs, self.obs_dim)?;
        crate::agent::check_finite("observation", obs, self.env_steps + 1)?;
        if self.env_steps - self.task_start_steps < self.cfg.warmup_steps && self.cfg.warmup_random_actions {
            return Ok((0..self.act_dim).map(|_| self.rng.random_range(-1.0..=1.0)).collect());
        }
        self.actor.gaussian(obs, 1, self.task);
        let mut s = std::mem::take(&mut self.sc.s);
        fill_normal(&mut self.rng, &mut self.sc.eps, self.act_dim);
        self.actor.squash(&self.sc.eps, &mut s);
        let out = s.action.clone();
        self.sc.s = s;
        Ok(out)
    }
    fn act_deterministic(&mut self, obs: &[f32], action: &mut [f32]) {
        self.actor.act_deterministic(obs, self.task, action);
    }
    fn quiet_steps(&self) -> u64 {
        let (now, warm_end, every) =
            (self.env_steps, self.task_start_steps + self.cfg.warmup_steps, self.cfg.update_every_steps);
        // The first env-step count at which `observe` updates ...
        let update_at = now.saturating_add(1).max(warm_end).div_ceil(every).saturating_mul(every);
        let mut quiet = update_at - now - 1;
        // ... and, during warm-up with random actions, where `act` stops acting at random.
        if self.cfg.warmup_random_actions && now < warm_end {
            quiet = quiet.min(warm_end - now - 1);
        }
        quiet
    }
    fn observe(&mut self, tr: &Transition<'_>) -> Result<Option<Metrics>> {
        tr.validate(self.obs_dim, self.act_dim, self.env_steps + 1)?;
        self.buffer.push(tr.obs, tr.action, tr.reward, tr.next_obs, tr.terminated);
        self.env_steps += 1;
        if self.env_steps - self.task_start_steps < self.cfg.warmup_steps
            || self.env_steps % self.cfg.update_every_steps != 0
        {
            return Ok(None);
        }
        let n = ((self.cfg.update_every_steps as f32) * self.cfg.utd_ratio).round().max(1.0) as usize;
        let mut acc = [0.0f64; 9];
        for i in 0..n {
            let s = self.update_then(i + 1 == n)?;
            for (x, v) in acc.iter_mut().zip([
                s.qf1_loss,
                s.qf2_loss,
                s.qf1_values,
                s.qf2_values,
                s.actor_loss,
                s.alpha_loss,
                s.log_pi,
                s.infer_loss,
                s.reg_loss,
            ]) {
                *x += v as f64 / n as f64;
            }
        }
        let mut m = BTreeMap::new();
        for (k, v) in [
            "losses/qf1_loss",
            "losses/qf2_loss",
            "losses/qf1_values",
            "losses/qf2_values",
            "losses/actor_loss",
            "losses/alpha_loss",
            "losses/log_pi",
            "losses/infer_loss",
            "losses/reg_loss",
        ]
        .iter()
        .zip(acc)
        {
            m.insert(k.to_string(), v);
        }
        m.insert("losses/qf_loss".into(), (acc[0] + acc[1]) / 2.0);
        m.insert("losses/alpha".into(), self.alpha() as f64);
        m.insert("charts/updates".into(), self.updates as f64);
        Ok(Some(m))
    }
    fn env_steps(&self) -> u64 {
        self.env_steps
    }
    fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }
    fn config_json(&self) -> Result<serde_json::Value> {
        Ok(serde_json::json!({"algo": "sac", "sac": self.cfg, "obs_dim": self.obs_dim, "act_dim": self.act_dim}))
    }
    fn save_state(&self) -> Result<(Vec<u8>, serde_json::Value)> {
        let mut groups_owned = self.groups();
        let la = vector_spec("log_alpha", 1);
        groups_owned.push(("sac".into(), &la, &self.log_alpha));
        let (bo, ba, b1) = (
            vec![ParamSpec { name: "obs".into(), shape: vec![self.buffer.len(), self.obs_dim], offset: 0 }],
            vec![ParamSpec { name: "action".into(), shape: vec![self.buffer.len(), self.act_dim], offset: 0 }],
            vec![ParamSpec { name: "x".into(), shape: vec![self.buffer.len()], offset: 0 }],
        );
        let bn = vec![ParamSpec { name: "next_obs".into(), shape: vec![self.buffer.len(), self.obs_dim], offset: 0 }];
        if self.cfg.checkpoint_buffer {
            groups_owned.push(("buffer".into(), &bo, &self.buffer.obs));
            groups_owned.push(("buffer".into(), &ba, &self.buffer.action));
            groups_owned.push(("buffer.reward".into(), &b1, &self.buffer.reward));
            groups_owned.push(("buffer".into(), &bn, &self.buffer.next_obs));
            groups_owned.push(("buffer.terminated".into(), &b1, &self.buffer.terminated));
        }
        let groups: Vec<Group<'_>> =
            groups_owned.iter().map(|(p, s, v)| Group { prefix: p.as_str(), specs: s, values: v }).collect();
        let bytes = weights::to_bytes(&groups, BTreeMap::new())?;
        let state = SacState {
            env_steps: self.env_steps,
            updates: self.updates,
            task: self.task,
            adam_t: [self.actor_opt.t, self.q1_opt.t, self.q2_opt.t, self.alpha_opt.t],
            actor_head_t: Some(self.actor_opt.head_t.clone()),
            alpha_m: self.alpha_opt.m[0],
            alpha_v: self.alpha_opt.v[0],
            rng: RngState::capture(&self.rng),
            buffer_len: self.cfg.checkpoint_buffer.then(|| self.buffer.len()),
            buffer_cursor: self.buffer.cursor,
            task_start_steps: self.task_start_steps,
        };
        Ok((bytes, serde_json::to_value(state)?))
    }
    fn load_state(&mut self, tensors: &[u8], state: &serde_json::Value) -> Result<()> {
        let st: SacState = serde_json::from_value(state.clone())?;
        let l = Loaded::parse(tensors)?;
        // Everything is read and checked before anything is written: a bad
        // file leaves the agent as it was.
        let log_alpha = l.tensor("sac.log_alpha", &[1])?;
        let buffer = match st.buffer_len {
            Some(n) => Some([
                l.tensor("buffer.obs", &[n, self.obs_dim])?,
                l.tensor("buffer.action", &[n, self.act_dim])?,
                l.tensor("buffer.reward.x", &[n])?,
                l.tensor("buffer.next_obs", &[n, self.obs_dim])?,
                l.tensor("buffer.terminated.x", &[n])?,
            ]),
            None => None,
        };
        let rng = st.rng.restore()?;
        let a = self.actor.net.specs().to_vec();
        let q = self.qnet.specs().to_vec();
        l.fill(&mut self.load_groups(&a, &q, true), false)?;
        self.log_alpha = log_alpha;
        self.buffer.clear();
        if let Some([obs, action, reward, next_obs, terminated]) = buffer {
            (self.buffer.obs, self.buffer.action, self.buffer.reward) = (obs, action, reward);
            (self.buffer.next_obs, self.buffer.terminated) = (next_obs, terminated);
            self.buffer.cursor = st.buffer_cursor;
        }
        self.env_steps = st.env_steps;
        self.updates = st.updates;
        self.task = st.task;
        self.task_start_steps = st.task_start_steps;
        [self.actor_opt.t, self.q1_opt.t, self.q2_opt.t, self.alpha_opt.t] = st.adam_t;
        self.actor_opt.set_head_steps_or_shared(st.actor_head_t)?;
        self.alpha_opt.m[0] = st.alpha_m;
        self.alpha_opt.v[0] = st.alpha_v;
        self.rng = rng;
        self.invalidate_device();
        Ok(())
    }
    fn policy_safetensors(&self) -> Result<Vec<u8>> {
        self.actor.to_safetensors()
    }
    fn set_device(&mut self, device: &candle_core::Device) -> Result<()> {
        Sac::set_device(self, Some(device.clone()))
    }
}
