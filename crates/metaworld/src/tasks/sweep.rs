//! sweep: sweep the puck off the table's edge.
use super::families::puck::Puck;
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "sweep",
    xml: "sawyer_sweep_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02],
    rand_high: &[0.1, 0.7, 0.02],
    goal_low: [0.49, 0.6, 0.0],
    goal_high: [0.51, 0.7, 0.02],
};

const OBJ_RADIUS: f64 = 0.02;
const TARGET_RADIUS: f64 = 0.05;
/// `self.goal`; its y is replaced by the puck's.
const GOAL: [f64; 3] = [0.5, 0.65, 0.01];
/// z of `init_config["obj_init_pos"]`.
const OBJ_INIT_Z: f64 = 0.02;

#[derive(Debug)]
pub struct Sweep {
    puck: Puck,
}

impl Sweep {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Sweep { puck: Puck::new(model)? })
    }
}

/// The `_gripper_caging_reward` that sweep and sweep-into override the base
/// one with: y-caging and y-gripping of the pads around the object (margins
/// from the pads' load-time positions), x-z alignment of the gripper centre;
/// the action is not used. `grip_success_margin` and `xz_success_margin` are
/// the two constants the tasks differ in.
pub(super) fn sweep_caging_reward(
    core: &EnvCore,
    obj_pos: [f64; 3],
    obj_radius: f64,
    grip_success_margin: f64,
    xz_success_margin: f64,
) -> f64 {
    let pad_success_margin = 0.05;
    let tcp = core.tcp_center();
    let left_pad = core.left_pad();
    let right_pad = core.right_pad();
    let delta_left = left_pad[1] - obj_pos[1];
    let delta_right = obj_pos[1] - right_pad[1];
    let right_margin = ((obj_pos[1] - core.right_pad()[1]).abs() - pad_success_margin).abs();
    let left_margin = ((obj_pos[1] - core.left_pad()[1]).abs() - pad_success_margin).abs();

    let right_caging = tolerance(delta_right, (obj_radius, pad_success_margin), right_margin, Sigmoid::LongTail);
    let left_caging = tolerance(delta_left, (obj_radius, pad_success_margin), left_margin, Sigmoid::LongTail);
    let right_gripping = tolerance(delta_right, (obj_radius, grip_success_margin), right_margin, Sigmoid::LongTail);
    let left_gripping = tolerance(delta_left, (obj_radius, grip_success_margin), left_margin, Sigmoid::LongTail);
    let y_caging = hamacher_product(right_caging, left_caging);
    let y_gripping = hamacher_product(right_gripping, left_gripping);

    let xz = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let xz_margin = xz(core.obj_init_pos, core.init_tcp) - xz_success_margin;
    let xz_caging = tolerance(xz(tcp, obj_pos), (0.0, xz_success_margin), xz_margin, Sigmoid::LongTail);

    let caging = hamacher_product(y_caging, xz_caging);
    let gripping = if caging > 0.95 { y_gripping } else { 0.0 };
    (caging + gripping) / 2.0
}

impl Task for Sweep {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.target_pos = GOAL;
        let obj_pos = vec3(v);
        core.obj_init_pos = [obj_pos[0], obj_pos[1], OBJ_INIT_Z];
        core.target_pos[1] = obj_pos[1];
        core.set_obj_xyz(core.obj_init_pos);
        self.puck.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.body_objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let obj_to_target = dist(obj, target);
        let tcp_to_obj = dist(obj, core.tcp_center());
        let in_place_margin = dist(core.obj_init_pos, target);
        let in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);
        let object_grasped = sweep_caging_reward(core, obj, OBJ_RADIUS, OBJ_RADIUS + 0.01, 0.005);
        let in_place_and_object_grasped = hamacher_product(object_grasped, in_place);
        let mut reward = 2.0 * object_grasped + 6.0 * in_place_and_object_grasped;
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.05,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(core.touching_object(self.puck.obj_geom) && tcp_opened > 0.0),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
