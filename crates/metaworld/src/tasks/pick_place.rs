//! pick-place: pick up the puck and place it at the goal in the air.
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "pick-place",
    xml: "sawyer_pick_place_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.1, 0.8, 0.05],
    rand_high: &[0.1, 0.7, 0.02, 0.1, 0.9, 0.3],
    goal_low: [-0.1, 0.8, 0.05],
    goal_high: [0.1, 0.9, 0.3],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct PickPlace {
    puck: Puck,
}

impl PickPlace {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PickPlace { puck: Puck::new(model)? })
    }
}

/// pick-place's own `_gripper_caging_reward` (it ignores the caller's
/// parameters): y-caging of the pads (margins from the "initial" pads, which
/// are live views of the current ones), x-z alignment, gripper closure, high density.
fn caging_reward(core: &EnvCore, action: &[f64; ACT_DIM], obj_pos: [f64; 3]) -> f64 {
    let pad_success_margin = 0.05;
    let x_z_success_margin = 0.005;
    let obj_radius = 0.015;
    let tcp = core.tcp_center();
    let left_pad = core.left_pad();
    let right_pad = core.right_pad();
    let delta_left = left_pad[1] - obj_pos[1];
    let delta_right = obj_pos[1] - right_pad[1];
    let right_margin = ((obj_pos[1] - core.right_pad()[1]).abs() - pad_success_margin).abs();
    let left_margin = ((obj_pos[1] - core.left_pad()[1]).abs() - pad_success_margin).abs();
    let right_caging = tolerance(delta_right, (obj_radius, pad_success_margin), right_margin, Sigmoid::LongTail);
    let left_caging = tolerance(delta_left, (obj_radius, pad_success_margin), left_margin, Sigmoid::LongTail);
    let y_caging = hamacher_product(left_caging, right_caging);

    let xz = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let tcp_obj_xz = xz(tcp, obj_pos);
    let margin = xz(core.obj_init_pos, core.init_tcp) - x_z_success_margin;
    let x_z_caging = tolerance(tcp_obj_xz, (0.0, x_z_success_margin), margin, Sigmoid::LongTail);

    let gripper_closed = action[3].max(0.0).min(1.0);
    let caging = hamacher_product(y_caging, x_z_caging);
    let gripping = if caging > 0.97 { gripper_closed } else { 0.0 };
    let caging_and_gripping = hamacher_product(caging, gripping);
    (caging_and_gripping + caging) / 2.0
}

impl Task for PickPlace {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "puck and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        self.puck.reset(core, v);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;

        let obj_to_target = dist(obj, target);
        let tcp_to_obj = dist(obj, tcp);
        let in_place_margin = dist(core.obj_init_pos, target);
        let in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);

        let object_grasped = caging_reward(core, action, obj);
        let mut reward = hamacher_product(object_grasped, in_place);
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2] {
            reward += 1.0 + 5.0 * in_place;
        }
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.07,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(
                core.touching_object(self.puck.obj_geom) && tcp_opened > 0.0 && obj[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
