//! The simulator as a driver: Meta-World (crates/metaworld) behind the driver
//! contract every other node talks to. A real arm driver replaces this node
//! by keeping the same contract:
//!
//! - publishes `sim/observation` (crl_msgs/Observation) after every reset and
//!   accepted step, `/joint_states` (sensor_msgs/JointState, sensor QoS) and
//!   `sim/ee_pose` (geometry_msgs/PoseStamped);
//! - subscribes `sim/action` (crl_msgs/Action) and steps once per action that
//!   comes from the engaged driver and answers the current (episode, step);
//!   a repeat of the action just answered gets the same observation again
//!   (its sender lost it: a lossy link); other stale actions, actions from
//!   other nodes, wrong lengths and non-finite values are dropped and counted;
//! - serves `sim/switch_task` (unknown task -> ok=false with the known
//!   tasks), `sim/reset` (starts an episode, returns and publishes its first
//!   observation) and `sim/engage` (chooses the one driver explicitly).
//!
//! The batched contract (a learner training on `num_envs` > 1 copies of the
//! task; a real arm, one environment, need not offer it):
//! `sim/reset_batch` (crl_msgs/ResetBatch) keeps `num_envs` environments
//! ("slots") of the current task and goal and starts episodes in the listed
//! slots (their first observations go out on `sim/observation_batch`, the
//! reply names that message's batch counter); `sim/action_batch` (crl_msgs/ActionBatch) steps the listed slots
//! together when it carries the current batch counter, and each step or
//! reset is answered by one `sim/observation_batch` (crl_msgs/ObservationBatch).
//! A repeat of one of the last two answered batches gets the same answer again; other
//! stale batches, other senders, bad slots, lengths and values are dropped
//! and counted. `/joint_states` and `sim/ee_pose` follow the single-env
//! contract's environment only.
//!
//! Time: `/clock` (rosgraph_msgs/Clock) after every env step, simulated time
//! moving `frame_skip` x MuJoCo's time step (5 x 2.5 ms) per step (a step of
//! the batched slots counts once), from 0 at start and never back. Stamps are
//! wall time, or this simulated time with `use_sim_time:=true`.
//!
//! Lifecycle (REP-2006, `transport::lifecycle`): a managed node, as a real
//! arm's driver is. Only `active` steps and publishes: in `unconfigured` and
//! `inactive` every action is dropped (counted as `inactive`), `sim/reset` and
//! `sim/reset_batch` refuse, and `sim/switch_task` and `sim/engage` still
//! answer once configured; `deactivate` ends the running episodes (an arm
//! stops; the next episode starts with a reset); `shutdown` stops the node.
//! The model is loaded at start from the parameters, so a bad `task` fails
//! the process before any manager sees it. `autostart:=true` (default)
//! configures and activates at start.
//!
//! Camera (off unless `camera` names one): `sim/camera/image/compressed`
//! (sensor_msgs/CompressedImage, PNG, sensor QoS) of the single-env
//! contract's environment, drawn offscreen with MuJoCo's renderer
//! (crates/render) after every reset and every `camera_every`-th step, after
//! that step's observation went out (a frame costs tens of milliseconds of
//! software GL here: the driver steps that much slower).
//!
//! Parameters: `task` (initial task, default `reach`), `seed` (goal seed, 0: a task's goal
//! without an explicit one is its first train task in Meta-World's MT50(seed), the paper's),
//! `autostart` (default true), `camera` (a camera of the model: `corner`,
//! `corner2`, `corner3`, `topview`, `behindGripper`, `gripperPOV`; default
//! empty: none), `camera_every` (env steps per frame, default 8: 10 frames per
//! simulated second), `camera_size` (default `320x240`).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::msg::{Action, ActionBatch, Observation, ObservationBatch};
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, ResetBatch_Request, ResetBatch_Response, Reset_Request, Reset_Response,
    SwitchTask_Request, SwitchTask_Response,
};
use crl_msgs::geometry_msgs::msg::{Point, Pose, PoseStamped, Quaternion};
use crl_msgs::rosgraph_msgs::msg::Clock as ClockMsg;
use crl_msgs::sensor_msgs::msg::{CompressedImage, JointState};
use transport::driver::{Admit, Lockstep, Unstepped};
use transport::lifecycle::{self, Lifecycle, Managed};
use transport::runtime::Shutdown;
use transport::{names, qos, Node, RosArgs};

/// Counters of what the node accepted and dropped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SimStats {
    /// Actions that stepped the simulator.
    pub steps: u64,
    /// Episodes started.
    pub resets: u64,
    /// `sim/action`s not carried out, by reason (and action batches from a
    /// node that is not the engaged driver, as `not_engaged`).
    pub actions: Unstepped,
    /// Samples on sim/action that did not decode.
    pub malformed: u64,
    /// Task switches.
    pub switches: u64,
    /// Env steps taken through `sim/action_batch` (one per slot stepped).
    pub batch_steps: u64,
    /// Episodes started through `sim/reset_batch`.
    pub batch_resets: u64,
    /// Action batches dropped: stale counter, bad slots, lengths or values.
    pub batch_dropped: u64,
    /// Action batches answered again (a repeat of the last answered batch).
    pub batch_repeats: u64,
    /// Actions and action batches dropped because the node was not `active`.
    pub inactive: u64,
    /// Camera frames published, and frames that could not be drawn (logged).
    pub camera_frames: u64,
    pub camera_failures: u64,
}

/// Answers to action batches kept for repeats.
const ANSWERS_KEPT: usize = 2;

/// The most slots `sim/reset_batch` keeps.
pub const MAX_SLOTS: usize = 64;

/// One environment of the batched contract.
struct Slot {
    env: metaworld::SawyerEnv,
    episode: u32,
    step: u32,
    live: bool,
}

/// The batched contract's slots and counter.
#[derive(Default)]
struct Batch {
    slots: Vec<Slot>,
    /// What the next ActionBatch must carry.
    counter: u32,
    /// The last [`ANSWERS_KEPT`] ObservationBatches sent for ActionBatches,
    /// with those batches' counters and slots (oldest first): a repeat of
    /// either gets its answer again (a learner keeps up to two steps out).
    last: std::collections::VecDeque<(u32, Vec<u32>, ObservationBatch)>,
}

const ARM_JOINTS: [&str; 9] =
    ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6", "r_close", "l_close"];

struct Sim {
    env: metaworld::SawyerEnv,
    seed: u64,
    goal: Vec<f64>,
    /// The single-env contract's episode, step, engaged driver and last answer.
    ls: Lockstep,
    stats: SimStats,
    joints: Vec<(String, usize)>,
    batch: Batch,
    /// Stamps: the node's clock (wall, or with `use_sim_time` this simulator's time).
    clock: transport::Clock,
    /// Simulated time: `step_nanos` per env step (a step of the batched slots
    /// counts once: they run side by side), never reset, published on `/clock`.
    sim_nanos: u64,
    step_nanos: u64,
    /// The camera, when the `camera` parameter names one.
    camera: Option<SimCamera>,
}

/// The driver's camera: which, how often, how large, and its renderer.
struct SimCamera {
    name: String,
    every: u64,
    size: (u32, u32),
    /// Made for the current model; a task switch drops it (the next frame makes one).
    renderer: Option<render::Renderer>,
    steps: u64,
}

impl SimCamera {
    /// From the parameters; None when `camera` is empty. The camera must be
    /// the model's, and a renderer is made at once, so a machine that cannot
    /// draw fails at start, not at the first frame.
    fn from_params(p: &transport::Params, env: &metaworld::SawyerEnv) -> Result<Option<Self>> {
        let name = p.string("camera", "")?;
        let every = p.u64("camera_every", 8)?;
        let size_text = p.string("camera_size", "320x240")?;
        if name.is_empty() {
            return Ok(None);
        }
        anyhow::ensure!(every > 0, "parameter camera_every: must be > 0");
        let size = render::parse_size(&size_text).context("parameter camera_size")?;
        let model = env.core().sim.model();
        model.id(mujoco::ObjKind::Camera, &name).with_context(|| format!("parameter camera: {name}"))?;
        let renderer = render::Renderer::new(model, size.0, size.1).context("parameter camera: offscreen rendering")?;
        Ok(Some(SimCamera { name, every, size, renderer: Some(renderer), steps: 0 }))
    }
}

impl Sim {
    fn make(task: &str, goal: &[f64], seed: u64) -> Result<(metaworld::SawyerEnv, Vec<f64>)> {
        let mut env = metaworld::make(task)?;
        let goal = if goal.is_empty() {
            metaworld::goals::set_mt50_goal(&mut env, seed)?
        } else {
            env.set_goal(goal)?;
            goal.to_vec()
        };
        Ok((env, goal))
    }

    fn joint_ids(env: &metaworld::SawyerEnv) -> Vec<(String, usize)> {
        let m = env.core().sim.model();
        ARM_JOINTS.iter().filter_map(|n| m.joint_id(n).ok().map(|j| (n.to_string(), m.jnt_qpos_adr(j)))).collect()
    }

    /// Simulated time moves one env step on; the node's clock follows it
    /// when it is a sim clock.
    fn tick(&mut self) {
        self.sim_nanos += self.step_nanos;
        self.clock.advance_to(&transport::clock::time_from_nanos(self.sim_nanos));
    }

    fn observation(&self, obs: &[f64], reward: f64, success: bool, truncated: bool) -> Observation {
        Observation {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: "world".into() },
            task: self.env.name().to_string(),
            episode: self.ls.episode,
            step: self.ls.step,
            observation: obs.to_vec(),
            reward,
            success,
            truncated,
            terminated: false,
        }
    }

    fn joint_state(&self) -> JointState {
        let qpos = self.env.core().sim.qpos();
        JointState {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: "world".into() },
            name: self.joints.iter().map(|(n, _)| n.clone()).collect(),
            position: self.joints.iter().map(|(_, a)| qpos[*a]).collect(),
            velocity: Vec::new(),
            effort: Vec::new(),
        }
    }

    /// The camera's frame of the single env, when one is due: after a reset
    /// (`reset`) and after every `camera_every`-th step since.
    fn camera_frame(&mut self, reset: bool) -> Option<CompressedImage> {
        let Sim { camera, env, clock, stats, .. } = self;
        let cam = camera.as_mut()?;
        if reset {
            cam.steps = 0;
        } else {
            cam.steps += 1;
            if cam.steps % cam.every != 0 {
                return None;
            }
        }
        let drawn = (|| -> Result<Vec<u8>> {
            let model = env.core().sim.model();
            let renderer = match &mut cam.renderer {
                Some(r) => r,
                None => cam.renderer.insert(render::Renderer::new(model, cam.size.0, cam.size.1)?),
            };
            let camera = render::Camera::Named(cam.name.clone());
            Ok(render::encode_png(&renderer.render(&env.core().sim, &camera)?)?)
        })();
        match drawn {
            Ok(data) => {
                stats.camera_frames += 1;
                Some(CompressedImage {
                    header: crl_msgs::std_msgs::msg::Header {
                        stamp: clock.now(),
                        frame_id: format!("camera_{}", cam.name),
                    },
                    format: "png".into(),
                    data,
                })
            }
            Err(e) => {
                stats.camera_failures += 1;
                if stats.camera_failures == 1 {
                    tracing::warn!(error = %format!("{e:#}"), camera = %cam.name, "camera frame not drawn (logged once)");
                }
                None
            }
        }
    }

    fn ee_pose(&self) -> PoseStamped {
        let p = self.env.core().hand_pos();
        PoseStamped {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: "world".into() },
            pose: Pose {
                position: Point { x: p[0], y: p[1], z: p[2] },
                orientation: Quaternion { x: 0.0, y: 1.0, z: 0.0, w: 0.0 },
            },
        }
    }
}

impl Sim {
    /// `sim/reset_batch`: (re)makes the slots when their number or the task
    /// changed, then starts an episode in each listed slot.
    fn reset_batch(&mut self, req: &ResetBatch_Request) -> Result<ObservationBatch> {
        let k = req.num_envs as usize;
        anyhow::ensure!((1..=MAX_SLOTS).contains(&k), "num_envs: must be 1..={MAX_SLOTS} (got {k})");
        check_slots(&req.slots, k)?;
        anyhow::ensure!(
            req.seeds.is_empty() || req.seeds.len() == req.slots.len(),
            "seeds: {} for {} slots",
            req.seeds.len(),
            req.slots.len()
        );
        if self.batch.slots.len() != k {
            let task = self.env.name().to_string();
            self.batch.slots = (0..k)
                .map(|_| {
                    let (env, _) = Sim::make(&task, &self.goal, self.seed)?;
                    Ok(Slot { env, episode: 0, step: 0, live: false })
                })
                .collect::<Result<_>>()?;
        }
        let mut rows = Vec::with_capacity(req.slots.len());
        for &i in &req.slots {
            let slot = &mut self.batch.slots[i as usize];
            let obs = slot.env.reset()?;
            slot.episode += 1;
            slot.step = 0;
            slot.live = true;
            self.stats.batch_resets += 1;
            rows.push((i, obs.to_vec(), 0.0, false, false));
        }
        self.batch.counter = self.batch.counter.wrapping_add(1);
        Ok(self.observation_batch(&rows))
    }

    /// `sim/action_batch`: the answer to send, if any (drops are counted).
    fn step_batch(&mut self, a: &ActionBatch) -> Option<ObservationBatch> {
        if a.source != self.ls.driver() || self.ls.driver().is_empty() {
            self.stats.actions.not_engaged += 1;
            return None;
        }
        if a.batch != self.batch.counter {
            match self.batch.last.iter().find(|(b, slots, _)| *b == a.batch && *slots == a.slots) {
                Some((_, _, o)) => {
                    self.stats.batch_repeats += 1;
                    return Some(o.clone());
                }
                None => {
                    self.stats.batch_dropped += 1;
                    return None;
                }
            }
        }
        let ad = metaworld::ACT_DIM;
        let valid = check_slots(&a.slots, self.batch.slots.len()).is_ok()
            && a.actions.len() == a.slots.len() * ad
            && a.actions.iter().all(|v| v.is_finite())
            && a.slots.iter().all(|&i| self.batch.slots[i as usize].live);
        if !valid {
            self.stats.batch_dropped += 1;
            tracing::warn!(slots = ?a.slots, actions = a.actions.len(), "invalid action batch dropped");
            return None;
        }
        let mut rows = Vec::with_capacity(a.slots.len());
        for (&i, act) in a.slots.iter().zip(a.actions.chunks(ad)) {
            let slot = &mut self.batch.slots[i as usize];
            match slot.env.step(act) {
                Ok(st) => {
                    slot.step += 1;
                    slot.live = !st.truncated;
                    self.stats.batch_steps += 1;
                    rows.push((i, st.obs.to_vec(), st.reward, st.info.success, st.truncated));
                }
                Err(e) => {
                    // Slots before this one stepped: the batch still answers, this slot's episode ends.
                    tracing::warn!(slot = i, error = %e, "batched step refused");
                    slot.live = false;
                    rows.push((i, vec![0.0; metaworld::OBS_DIM], 0.0, false, true));
                }
            }
        }
        self.tick();
        let answered = self.batch.counter;
        self.batch.counter = self.batch.counter.wrapping_add(1);
        let o = self.observation_batch(&rows);
        if self.batch.last.len() == ANSWERS_KEPT {
            self.batch.last.pop_front();
        }
        self.batch.last.push_back((answered, a.slots.clone(), o.clone()));
        Some(o)
    }

    /// Rows (slot, observation, reward, success, truncated) as one message.
    fn observation_batch(&self, rows: &[(u32, Vec<f64>, f64, bool, bool)]) -> ObservationBatch {
        let slot = |i: u32| &self.batch.slots[i as usize];
        ObservationBatch {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: "world".into() },
            task: self.env.name().to_string(),
            batch: self.batch.counter,
            slots: rows.iter().map(|r| r.0).collect(),
            episode: rows.iter().map(|r| slot(r.0).episode).collect(),
            step: rows.iter().map(|r| slot(r.0).step).collect(),
            obs_dim: metaworld::OBS_DIM as u32,
            observations: rows.iter().flat_map(|r| r.1.iter().copied()).collect(),
            reward: rows.iter().map(|r| r.2).collect(),
            success: rows.iter().map(|r| r.3).collect(),
            truncated: rows.iter().map(|r| r.4).collect(),
            terminated: vec![false; rows.len()],
        }
    }
}

/// Slots must be increasing and below `k`.
fn check_slots(slots: &[u32], k: usize) -> Result<()> {
    anyhow::ensure!(!slots.is_empty(), "slots: none listed");
    anyhow::ensure!(slots.windows(2).all(|w| w[0] < w[1]), "slots: must be increasing ({slots:?})");
    anyhow::ensure!(slots.iter().all(|&i| (i as usize) < k), "slots: {slots:?} outside 0..{k}");
    Ok(())
}

struct Pubs {
    obs: transport::Publisher<Observation>,
    joints: transport::Publisher<JointState>,
    pose: transport::Publisher<PoseStamped>,
    clock: transport::Publisher<ClockMsg>,
    /// With a camera only.
    camera: Option<transport::Publisher<CompressedImage>>,
}

impl Pubs {
    /// The observation first (the lockstep's answer), then the joint states,
    /// the pose and, when due, the camera's frame.
    fn publish(&self, sim: &mut Sim, o: &Observation) {
        for r in [self.obs.publish(o.clone()), self.joints.publish(sim.joint_state()), self.pose.publish(sim.ee_pose())]
        {
            if let Err(e) = r {
                tracing::warn!(error = %e, "publish failed");
            }
        }
        if let Some(p) = &self.camera {
            if let Some(frame) = sim.camera_frame(o.step == 0) {
                if let Err(e) = p.publish(frame) {
                    tracing::warn!(error = %e, "camera publish failed");
                }
            }
        }
    }

    /// `/clock` after a step (after the observation: off the lockstep's path).
    fn clock(&self, sim: &Sim) {
        let clock = transport::clock::time_from_nanos(sim.sim_nanos);
        if let Err(e) = self.clock.publish(ClockMsg { clock }) {
            tracing::warn!(error = %e, "/clock publish failed");
        }
    }
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] = &[
    "task",
    "seed",
    "camera",
    "camera_every",
    "camera_size",
    transport::lifecycle::AUTOSTART_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// The simulator's lifecycle callbacks.
struct Hooks(Arc<Mutex<Sim>>);

impl Hooks {
    fn sim(&self) -> std::sync::MutexGuard<'_, Sim> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Managed for Hooks {
    /// Episodes end: the next one starts with a reset once active again.
    fn on_deactivate(&mut self) -> lifecycle::Outcome {
        let mut g = self.sim();
        g.ls.end_episode();
        for slot in &mut g.batch.slots {
            slot.live = false;
        }
        g.batch.last.clear();
        Ok(())
    }

    /// The driver is released and the batched slots dropped.
    fn on_cleanup(&mut self) -> lifecycle::Outcome {
        let mut g = self.sim();
        g.ls.release();
        g.batch.slots.clear();
        Ok(())
    }

    fn on_shutdown(&mut self, from: lifecycle::Primary) -> lifecycle::Outcome {
        if from == lifecycle::Primary::Active {
            self.on_deactivate()?;
        }
        self.on_cleanup()
    }
}

/// Why a service that needs `active` refuses in `state`.
fn not_active(what: &str, state: lifecycle::Primary) -> String {
    format!("{what}: the sim is {} (lifecycle): activate it first", state.label())
}

/// Runs the node until `shutdown`; returns its counters.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<SimStats> {
    let mut node = Node::new("sim", args, None)?;
    let p = node.params().clone();
    p.check_known(PARAMS)?;
    let task = p.string("task", "reach")?;
    let seed = p.u64("seed", 0)?;
    let (env, goal) = Sim::make(&task, &[], seed).with_context(|| format!("parameter task: {task}"))?;
    let joints = Sim::joint_ids(&env);
    let camera = SimCamera::from_params(&p, &env)?;
    let has_camera = camera.is_some();
    let step_nanos = (metaworld::env::FRAME_SKIP as f64 * env.core().sim.model().timestep_secs() * 1e9).round() as u64;
    let sim = Arc::new(Mutex::new(Sim {
        env,
        seed,
        goal,
        ls: Lockstep::default(),
        stats: SimStats::default(),
        joints,
        batch: Batch::default(),
        clock: node.clock(),
        sim_nanos: 0,
        step_nanos,
        camera,
    }));
    let pubs = Arc::new(Pubs {
        obs: node.publisher(names::SIM_OBSERVATION, qos::control())?,
        joints: node.publisher(names::JOINT_STATES, qos::sensor_data())?,
        pose: node.publisher(names::SIM_EE_POSE, qos::sensor_data())?,
        clock: node.publisher(names::CLOCK, qos::clock())?,
        camera: if has_camera { Some(node.publisher(names::SIM_CAMERA, qos::sensor_data())?) } else { None },
    });
    let obs_batch = Arc::new(node.publisher::<ObservationBatch>(names::SIM_OBSERVATION_BATCH, qos::control())?);
    let lc = Lifecycle::new(&mut node, Box::new(Hooks(sim.clone())), shutdown)?;
    let state = lc.state();
    // The node's loops stop on finalized too (a lifecycle shutdown), which
    // leaves the launcher's flag alone.
    let shutdown = lc.finalized();
    let actions = node.subscription::<Action>(names::SIM_ACTION, qos::control())?;
    let action_batches = node.subscription::<ActionBatch>(names::SIM_ACTION_BATCH, qos::control())?;
    let reset_batch = node.server::<ResetBatch_Request, ResetBatch_Response>(names::SIM_RESET_BATCH)?;
    let switch = node.server::<SwitchTask_Request, SwitchTask_Response>(names::SIM_SWITCH_TASK)?;
    let reset = node.server::<Reset_Request, Reset_Response>(names::SIM_RESET)?;
    let engage = node.server::<Engage_Request, Engage_Response>(names::SIM_ENGAGE)?;
    lc.autostart(&node)?;
    tracing::info!(task = %task, state = state.get().label(), "sim ready");

    std::thread::scope(|s| -> Result<()> {
        lc.serve(s);
        let (sim1, sd, st) = (sim.clone(), shutdown.clone(), state.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&switch, &sd, |req| {
                if st.get() == lifecycle::Primary::Unconfigured {
                    let message =
                        format!("switch_task: the sim is {} (lifecycle): configure it first", st.get().label());
                    return SwitchTask_Response { ok: false, message, known_tasks: Vec::new() };
                }
                let mut g = sim1.lock().unwrap_or_else(|e| e.into_inner());
                switch_task(&mut g, req)
            })
        });
        let (sim2, sd, pubs2, st) = (sim.clone(), shutdown.clone(), pubs.clone(), state.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&reset, &sd, |_req| {
                if !st.is_active() {
                    let message = not_active("reset", st.get());
                    return Reset_Response { ok: false, message, observation: Default::default() };
                }
                let mut g = sim2.lock().unwrap_or_else(|e| e.into_inner());
                match g.env.reset() {
                    Ok(obs) => {
                        g.ls.begin_episode();
                        g.stats.resets += 1;
                        let o = g.observation(&obs, 0.0, false, false);
                        g.ls.answered(&o);
                        pubs2.publish(&mut g, &o);
                        Reset_Response { ok: true, message: String::new(), observation: o }
                    }
                    Err(e) => Reset_Response {
                        ok: false,
                        message: format!("reset failed: {e}"),
                        observation: Default::default(),
                    },
                }
            })
        });
        let (sim4, sd, ob, st) = (sim.clone(), shutdown.clone(), obs_batch.clone(), state.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&reset_batch, &sd, |req| {
                if !st.is_active() {
                    return ResetBatch_Response { ok: false, message: not_active("reset_batch", st.get()), batch: 0 };
                }
                let mut g = sim4.lock().unwrap_or_else(|e| e.into_inner());
                match g.reset_batch(&req) {
                    Ok(o) => {
                        let batch = o.batch;
                        if let Err(e) = ob.publish(o) {
                            tracing::warn!(error = %e, "publish failed");
                            return ResetBatch_Response { ok: false, message: format!("publish: {e}"), batch };
                        }
                        ResetBatch_Response { ok: true, message: String::new(), batch }
                    }
                    Err(e) => ResetBatch_Response { ok: false, message: format!("reset_batch: {e:#}"), batch: 0 },
                }
            })
        });
        let (sim3, sd) = (sim.clone(), shutdown.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&engage, &sd, |req| {
                sim3.lock().unwrap_or_else(|e| e.into_inner()).ls.engage(req)
            })
        });
        // The action loop: lockstep stepping (one timer for the idle wake-ups, not one per action).
        let mut ticker = transport::Ticker::new(Duration::from_millis(200));
        while !shutdown.is_set() {
            // Both contracts on one loop (recv is cancel-safe: the loser takes nothing).
            let (one, many) = (std::pin::pin!(actions.recv()), std::pin::pin!(action_batches.recv()));
            let next = futures::future::select(one, many);
            let r = match ticker.block_race(next) {
                None => continue,
                Some(futures::future::Either::Left((r, _))) => r,
                Some(futures::future::Either::Right((r, _))) => {
                    match r {
                        Ok((a, _)) => {
                            let mut g = sim.lock().unwrap_or_else(|e| e.into_inner());
                            if !state.is_active() {
                                g.stats.inactive += 1;
                                continue;
                            }
                            if let Some(o) = g.step_batch(&a) {
                                if let Err(e) = obs_batch.publish(o) {
                                    tracing::warn!(error = %e, "publish failed");
                                }
                                pubs.clock(&g);
                            }
                        }
                        Err(e) => tracing::warn!(error = %e, "sim/action_batch"),
                    }
                    continue;
                }
            };
            let (a, _) = match r {
                Ok(v) => v,
                Err(e) => {
                    tracing::warn!(error = %e, "sim/action");
                    continue;
                }
            };
            let mut g = sim.lock().unwrap_or_else(|e| e.into_inner());
            g.stats.malformed = actions.malformed() + action_batches.malformed();
            if !state.is_active() {
                g.stats.inactive += 1;
                continue;
            }
            let admit = {
                let s = &mut *g;
                s.ls.admit(&a, metaworld::ACT_DIM, &mut s.stats.actions)
            };
            match admit {
                Admit::Step => {}
                Admit::Repeat(o) => {
                    if let Err(e) = pubs.obs.publish(o) {
                        tracing::warn!(error = %e, "publish failed");
                    }
                    continue;
                }
                Admit::Drop => continue,
            }
            match g.env.step(&a.action) {
                Ok(st) => {
                    g.ls.stepped(st.truncated);
                    g.stats.steps += 1;
                    g.tick();
                    let o = g.observation(&st.obs, st.reward, st.info.success, st.truncated);
                    g.ls.answered(&o);
                    pubs.publish(&mut g, &o);
                    pubs.clock(&g);
                }
                Err(e) => {
                    g.stats.actions.invalid += 1;
                    tracing::warn!(error = %e, "step refused");
                }
            }
        }
        Ok(())
    })?;
    if state.get() == lifecycle::Primary::Finalized {
        // The answer to the shutdown call is still on its way.
        node.linger();
    }
    let mut st = sim.lock().unwrap_or_else(|e| e.into_inner()).stats.clone();
    st.malformed = actions.malformed() + action_batches.malformed();
    Ok(st)
}

fn switch_task(g: &mut Sim, req: SwitchTask_Request) -> SwitchTask_Response {
    let known: Vec<String> = metaworld::task_names().into_iter().map(String::from).collect();
    if !known.contains(&req.task) {
        return SwitchTask_Response { ok: false, message: format!("unknown task {:?}", req.task), known_tasks: known };
    }
    match Sim::make(&req.task, &req.goal, g.seed) {
        Ok((env, goal)) => {
            g.joints = Sim::joint_ids(&env);
            if let Some(c) = &mut g.camera {
                // Its scene was made for the old model.
                c.renderer = None;
            }
            g.env = env;
            g.goal = goal;
            g.ls.end_episode();
            // The batched slots are remade for the new task at the next reset_batch.
            g.batch.slots.clear();
            g.batch.last.clear();
            g.stats.switches += 1;
            tracing::info!(task = %req.task, goal = ?g.goal, "switched task");
            SwitchTask_Response { ok: true, message: format!("goal {:?}", g.goal), known_tasks: Vec::new() }
        }
        Err(e) => SwitchTask_Response { ok: false, message: format!("{e:#}"), known_tasks: known },
    }
}
