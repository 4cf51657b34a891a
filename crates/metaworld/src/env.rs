//! The Sawyer XYZ base environment (Meta-World's `SawyerXYZEnv`, re-derived):
//! mocap xyz actions, gripper control, hand reset, the 39-value observation
//! (current frame, previous frame, goal), clipping to the observation space,
//! goal visibility, 500-step truncation, and the helpers rewards share.
//!
//! The order of MuJoCo calls follows Python Meta-World 3.1.1 exactly (it matters:
//! after `mj_step`, body positions lag the state by one integration step, and the
//! reset observation is read in that state). Two calls are left out because they
//! cannot change anything a task reads: `mj_rnePostConstraint` after stepping
//! (it fills accelerations and body forces only) and the write of target sites
//! into `site_xpos` (the `mj_forward` that follows overwrites it).

use crate::error::{Error, Result};
use crate::reward::{hamacher_product, tolerance, Sigmoid};
use mujoco::Simulation;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Observation length: hand (3), gripper (1), objects (14), previous frame (18), goal (3).
pub const OBS_DIM: usize = 39;
/// Action length: dx, dy, dz (mocap deltas in [-1, 1]), gripper effort.
pub const ACT_DIM: usize = 4;
/// One frame: hand, gripper, objects.
pub const FRAME_DIM: usize = 18;
/// Episode length (`max_path_length`).
pub const MAX_PATH_LENGTH: usize = 500;
/// MuJoCo steps per environment step.
pub const FRAME_SKIP: usize = 5;

pub type Obs = [f64; OBS_DIM];

/// Meta-World's `info` dict.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub success: bool,
    pub near_object: f64,
    pub grasp_success: f64,
    pub grasp_reward: f64,
    pub in_place_reward: f64,
    pub obj_to_target: f64,
    pub unscaled_reward: f64,
}

/// What `step` returns. `terminated` is always false in Meta-World.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub obs: Obs,
    pub reward: f64,
    pub truncated: bool,
    pub info: Info,
}

/// The fixed description of a task: its model, its hand/mocap bounds, where the
/// hand starts, and the box its goal vector (`rand_vec`) is drawn from.
#[derive(Debug, Clone)]
pub struct TaskSpec {
    /// Meta-World's name without the version suffix, e.g. `faucet-open`.
    pub name: &'static str,
    /// Model file under `assets/sawyer_xyz/`.
    pub xml: &'static str,
    pub hand_low: [f64; 3],
    pub hand_high: [f64; 3],
    /// Mocap bounds; Meta-World defaults them to the hand bounds.
    pub mocap_low: Option<[f64; 3]>,
    pub mocap_high: Option<[f64; 3]>,
    pub hand_init_pos: [f64; 3],
    /// The goal vector's box (`_random_reset_space`).
    pub rand_low: &'static [f64],
    pub rand_high: &'static [f64],
    /// Bounds of the goal in the observation (`goal_space`).
    pub goal_low: [f64; 3],
    pub goal_high: [f64; 3],
}

/// The weld's torquescale. Meta-World 3 sets 5, tuned on MuJoCo >= 3.0.1,
/// where torquescale multiplies both the rotational residual and its Jacobian:
/// for a soft weld whose regulariser scales with the Jacobian (diagApprox) that
/// leaves the constraint almost unchanged. MuJoCo 2.2.2 multiplies only the
/// Jacobian (fixed upstream in 3.0.1, commit 86d9c84e "Fix bug in implementation
/// of torquescale"), which divides the rotational stiffness by torquescale.
/// With 1.0 the 2.2.2 weld behaves as Meta-World's does on 3.x: the hand after
/// reset lands 2 mm from Python's instead of 12 mm, and the push expert succeeds
/// on 50/50 goals instead of 47/50 (tests/env_parity.rs, tests/scripted_success.rs).
pub const WELD_TORQUESCALE_MUJOCO_2_2: f64 = 1.0;

/// The `eq_data` every weld gets at start-up (Meta-World's `reset_mocap_welds`):
/// anchor 0, relative pose (position 0, quaternion -1 0 0 0, as Meta-World 3
/// writes it), torquescale [`WELD_TORQUESCALE_MUJOCO_2_2`]. Meta-World v2 (the
/// paper's) wrote the identity quaternion +1 0 0 0 with an implicit
/// torquescale 1; on MuJoCo 2.2.2 the sign of the quaternion changes nothing
/// (bitwise, `weld_matches_meta_world_v2_on_this_engine` in
/// crates/metaworld/tests/env_behaviour.rs), so this weld is v2's too.
pub const MOCAP_WELD: [f64; mujoco::NEQDATA] =
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, WELD_TORQUESCALE_MUJOCO_2_2];

/// Writes `weld` into the `eq_data` of every weld of a model with mocap
/// bodies (the others are left as they are).
pub fn set_welds(model: &mut mujoco::Model, weld: &[f64; mujoco::NEQDATA]) {
    if model.nmocap() == 0 {
        return;
    }
    for i in 0..model.neq() {
        if model.eq_is_weld(i) {
            model.eq_data_mut()[i * mujoco::NEQDATA..(i + 1) * mujoco::NEQDATA].copy_from_slice(weld);
        }
    }
}

/// Up to two objects' (position, quaternion) for the observation's object block.
#[derive(Debug, Clone, Copy, Default)]
pub struct Objects {
    values: [f64; 14],
    len: usize,
}

impl Objects {
    pub fn one(pos: [f64; 3], quat: [f64; 4]) -> Objects {
        let mut o = Objects::default();
        o.push(pos, quat);
        o
    }
    pub fn two(pos1: [f64; 3], quat1: [f64; 4], pos2: [f64; 3], quat2: [f64; 4]) -> Objects {
        let mut o = Objects::one(pos1, quat1);
        o.push(pos2, quat2);
        o
    }
    fn push(&mut self, pos: [f64; 3], quat: [f64; 4]) {
        self.values[self.len..self.len + 3].copy_from_slice(&pos);
        self.values[self.len + 3..self.len + 7].copy_from_slice(&quat);
        self.len += 7;
    }
}

/// One Meta-World task: its reset (`reset_model`), the objects it shows in the
/// observation, and its v2 reward and success test. The shared machinery is in
/// [`EnvCore`].
pub trait Task: Send + std::fmt::Debug {
    fn spec(&self) -> &'static TaskSpec;
    /// Meta-World's `reset_model`, with the goal vector already chosen.
    /// Usually starts with `core.reset_hand()`.
    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()>;
    /// The object block of the observation.
    fn objects(&self, core: &EnvCore) -> Objects;
    /// The v2 reward and the info fields for the (clipped) observation and the action.
    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info);
    /// Goal vectors the task's reset would loop forever on (Meta-World
    /// re-samples them) are rejected here with the reason.
    fn check_rand_vec(&self, _rand_vec: &[f64]) -> std::result::Result<(), String> {
        Ok(())
    }
    /// Task-specific values set at reset (named as Meta-World's attributes),
    /// for snapshots and state injection in parity tests.
    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        Vec::new()
    }
    /// Restores one value reported by [`Task::state`]; false if the name is unknown.
    fn set_state_field(&mut self, _name: &str, _value: &[f64]) -> bool {
        false
    }
}

/// Model ids every Sawyer model has.
#[derive(Debug, Clone, Copy)]
struct BaseIds {
    hand: usize,
    mocap: usize,
    right_ee: usize,
    left_ee: usize,
    right_claw: usize,
    left_claw: usize,
    left_pad: usize,
    right_pad: usize,
    left_pad_geom: usize,
    right_pad_geom: usize,
}

/// The simulator and the state every task shares, with the helpers rewards use.
#[derive(Debug)]
pub struct EnvCore {
    pub sim: Simulation,
    ids: BaseIds,
    pub hand_init_pos: [f64; 3],
    pub mocap_low: [f64; 3],
    pub mocap_high: [f64; 3],
    /// Gripper centre right after the hand reset.
    pub init_tcp: [f64; 3],
    pub obj_init_pos: [f64; 3],
    /// The goal position (`_target_pos`).
    pub target_pos: [f64; 3],
}

/// Parameters of Meta-World's `_gripper_caging_reward`.
#[derive(Debug, Clone, Copy)]
pub struct Caging {
    pub obj_radius: f64,
    pub pad_success_thresh: f64,
    pub object_reach_radius: f64,
    pub xz_thresh: f64,
    pub desired_gripper_effort: f64,
    pub high_density: bool,
    pub medium_density: bool,
}

impl Default for Caging {
    fn default() -> Caging {
        Caging {
            obj_radius: 0.0,
            pad_success_thresh: 0.0,
            object_reach_radius: 0.0,
            xz_thresh: 0.0,
            desired_gripper_effort: 1.0,
            high_density: false,
            medium_density: false,
        }
    }
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[allow(dead_code)]
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}
pub(crate) fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm(sub(a, b))
}
pub(crate) fn vec3(s: &[f64]) -> [f64; 3] {
    [s[0], s[1], s[2]]
}

impl EnvCore {
    fn new(sim: Simulation, spec: &TaskSpec) -> Result<EnvCore> {
        let m = sim.model();
        let mocap_body = m.body_id("mocap")?;
        let ids = BaseIds {
            hand: m.body_id("hand")?,
            mocap: m
                .body_mocap_id(mocap_body)
                .ok_or(mujoco::Error::UnknownName { kind: "mocap body", name: "mocap".into() })?,
            right_ee: m.site_id("rightEndEffector")?,
            left_ee: m.site_id("leftEndEffector")?,
            right_claw: m.body_id("rightclaw")?,
            left_claw: m.body_id("leftclaw")?,
            left_pad: m.body_id("leftpad")?,
            right_pad: m.body_id("rightpad")?,
            left_pad_geom: m.geom_id("leftpad_geom")?,
            right_pad_geom: m.geom_id("rightpad_geom")?,
        };
        let mut core = EnvCore {
            sim,
            ids,
            hand_init_pos: spec.hand_init_pos,
            mocap_low: spec.mocap_low.unwrap_or(spec.hand_low),
            mocap_high: spec.mocap_high.unwrap_or(spec.hand_high),
            init_tcp: [0.0; 3],
            obj_init_pos: [0.0; 3],
            target_pos: [0.0; 3],
        };
        core.reset_mocap_welds();
        core.sim.forward();
        Ok(core)
    }

    /// Meta-World's weld set-up: the mocap body drags the hand with the
    /// parameters of [`MOCAP_WELD`].
    fn reset_mocap_welds(&mut self) {
        set_welds(self.sim.model_mut(), &MOCAP_WELD);
    }

    /// `do_simulation`: set the two finger controls and take `n` MuJoCo steps.
    pub fn do_simulation(&mut self, ctrl: [f64; 2], n: usize) {
        self.sim.ctrl_mut()[..2].copy_from_slice(&ctrl);
        for _ in 0..n {
            self.sim.step();
        }
    }

    fn set_mocap(&mut self, pos: [f64; 3]) {
        let m = self.ids.mocap;
        self.sim.mocap_pos_mut()[3 * m..3 * m + 3].copy_from_slice(&pos);
        self.sim.mocap_quat_mut()[4 * m..4 * m + 4].copy_from_slice(&[1.0, 0.0, 1.0, 0.0]);
    }

    /// Holds the mocap at the hand's start for `steps` steps with the gripper
    /// open, then records the gripper centre as `init_tcp`.
    pub fn reset_hand(&mut self, steps: usize) {
        for _ in 0..steps {
            self.set_mocap(self.hand_init_pos);
            self.do_simulation([-1.0, 1.0], FRAME_SKIP);
        }
        self.init_tcp = self.tcp_center();
    }

    /// The mean of the two finger sites.
    pub fn tcp_center(&self) -> [f64; 3] {
        let r = self.sim.site_xpos(self.ids.right_ee);
        let l = self.sim.site_xpos(self.ids.left_ee);
        [(r[0] + l[0]) / 2.0, (r[1] + l[1]) / 2.0, (r[2] + l[2]) / 2.0]
    }

    /// The body frame's position (`get_body_com` in Meta-World).
    pub fn body_com(&self, body: usize) -> [f64; 3] {
        self.sim.xpos(body)
    }
    pub fn site_pos(&self, site: usize) -> [f64; 3] {
        self.sim.site_xpos(site)
    }
    pub fn hand_pos(&self) -> [f64; 3] {
        self.sim.xpos(self.ids.hand)
    }
    /// The left pad's position. Meta-World's `init_left_pad`/`init_right_pad` are
    /// numpy views of these live positions (gymnasium's `get_body_com` does not
    /// copy), so rewards that read the "initial" pads read these.
    pub fn left_pad(&self) -> [f64; 3] {
        self.body_com(self.ids.left_pad)
    }
    pub fn right_pad(&self) -> [f64; 3] {
        self.body_com(self.ids.right_pad)
    }

    /// `model.body(..).pos = pos`: a model edit, seen from the next mj_forward or step.
    pub fn set_body_pos(&mut self, body: usize, pos: [f64; 3]) {
        self.sim.model_mut().body_pos_mut()[3 * body..3 * body + 3].copy_from_slice(&pos);
    }

    /// `model.site(..).pos = pos`: a model edit, seen from the next mj_forward or step.
    pub fn set_site_pos(&mut self, site: usize, pos: [f64; 3]) {
        self.sim.model_mut().site_pos_mut()[3 * site..3 * site + 3].copy_from_slice(&pos);
    }

    /// `_set_obj_xyz`: the free joint of the main object starts at qpos[9]
    /// (after the arm's 7 and the fingers' 2 coordinates).
    pub fn set_obj_xyz(&mut self, pos: [f64; 3]) {
        self.sim.qpos_mut()[9..12].copy_from_slice(&pos);
        self.sim.qvel_mut()[9..15].fill(0.0);
        self.sim.forward();
    }

    /// Both pads press on the geom (positive normal force on each).
    pub fn touching_object(&self, geom: usize) -> bool {
        let force = self.sim.efc_force();
        let pad_force = |pad: usize| -> f64 {
            self.sim
                .contacts()
                .filter(|c| (c.geom1 == pad || c.geom2 == pad) && (c.geom1 == geom || c.geom2 == geom))
                .map(|c| c.efc_address.map_or(0.0, |a| force[a]))
                .sum()
        };
        pad_force(self.ids.left_pad_geom) > 0.0 && pad_force(self.ids.right_pad_geom) > 0.0
    }

    /// Meta-World's `_gripper_caging_reward`: y-caging of the pads around the
    /// object, x-z alignment of the gripper centre, and gripper closure.
    pub fn gripper_caging_reward(&self, action: &[f64; ACT_DIM], obj_pos: [f64; 3], p: Caging) -> f64 {
        let left_pad = self.left_pad();
        let right_pad = self.right_pad();
        let pad_y = [left_pad[1], right_pad[1]];
        let mut caging_lr = [0.0; 2];
        for i in 0..2 {
            let pad_to_obj = (pad_y[i] - obj_pos[1]).abs();
            let pad_to_objinit = (pad_y[i] - self.obj_init_pos[1]).abs();
            let margin = (pad_to_objinit - p.pad_success_thresh).abs();
            caging_lr[i] = tolerance(pad_to_obj, (p.obj_radius, p.pad_success_thresh), margin, Sigmoid::LongTail);
        }
        let caging_y = hamacher_product(caging_lr[0], caging_lr[1]);

        let tcp = self.tcp_center();
        let xz = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        let caging_xz_margin = xz(self.obj_init_pos, self.init_tcp) - p.xz_thresh;
        let caging_xz = tolerance(xz(tcp, obj_pos), (0.0, p.xz_thresh), caging_xz_margin, Sigmoid::LongTail);

        let gripper_closed = action[3].max(0.0).min(p.desired_gripper_effort) / p.desired_gripper_effort;
        let caging = hamacher_product(caging_y, caging_xz);
        let gripping = if caging > 0.97 { gripper_closed } else { 0.0 };
        let mut caging_and_gripping = hamacher_product(caging, gripping);
        if p.high_density {
            caging_and_gripping = (caging_and_gripping + caging) / 2.0;
        }
        if p.medium_density {
            let tcp_to_obj = dist(obj_pos, tcp);
            let tcp_to_obj_init = dist(self.obj_init_pos, self.init_tcp);
            let reach_margin = (tcp_to_obj_init - p.object_reach_radius).abs();
            let reach = tolerance(tcp_to_obj, (0.0, p.object_reach_radius), reach_margin, Sigmoid::LongTail);
            caging_and_gripping = (caging_and_gripping + reach) / 2.0;
        }
        caging_and_gripping
    }

    /// One frame: hand, normalised gripper opening, object block.
    fn frame(&self, objects: &Objects) -> [f64; FRAME_DIM] {
        let mut f = [0.0; FRAME_DIM];
        f[..3].copy_from_slice(&self.hand_pos());
        let apart = dist(self.sim.xpos(self.ids.right_claw), self.sim.xpos(self.ids.left_claw));
        f[3] = (apart / 0.1).clamp(0.0, 1.0);
        f[4..4 + objects.len].copy_from_slice(&objects.values[..objects.len]);
        f
    }
}

/// Quaternion (x, y, z, w) of a rotation matrix, computed as scipy's
/// `Rotation.from_matrix(m).as_quat()` does (some tasks report object
/// orientation that way, scalar last).
pub fn quat_from_matrix_scipy(m: &[f64]) -> [f64; 4] {
    let at = |i: usize, j: usize| m[3 * i + j];
    let trace = at(0, 0) + at(1, 1) + at(2, 2);
    let decision = [at(0, 0), at(1, 1), at(2, 2), trace];
    let mut choice = 0;
    for (k, &d) in decision.iter().enumerate() {
        if d > decision[choice] {
            choice = k;
        }
    }
    let mut q = [0.0; 4];
    if choice != 3 {
        let i = choice;
        let j = (i + 1) % 3;
        let k = (j + 1) % 3;
        q[i] = 1.0 - trace + 2.0 * at(i, i);
        q[j] = at(j, i) + at(i, j);
        q[k] = at(k, i) + at(i, k);
        q[3] = at(k, j) - at(j, k);
    } else {
        q[0] = at(2, 1) - at(1, 2);
        q[1] = at(0, 2) - at(2, 0);
        q[2] = at(1, 0) - at(0, 1);
        q[3] = 1.0 + trace;
    }
    let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
    q.map(|v| v / n)
}

/// Everything needed to put an environment back into a given state: MuJoCo's
/// physics state plus the values Meta-World computes at reset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub mocap_pos: Vec<f64>,
    pub mocap_quat: Vec<f64>,
    pub qacc_warmstart: Vec<f64>,
    pub act: Vec<f64>,
    pub ctrl: Vec<f64>,
    pub curr_path_length: usize,
    /// The previous frame (`_prev_obs`) the next observation will stack.
    pub prev_obs: Vec<f64>,
    pub rand_vec: Vec<f64>,
    pub init_tcp: [f64; 3],
    pub obj_init_pos: [f64; 3],
    pub target_pos: [f64; 3],
    /// Task-specific values, named as Meta-World's attributes.
    pub task: std::collections::BTreeMap<String, Vec<f64>>,
}

/// Options of an environment.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
pub struct EnvConfig {
    /// Show the goal in the observation (Meta-World's MT benchmarks and the
    /// paper's code do; a partially observable task shows zeros).
    pub goal_visible: bool,
    /// Episode length before truncation.
    pub max_path_length: usize,
}

impl Default for EnvConfig {
    fn default() -> EnvConfig {
        EnvConfig { goal_visible: true, max_path_length: MAX_PATH_LENGTH }
    }
}

/// A Meta-World task on MuJoCo 2.2.
#[derive(Debug)]
pub struct SawyerEnv {
    core: EnvCore,
    task: Box<dyn Task>,
    config: EnvConfig,
    rand_vec: Option<Vec<f64>>,
    /// The goal whose model edits are in place (see `reset`).
    model_goal: Option<Vec<f64>>,
    prev_obs: [f64; FRAME_DIM],
    curr_path_length: usize,
    is_reset: bool,
    obs_low: Obs,
    obs_high: Obs,
}

impl SawyerEnv {
    /// Builds the environment for a task loaded from the model file at `xml`.
    pub(crate) fn build(task: Box<dyn Task>, sim: Simulation, config: EnvConfig) -> Result<SawyerEnv> {
        let spec = task.spec();
        let core = EnvCore::new(sim, spec)?;
        let (obs_low, obs_high) = observation_bounds(spec, config.goal_visible);
        let mut env = SawyerEnv {
            core,
            task,
            config,
            rand_vec: None,
            model_goal: None,
            prev_obs: [0.0; FRAME_DIM],
            curr_path_length: 0,
            is_reset: false,
            obs_low,
            obs_high,
        };
        env.prev_obs = env.core.frame(&env.task.objects(&env.core));
        Ok(env)
    }

    pub fn name(&self) -> &'static str {
        self.task.spec().name
    }
    pub fn spec(&self) -> &'static TaskSpec {
        self.task.spec()
    }
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
    pub fn core(&self) -> &EnvCore {
        &self.core
    }
    /// Steps taken in the current episode.
    pub fn curr_path_length(&self) -> usize {
        self.curr_path_length
    }
    /// The goal vector in force, if one was set or sampled.
    pub fn rand_vec(&self) -> Option<&[f64]> {
        self.rand_vec.as_deref()
    }
    /// Times MuJoCo found a bad acceleration and reset its state (an unstable simulation).
    pub fn sim_instabilities(&self) -> i32 {
        self.core.sim.bad_qacc_count()
    }

    /// Fixes the goal vector (`rand_vec`), e.g. the one Python Meta-World gives
    /// for `MT1(name, seed).train_tasks[k]`; every reset uses it.
    pub fn set_goal(&mut self, rand_vec: &[f64]) -> Result<()> {
        let spec = self.task.spec();
        if rand_vec.len() != spec.rand_low.len() {
            return Err(Error::GoalLength { task: spec.name, expected: spec.rand_low.len(), got: rand_vec.len() });
        }
        let bad = |why: String| Error::BadGoal { task: spec.name, rand_vec: rand_vec.to_vec(), why };
        // Meta-World's own goals are drawn from this box; allow float rounding.
        for (i, &v) in rand_vec.iter().enumerate() {
            let (lo, hi) = (spec.rand_low[i], spec.rand_high[i]);
            if !v.is_finite() || v < lo - 1e-9 || v > hi + 1e-9 {
                return Err(bad(format!("value {i} = {v} is outside [{lo}, {hi}]")));
            }
        }
        self.task.check_rand_vec(rand_vec).map_err(bad)?;
        self.rand_vec = Some(rand_vec.to_vec());
        Ok(())
    }

    /// Draws a goal vector uniformly from the task's reset space (re-drawing
    /// the ones the task rejects) and fixes it.
    pub fn sample_goal(&mut self, rng: &mut impl Rng) -> Vec<f64> {
        let spec = self.task.spec();
        loop {
            let v: Vec<f64> = spec
                .rand_low
                .iter()
                .zip(spec.rand_high)
                .map(|(&lo, &hi)| if hi > lo { rng.random_range(lo..hi) } else { lo })
                .collect();
            if self.task.check_rand_vec(&v).is_ok() {
                self.rand_vec = Some(v.clone());
                return v;
            }
        }
    }

    /// Starts an episode. The goal must have been set or sampled.
    pub fn reset(&mut self) -> Result<Obs> {
        let rand_vec = match &self.rand_vec {
            Some(v) => v.clone(),
            None => {
                return Err(Error::BadGoal {
                    task: self.name(),
                    rand_vec: Vec::new(),
                    why: "no goal set: call set_goal() or sample_goal() before reset()".into(),
                })
            }
        };
        self.curr_path_length = 0;
        // Python runs reset_model() before mj_resetData and again after it. The data
        // reset undoes the first run's physics, but its model edits (bodies and
        // sites placed from the goal) stay, and the second run's hand reset happens
        // with them in place. With the goal unchanged since the last reset those
        // edits are already there, so the first run is only needed for a new goal.
        if self.model_goal.as_deref() != Some(rand_vec.as_slice()) {
            self.task.reset(&mut self.core, &rand_vec)?;
            self.model_goal = Some(rand_vec.clone());
        }
        self.core.sim.reset();
        self.task.reset(&mut self.core, &rand_vec)?;
        let obs = self.observe(); // unclipped, as Meta-World's reset returns it
        self.prev_obs.copy_from_slice(&obs[..FRAME_DIM]);
        let mut obs = obs;
        obs[FRAME_DIM..2 * FRAME_DIM].copy_from_slice(&self.prev_obs);
        self.is_reset = true;
        Ok(obs)
    }

    /// One environment step. Actions are clipped to [-1, 1] (xyz) as Meta-World
    /// does; NaN/inf actions and wrong lengths are rejected without stepping.
    pub fn step(&mut self, action: &[f64]) -> Result<Step> {
        let action = validate_action(action)?;
        if !self.is_reset {
            return Err(Error::NotReset);
        }
        if self.curr_path_length >= self.config.max_path_length {
            return Err(Error::EpisodeOver(self.curr_path_length));
        }
        self.set_xyz_action(&action);
        self.core.do_simulation([action[3], -action[3]], FRAME_SKIP);
        self.curr_path_length += 1;
        self.core.sim.forward();
        let mut obs = self.observe();
        for i in 0..OBS_DIM {
            obs[i] = obs[i].clamp(self.obs_low[i], self.obs_high[i]);
        }
        let (reward, info) = self.task.evaluate(&self.core, &obs, &action);
        let truncated = self.curr_path_length == self.config.max_path_length;
        Ok(Step { obs, reward, truncated, info })
    }

    fn set_xyz_action(&mut self, action: &[f64; ACT_DIM]) {
        let nmocap = self.core.sim.model().nmocap();
        let (lo, hi) = (self.core.mocap_low, self.core.mocap_high);
        let mocap = self.core.sim.mocap_pos_mut();
        for b in 0..nmocap {
            for k in 0..3 {
                let v = mocap[3 * b + k] + action[k].clamp(-1.0, 1.0) * 0.01;
                // Meta-World clips only the first mocap body to the mocap bounds.
                mocap[3 * b + k] = if b == 0 { v.clamp(lo[k], hi[k]) } else { v };
            }
        }
        let quat = self.core.sim.mocap_quat_mut();
        for b in 0..nmocap {
            quat[4 * b..4 * b + 4].copy_from_slice(&[1.0, 0.0, 1.0, 0.0]);
        }
    }

    /// `_get_obs`: current frame, previous frame, goal; updates the previous frame.
    fn observe(&mut self) -> Obs {
        let frame = self.core.frame(&self.task.objects(&self.core));
        let mut obs = [0.0; OBS_DIM];
        obs[..FRAME_DIM].copy_from_slice(&frame);
        obs[FRAME_DIM..2 * FRAME_DIM].copy_from_slice(&self.prev_obs);
        if self.config.goal_visible {
            obs[2 * FRAME_DIM..].copy_from_slice(&self.core.target_pos);
        }
        self.prev_obs = frame;
        obs
    }

    /// Everything that defines the current state.
    pub fn state(&self) -> EnvState {
        let sim = &self.core.sim;
        EnvState {
            qpos: sim.qpos().to_vec(),
            qvel: sim.qvel().to_vec(),
            mocap_pos: sim.mocap_pos().to_vec(),
            mocap_quat: sim.mocap_quat().to_vec(),
            qacc_warmstart: sim.qacc_warmstart().to_vec(),
            act: sim.act().to_vec(),
            ctrl: sim.ctrl().to_vec(),
            curr_path_length: self.curr_path_length,
            prev_obs: self.prev_obs.to_vec(),
            rand_vec: self.rand_vec.clone().unwrap_or_default(),
            init_tcp: self.core.init_tcp,
            obj_init_pos: self.core.obj_init_pos,
            target_pos: self.core.target_pos,
            task: self.task.state().into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        }
    }

    /// Puts the environment into `state`: resets to the state's goal (so the
    /// model's bodies and sites are where that goal puts them), then overwrites
    /// physics and reset-time values and runs `mj_forward`. Returns the
    /// observation and, given the action that led there, the reward and info, as
    /// `step` would have returned them.
    pub fn restore(&mut self, state: &EnvState) -> Result<()> {
        self.set_goal(&state.rand_vec)?;
        self.reset()?;
        let check = |field: &str, got: usize, expected: usize| {
            if got == expected {
                Ok(())
            } else {
                Err(Error::StateLength { field: field.to_string(), expected, got })
            }
        };
        let sim = &mut self.core.sim;
        check("qpos", state.qpos.len(), sim.qpos().len())?;
        check("qvel", state.qvel.len(), sim.qvel().len())?;
        check("mocap_pos", state.mocap_pos.len(), sim.mocap_pos().len())?;
        check("mocap_quat", state.mocap_quat.len(), sim.mocap_quat().len())?;
        check("prev_obs", state.prev_obs.len(), FRAME_DIM)?;
        sim.qpos_mut().copy_from_slice(&state.qpos);
        sim.qvel_mut().copy_from_slice(&state.qvel);
        sim.mocap_pos_mut().copy_from_slice(&state.mocap_pos);
        sim.mocap_quat_mut().copy_from_slice(&state.mocap_quat);
        if state.qacc_warmstart.len() == sim.qacc_warmstart().len() {
            sim.qacc_warmstart_mut().copy_from_slice(&state.qacc_warmstart);
        }
        if state.ctrl.len() == sim.ctrl().len() {
            sim.ctrl_mut().copy_from_slice(&state.ctrl);
        }
        if state.act.len() == sim.act().len() {
            sim.act_mut().copy_from_slice(&state.act);
        }
        self.core.init_tcp = state.init_tcp;
        self.core.obj_init_pos = state.obj_init_pos;
        self.core.target_pos = state.target_pos;
        for (name, value) in &state.task {
            if !self.task.set_state_field(name, value) {
                return Err(Error::UnknownStateField { task: self.name(), field: name.clone() });
            }
        }
        self.prev_obs.copy_from_slice(&state.prev_obs);
        self.curr_path_length = state.curr_path_length;
        self.core.sim.forward();
        Ok(())
    }

    /// Only the MuJoCo work of a step (mocap move, 5 x `mj_step`, `mj_forward`),
    /// with no observation or reward: the ceiling a step can reach, for benchmarks.
    pub fn physics_only_step(&mut self, action: &[f64; ACT_DIM]) {
        self.set_xyz_action(action);
        self.core.do_simulation([action[3], -action[3]], FRAME_SKIP);
        self.core.sim.forward();
    }

    /// The observation and reward of the current state for `action`, computed
    /// as `step` computes them after stepping (for state-injection tests).
    pub fn evaluate_current(&mut self, action: &[f64]) -> Result<Step> {
        let action = validate_action(action)?;
        let mut obs = self.observe();
        for i in 0..OBS_DIM {
            obs[i] = obs[i].clamp(self.obs_low[i], self.obs_high[i]);
        }
        let (reward, info) = self.task.evaluate(&self.core, &obs, &action);
        let truncated = self.curr_path_length == self.config.max_path_length;
        Ok(Step { obs, reward, truncated, info })
    }
}

fn validate_action(action: &[f64]) -> Result<[f64; ACT_DIM]> {
    let action: [f64; ACT_DIM] = action.try_into().map_err(|_| Error::ActionLength(action.len()))?;
    if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::NonFiniteAction { index, value });
    }
    Ok(action)
}

/// Meta-World's observation space: hand box, gripper in [-1, 1], unbounded
/// objects, and the goal box (zeros when the goal is hidden).
fn observation_bounds(spec: &TaskSpec, goal_visible: bool) -> (Obs, Obs) {
    const HAND_LOW: [f64; 3] = [-0.525, 0.348, -0.0525];
    const HAND_HIGH: [f64; 3] = [0.525, 1.025, 0.7];
    let mut low = [f64::NEG_INFINITY; OBS_DIM];
    let mut high = [f64::INFINITY; OBS_DIM];
    for frame in 0..2 {
        let o = frame * FRAME_DIM;
        low[o..o + 3].copy_from_slice(&HAND_LOW);
        high[o..o + 3].copy_from_slice(&HAND_HIGH);
        low[o + 3] = -1.0;
        high[o + 3] = 1.0;
    }
    let (glo, ghi) = if goal_visible { (spec.goal_low, spec.goal_high) } else { ([0.0; 3], [0.0; 3]) };
    low[2 * FRAME_DIM..].copy_from_slice(&glo);
    high[2 * FRAME_DIM..].copy_from_slice(&ghi);
    (low, high)
}
