//! The learner node: the online SAC/PPO learner of the continual runner,
//! trained through whatever driver is engaged (sim_node or a real arm), with
//! the method's state across tasks (`continual::MethodState`: the same code
//! as `crl sequence`, on the driver instead of an in-process env). R&D's
//! distillation runs in distiller_node; every other method's end-of-task
//! step (EWC's Fisher, ClonEx/BC's cloning data, P&C's compression) runs
//! here, and the deployable policy goes to the policy node.
//!
//! - `learner/switch_task` (crl_msgs/SwitchTask): prepares task i as the
//!   method does (R&D: a fresh actor and critic; the others keep them,
//!   switch the head and install their loss term); `reset_networks=true`
//!   forces a fresh learner. The task must be in the run's sequence.
//! - `learner/train_task` (ROS 2 action crl_msgs/action/TrainTask): a goal
//!   for another task than the switched one is rejected. An accepted goal
//!   engages the driver (`sim/engage`), trains for the budget in lockstep
//!   (`sim/action` for the observation's (episode, step), then the next
//!   `sim/observation`; with `num_envs` > 1 in the config, the driver's
//!   batched contract instead: `sim/reset_batch`, then one `sim/action_batch`
//!   / `sim/observation_batch` exchange per step of all its envs), resets
//!   episodes through `sim/reset`, sends feedback
//!   every 1000 steps (also published on `learner/progress`, crl_msgs/Progress,
//!   with the time split between waiting for the driver and learning),
//!   evaluates the online actor, releases the driver, and publishes the
//!   online actor (`learner/online_actor`; for the baselines, the deployable
//!   policy: the multi-head learner or P&C's knowledge base) and, for R&D,
//!   the distillation data (`learner/distill_data`: states with the online
//!   Gaussian) as bulk transfers whose ids the result carries. A cancel request stops training
//!   at the next step; the goal ends CANCELED with nothing published.
//!
//! Parameters: `config` (path of the run's `config.json`, a
//! `continual::SequenceConfig`); `state_dir` (optional: where the learner
//! keeps its state after every task, `after_<k>/` for k tasks trained,
//! [`continual::checkpoint`]'s layout plus `learner_node.json` with the run
//! RNG and counters; a restarted learner resumes from the newest one, and a
//! switch to a task it has already trained, or one whose training failed
//! halfway, first goes back to the state before it, so a task redone after
//! a fault trains exactly what it trained the first time);
//! `driver_timeout_secs` (default 30: a driver that does not answer a step
//! for that long fails the goal, e.g. a simulator that died, so the
//! coordinator can redo the task).

use std::cell::Cell;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use continual::learner::Learner;
use continual::{Method, MethodState, SequenceConfig};
use crl_msgs::crl_msgs::action::{TrainTask_Feedback, TrainTask_Goal, TrainTask_Result};
use crl_msgs::crl_msgs::msg::{Action, ActionBatch, Observation, ObservationBatch, Progress};
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, ResetBatch_Request, ResetBatch_Response, Reset_Request, Reset_Response,
    SwitchTask_Request, SwitchTask_Response,
};
use rl::rollout::Flow;
use transport::contract::{DistillDataMeta, TaskRef, WeightsMeta, KIND_DISTILL_BUFFER, KIND_WEIGHTS};
use transport::runtime::{serve_until, Shutdown};
use transport::{names, qos, BulkSender, BulkSenderConfig, Client, Node, Publisher, RosArgs, Subscription};

/// Reads the run config a launcher wrote.
pub fn load_config(node: &Node) -> Result<SequenceConfig> {
    let path = node.params().require_string("config")?;
    SequenceConfig::load_json(std::path::Path::new(&path)).with_context(|| format!("parameter config: {path}"))
}

/// Counters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LearnerStats {
    /// Tasks trained.
    pub tasks: u64,
    /// Env steps trained.
    pub steps: u64,
    /// Times an action had to be sent again (no observation in time).
    pub resent: u64,
    /// Action batches sent while another step was out (the overlapped
    /// training loop, [`rl::rollout::TrainLoop::run`]).
    pub overlapped: u64,
}

/// One driver's batched contract and its engagement.
struct DriverLink {
    act_batch: Publisher<ActionBatch>,
    obs_batch: Subscription<ObservationBatch>,
    reset_batch: Client<ResetBatch_Request, ResetBatch_Response>,
    engage: Client<Engage_Request, Engage_Response>,
}

impl DriverLink {
    /// Driver `j`'s endpoints ([`names::driver`]: driver 0 at the graph's own names).
    fn new(node: &mut Node, j: usize) -> Result<Self> {
        Ok(Self {
            act_batch: node.publisher(&names::driver(j, names::SIM_ACTION_BATCH), qos::control())?,
            obs_batch: node.subscription(&names::driver(j, names::SIM_OBSERVATION_BATCH), qos::control())?,
            reset_batch: node.client(&names::driver(j, names::SIM_RESET_BATCH))?,
            engage: node.client(&names::driver(j, names::SIM_ENGAGE))?,
        })
    }
}

struct Io<'a> {
    me: String,
    /// The single-env contract (driver 0's; a real arm is one environment).
    act: Publisher<Action>,
    obs: &'a Subscription<Observation>,
    reset: Client<Reset_Request, Reset_Response>,
    /// The batched contract of every driver (`drivers` parameter; one by default).
    drivers: Vec<DriverLink>,
    progress: Publisher<Progress>,
    shutdown: &'a Shutdown,
    /// Wake-ups of the lockstep wait (one timer, not one per step).
    ticker: std::cell::RefCell<transport::Ticker>,
    /// Action batches sent again (no answer in time).
    resent: Cell<u64>,
    /// When a lockstep message is late ([`transport::Rto::lockstep`]: a
    /// lost datagram costs about that, not RustDDS's slower reliable repair).
    rto: std::cell::RefCell<transport::Rto>,
    /// Stamps (wall, or `/clock` with `use_sim_time`).
    clock: transport::Clock,
    /// A driver that does not answer a step for this long has stopped (parameter `driver_timeout_secs`).
    driver_timeout: Duration,
}

const CALL: Duration = Duration::from_secs(8);

impl Io<'_> {
    /// Engages (or releases) every driver.
    fn engage(&self, on: bool) -> Result<()> {
        for (j, d) in self.drivers.iter().enumerate() {
            let req = Engage_Request { driver: self.me.clone(), engage: on };
            let r = d.engage.call_idempotent(req, CALL, 4).with_context(|| names::driver(j, names::SIM_ENGAGE))?;
            if !r.ok {
                bail!("{}: {}", names::driver(j, names::SIM_ENGAGE), r.message);
            }
        }
        Ok(())
    }
    fn reset(&self) -> Result<Observation> {
        let r = self.reset.call_idempotent(Reset_Request { seed: 0 }, CALL, 4)?;
        if !r.ok {
            bail!("sim/reset: {}", r.message);
        }
        Ok(r.observation)
    }
    /// Sends the action for `o` and waits for the next observation of the same episode.
    fn step(&self, o: &Observation, action: &[f32], stats: &mut LearnerStats) -> Result<Observation> {
        let msg = Action {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: String::new() },
            episode: o.episode,
            step: o.step,
            action: action.iter().map(|&v| f64::from(v)).collect(),
            source: self.me.clone(),
        };
        self.act.publish(msg.clone())?;
        let (sent, mut waited, mut repeated) = (Instant::now(), Instant::now(), false);
        loop {
            if self.shutdown.is_set() {
                bail!("shutdown");
            }
            let got = self.ticker.borrow_mut().block_race(self.obs.recv());
            match got {
                Some(Ok((n, _))) if n.episode == o.episode && n.step == o.step + 1 => {
                    if !repeated {
                        self.rto.borrow_mut().observe(sent.elapsed());
                    }
                    return Ok(n);
                }
                Some(_) => {}
                None if sent.elapsed() > self.driver_timeout => {
                    bail!(
                        "{}: no observation for step {} of episode {} in {:?} (the driver stopped answering)",
                        names::SIM_OBSERVATION,
                        o.step + 1,
                        o.episode,
                        self.driver_timeout
                    )
                }
                None if waited.elapsed() > self.rto.borrow().timeout() => {
                    repeated = true;
                    // Lost on a lossy link (reliable QoS repairs it too, but later):
                    // send it again; the driver answers a repeat of the step it took.
                    stats.resent += 1;
                    self.act.publish(msg.clone())?;
                    waited = Instant::now();
                }
                None => {}
            }
        }
    }
}

impl Io<'_> {
    /// Starts episodes in `slots` of driver `j` (of its `k` slots).
    fn reset_batch(&self, j: usize, k: usize, slots: &[usize], seeds: &[u64]) -> Result<ObservationBatch> {
        let req = ResetBatch_Request {
            num_envs: u32::try_from(k).context("num_envs")?,
            slots: slots_u32(slots)?,
            seeds: seeds.to_vec(),
        };
        let r = self.drivers[j].reset_batch.call_idempotent(req, CALL, 4).with_context(|| {
            format!(
                "{} (the batched driver contract; a driver of one environment, e.g. a real arm, \
                 needs num_envs: 1)",
                names::driver(j, names::SIM_RESET_BATCH)
            )
        })?;
        if !r.ok {
            bail!("{}: {}", names::driver(j, names::SIM_RESET_BATCH), r.message);
        }
        // The first observations come on the topic (the reply names their batch).
        self.wait_batch(j, r.batch, &slots_u32(slots)?, None)
    }
    /// Driver `j`'s ObservationBatch `want` for `slots`; `resend` goes out
    /// again whenever the answer is late ([`transport::Rto::lockstep`]; the
    /// driver answers a repeat again).
    fn wait_batch(&self, j: usize, want: u32, slots: &[u32], resend: Option<&ActionBatch>) -> Result<ObservationBatch> {
        let d = &self.drivers[j];
        let t0 = Instant::now();
        let (mut waited, mut repeated) = (Instant::now(), false);
        loop {
            if self.shutdown.is_set() {
                bail!("shutdown");
            }
            match self.ticker.borrow_mut().block_race(d.obs_batch.recv()) {
                Some(Ok((n, _))) if n.batch == want && n.slots == slots => {
                    if resend.is_some() && !repeated {
                        self.rto.borrow_mut().observe(t0.elapsed());
                    }
                    return Ok(n);
                }
                Some(_) => {}
                None => {
                    if t0.elapsed() > self.driver_timeout {
                        bail!(
                            "{}: no batch {want} in {:?} (the driver stopped answering)",
                            names::driver(j, names::SIM_OBSERVATION_BATCH),
                            self.driver_timeout
                        );
                    }
                    let Some(msg) = resend else {
                        if t0.elapsed() > CALL {
                            bail!(
                                "{}: no batch {want} within {CALL:?} of the reset",
                                names::driver(j, names::SIM_OBSERVATION_BATCH)
                            );
                        }
                        continue;
                    };
                    if waited.elapsed() > self.rto.borrow().timeout() {
                        repeated = true;
                        self.resent.set(self.resent.get() + 1);
                        d.act_batch.publish(msg.clone())?;
                        waited = Instant::now();
                    }
                }
            }
        }
    }
    /// Sends driver `j` the actions of `slots` for its batch `batch`; the
    /// answer is [`Self::wait_batch`] of `batch + 1` (the driver's next counter).
    fn send_batch(&self, j: usize, batch: u32, slots: &[usize], actions: &[f32]) -> Result<ActionBatch> {
        let msg = ActionBatch {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: String::new() },
            batch,
            slots: slots_u32(slots)?,
            actions: actions.iter().map(|&v| f64::from(v)).collect(),
            source: self.me.clone(),
        };
        self.drivers[j].act_batch.publish(msg.clone())?;
        Ok(msg)
    }
}

fn slots_u32(slots: &[usize]) -> Result<Vec<u32>> {
    slots.iter().map(|&i| u32::try_from(i).context("slot")).collect()
}

/// The rows of an ObservationBatch for `slots`, checked.
fn batch_rows(o: &ObservationBatch, slots: &[usize]) -> Result<Vec<rl::Step>, rl::EnvError> {
    let d = metaworld::OBS_DIM;
    let n = slots.len();
    let ok = o.slots.len() == n
        && o.slots.iter().zip(slots).all(|(&a, &b)| a as usize == b)
        && o.obs_dim as usize == d
        && o.observations.len() == n * d
        && [o.reward.len(), o.success.len(), o.truncated.len(), o.terminated.len()].iter().all(|&l| l == n);
    if !ok {
        return Err(format!("sim/observation_batch: malformed answer for slots {slots:?}").into());
    }
    Ok((0..n)
        .map(|j| rl::Step {
            obs: o.observations[j * d..(j + 1) * d].iter().map(|&v| v as f32).collect(),
            reward: o.reward[j] as f32,
            terminated: o.terminated[j],
            truncated: o.truncated[j],
            success: o.success[j],
        })
        .collect())
}

/// The engaged drivers' batched contract as one [`rl::VecEnv`] of
/// `num_envs` slots: slot `i` is a slot of one driver (contiguous ranges,
/// [`split_slots`]); a reset of slots is one `sim/reset_batch` call per
/// driver concerned, a step of slots one `sim/action_batch` to each of them
/// (all sent before any answer is awaited, so the drivers step at once) and
/// their `sim/observation_batch` answers. It overlaps ([`rl::VecEnv::send`]):
/// the training loop keeps up to two steps out per driver (the driver
/// answers a repeat of either). The learner passes every slot's seed, so the
/// slots' content does not depend on how they are split.
struct DriverBatchEnv<'a, 'b> {
    io: &'a Io<'b>,
    k: usize,
    /// Per driver: its first slot and number of slots.
    parts: Vec<(usize, usize)>,
    /// Per driver: the batch counter its next ActionBatch carries.
    batch: Vec<u32>,
    /// Steps sent and not received, oldest first: the slots, and per driver
    /// concerned its local slots, their positions in the slots, the message.
    out: std::collections::VecDeque<(Vec<usize>, Vec<Sent>)>,
    /// Env steps taken (one per slot stepped).
    steps: u64,
    /// Sends while another step was out.
    overlapped: u64,
    wait: &'a Cell<Duration>,
}

/// One driver's part of a step out: (driver, its local slots, their positions, the message).
type Sent = (usize, Vec<usize>, Vec<usize>, ActionBatch);

/// `k` slots over `n` drivers: contiguous ranges `(first, len)`, the first
/// `k % n` drivers one slot more.
fn split_slots(k: usize, n: usize) -> Vec<(usize, usize)> {
    let mut at = 0;
    (0..n)
        .map(|j| {
            let len = k / n + usize::from(j < k % n);
            let part = (at, len);
            at += len;
            part
        })
        .collect()
}

impl DriverBatchEnv<'_, '_> {
    /// `slots` by driver: `(driver, its local slots, positions in slots)`.
    fn by_driver(&self, slots: &[usize]) -> std::result::Result<Vec<(usize, Vec<usize>, Vec<usize>)>, rl::EnvError> {
        let mut out: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
        for (pos, &s) in slots.iter().enumerate() {
            let j = self
                .parts
                .iter()
                .position(|&(first, len)| (first..first + len).contains(&s))
                .ok_or_else(|| format!("slot {s} outside the {} slots", self.k))?;
            match out.iter_mut().find(|(d, _, _)| *d == j) {
                Some((_, local, at)) => {
                    local.push(s - self.parts[j].0);
                    at.push(pos);
                }
                None => out.push((j, vec![s - self.parts[j].0], vec![pos])),
            }
        }
        Ok(out)
    }
}

impl rl::VecEnv for DriverBatchEnv<'_, '_> {
    fn num_envs(&self) -> usize {
        self.k
    }
    fn obs_dim(&self) -> usize {
        metaworld::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        metaworld::ACT_DIM
    }
    fn reset(&mut self, slots: &[usize], seeds: &[u64]) -> std::result::Result<Vec<Vec<f32>>, rl::EnvError> {
        if !self.out.is_empty() {
            return Err("reset_batch: a step is still out (the training loop receives it first)".into());
        }
        let t = Instant::now();
        let mut out = vec![Vec::new(); slots.len()];
        for (j, local, at) in self.by_driver(slots)? {
            let s: Vec<u64> = if seeds.is_empty() { Vec::new() } else { at.iter().map(|&p| seeds[p]).collect() };
            let o = self.io.reset_batch(j, self.parts[j].1, &local, &s)?;
            self.batch[j] = o.batch;
            for (row, p) in batch_rows(&o, &local)?.into_iter().zip(at) {
                out[p] = row.obs;
            }
        }
        self.wait.set(self.wait.get() + t.elapsed());
        Ok(out)
    }
    fn step(&mut self, slots: &[usize], actions: &[f32]) -> std::result::Result<Vec<rl::Step>, rl::EnvError> {
        self.send(slots, actions)?;
        self.receive(slots)
    }
    fn overlaps(&self) -> bool {
        true
    }
    fn send(&mut self, slots: &[usize], actions: &[f32]) -> std::result::Result<(), rl::EnvError> {
        let ad = metaworld::ACT_DIM;
        if actions.len() != slots.len() * ad {
            return Err(format!("{} actions for {} slots", actions.len(), slots.len()).into());
        }
        let mut sent = Vec::new();
        for (j, local, at) in self.by_driver(slots)? {
            if self.out.iter().filter(|(_, parts)| parts.iter().any(|p| p.0 == j)).count() >= 2 {
                return Err(format!("driver {j}: two steps are out already").into());
            }
            let a: Vec<f32> = at.iter().flat_map(|&p| actions[p * ad..(p + 1) * ad].iter().copied()).collect();
            let msg = self.io.send_batch(j, self.batch[j], &local, &a)?;
            // The driver answers with its counter after this batch.
            self.batch[j] = self.batch[j].wrapping_add(1);
            sent.push((j, local, at, msg));
        }
        self.overlapped += u64::from(!self.out.is_empty());
        self.out.push_back((slots.to_vec(), sent));
        Ok(())
    }
    fn receive(&mut self, slots: &[usize]) -> std::result::Result<Vec<rl::Step>, rl::EnvError> {
        let t = Instant::now();
        let (sent_slots, parts) = self.out.pop_front().ok_or("receive: no step is out")?;
        if sent_slots != slots {
            return Err(format!("receive: the oldest step out is for slots {sent_slots:?}, not {slots:?}").into());
        }
        let mut out: Vec<Option<rl::Step>> = vec![None; slots.len()];
        for (j, local, at, msg) in parts {
            let o = self.io.wait_batch(j, msg.batch.wrapping_add(1), &msg.slots, Some(&msg))?;
            for (row, p) in batch_rows(&o, &local)?.into_iter().zip(at) {
                out[p] = Some(row);
            }
        }
        self.wait.set(self.wait.get() + t.elapsed());
        self.steps += slots.len() as u64;
        Ok(out.into_iter().map(|r| r.expect("every slot answered")).collect())
    }
}

/// Runs `f` on the driver's slots as the training loop and evaluation see
/// them: the single-env contract (`num_envs` 1) or the batched one, with
/// P&C's knowledge-base features on top where there is a knowledge base.
fn with_slots<R>(
    io: &Io<'_>,
    num_envs: usize,
    env: &mut DriverEnv<'_, '_>,
    kb: Option<&mut continual::pandc::KnowledgeBase>,
    f: impl FnOnce(&mut dyn rl::VecEnv) -> R,
) -> R {
    fn lateral<R>(
        slots: &mut dyn rl::VecEnv,
        kb: Option<&mut continual::pandc::KnowledgeBase>,
        f: impl FnOnce(&mut dyn rl::VecEnv) -> R,
    ) -> R {
        match kb {
            Some(kb) => f(&mut continual::pandc::LateralVecEnv::new(slots, kb)),
            None => f(slots),
        }
    }
    if num_envs > 1 {
        let parts = split_slots(num_envs, io.drivers.len());
        let batch = vec![0; parts.len()];
        let mut b = DriverBatchEnv {
            io,
            k: num_envs,
            parts,
            batch,
            out: Default::default(),
            steps: 0,
            overlapped: 0,
            wait: env.wait,
        };
        let r = lateral(&mut b, kb, f);
        env.stats.steps += b.steps;
        env.stats.overlapped += b.overlapped;
        env.stats.resent += io.resent.take();
        r
    } else {
        lateral(&mut rl::Envs::one(env), kb, f)
    }
}

fn obs_f32(o: &Observation) -> Vec<f32> {
    o.observation.iter().map(|&v| v as f32).collect()
}

/// The engaged driver as an [`rl::Env`]: `reset` is `sim/reset`, `step`
/// publishes `sim/action` for the current (episode, step) and waits for the
/// next `sim/observation`. The learner's loops (training, evaluation,
/// distillation rollouts) are then the in-process runner's, on another env.
struct DriverEnv<'a, 'b> {
    io: &'a Io<'b>,
    current: Option<Observation>,
    stats: &'a mut LearnerStats,
    /// Time spent waiting for the driver (round trip + its env step); a cell,
    /// so the training loop's hook reads it while the loop holds the env.
    wait: &'a Cell<Duration>,
}

impl<'a, 'b> DriverEnv<'a, 'b> {
    fn new(io: &'a Io<'b>, stats: &'a mut LearnerStats, wait: &'a Cell<Duration>) -> Self {
        Self { io, current: None, stats, wait }
    }
}

impl rl::Env for DriverEnv<'_, '_> {
    fn obs_dim(&self) -> usize {
        metaworld::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        metaworld::ACT_DIM
    }
    fn reset(&mut self, _seed: u64) -> std::result::Result<Vec<f32>, rl::EnvError> {
        // The goal is fixed per task (the paper's protocol): resets are deterministic.
        let o = self.io.reset()?;
        let x = obs_f32(&o);
        self.current = Some(o);
        Ok(x)
    }
    fn step(&mut self, action: &[f32]) -> std::result::Result<rl::Step, rl::EnvError> {
        let o = self.current.take().ok_or("step before reset")?;
        let t = Instant::now();
        let n = self.io.step(&o, action, self.stats)?;
        self.wait.set(self.wait.get() + t.elapsed());
        self.stats.steps += 1;
        let step = rl::Step {
            obs: obs_f32(&n),
            reward: n.reward as f32,
            terminated: n.terminated,
            truncated: n.truncated,
            success: n.success,
        };
        if !(n.terminated || n.truncated) {
            self.current = Some(n);
        }
        Ok(step)
    }
}

struct LearnerState {
    cfg: SequenceConfig,
    /// Tasks trained (the sequence position the state is at).
    completed: usize,
    /// A goal was accepted and did not succeed: the state is halfway through a task.
    dirty: bool,
    /// Where the state after every task is kept (parameter `state_dir`).
    state_dir: Option<std::path::PathBuf>,
    /// The current task's mid-task state, when the learner came back from one.
    resume: Option<kept::InTask>,
    /// The method's state across tasks (online learner, EWC, BC data, P&C
    /// knowledge base), the same code as the in-process runner's.
    m: MethodState,
    task: Option<usize>,
    stats: LearnerStats,
    /// The run-level RNG stream ([`continual::runner::run_rng`]).
    rng: rand_chacha::ChaCha8Rng,
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] = &[
    "config",
    "state_dir",
    "driver_timeout_secs",
    names::DRIVERS_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// Runs the node until `shutdown`.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<LearnerStats> {
    let mut node = Node::new("learner", args, None)?;
    node.params().check_known(PARAMS)?;
    let cfg = load_config(&node)?;
    if cfg.shared_head {
        bail!(
            "shared_head: the policy node serves one head per task; run shared-head configs in-process (crl sequence)"
        );
    }
    let n_drivers = names::drivers(node.params())?;
    if n_drivers > 1 && cfg.num_envs < n_drivers {
        bail!(
            "parameter {}: {n_drivers} drivers need at least one env each (num_envs is {}); the single-env \
             contract has one driver",
            names::DRIVERS_PARAM,
            cfg.num_envs
        );
    }
    let me = node.fully_qualified_name();
    let obs = node.subscription::<Observation>(names::SIM_OBSERVATION, qos::control())?;
    let drivers = (0..n_drivers).map(|j| DriverLink::new(&mut node, j)).collect::<Result<Vec<_>>>()?;
    let io = Io {
        me: me.clone(),
        act: node.publisher(names::SIM_ACTION, qos::control())?,
        obs: &obs,
        reset: node.client(names::SIM_RESET)?,
        drivers,
        progress: node.publisher(names::LEARNER_PROGRESS, qos::control())?,
        shutdown,
        ticker: std::cell::RefCell::new(transport::Ticker::new(transport::Rto::LOCKSTEP_MIN / 2)),
        resent: Cell::new(0),
        rto: std::cell::RefCell::new(transport::Rto::lockstep()),
        clock: node.clock(),
        driver_timeout: Duration::from_secs(node.params().u64("driver_timeout_secs", 30)?.max(1)),
    };
    let online_pub = BulkSender::new(&mut node, names::LEARNER_ONLINE_ACTOR, BulkSenderConfig::default())?;
    let data_pub = BulkSender::new(&mut node, names::LEARNER_DISTILL_DATA, BulkSenderConfig::default())?;
    let switch = node.server::<SwitchTask_Request, SwitchTask_Response>(names::LEARNER_SWITCH_TASK)?;
    let train =
        node.action_server::<TrainTask_Goal, TrainTask_Result, TrainTask_Feedback>(names::LEARNER_TRAIN_TASK)?;
    let state_dir = node.params().optional_path("state_dir")?;
    let mut st = LearnerState {
        m: MethodState::new(&cfg, metaworld::OBS_DIM, metaworld::ACT_DIM)?,
        cfg: cfg.clone(),
        completed: 0,
        dirty: false,
        state_dir,
        resume: None,
        task: None,
        stats: LearnerStats::default(),
        rng: continual::runner::run_rng(&cfg),
    };
    if let Some(k) = st.state_dir.as_deref().and_then(kept::newest) {
        kept::restore(&mut st, k)?;
        let mid = st.resume.as_ref().map_or(String::new(), |t| format!(", task {k} at step {}", t.steps));
        tracing::info!(completed = k, "resumed from the state after task {k}{mid}");
    }
    let state = Mutex::new(st);
    tracing::info!(method = cfg.method.name(), tasks = ?cfg.tasks, drivers = n_drivers, "learner ready");
    std::thread::scope(|s| {
        s.spawn(|| {
            futures::executor::block_on(futures::future::join(
                online_pub.serve_requests_until(shutdown),
                data_pub.serve_requests_until(shutdown),
            ))
        });
        s.spawn(|| {
            serve_until(&switch, shutdown, |req| {
                let mut g = match state.try_lock() {
                    Ok(g) => g,
                    Err(std::sync::TryLockError::Poisoned(e)) => e.into_inner(),
                    Err(std::sync::TryLockError::WouldBlock) => {
                        return SwitchTask_Response {
                            ok: false,
                            message: transport::contract::LEARNER_BUSY.into(),
                            known_tasks: Vec::new(),
                        }
                    }
                };
                match switch_task(&mut g, &req) {
                    Ok(m) => SwitchTask_Response { ok: true, message: m, known_tasks: Vec::new() },
                    Err(e) => {
                        SwitchTask_Response { ok: false, message: format!("{e:#}"), known_tasks: g.cfg.tasks.clone() }
                    }
                }
            })
        });
        while !shutdown.is_set() {
            let Some(new) = futures::executor::block_on(transport::node::with_timeout(
                Duration::from_millis(300),
                train.next_goal(),
            )) else {
                continue;
            };
            let new = match new {
                Ok(n) => n,
                Err(e) => {
                    tracing::warn!(error = %e, "learner/train_task goal");
                    continue;
                }
            };
            let goal = new.goal().clone();
            let mut g = state.lock().unwrap_or_else(|e| e.into_inner());
            if let Err(e) = check_goal(&g, &goal) {
                // A ROS 2 goal response carries no reason: it goes to the log.
                tracing::warn!(error = %format!("{e:#}"), "learner/train_task goal rejected");
                if let Err(e) = new.reject() {
                    tracing::warn!(error = %e, "rejecting a goal");
                }
                continue;
            }
            let active = match new.accept() {
                Ok(a) => a,
                Err(e) => {
                    tracing::warn!(error = %e, "accepting a goal");
                    continue;
                }
            };
            g.dirty = true;
            let r = train_task(&mut g, &goal, &io, &active, &online_pub, &data_pub);
            if let Err(e) = io.engage(false) {
                tracing::warn!(error = %format!("{e:#}"), "releasing the driver");
            }
            let ended = match r {
                Ok((result, false)) => active.succeed(result),
                Ok((result, true)) => active.canceled(result),
                Err(e) => {
                    tracing::warn!(error = %format!("{e:#}"), "train_task failed");
                    active.abort(TrainTask_Result { ok: false, message: format!("{e:#}"), ..Default::default() })
                }
            };
            if let Err(e) = ended {
                tracing::warn!(error = %e, "sending the train_task result");
            }
        }
    });
    let st = state.lock().unwrap_or_else(|e| e.into_inner()).stats.clone();
    Ok(st)
}

fn switch_task(g: &mut LearnerState, req: &SwitchTask_Request) -> Result<String> {
    let i =
        g.cfg.task_index(&req.task).with_context(|| format!("task {:?} is not in this run's sequence", req.task))?;
    if g.state_dir.is_some() && (g.completed != i || g.dirty) {
        // A task redone (after a fault somewhere in the graph) starts from
        // the state before it, or its last mid-task state, as the first time.
        let why = if g.dirty { "its training did not finish" } else { "the learner is elsewhere in the sequence" };
        tracing::info!(task = %req.task, index = i, completed = g.completed, why, "going back to the state before it");
        kept::restore(g, i)?;
    }
    if let Some(t) = g.resume.as_ref().filter(|t| t.index == i) {
        // The learner is as it was at that step: only the method's term goes back on.
        g.m.install_term(i)?;
        g.task = Some(i);
        return Ok(format!("task {} (index {i}) resumes at step {}", req.task, t.steps));
    }
    g.resume = None;
    if req.reset_networks {
        // A fresh online actor and critic (R&D always gets one).
        g.m.learner = None;
    }
    g.m.prepare(i)?;
    g.task = Some(i);
    let head = g.m.learner.as_ref().map(|l| l.head()).unwrap_or(0);
    Ok(format!(
        "task {} (index {i}), head {head}, reset {}",
        req.task,
        req.reset_networks || g.cfg.method == Method::Rnd
    ))
}

/// Why a goal cannot run now (it is then rejected).
fn check_goal(g: &LearnerState, goal: &TrainTask_Goal) -> Result<()> {
    let i = g.task.context("call learner/switch_task first")?;
    if g.cfg.tasks[i] != goal.task {
        bail!("train_task {:?} but the current task is {:?}", goal.task, g.cfg.tasks[i]);
    }
    Ok(())
}

type Goal = transport::ActiveGoal<TrainTask_Goal, TrainTask_Result, TrainTask_Feedback>;

/// Trains the accepted goal; `(result, canceled)`.
///
/// The steps of the in-process runner's task, on the engaged driver:
/// ClonEx's exploration over previous heads, the training loop (P&C's
/// active column sees the knowledge base's features), the online learner's
/// own evaluation, then R&D's distillation data for the distiller node or,
/// for the other methods, the method's end-of-task step here and the
/// deployable policy (multi-head learner, P&C's knowledge base) for the
/// policy node.
fn train_task(
    g: &mut LearnerState,
    req: &TrainTask_Goal,
    io: &Io<'_>,
    active: &Goal,
    online_pub: &BulkSender,
    data_pub: &BulkSender,
) -> Result<(TrainTask_Result, bool)> {
    check_goal(g, req)?;
    let i = g.task.context("call learner/switch_task first")?;
    let budget = if req.budget_steps > 0 { req.budget_steps } else { g.cfg.steps_per_task };
    let cfg = g.cfg.clone();
    let max_steps = metaworld::MAX_PATH_LENGTH;
    io.engage(true)?;
    let env_wait = Cell::new(Duration::ZERO);
    let mut env = DriverEnv::new(io, &mut g.stats, &env_wait);
    let m = &mut g.m;
    // The in-process runner's run-level stream, drawn at the same points
    // (ClonEx's exploration, reset seeds, the method's step), so a graph run
    // and `crl sequence` of one config train the same learner.
    let rng = &mut g.rng;
    // A task resumed from a mid-task state (switch_task kept it for this task).
    let resume = g.resume.take().filter(|t| t.index == i);
    let (task_start, recent, mut next_ckpt) = match &resume {
        Some(t) => (t.task_start, t.recent.clone(), t.next_ckpt),
        None => {
            // ClonEx's exploration steps count in the task's budget (the official code).
            let task_start = m.learner.as_ref().map(|l| l.agent_ref().env_steps()).unwrap_or(0);
            if cfg.method == Method::Clonex {
                let x = m.explore_best_head(i, &mut env, rng)?;
                tracing::info!(task = %req.task, exploration = %x, "clonex exploration");
            }
            (task_start, Vec::new(), cfg.eval_every_steps)
        }
    };
    // Mid-task states at the in-process runner's checkpoint points: the first
    // episode boundary at or after every `eval_every_steps` (with state_dir).
    let ckpt_every = if g.state_dir.is_some() { cfg.eval_every_steps } else { 0 };
    let first_step = m.learner.as_ref().map(|l| l.agent_ref().env_steps()).unwrap_or(0) - task_start;
    let t0 = Instant::now();
    let (sps, final_success) = {
        let mut next_progress = (first_step / 1000 + 1) * 1000;
        let mut canceled = None;
        let mut lp =
            rl::rollout::TrainLoop::new(rl::rollout::SuccessWindow::from_recent(rl::rollout::SUCCESS_WINDOW, &recent));
        loop {
            let learner = m.learner.as_mut().context("no learner")?;
            let stopped = with_slots(io, cfg.num_envs, &mut env, m.kb.as_mut(), |e| -> Result<rl::rollout::Stopped> {
                let mut seeds = rl::rollout::ResetSeeds::Rng(&mut *rng);
                lp.run(e, learner.agent(), task_start + budget, &mut seeds, &mut |_, r| -> Result<Flow> {
                    let steps = r.env_steps - task_start;
                    if steps % 100 == 0 && active.cancel_requested() {
                        canceled = Some(steps);
                        return Ok(Flow::Stop);
                    }
                    if steps >= next_progress {
                        next_progress += 1000;
                        let elapsed = t0.elapsed();
                        let sps = (steps - first_step) as f64 / elapsed.as_secs_f64().max(1e-9);
                        let sr = r.window.rate();
                        let ret = r.running_return;
                        let wait = env_wait.get();
                        let _ = active.publish_feedback(TrainTask_Feedback {
                            steps,
                            steps_per_sec: sps,
                            success_rate: sr,
                            episodic_return: ret,
                        });
                        let _ = io.progress.publish(Progress {
                            header: crl_msgs::std_msgs::msg::Header { stamp: io.clock.now(), frame_id: String::new() },
                            node: io.me.clone(),
                            task: req.task.clone(),
                            steps,
                            budget_steps: budget,
                            steps_per_sec: sps,
                            success_rate: sr,
                            episodic_return: ret,
                            metric_names: vec!["time/driver_wait_s".into(), "time/learner_s".into()],
                            metric_values: vec![wait.as_secs_f64(), (elapsed - wait.min(elapsed)).as_secs_f64()],
                        });
                        if steps % 10_000 == 0 {
                            tracing::info!(task = %req.task, steps, of = budget, sps = format!("{sps:.0}"), train_success = format!("{sr:.2}"), "progress");
                        }
                    }
                    // A mid-task state is due at this episode boundary (no episode open).
                    let due = ckpt_every > 0 && steps >= next_ckpt && steps < budget && r.batch_end && r.open_episodes == 0;
                    Ok(if due { Flow::Stop } else { Flow::Continue })
                })
            })?;
            if canceled.is_some() || stopped == rl::rollout::Stopped::Budget {
                break;
            }
            let steps = m.learner.as_ref().map(|l| l.agent_ref().env_steps()).unwrap_or(0) - task_start;
            while next_ckpt <= steps {
                next_ckpt += ckpt_every;
            }
            let t = kept::InTask { index: i, task_start, next_ckpt, recent: lp.window().recent(), steps };
            if let Some(root) = g.state_dir.as_deref() {
                kept::save_in_task(root, m, rng, env.stats.tasks, i, &t)?;
            }
        }
        if let Some(steps) = canceled {
            tracing::info!(task = %req.task, steps, "train_task canceled");
            let message = format!("canceled after {steps} of {budget} steps");
            return Ok((TrainTask_Result { ok: false, message, steps, ..Default::default() }, true));
        }
        let learner = m.learner.as_mut().context("no learner")?;
        let wait = env_wait.get();
        let train_secs = t0.elapsed().as_secs_f64();
        let sps = (budget - first_step) as f64 / train_secs.max(1e-9);
        let w = wait.as_secs_f64();
        tracing::info!(
            task = %req.task,
            sps = format!("{sps:.0}"),
            train_s = format!("{train_secs:.1}"),
            driver_wait_s = format!("{w:.1}"),
            learner_s = format!("{:.1}", train_secs - w),
            wait_per_step_us = format!("{:.0}", w * 1e6 / budget.max(1) as f64),
            num_envs = cfg.num_envs,
            "training loop done"
        );
        // The online learner's own deterministic success, through the driver
        // (its slots at once with the batched contract; the same result).
        let agent = learner.agent();
        let seed = continual::seeds::evaluation(cfg.seed);
        let r = with_slots(io, cfg.num_envs, &mut env, m.kb.as_mut(), |e| {
            rl::evaluate_vec(e, &mut |o, a| agent.act_deterministic(o, a), cfg.eval_episodes, seed, max_steps)
        })?;
        (sps, r.success_rate)
    };
    let version = u32::try_from(env.stats.tasks + 1).context("version")?;
    let trained = TaskRef { task: req.task.clone(), index: u32::try_from(i).context("task index")? };
    let meta_for =
        |tasks: &[String]| WeightsMeta { tasks: tasks.to_vec(), version, trained: Some(trained.clone()) }.to_metadata();
    let (online, dist) = if cfg.method == Method::Rnd {
        // R&D: the distiller node distils; it gets the online actor and its
        // states labelled with the online Gaussian (replay states, or rollouts
        // of the online policy through the driver, as `distill.data` says).
        let n =
            if i == 0 { cfg.distill.expert_states_per_task.min(cfg.distill.data_size) } else { cfg.distill.data_size };
        let states = m.task_states(&mut env, n, cfg.distill.data, max_steps, rng)?;
        io.engage(false)?;
        let learner = m.learner.as_mut().context("no learner")?;
        let head = learner.head();
        let (bytes, data) = learner.with_policy(|p| -> Result<_> {
            let d = continual::distill::DistillSet::label_states(p, head, states);
            Ok((p.to_safetensors()?, d))
        })??;
        let meta = meta_for(&[req.task.clone()]);
        let online = futures::executor::block_on(online_pub.send(KIND_WEIGHTS, &meta, bytes))?;
        let f = data.to_tensor_file(metaworld::OBS_DIM, metaworld::ACT_DIM);
        let data_meta = DistillDataMeta { task: trained.clone(), version }.to_metadata();
        let dist = futures::executor::block_on(data_pub.send(KIND_DISTILL_BUFFER, &data_meta, f.to_bytes()?))?;
        (online.transfer_id, dist.transfer_id)
    } else {
        // The method's end-of-task step (EWC's Fisher, BC data, P&C's
        // compression), then the deployable policy, one head per task.
        let finish = m.finish_task(i, &mut env, max_steps, rng)?;
        io.engage(false)?;
        tracing::info!(task = %req.task, method = cfg.method.name(), %finish, "method step");
        let bytes = m.with_deployable(|p| p.to_safetensors())??;
        let meta = meta_for(&cfg.tasks);
        let online = futures::executor::block_on(online_pub.send(KIND_WEIGHTS, &meta, bytes))?;
        (online.transfer_id, String::new())
    };
    if let Some(Learner::Sac(s)) = m.learner.as_mut() {
        // The next task starts with an empty buffer anyway.
        s.buffer.clear();
    }
    g.stats.tasks += 1;
    g.completed = i + 1;
    g.dirty = false;
    // Kept before the result goes out: a learner that dies now comes back
    // with this task trained.
    kept::save(g)?;
    tracing::info!(task = %req.task, steps = budget, sps = format!("{sps:.0}"), final_success, "task trained");
    let result = TrainTask_Result {
        ok: true,
        message: String::new(),
        steps: budget,
        final_success_rate: final_success,
        steps_per_sec: sps,
        online_transfer_id: online,
        distill_transfer_id: dist,
    };
    Ok((result, false))
}

/// The learner's state after each task, in `state_dir/after_<k>/`.
mod kept {
    use super::LearnerState;
    use anyhow::{bail, Context, Result};
    use continual::{checkpoint, MethodState};
    use std::path::{Path, PathBuf};

    /// What `learner_node.json` holds beside the method's state.
    #[derive(serde::Serialize, serde::Deserialize)]
    struct NodeState {
        completed: usize,
        stats_tasks: u64,
        rng: rl::RngState,
        /// In `in_task/`: where the task stood.
        #[serde(default)]
        in_task: Option<InTask>,
    }

    /// A task's training loop at a mid-task state (an episode boundary).
    #[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
    pub struct InTask {
        pub index: usize,
        /// The agent's env-step counter when the task started.
        pub task_start: u64,
        /// Task step of the next mid-task state.
        pub next_ckpt: u64,
        /// Success of the last training episodes.
        pub recent: Vec<bool>,
        /// Task steps done.
        pub steps: u64,
    }

    const IN_TASK: &str = "in_task";

    /// Writes the state in the middle of task `i` (`state_dir/in_task/`).
    pub fn save_in_task(
        root: &Path,
        m: &MethodState,
        rng: &rand_chacha::ChaCha8Rng,
        stats_tasks: u64,
        i: usize,
        t: &InTask,
    ) -> Result<()> {
        std::fs::create_dir_all(root).with_context(|| format!("parameter state_dir: {}", root.display()))?;
        let dir = root.join(IN_TASK);
        let tmp = checkpoint::partial(&dir)?;
        checkpoint::save_method(m, &tmp)?;
        let ns = NodeState { completed: i, stats_tasks, rng: rl::RngState::capture(rng), in_task: Some(t.clone()) };
        continual::store::write_atomic(&tmp.join(MARKER), serde_json::to_string(&ns)?.as_bytes())?;
        checkpoint::swap_in(&tmp, &dir)?;
        tracing::info!(task = i, steps = t.steps, "mid-task state kept");
        Ok(())
    }

    const MARKER: &str = "learner_node.json";

    fn after(root: &Path, k: usize) -> PathBuf {
        checkpoint::after_dir(root, k)
    }

    /// The largest k with a whole `after_<k>/`.
    pub fn newest(root: &Path) -> Option<usize> {
        checkpoint::newest_after(root, MARKER)
    }

    /// Writes the state after `g.completed` tasks; keeps that and the one before.
    pub fn save(g: &LearnerState) -> Result<()> {
        let Some(root) = g.state_dir.as_deref() else { return Ok(()) };
        std::fs::create_dir_all(root).with_context(|| format!("parameter state_dir: {}", root.display()))?;
        let dir = after(root, g.completed);
        let tmp = checkpoint::partial(&dir)?;
        checkpoint::save_method(&g.m, &tmp)?;
        let ns = NodeState {
            completed: g.completed,
            stats_tasks: g.stats.tasks,
            rng: rl::RngState::capture(&g.rng),
            in_task: None,
        };
        continual::store::write_atomic(&tmp.join(MARKER), serde_json::to_string(&ns)?.as_bytes())?;
        checkpoint::swap_in(&tmp, &dir)?;
        // The finished task's mid-task state is of no use any more.
        let _ = std::fs::remove_dir_all(root.join(IN_TASK));
        checkpoint::prune_after(root, g.completed);
        Ok(())
    }

    /// Puts `g` in the state after `k` tasks: a fresh one for k = 0, else
    /// what [`save`] kept.
    pub fn restore(g: &mut LearnerState, k: usize) -> Result<()> {
        let mut m = MethodState::new(&g.cfg, metaworld::OBS_DIM, metaworld::ACT_DIM)?;
        let (mut tasks, mut rng) = (0, continual::runner::run_rng(&g.cfg));
        if k > 0 {
            let Some(root) = g.state_dir.as_deref() else {
                bail!("the state after task {} was not kept (parameter state_dir)", k - 1)
            };
            let ns: NodeState = checkpoint::read_after(root, k, MARKER, |n: &NodeState| n.completed)?;
            checkpoint::load_method(&mut m, &after(root, k), k, None)?;
            tasks = ns.stats_tasks;
            rng = ns.rng.restore()?;
        }
        g.m = m;
        g.rng = rng;
        g.stats.tasks = tasks;
        g.completed = k;
        g.dirty = false;
        g.task = None;
        g.resume = None;
        // Task k's mid-task state, if one was kept after that task began.
        let Some(dir) = g.state_dir.as_deref().map(|r| r.join(IN_TASK)) else { return Ok(()) };
        let p = dir.join(MARKER);
        let Ok(bytes) = std::fs::read(&p) else { return Ok(()) };
        let ns: NodeState = serde_json::from_slice(&bytes).with_context(|| format!("{} is damaged", p.display()))?;
        let Some(t) = ns.in_task.filter(|t| t.index == k && ns.completed == k) else { return Ok(()) };
        let mut m = MethodState::new(&g.cfg, metaworld::OBS_DIM, metaworld::ACT_DIM)?;
        checkpoint::load_method(&mut m, &dir, k, Some(k))?;
        g.m = m;
        g.rng = ns.rng.restore()?;
        g.stats.tasks = ns.stats_tasks;
        tracing::info!(task = k, steps = t.steps, "task {k} resumes from its mid-task state at step {}", t.steps);
        g.resume = Some(t);
        Ok(())
    }
}
