//! assembly: pick up the nut by its wrench handle and drop it over the peg
//! (Meta-World's `SawyerNutAssemblyEnvV3`). The nut model machinery shared with
//! disassemble lives here too.
use super::check_apart_xy;
use crate::env::{vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "assembly",
    xml: "sawyer_assembly_peg.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.6, 0.02, -0.1, 0.75, 0.1],
    rand_high: &[0.0, 0.6, 0.02, 0.1, 0.85, 0.1],
    goal_low: [-0.1, 0.75, 0.1],
    goal_high: [0.1, 0.85, 0.1],
};

/// `WRENCH_HANDLE_LENGTH`.
const WRENCH_HANDLE_LENGTH: f64 = 0.02;

/// Model ids of the nut-and-peg model (shared with disassemble).
#[derive(Debug)]
pub(super) struct Nut {
    pub nut: usize,
    pub grip_site: usize,
    pub center_site: usize,
    pub peg: usize,
    pub peg_top: usize,
}

impl Nut {
    pub(super) fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Nut {
            nut: model.body_id("RoundNut")?,
            grip_site: model.site_id("RoundNut-8")?,
            center_site: model.site_id("RoundNut")?,
            peg: model.body_id("peg")?,
            peg_top: model.site_id("pegTop")?,
        })
    }

    /// Meta-World re-samples goals while the nut and the goal are under 0.1 apart in xy.
    pub(super) fn check_rand_vec(task: &str, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(task, "nut and goal", v, &v[3..], 0.1)
    }

    pub(super) fn set_peg_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.peg, pos);
    }

    pub(super) fn set_peg_top(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_site_pos(self.peg_top, pos);
    }

    /// The wrench handle's grip site and the nut's orientation.
    pub(super) fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.grip_site), core.sim.xquat(self.nut))
    }

    /// The shared start of both rewards: the grip position for the caging
    /// reward (the hand's x along the handle) and `_reward_quat`, how close
    /// the nut lies to the laid-down orientation.
    pub(super) fn threshed_and_quat(obs: &Obs) -> ([f64; 3], f64) {
        let hand = [obs[0], obs[1], obs[2]];
        let wrench = [obs[4], obs[5], obs[6]];
        let mut threshed = wrench;
        if (wrench[0] - hand[0]).abs() < WRENCH_HANDLE_LENGTH / 2.0 {
            threshed[0] = hand[0];
        }
        let d = [obs[7] - 0.707, obs[8] - 0.0, obs[9] - 0.0, obs[10] - 0.707];
        let error = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3]).sqrt();
        (threshed, (1.0 - error / 0.4).max(0.0))
    }
}

/// The info both nut tasks report.
pub(super) fn nut_info(success: bool, quat: f64, grab: f64, in_place: f64, reward: f64) -> Info {
    Info {
        success,
        near_object: quat,
        grasp_success: f64::from(grab >= 0.5),
        grasp_reward: grab,
        in_place_reward: in_place,
        obj_to_target: 0.0,
        unscaled_reward: reward,
    }
}

#[derive(Debug)]
pub struct Assembly {
    nut: Nut,
}

impl Assembly {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Assembly { nut: Nut::new(model)? })
    }
}

/// `_reward_pos`: (in place, success). A funnel centred on the peg sets the
/// height the nut should be at; success is the nut centred on the peg and below its top.
fn reward_pos(wrench_center: [f64; 3], target: [f64; 3]) -> (f64, bool) {
    let mut pos_error = [target[0] - wrench_center[0], target[1] - wrench_center[1], target[2] - wrench_center[2]];
    let radius = (pos_error[0] * pos_error[0] + pos_error[1] * pos_error[1]).sqrt();
    let aligned = radius < 0.02;
    let hooked = pos_error[2] > 0.0;
    let success = aligned && hooked;
    let threshold = if success { 0.02 } else { 0.01 };
    let mut target_height = 0.0;
    if radius > threshold {
        target_height = 0.02 * (radius - threshold).ln() + 0.2;
    }
    pos_error[2] = target_height - wrench_center[2];
    let s = [pos_error[0] * 1.0, pos_error[1] * 1.0, pos_error[2] * 3.0];
    let lifted = wrench_center[2] > 0.02 || radius < threshold;
    let in_place = 0.1 * f64::from(lifted)
        + 0.9 * tolerance((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt(), (0.0, 0.02), 0.4, Sigmoid::LongTail);
    (in_place, success)
}

impl Task for Assembly {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        Nut::check_rand_vec("assembly", v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        core.target_pos = vec3(&v[3..]);
        let t = core.target_pos;
        core.set_obj_xyz(core.obj_init_pos);
        self.nut.set_peg_pos(core, [t[0] - 0.0, t[1] - 0.0, t[2] - 0.05]);
        self.nut.set_peg_top(core, t);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.nut.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let wrench_center = core.site_pos(self.nut.center_site);
        let (threshed, quat) = Nut::threshed_and_quat(obs);
        let grab = core.gripper_caging_reward(
            action,
            threshed,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.02,
                xz_thresh: 0.01,
                medium_density: true,
                ..Caging::default()
            },
        );
        let (in_place, success) = reward_pos(wrench_center, core.target_pos);
        let mut reward = (2.0 * grab + 6.0 * in_place) * quat;
        if success {
            reward = 10.0;
        }
        (reward, nut_info(success, quat, grab, in_place, reward))
    }
}
