//! The real-arm adapter: a driver that keeps the driver contract (DESIGN.md;
//! the lockstep rules are `transport::driver`, shared with `sim_node`) on one
//! side and speaks a real arm's standard ROS 2 interfaces on the other, so
//! the policy, learner and coordinator nodes drive an arm unchanged.
//!
//! Contract side (as `sim_node`): subscribes `sim/action`, publishes
//! `sim/observation` and `sim/ee_pose`, serves `sim/switch_task`,
//! `sim/reset`, `sim/engage`; managed (REP-2006). Not offered: the batched
//! contract (one arm is one environment), `/clock` (an arm runs in real
//! time) and `/joint_states` (the arm's own joint_state_broadcaster
//! publishes them).
//!
//! Arm side:
//! - motion: MoveIt Servo's `geometry_msgs/TwistStamped` on `twist_topic`
//!   (default `/servo_node/delta_twist_cmds`) in `base_frame`;
//! - gripper: `control_msgs/action/GripperCommand` goals on `gripper_action`
//!   (default `/gripper_controller/gripper_cmd`, ros2_controllers'
//!   GripperActionController);
//! - state: the end-effector pose `base_frame` -> `ee_frame`, composed along
//!   the chain of `/tf` and `/tf_static` (tf2_msgs/TFMessage); the finger gap
//!   from `/joint_states` (sum of the `finger_joints` positions, m); an
//!   object's pose from `object_topic` (geometry_msgs/PoseStamped) if set.
//!
//! The mapping of Meta-World's action `[dx, dy, dz, g]` in [-1, 1]^4, with
//! its units: Meta-World moves the hand by `0.01 * a` m per env step. Here
//! an accepted action commands the linear velocity `0.01 * a / step_secs`
//! m/s for one control period of `step_secs`, then a zero twist: the arm
//! never moves on a stale command (a late or lost next action finds it
//! stopped). The velocity is clamped to `max_speed` m/s (its norm; the
//! direction kept), and each component toward a wall of the box
//! `workspace_min`..`workspace_max` (m, `base_frame`) is slowed so that the
//! end effector stays inside even if the stop comes `stop_latency_secs` late
//! (a loaded machine's timer, a lost zero twist caught by the driver's
//! command timeout): the hand approaches a wall and comes to rest at it. The angular velocity is always 0 (Meta-World's hand
//! keeps its orientation). `g` (-1 open .. +1 closed) becomes the gap
//! `gripper_open * (1 - g) / 2` m, sent as a goal with `gripper_effort` N
//! when it moves more than `gripper_deadband` m from the last goal sent (a
//! newer goal preempts an older one, as GripperActionController does).
//!
//! The observation (39 values, Meta-World's layout): the end effector's
//! position; the gap over `gripper_obs_scale` (Meta-World: pads 0.1 m apart
//! = 1) clamped to [0, 1]; the object's position and quaternion (x, y, z, w)
//! from `object_topic`, zeros without one; zeros for a second object; the
//! previous step's 18 values; the goal. The goal is the 3-d target in
//! `base_frame`: `switch_task`'s `goal` when it has 3 values, else the `goal`
//! parameter. Reward is 0 and success false (a real arm has no Meta-World
//! reward: evaluate with a detector or by hand); episodes are truncated at
//! `max_steps` (Meta-World's 500).
//!
//! `sim/reset` moves the end effector to `home` (m) with the same clamped
//! twists (proportional, gain `reset_gain` 1/s) until it is within
//! `home_tolerance` m, opens the gripper, and starts the episode; it fails
//! with the distance left after `reset_timeout_secs`, or when no transform
//! `base_frame` -> `ee_frame` arrives.

use std::collections::HashMap;
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crl_msgs::control_msgs::action::{GripperCommand_Feedback, GripperCommand_Goal, GripperCommand_Result};
use crl_msgs::control_msgs::msg::GripperCommand;
use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, Reset_Request, Reset_Response, SwitchTask_Request, SwitchTask_Response,
};
use crl_msgs::geometry_msgs::msg::{Point, Pose, PoseStamped, Quaternion, Transform, Twist, TwistStamped, Vector3};
use crl_msgs::sensor_msgs::msg::JointState;
use crl_msgs::std_msgs::msg::Header;
use crl_msgs::tf2_msgs::msg::TFMessage;
use transport::driver::{Admit, Lockstep, Unstepped};
use transport::lifecycle::{self, Lifecycle, Managed};
use transport::runtime::Shutdown;
use transport::{names, qos, Node, Publisher, RosArgs, Subscription};

/// Parameters the node reads.
pub const PARAMS: &[&str] = &[
    "task",
    "goal",
    "base_frame",
    "ee_frame",
    "twist_topic",
    "gripper_action",
    "finger_joints",
    "object_topic",
    "step_secs",
    "max_speed",
    "stop_latency_secs",
    "workspace_min",
    "workspace_max",
    "home",
    "home_tolerance",
    "reset_gain",
    "reset_timeout_secs",
    "gripper_open",
    "gripper_effort",
    "gripper_deadband",
    "gripper_obs_scale",
    "max_steps",
    transport::lifecycle::AUTOSTART_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// Meta-World's hand displacement per env step at a full action (m).
pub const METAWORLD_STEP_M: f64 = 0.01;

/// The adapter's settings (its parameters).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmConfig {
    /// Frame the twists are in and the pose is read in.
    pub base_frame: String,
    /// End-effector frame.
    pub ee_frame: String,
    /// Control period of one env step (s).
    pub step_secs: f64,
    /// Largest commanded linear speed (m/s).
    pub max_speed: f64,
    /// How late the stop after a control period may come with the end
    /// effector still inside the workspace (s): near a wall the speed toward
    /// it is at most the distance over `step_secs + stop_latency_secs`.
    pub stop_latency_secs: f64,
    /// Workspace box, base frame (m).
    pub workspace_min: [f64; 3],
    /// Workspace box, base frame (m).
    pub workspace_max: [f64; 3],
    /// Where a reset moves the end effector (m).
    pub home: [f64; 3],
    /// A reset is done within this distance of `home` (m).
    pub home_tolerance: f64,
    /// Proportional gain of the reset motion (1/s).
    pub reset_gain: f64,
    /// A reset fails after this long (s).
    pub reset_timeout_secs: f64,
    /// Gripper gap when open (m).
    pub gripper_open: f64,
    /// Most effort of a gripper goal (N).
    pub gripper_effort: f64,
    /// A new gripper goal goes out when the gap moves more than this (m).
    pub gripper_deadband: f64,
    /// Gap that reads as 1 in the observation (m).
    pub gripper_obs_scale: f64,
    /// Finger joints whose positions sum to the gap (empty: the last goal's gap).
    pub finger_joints: Vec<String>,
    /// Steps per episode.
    pub max_steps: u32,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            base_frame: "base_link".into(),
            ee_frame: "tool0".into(),
            step_secs: 0.05,
            max_speed: 0.25,
            stop_latency_secs: 0.02,
            // Meta-World's hand box (SawyerXYZEnv's mocap limits).
            workspace_min: [-0.525, 0.348, -0.0525],
            workspace_max: [0.525, 1.025, 0.7],
            home: [0.0, 0.6, 0.2],
            home_tolerance: 0.005,
            reset_gain: 4.0,
            reset_timeout_secs: 10.0,
            gripper_open: 0.08,
            gripper_effort: 20.0,
            gripper_deadband: 0.002,
            gripper_obs_scale: 0.1,
            finger_joints: Vec::new(),
            max_steps: metaworld::MAX_PATH_LENGTH as u32,
        }
    }
}

fn vec3(v: Vec<f64>, name: &str) -> Result<[f64; 3]> {
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| anyhow::anyhow!("parameter {name}: 3 values (m), got {}", v.len()))
}

impl ArmConfig {
    /// Reads the parameters (defaults above); refuses values that make no sense.
    pub fn from_params(p: &transport::Params) -> Result<Self> {
        let d = Self::default();
        let c = Self {
            base_frame: p.string("base_frame", &d.base_frame)?,
            ee_frame: p.string("ee_frame", &d.ee_frame)?,
            step_secs: p.f64("step_secs", d.step_secs)?,
            max_speed: p.f64("max_speed", d.max_speed)?,
            stop_latency_secs: p.f64("stop_latency_secs", d.stop_latency_secs)?,
            workspace_min: vec3(p.f64_array("workspace_min", d.workspace_min.to_vec())?, "workspace_min")?,
            workspace_max: vec3(p.f64_array("workspace_max", d.workspace_max.to_vec())?, "workspace_max")?,
            home: vec3(p.f64_array("home", d.home.to_vec())?, "home")?,
            home_tolerance: p.f64("home_tolerance", d.home_tolerance)?,
            reset_gain: p.f64("reset_gain", d.reset_gain)?,
            reset_timeout_secs: p.f64("reset_timeout_secs", d.reset_timeout_secs)?,
            gripper_open: p.f64("gripper_open", d.gripper_open)?,
            gripper_effort: p.f64("gripper_effort", d.gripper_effort)?,
            gripper_deadband: p.f64("gripper_deadband", d.gripper_deadband)?,
            gripper_obs_scale: p.f64("gripper_obs_scale", d.gripper_obs_scale)?,
            finger_joints: p.string_array("finger_joints", d.finger_joints.clone())?,
            max_steps: u32::try_from(p.i64("max_steps", i64::from(d.max_steps))?)
                .context("parameter max_steps: a count")?,
        };
        let positive = [
            ("step_secs", c.step_secs),
            ("max_speed", c.max_speed),
            ("home_tolerance", c.home_tolerance),
            ("reset_gain", c.reset_gain),
            ("reset_timeout_secs", c.reset_timeout_secs),
            ("gripper_open", c.gripper_open),
            ("gripper_obs_scale", c.gripper_obs_scale),
        ];
        for (name, v) in positive {
            anyhow::ensure!(v.is_finite() && v > 0.0, "parameter {name}: must be > 0, got {v}");
        }
        anyhow::ensure!(
            c.stop_latency_secs.is_finite() && c.stop_latency_secs >= 0.0,
            "parameter stop_latency_secs: must be >= 0, got {}",
            c.stop_latency_secs
        );
        for k in 0..3 {
            anyhow::ensure!(
                c.workspace_min[k] < c.workspace_max[k],
                "parameters workspace_min/workspace_max: axis {k}: {} is not below {}",
                c.workspace_min[k],
                c.workspace_max[k]
            );
            anyhow::ensure!(
                (c.workspace_min[k]..=c.workspace_max[k]).contains(&c.home[k]),
                "parameter home: axis {k} ({}) is outside the workspace",
                c.home[k]
            );
        }
        anyhow::ensure!(c.max_steps > 0, "parameter max_steps: must be > 0");
        Ok(c)
    }

    /// The linear velocity (m/s) an action's `[dx, dy, dz]` commands from the
    /// end-effector position `at`: Meta-World's displacement over one control
    /// period, its norm clamped to `max_speed`, and every component toward a
    /// wall limited as [`Self::limit`] says.
    pub fn velocity(&self, action: &[f64], at: [f64; 3]) -> [f64; 3] {
        let mut v = [0.0; 3];
        for k in 0..3 {
            v[k] = action[k].clamp(-1.0, 1.0) * METAWORLD_STEP_M / self.step_secs;
        }
        self.limit(v, at)
    }

    /// `v` with its norm clamped to `max_speed` and every component toward a
    /// wall at most the distance from `at` to it over `step_secs +
    /// stop_latency_secs` (0 at or past the wall): a stop up to
    /// `stop_latency_secs` late still leaves the end effector inside.
    pub fn limit(&self, mut v: [f64; 3], at: [f64; 3]) -> [f64; 3] {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > self.max_speed {
            for x in &mut v {
                *x *= self.max_speed / n;
            }
        }
        let horizon = self.step_secs + self.stop_latency_secs;
        for k in 0..3 {
            if v[k] > 0.0 {
                v[k] = v[k].min((self.workspace_max[k] - at[k]).max(0.0) / horizon);
            } else if v[k] < 0.0 {
                v[k] = v[k].max((self.workspace_min[k] - at[k]).min(0.0) / horizon);
            }
        }
        v
    }

    /// The gripper gap (m) Meta-World's gripper value `g` (-1 open, +1 closed) asks for.
    pub fn gripper_gap(&self, g: f64) -> f64 {
        self.gripper_open * (1.0 - g.clamp(-1.0, 1.0)) / 2.0
    }
}

/// A rigid transform: translation and unit quaternion (x, y, z, w).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Translation (m).
    pub t: [f64; 3],
    /// Rotation (x, y, z, w).
    pub q: [f64; 4],
}

impl Rigid {
    const IDENTITY: Rigid = Rigid { t: [0.0; 3], q: [0.0, 0.0, 0.0, 1.0] };

    fn of(m: &Transform) -> Self {
        let r = &m.rotation;
        Self { t: [m.translation.x, m.translation.y, m.translation.z], q: [r.x, r.y, r.z, r.w] }
    }

    fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2w (u x v) + 2 u x (u x v), u the vector part.
        let [x, y, z, w] = self.q;
        let u = [x, y, z];
        let c1 = cross(u, v);
        let c2 = cross(u, c1);
        [v[0] + 2.0 * (w * c1[0] + c2[0]), v[1] + 2.0 * (w * c1[1] + c2[1]), v[2] + 2.0 * (w * c1[2] + c2[2])]
    }

    /// `self * other`: other's frame expressed in self's parent.
    pub fn then(&self, other: &Rigid) -> Rigid {
        let r = self.rotate(other.t);
        let [x1, y1, z1, w1] = self.q;
        let [x2, y2, z2, w2] = other.q;
        Rigid {
            t: [self.t[0] + r[0], self.t[1] + r[1], self.t[2] + r[2]],
            q: [
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            ],
        }
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The newest transform to every child frame from its parent (`/tf` and `/tf_static`).
#[derive(Clone, Debug, Default)]
pub struct TfTree {
    parent: HashMap<String, (String, Rigid)>,
}

impl TfTree {
    /// Takes every transform of `m`.
    pub fn update(&mut self, m: &TFMessage) {
        for t in &m.transforms {
            let child = t.child_frame_id.trim_start_matches('/').to_string();
            let parent = t.header.frame_id.trim_start_matches('/').to_string();
            self.parent.insert(child, (parent, Rigid::of(&t.transform)));
        }
    }

    /// The pose of `child` in `base`, composed along the chain of parents;
    /// `None` when the chain does not reach `base`.
    pub fn lookup(&self, base: &str, child: &str) -> Option<Rigid> {
        let mut acc = Rigid::IDENTITY;
        let mut frame = child;
        for _ in 0..64 {
            if frame == base {
                return Some(acc);
            }
            let (parent, t) = self.parent.get(frame)?;
            acc = t.then(&acc);
            frame = parent;
        }
        None
    }
}

/// Counters of what the node accepted, dropped and commanded.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ArmStats {
    /// Actions carried out (one control period each).
    pub steps: u64,
    /// Episodes started.
    pub resets: u64,
    /// Resets that failed (timeout, no transform).
    pub failed_resets: u64,
    /// `sim/action`s not carried out, by reason.
    pub actions: Unstepped,
    /// Actions while not `active`.
    pub inactive: u64,
    /// Task switches.
    pub switches: u64,
    /// Steps where the speed clamp or the workspace box changed the command.
    pub limited: u64,
    /// Gripper goals sent.
    pub gripper_goals: u64,
}

/// What the adapter reads of the arm: its subscriptions and what they brought.
struct ArmState {
    tf_sub: Subscription<TFMessage>,
    tf_static_sub: Subscription<TFMessage>,
    joints_sub: Subscription<JointState>,
    object_sub: Option<Subscription<PoseStamped>>,
    tf: TfTree,
    joints: HashMap<String, f64>,
    object: Option<Pose>,
}

struct Arm {
    cfg: ArmConfig,
    task: String,
    goal: [f64; 3],
    default_goal: [f64; 3],
    ls: Lockstep,
    stats: ArmStats,
    /// The previous frame's 18 values (hand, gripper, objects).
    prev: Option<[f64; 18]>,
    /// The last gripper gap asked for.
    gap: f64,
    clock: transport::Clock,
}

struct Io {
    twist: Publisher<TwistStamped>,
    obs: Publisher<Observation>,
    pose: Publisher<PoseStamped>,
    state: Mutex<ArmState>,
    gripper: mpsc::Sender<f64>,
}

impl Io {
    /// Takes every sample waiting on the state topics.
    fn drain(&self) -> std::sync::MutexGuard<'_, ArmState> {
        let mut guard = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let s = &mut *guard;
        for sub in [&s.tf_sub, &s.tf_static_sub] {
            while let Ok(Some((m, _))) = sub.try_recv() {
                s.tf.update(&m);
            }
        }
        while let Ok(Some((m, _))) = s.joints_sub.try_recv() {
            for (n, p) in m.name.iter().zip(&m.position) {
                s.joints.insert(n.clone(), *p);
            }
        }
        if let Some(o) = &s.object_sub {
            while let Ok(Some((m, _))) = o.try_recv() {
                s.object = Some(m.pose);
            }
        }
        guard
    }

    fn ee(&self, cfg: &ArmConfig) -> Option<Rigid> {
        self.drain().tf.lookup(&cfg.base_frame, &cfg.ee_frame)
    }

    fn command(&self, arm: &Arm, v: [f64; 3]) {
        let m = TwistStamped {
            header: Header { stamp: arm.clock.now(), frame_id: arm.cfg.base_frame.clone() },
            twist: Twist { linear: Vector3 { x: v[0], y: v[1], z: v[2] }, angular: Vector3 { x: 0.0, y: 0.0, z: 0.0 } },
        };
        if let Err(e) = self.twist.publish(m) {
            tracing::warn!(error = %e, "twist publish failed");
        }
    }

    fn stop(&self, arm: &Arm) {
        self.command(arm, [0.0; 3]);
    }

    fn grip(&self, arm: &mut Arm, gap: f64) {
        // NaN (nothing sent yet) never compares: the first goal always goes out.
        if !((gap - arm.gap).abs() <= arm.cfg.gripper_deadband) {
            arm.gap = gap;
            arm.stats.gripper_goals += 1;
            let _ = self.gripper.send(gap);
        }
    }
}

impl Arm {
    /// The observation of the arm as it is now.
    fn observe(&mut self, io: &Io, reward: f64, truncated: bool) -> Result<Observation> {
        let (ee, gap, object) = {
            let s = io.drain();
            let ee = s.tf.lookup(&self.cfg.base_frame, &self.cfg.ee_frame).with_context(|| {
                format!(
                    "no transform {} -> {} on /tf: is the arm's robot_state_publisher running?",
                    self.cfg.base_frame, self.cfg.ee_frame
                )
            })?;
            let gap = if self.cfg.finger_joints.is_empty() {
                self.gap
            } else {
                self.cfg.finger_joints.iter().map(|j| s.joints.get(j).copied().unwrap_or(0.0)).sum()
            };
            (ee, gap, s.object.clone())
        };
        let mut frame = [0.0; 18];
        frame[..3].copy_from_slice(&ee.t);
        frame[3] = (gap / self.cfg.gripper_obs_scale).clamp(0.0, 1.0);
        if let Some(p) = object {
            let o = p.orientation;
            frame[4..11].copy_from_slice(&[p.position.x, p.position.y, p.position.z, o.x, o.y, o.z, o.w]);
        }
        let prev = self.prev.unwrap_or(frame);
        self.prev = Some(frame);
        let mut obs = Vec::with_capacity(metaworld::OBS_DIM);
        obs.extend_from_slice(&frame);
        obs.extend_from_slice(&prev);
        obs.extend_from_slice(&self.goal);
        let o = Observation {
            header: Header { stamp: self.clock.now(), frame_id: self.cfg.base_frame.clone() },
            task: self.task.clone(),
            episode: self.ls.episode,
            step: self.ls.step,
            observation: obs,
            reward,
            success: false,
            truncated,
            terminated: false,
        };
        let pose = PoseStamped {
            header: o.header.clone(),
            pose: Pose {
                position: Point { x: ee.t[0], y: ee.t[1], z: ee.t[2] },
                orientation: Quaternion { x: ee.q[0], y: ee.q[1], z: ee.q[2], w: ee.q[3] },
            },
        };
        if let Err(e) = io.pose.publish(pose) {
            tracing::warn!(error = %e, "ee_pose publish failed");
        }
        Ok(o)
    }

    /// `sim/reset`: home, gripper open, a new episode.
    fn reset(&mut self, io: &Io, shutdown: &Shutdown) -> Result<Observation> {
        let t0 = Instant::now();
        let period = Duration::from_secs_f64(self.cfg.step_secs);
        let gap = self.cfg.gripper_open;
        io.grip(self, gap);
        let result = loop {
            let Some(ee) = io.ee(&self.cfg) else {
                if t0.elapsed().as_secs_f64() > self.cfg.reset_timeout_secs.min(2.0) {
                    break Err(anyhow::anyhow!(
                        "reset: no transform {} -> {} on /tf: is the arm's robot_state_publisher running?",
                        self.cfg.base_frame,
                        self.cfg.ee_frame
                    ));
                }
                std::thread::sleep(period);
                continue;
            };
            let d: Vec<f64> = (0..3).map(|k| self.cfg.home[k] - ee.t[k]).collect();
            let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if dist <= self.cfg.home_tolerance {
                break Ok(());
            }
            if t0.elapsed().as_secs_f64() > self.cfg.reset_timeout_secs || shutdown.is_set() {
                break Err(anyhow::anyhow!(
                    "reset: the end effector is still {dist:.4} m from home {:?} after {} s",
                    self.cfg.home,
                    self.cfg.reset_timeout_secs
                ));
            }
            let g = self.cfg.reset_gain;
            let v = self.cfg.limit([g * d[0], g * d[1], g * d[2]], ee.t);
            io.command(self, v);
            std::thread::sleep(period);
        };
        io.stop(self);
        if let Err(e) = result {
            self.stats.failed_resets += 1;
            return Err(e);
        }
        self.ls.begin_episode();
        self.prev = None;
        self.stats.resets += 1;
        let o = self.observe(io, 0.0, false)?;
        self.ls.answered(&o);
        Ok(o)
    }

    /// One accepted action: a control period of motion, then a stop and the observation.
    fn step(&mut self, io: &Io, a: &Action) -> Result<Observation> {
        let at = io
            .ee(&self.cfg)
            .map(|r| r.t)
            .with_context(|| format!("no transform {} -> {} on /tf", self.cfg.base_frame, self.cfg.ee_frame))?;
        let v = self.cfg.velocity(&a.action, at);
        let asked = (0..3).map(|k| a.action[k].clamp(-1.0, 1.0) * METAWORLD_STEP_M / self.cfg.step_secs);
        if asked.zip(v).any(|(x, y)| x != y) {
            self.stats.limited += 1;
        }
        let gap = self.cfg.gripper_gap(a.action[3]);
        io.grip(self, gap);
        io.command(self, v);
        std::thread::sleep(Duration::from_secs_f64(self.cfg.step_secs));
        io.stop(self);
        self.ls.stepped(self.ls.step + 1 >= self.cfg.max_steps);
        self.stats.steps += 1;
        let truncated = !self.ls.live;
        let o = self.observe(io, 0.0, truncated)?;
        self.ls.answered(&o);
        Ok(o)
    }

    fn switch_task(&mut self, req: SwitchTask_Request) -> SwitchTask_Response {
        let known: Vec<String> = metaworld::task_names().into_iter().map(String::from).collect();
        if !known.contains(&req.task) {
            return SwitchTask_Response {
                ok: false,
                message: format!("unknown task {:?}", req.task),
                known_tasks: known,
            };
        }
        let goal = match req.goal.len() {
            0 => self.default_goal,
            3 if req.goal.iter().all(|v| v.is_finite()) => [req.goal[0], req.goal[1], req.goal[2]],
            n => {
                let message = format!(
                    "goal: the arm takes a 3-d target position in {} (m), got {n} values (or a non-finite one)",
                    self.cfg.base_frame
                );
                return SwitchTask_Response { ok: false, message, known_tasks: Vec::new() };
            }
        };
        self.task = req.task;
        self.goal = goal;
        self.ls.end_episode();
        self.stats.switches += 1;
        tracing::info!(task = %self.task, goal = ?self.goal, "switched task");
        SwitchTask_Response { ok: true, message: format!("goal {:?}", self.goal), known_tasks: Vec::new() }
    }
}

/// The adapter's lifecycle callbacks: deactivating stops the arm and ends the episode.
struct Hooks(Arc<Mutex<Arm>>, Arc<Io>);

impl Managed for Hooks {
    fn on_deactivate(&mut self) -> lifecycle::Outcome {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        self.1.stop(&g);
        g.ls.end_episode();
        Ok(())
    }

    fn on_cleanup(&mut self) -> lifecycle::Outcome {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).ls.release();
        Ok(())
    }

    fn on_shutdown(&mut self, from: lifecycle::Primary) -> lifecycle::Outcome {
        if from == lifecycle::Primary::Active {
            self.on_deactivate()?;
        }
        self.on_cleanup()
    }
}

/// Sends the newest gripper gap as a GripperCommand goal (older ones still
/// queued are skipped: a newer goal preempts them anyway).
fn gripper_loop(
    client: &transport::ActionClient<GripperCommand_Goal, GripperCommand_Result, GripperCommand_Feedback>,
    gaps: &mpsc::Receiver<f64>,
    effort: f64,
    shutdown: &Shutdown,
) {
    let mut warned = false;
    while !shutdown.is_set() {
        let Ok(mut gap) = gaps.recv_timeout(Duration::from_millis(200)) else { continue };
        while let Ok(g) = gaps.try_recv() {
            gap = g;
        }
        let goal = GripperCommand_Goal { command: GripperCommand { position: gap, max_effort: effort } };
        match futures::executor::block_on(client.send_goal(goal, Duration::from_secs(2))) {
            Ok(Ok(_)) => warned = false,
            Ok(Err(e)) => tracing::warn!(error = %e, "gripper goal rejected"),
            Err(e) if !warned => {
                warned = true;
                tracing::warn!(error = %e, action = client.action(), "gripper goal not answered (is the gripper controller up?)");
            }
            Err(_) => {}
        }
    }
}

/// Runs the adapter until `shutdown` (or a lifecycle shutdown); returns its counters.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<ArmStats> {
    let mut node = Node::new("arm", args, None)?;
    let p = node.params().clone();
    p.check_known(PARAMS)?;
    let cfg = ArmConfig::from_params(&p)?;
    let task = p.string("task", "reach")?;
    anyhow::ensure!(metaworld::task_names().contains(&task.as_str()), "parameter task: unknown task {task:?}");
    let default_goal = vec3(p.f64_array("goal", vec![0.0, 0.85, 0.175])?, "goal")?;
    let twist_topic = p.string("twist_topic", "/servo_node/delta_twist_cmds")?;
    let gripper_action = p.string("gripper_action", "/gripper_controller/gripper_cmd")?;
    let object_topic = p.string("object_topic", "")?;
    let (gtx, grx) = mpsc::channel();
    let io = Arc::new(Io {
        twist: node.publisher(&twist_topic, qos::control())?,
        obs: node.publisher(names::SIM_OBSERVATION, qos::control())?,
        pose: node.publisher(names::SIM_EE_POSE, qos::sensor_data())?,
        state: Mutex::new(ArmState {
            tf_sub: node.subscription(names::TF, qos::tf())?,
            tf_static_sub: node.subscription(names::TF_STATIC, qos::tf_static())?,
            joints_sub: node.subscription(names::JOINT_STATES, qos::sensor_data())?,
            object_sub: if object_topic.is_empty() {
                None
            } else {
                Some(node.subscription(&object_topic, qos::sensor_data())?)
            },
            tf: TfTree::default(),
            joints: HashMap::new(),
            object: None,
        }),
        gripper: gtx,
    });
    let gripper =
        node.action_client::<GripperCommand_Goal, GripperCommand_Result, GripperCommand_Feedback>(&gripper_action)?;
    let arm = Arc::new(Mutex::new(Arm {
        gap: f64::NAN,
        cfg: cfg.clone(),
        task: task.clone(),
        goal: default_goal,
        default_goal,
        ls: Lockstep::default(),
        stats: ArmStats::default(),
        prev: None,
        clock: node.clock(),
    }));
    let lc = Lifecycle::new(&mut node, Box::new(Hooks(arm.clone(), io.clone())), shutdown)?;
    let state = lc.state();
    let shutdown = lc.finalized();
    let actions = node.subscription::<Action>(names::SIM_ACTION, qos::control())?;
    let switch = node.server::<SwitchTask_Request, SwitchTask_Response>(names::SIM_SWITCH_TASK)?;
    let reset = node.server::<Reset_Request, Reset_Response>(names::SIM_RESET)?;
    let engage = node.server::<Engage_Request, Engage_Response>(names::SIM_ENGAGE)?;
    lc.autostart(&node)?;
    tracing::info!(task = %task, twist = %twist_topic, gripper = %gripper_action, ?cfg, "arm adapter ready");

    std::thread::scope(|s| -> Result<()> {
        lc.serve(s);
        let (a1, sd, st) = (arm.clone(), shutdown.clone(), state.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&switch, &sd, |req| {
                if st.get() == lifecycle::Primary::Unconfigured {
                    let message =
                        format!("switch_task: the arm is {} (lifecycle): configure it first", st.get().label());
                    return SwitchTask_Response { ok: false, message, known_tasks: Vec::new() };
                }
                a1.lock().unwrap_or_else(|e| e.into_inner()).switch_task(req)
            })
        });
        let (a2, sd, st, io2) = (arm.clone(), shutdown.clone(), state.clone(), io.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&reset, &sd, |_req| {
                if !st.is_active() {
                    let message = format!("reset: the arm is {} (lifecycle): activate it first", st.get().label());
                    return Reset_Response { ok: false, message, observation: Default::default() };
                }
                let mut g = a2.lock().unwrap_or_else(|e| e.into_inner());
                match g.reset(&io2, &sd) {
                    Ok(o) => {
                        if let Err(e) = io2.obs.publish(o.clone()) {
                            tracing::warn!(error = %e, "publish failed");
                        }
                        Reset_Response { ok: true, message: String::new(), observation: o }
                    }
                    Err(e) => Reset_Response { ok: false, message: format!("{e:#}"), observation: Default::default() },
                }
            })
        });
        let (a3, sd) = (arm.clone(), shutdown.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&engage, &sd, |req| {
                a3.lock().unwrap_or_else(|e| e.into_inner()).ls.engage(req)
            })
        });
        let (sd, effort) = (shutdown.clone(), cfg.gripper_effort);
        let gripper = &gripper;
        s.spawn(move || gripper_loop(gripper, &grx, effort, &sd));
        let mut ticker = transport::Ticker::new(Duration::from_millis(200));
        while !shutdown.is_set() {
            let Some(r) = ticker.block_race(actions.recv()) else { continue };
            let a = match r {
                Ok((a, _)) => a,
                Err(e) => {
                    tracing::warn!(error = %e, "sim/action");
                    continue;
                }
            };
            let mut g = arm.lock().unwrap_or_else(|e| e.into_inner());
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
                    if let Err(e) = io.obs.publish(o) {
                        tracing::warn!(error = %e, "publish failed");
                    }
                    continue;
                }
                Admit::Drop => continue,
            }
            match g.step(&io, &a) {
                Ok(o) => {
                    if let Err(e) = io.obs.publish(o) {
                        tracing::warn!(error = %e, "publish failed");
                    }
                }
                Err(e) => {
                    // The arm's state is gone (no /tf): stop and end the episode.
                    io.stop(&g);
                    g.ls.end_episode();
                    tracing::error!(error = %format!("{e:#}"), "step failed: episode ended");
                }
            }
        }
        io.stop(&arm.lock().unwrap_or_else(|e| e.into_inner()));
        Ok(())
    })?;
    if state.get() == lifecycle::Primary::Finalized {
        node.linger();
    }
    let st = arm.lock().unwrap_or_else(|e| e.into_inner()).stats.clone();
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_map_to_clamped_twists_inside_the_workspace() {
        let c = ArmConfig { step_secs: 0.1, max_speed: 0.25, ..ArmConfig::default() };
        let mid = [0.0, 0.6, 0.2];
        // 0.01 m per step at a full action over 0.1 s: 0.1 m/s, under the clamp.
        let v = c.velocity(&[1.0, 0.0, -0.5, 0.0], mid);
        assert!((v[0] - 0.1).abs() < 1e-12 && v[1] == 0.0 && (v[2] + 0.05).abs() < 1e-12, "{v:?}");
        // Out-of-range actions are clipped to [-1, 1] first, as Meta-World does.
        assert_eq!(c.velocity(&[7.0, 0.0, 0.0, 0.0], mid), c.velocity(&[1.0, 0.0, 0.0, 0.0], mid));
        // A short period asks for more than max_speed: the norm is clamped, the direction kept.
        let fast = ArmConfig { step_secs: 0.01, ..c.clone() };
        let v = fast.velocity(&[1.0, 1.0, 0.0, 0.0], mid);
        let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
        assert!((n - 0.25).abs() < 1e-12 && (v[0] - v[1]).abs() < 1e-12, "{v:?}");
        // Near the box's edge the component toward it is slowed so that a stop
        // stop_latency_secs late still ends inside; the others are kept.
        let edge = [c.workspace_max[0] - 0.001, 0.6, 0.2];
        let v = c.velocity(&[1.0, 1.0, 0.0, 0.0], edge);
        let horizon = c.step_secs + c.stop_latency_secs;
        assert!((v[0] - 0.001 / horizon).abs() < 1e-12, "{v:?}");
        assert!(edge[0] + v[0] * horizon <= c.workspace_max[0] + 1e-12);
        assert!((v[1] - 0.1).abs() < 1e-12, "{v:?}");
        assert!(c.velocity(&[-1.0, 0.0, 0.0, 0.0], edge)[0] < 0.0, "moving back in is allowed");
        // At or past a wall nothing moves further out, whatever the action.
        let out = [c.workspace_max[0] + 0.002, 0.6, c.workspace_min[2]];
        let v = c.velocity(&[1.0, 0.0, -1.0, 0.0], out);
        assert_eq!((v[0], v[2]), (0.0, 0.0));
        // Repeated full actions toward a wall approach it and never cross it,
        // even with every stop stop_latency_secs late.
        let mut x = [c.workspace_max[0] - 0.05, 0.6, 0.2];
        for _ in 0..60 {
            let v = c.velocity(&[1.0, 0.0, 0.0, 0.0], x);
            x[0] += v[0] * horizon;
            assert!(x[0] <= c.workspace_max[0] + 1e-12, "{x:?}");
        }
        assert!(c.workspace_max[0] - x[0] < 1e-4, "came to rest at the wall: {x:?}");
        // The gripper: -1 open, +1 closed.
        assert_eq!(c.gripper_gap(-1.0), c.gripper_open);
        assert_eq!(c.gripper_gap(1.0), 0.0);
        assert_eq!(c.gripper_gap(0.0), c.gripper_open / 2.0);
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let parse = |a: &[&str]| {
            let mut v = vec!["--ros-args"];
            for x in a {
                v.extend(["-p", x]);
            }
            let args = RosArgs::parse(v).unwrap();
            ArmConfig::from_params(&args.params_for("/crl/arm").unwrap()).map_err(|e| e.to_string())
        };
        assert_eq!(parse(&[]).unwrap(), ArmConfig::default());
        assert!(parse(&["max_speed:=0.0"]).unwrap_err().contains("max_speed"));
        assert!(parse(&["workspace_min:=[0.0, 0.0]"]).unwrap_err().contains("workspace_min"));
        assert!(parse(&["home:=[5.0, 0.6, 0.2]"]).unwrap_err().contains("home"));
        assert!(parse(&["workspace_min:=[1.0, 0.0, 0.0]"]).unwrap_err().contains("axis 0"));
    }

    #[test]
    fn tf_chains_compose() {
        let tf = |parent: &str, child: &str, t: [f64; 3], q: [f64; 4]| crl_msgs::geometry_msgs::msg::TransformStamped {
            header: Header { frame_id: parent.into(), ..Default::default() },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x: t[0], y: t[1], z: t[2] },
                rotation: Quaternion { x: q[0], y: q[1], z: q[2], w: q[3] },
            },
        };
        // link1 is 1 m up, turned 90 degrees about z; tool0 is 0.5 m along link1's x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let mut t = TfTree::default();
        t.update(&TFMessage {
            transforms: vec![
                tf("base_link", "link1", [0.0, 0.0, 1.0], [0.0, 0.0, h, h]),
                tf("link1", "tool0", [0.5, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            ],
        });
        let p = t.lookup("base_link", "tool0").unwrap();
        assert!((p.t[0]).abs() < 1e-12 && (p.t[1] - 0.5).abs() < 1e-12 && (p.t[2] - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.q[2] - h).abs() < 1e-12 && (p.q[3] - h).abs() < 1e-12, "{p:?}");
        assert!(t.lookup("base_link", "camera").is_none());
        assert!(t.lookup("world", "tool0").is_none(), "the chain must reach the base");
        assert_eq!(t.lookup("tool0", "tool0"), Some(Rigid::IDENTITY));
    }
}
