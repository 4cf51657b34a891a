//! The state a continual-learning method keeps across tasks, and its steps:
//! build or switch the online learner and install the method's loss term
//! (`prepare`), ClonEx's best-return exploration, and the end-of-task step
//! (`finish_task`: R&D's distillation, EWC's Fisher, ClonEx/BC's cloning
//! data, P&C's compression). Written against `rl::Env`, so the in-process
//! runner (one env per task) and the graph's learner node (the engaged
//! driver over DDS) run the same code.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use rl::{Agent, Env, GaussianPolicy, Transition};

use crate::config::{Algo, Method, PandcLateral, PpoFisher, SequenceConfig};
use crate::distill::{DistillData, DistillSet, Distiller};
use crate::error::{Error, Result};
use crate::expert_buffer::{ExpertBuffer, TaskStore};
use crate::learner::{rollout_episodes, rollout_states, Learner, States};
use crate::pandc::KnowledgeBase;
use crate::regularizers::{BcRegularizer, Ewc};

/// What a method keeps across tasks.
pub struct MethodState {
    /// The run's config.
    pub cfg: SequenceConfig,
    /// Environment observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// The online learner (rebuilt per task for R&D).
    pub learner: Option<Learner>,
    /// R&D's offline actor and expert buffer (in-process runs; the graph's distiller node has its own).
    pub distiller: Option<Distiller>,
    /// P&C's knowledge base.
    pub kb: Option<KnowledgeBase>,
    /// ClonEx/BC's stored states with their targets.
    pub bc: Option<ExpertBuffer>,
    /// EWC's penalty and the number of tasks its Fisher averages.
    pub ewc: Option<(Ewc, usize)>,
    /// Keep a repeated deterministic rollout episode once (same results,
    /// less work; issue 18). False plays every episode.
    pub fold_repeats: bool,
}

impl std::fmt::Debug for MethodState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MethodState")
            .field("method", &self.cfg.method)
            .field("learner", &self.learner.is_some())
            .finish_non_exhaustive()
    }
}

impl MethodState {
    /// Structures that live across tasks, freshly initialised.
    pub fn new(cfg: &SequenceConfig, obs_dim: usize, act_dim: usize) -> Result<Self> {
        let mut m = Self {
            cfg: cfg.clone(),
            obs_dim,
            act_dim,
            learner: None,
            distiller: None,
            kb: None,
            bc: None,
            ewc: None,
            fold_repeats: true,
        };
        m.init()?;
        Ok(m)
    }

    fn init(&mut self) -> Result<()> {
        let n = self.cfg.n_heads();
        let seed = self.cfg.seed;
        match self.cfg.method {
            Method::Rnd => {
                self.distiller = Some(Distiller::for_sequence(&self.cfg, self.obs_dim, self.act_dim)?);
            }
            Method::Pandc => {
                self.kb = Some(match self.cfg.pandc.lateral {
                    PandcLateral::Adaptors => {
                        // The KB starts as a copy of the active actor (the learner
                        // `fresh_learner` builds: same config and seed).
                        let Learner::Sac(s) = self.fresh_learner(0)? else {
                            return Err(Error::Config("pandc needs SAC".into()));
                        };
                        KnowledgeBase::with_adaptors(
                            &s.actor,
                            &self.cfg.pandc,
                            self.cfg.sac.actor_lr,
                            crate::seeds::stream(seed, crate::seeds::PANDC_ADAPTORS_INIT),
                        )?
                    }
                    PandcLateral::InputFeatures => {
                        let Learner::Sac(s) = Learner::build(
                            &self.cfg,
                            self.obs_dim,
                            self.act_dim,
                            n,
                            crate::seeds::stream(seed, crate::seeds::PANDC_KB_INIT),
                        )?
                        else {
                            return Err(Error::Config("pandc needs SAC".into()));
                        };
                        KnowledgeBase::input_features(s.actor.clone())
                    }
                });
            }
            Method::Clonex | Method::Bc => {
                self.bc = Some(ExpertBuffer::new(self.obs_dim, self.act_dim, self.cfg.clonex.states_per_task));
            }
            Method::Finetune | Method::Ewc => {}
        }
        Ok(())
    }

    /// Observation width of the online learner (P&C's active column also sees the knowledge base's features).
    pub fn learner_obs_dim(&self) -> usize {
        match &self.kb {
            Some(kb) => self.obs_dim + kb.feature_dim(),
            None => self.obs_dim,
        }
    }

    /// Builds or switches the learner for task `i` and installs the method's term.
    pub fn prepare(&mut self, i: usize) -> Result<()> {
        let cfg = &self.cfg.clone();
        if cfg.method == Method::Rnd {
            // Reset: a fresh online actor and critic for every task.
            self.learner = Some(self.fresh_learner(i)?);
        } else {
            if self.learner.is_none() {
                self.learner = Some(self.fresh_learner(i)?);
            }
            let l = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
            l.set_task(cfg.head(i))?;
        }
        self.install_term(i)
    }

    /// The learner a task starts from when none is carried over: R&D's reset
    /// online learner (one head, a seed per task) or the carried learner's
    /// first build (a head per task). A checkpoint's learner state is loaded
    /// into exactly this shape.
    pub fn fresh_learner(&self, i: usize) -> Result<Learner> {
        let cfg = &self.cfg;
        if cfg.method == Method::Rnd {
            Learner::build(cfg, self.obs_dim, self.act_dim, 1, crate::seeds::fresh_learner(cfg.seed, i))
        } else {
            Learner::build(
                cfg,
                self.learner_obs_dim(),
                self.act_dim,
                cfg.n_heads(),
                crate::seeds::carried_learner(cfg.seed),
            )
        }
    }

    /// Installs the method's loss term for task `i` on the current learner
    /// (part of [`MethodState::prepare`]; alone when a task resumes mid-way).
    pub fn install_term(&mut self, i: usize) -> Result<()> {
        let cfg = &self.cfg.clone();
        let reg: Option<Box<dyn rl::PolicyRegularizer>> = match cfg.method {
            Method::Ewc => self.ewc.as_ref().map(|(e, _)| Box::new(e.clone()) as Box<dyn rl::PolicyRegularizer>),
            Method::Clonex | Method::Bc => self.bc.as_ref().filter(|b| !b.is_empty()).map(|b| {
                Box::new(BcRegularizer::new(
                    b.clone(),
                    cfg.clonex.bc_batch_size,
                    cfg.clonex.bc_weight,
                    cfg.distill.kl_space,
                )) as Box<dyn rl::PolicyRegularizer>
            }),
            _ => None,
        };
        if let Some(l) = self.learner.as_mut() {
            l.set_regularizer(reg);
        }
        // P&C's adaptors feed the active actor's loss from task 1 on (none on the first task).
        if let (Some(kb), Some(Learner::Sac(s))) = (self.kb.as_ref(), self.learner.as_mut()) {
            s.lateral = if i > 0 { kb.lateral_hook() } else { None };
        }
        Ok(())
    }

    /// ClonEx's best-return exploration (the paper's sac.py ~402-424): at the
    /// start of task i > 0 every head 0..=i (the new one included) collects
    /// `exploration_steps` env steps with its own policy; a head's score is the
    /// discounted return of its LAST episode; the best head's transitions
    /// alone become the task's warm-up data in the replay buffer, the others
    /// are dropped. No weights are copied between heads. Every step counts in
    /// the task's budget (the learner's env-step counter).
    pub fn explore_best_head(
        &mut self,
        i: usize,
        env: &mut dyn Env,
        rng: &mut ChaCha8Rng,
    ) -> Result<serde_json::Value> {
        let budget = self.cfg.clonex.exploration_steps;
        let Some(Learner::Sac(sac)) = self.learner.as_mut() else { return Ok(serde_json::Value::Null) };
        if i == 0 || budget == 0 || self.cfg.shared_head {
            return Ok(serde_json::Value::Null);
        }
        let gamma = sac.cfg.gamma as f64;
        let (o, a) = (sac.actor.spec.obs_dim, sac.actor.spec.act_dim);
        struct Collected {
            obs: Vec<f32>,
            act: Vec<f32>,
            rew: Vec<f32>,
            next: Vec<f32>,
            term: Vec<bool>,
            last_return: f64,
        }
        let mut heads = Vec::new();
        for k in 0..=i {
            sac.task = k;
            let mut c = Collected {
                obs: Vec::new(),
                act: Vec::new(),
                rew: Vec::new(),
                next: Vec::new(),
                term: Vec::new(),
                last_return: f64::NEG_INFINITY,
            };
            let mut steps = 0u64;
            while steps < budget {
                let mut obs = env.reset(rng.random()).map_err(Error::Env)?;
                let (mut ret, mut disc) = (0.0f64, 1.0f64);
                loop {
                    let act = sac.act(&obs)?;
                    let s = env.step(&act).map_err(Error::Env)?;
                    Transition {
                        obs: &obs,
                        action: &act,
                        reward: s.reward,
                        next_obs: &s.obs,
                        terminated: s.terminated,
                        truncated: s.truncated,
                    }
                    .validate(o, a, sac.env_steps + 1)?;
                    c.obs.extend_from_slice(&obs);
                    c.act.extend_from_slice(&act);
                    c.rew.push(s.reward);
                    c.next.extend_from_slice(&s.obs);
                    c.term.push(s.terminated);
                    sac.env_steps += 1;
                    steps += 1;
                    ret += disc * s.reward as f64;
                    disc *= gamma;
                    obs = s.obs;
                    if s.terminated || s.truncated || steps >= budget {
                        break;
                    }
                }
                // The official code overwrites the score with each episode's return: the last one counts.
                c.last_return = ret;
            }
            heads.push(c);
        }
        let best = heads
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.last_return.total_cmp(&y.1.last_return))
            .map(|(k, _)| k)
            .unwrap_or(i);
        let c = &heads[best];
        for t in 0..c.rew.len() {
            sac.buffer.push(
                &c.obs[t * o..(t + 1) * o],
                &c.act[t * a..(t + 1) * a],
                c.rew[t],
                &c.next[t * o..(t + 1) * o],
                c.term[t],
            );
        }
        sac.task = i;
        let returns: Vec<f64> = heads.iter().map(|h| h.last_return).collect();
        tracing::info!(task = i, best_head = best, ?returns, "clonex best-return exploration");
        Ok(
            serde_json::json!({"best_head": best, "last_episode_discounted_returns": returns, "steps": budget * (i as u64 + 1)}),
        )
    }

    /// States of the current task for the method's end-of-task step: replay
    /// states, or rollouts of the learner (sampled or deterministic) in `env`;
    /// a repeated deterministic episode comes back once (`States::rows`).
    pub fn task_states(
        &mut self,
        env: &mut dyn Env,
        n: usize,
        source: DistillData,
        max_steps: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<States> {
        let obs_dim = self.obs_dim;
        let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
        let (deterministic, replay) = match source {
            DistillData::ReplayBuffer => (false, true),
            DistillData::ExpertRollouts => (true, false),
            DistillData::SampledRollouts => (false, false),
        };
        if replay {
            if let Some(s) = learner.replay_states(n, rng) {
                if !s.is_empty() {
                    return Ok(States::plain(s, obs_dim));
                }
            }
        }
        let head = learner.head();
        let mut policy = learner.policy_snapshot()?;
        rollout_states(env, policy.as_mut(), head, n, deterministic, max_steps, self.fold_repeats, rng)
    }

    /// States R&D collects at the end of the next task: the distillation
    /// budget, or for the first task (the offline actor becomes a copy of
    /// the expert, nothing is distilled) only what the expert buffer keeps.
    pub fn distill_data_size(&self) -> usize {
        match &self.distiller {
            Some(d) if d.heads_done.is_empty() => {
                self.cfg.distill.expert_states_per_task.min(self.cfg.distill.data_size)
            }
            _ => self.cfg.distill.data_size,
        }
    }

    /// The method's step at the end of task `i` (distillation, Fisher,
    /// behavioural-cloning data, P&C compression), with `env` on task `i`.
    pub fn finish_task(
        &mut self,
        i: usize,
        env: &mut dyn Env,
        max_steps: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<serde_json::Value> {
        let cfg = &self.cfg.clone();
        Ok(match cfg.method {
            Method::Finetune => serde_json::Value::Null,
            Method::Rnd => {
                let n = self.distill_data_size();
                let states = self.task_states(env, n, cfg.distill.data, max_steps, rng)?;
                let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
                let distiller = self.distiller.as_mut().ok_or_else(|| Error::State("no distiller".into()))?;
                let head = cfg.head(i);
                let stats = learner.with_policy(|online| -> Result<_> {
                    let data = DistillSet::label_states(online, 0, states);
                    distiller.distill(online, 0, i, head, &data, rng)
                })??;
                tracing::info!(task = i, ?stats, "distilled");
                serde_json::to_value(stats)?
            }
            Method::Ewc => {
                let (f_new, n_states) = if cfg.algo == Algo::Ppo && cfg.ewc.ppo_fisher == PpoFisher::ClippedSurrogate {
                    // ewc.py l.138-156: 20k / 2000 = 10 batches of whole deterministic episodes.
                    let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
                    let head = learner.head();
                    let mut policy = learner.policy_snapshot()?;
                    let per = cfg.ewc.ppo_rollout_states;
                    let batches = (0..cfg.ewc.fisher_states / per)
                        .map(|_| rollout_episodes(env, policy.as_mut(), head, per, true, max_steps, rng))
                        .collect::<Result<Vec<_>>>()?;
                    let n: usize = batches.iter().map(|b| b.reward.len()).sum();
                    (learner.ppo_surrogate_fisher(&batches, cfg.ewc.fisher_states, rng)?, n)
                } else {
                    let source =
                        if cfg.algo == Algo::Sac { DistillData::ReplayBuffer } else { DistillData::SampledRollouts };
                    let states = self.task_states(env, cfg.ewc.fisher_states, source, max_steps, rng)?;
                    let states = states.expanded(self.obs_dim);
                    let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
                    (learner.fisher(&states, cfg.ewc.fisher_batch, rng)?, states.len() / self.obs_dim)
                };
                let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
                let anchor = learner.policy_snapshot()?.params().to_vec();
                // Fisher averaged over the tasks so far; anchor = parameters after the last task.
                let (fisher, tasks) = match self.ewc.take() {
                    Some((e, k)) => {
                        let f = e.fisher.iter().zip(&f_new).map(|(a, b)| (a * k as f32 + b) / (k + 1) as f32).collect();
                        (f, k + 1)
                    }
                    None => (f_new, 1),
                };
                let mean_f = fisher.iter().map(|x: &f32| f64::from(*x)).sum::<f64>() / fisher.len().max(1) as f64;
                self.ewc = Some((Ewc { fisher, anchor, coefficient: cfg.ewc.coefficient }, tasks));
                serde_json::json!({"fisher_states": n_states, "mean_fisher": mean_f})
            }
            Method::Clonex | Method::Bc => {
                let source =
                    if cfg.algo == Algo::Sac { DistillData::ReplayBuffer } else { DistillData::SampledRollouts };
                let states = self.task_states(env, cfg.clonex.states_per_task, source, max_steps, rng)?;
                let learner = self.learner.as_mut().ok_or_else(|| Error::State("no learner".into()))?;
                let head = learner.head();
                let states = states.expanded(self.obs_dim);
                let data = learner.with_policy(|p| DistillSet::label(p, head, states))?;
                let n = data.obs.len() / self.obs_dim;
                let bc = self.bc.as_mut().ok_or_else(|| Error::State("no BC buffer".into()))?;
                bc.insert(TaskStore { task: i, head, obs: data.obs, mean: data.mean, log_std: data.log_std })?;
                serde_json::json!({"bc_states": n})
            }
            Method::Pandc => {
                let Some(Learner::Sac(active)) = self.learner.as_mut() else {
                    return Err(Error::State("pandc: no active column".into()));
                };
                let kb = self.kb.as_mut().ok_or_else(|| Error::State("no knowledge base".into()))?;
                let st = kb.compress(active, i, cfg.head(i), &cfg.pandc, cfg.distill.kl_space, rng)?;
                tracing::info!(task = i, ?st, "compressed");
                serde_json::to_value(st)?
            }
        })
    }

    /// Runs `f` on the deployable policy: the offline actor (R&D), the
    /// knowledge base (P&C), or a snapshot of the learner (the others);
    /// head j serves task j.
    pub fn with_deployable<R>(&mut self, f: impl FnOnce(&mut dyn GaussianPolicy) -> R) -> Result<R> {
        let mut snapshot;
        let policy: &mut dyn GaussianPolicy = match self.cfg.method {
            Method::Rnd => self.distiller.as_mut().ok_or_else(|| Error::State("no distiller".into()))?.offline.as_mut(),
            Method::Pandc => &mut self.kb.as_mut().ok_or_else(|| Error::State("no knowledge base".into()))?.kb,
            _ => {
                snapshot = self.learner.as_ref().ok_or_else(|| Error::State("no learner".into()))?.policy_snapshot()?;
                snapshot.as_mut()
            }
        };
        Ok(f(policy))
    }
}
