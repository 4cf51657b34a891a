//! handle-pull: pull the handle up.
use super::families::handle_box::HandleBox;
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "handle-pull",
    xml: "sawyer_handle_press.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.8, -0.001],
    rand_high: &[0.1, 0.9, 0.001],
    goal_low: [-0.1, 0.55, 0.04],
    goal_high: [0.1, 0.70, 0.18],
};

const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct HandlePull {
    handle: HandleBox,
}

impl HandlePull {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandlePull { handle: HandleBox::new(model, "handleRight", "goalPull")? })
    }
}

impl Task for HandlePull {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // `_set_obj_xyz(-0.1)`: the handle starts pressed down.
        self.handle.reset(core, rand_vec, -0.1);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.handle.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let target = core.target_pos;
        let target_to_obj = (target[2] - obj[2]).abs();
        let target_to_obj_init = (target[2] - core.obj_init_pos[2]).abs();
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                pad_success_thresh: 0.05,
                obj_radius: 0.022,
                object_reach_radius: 0.01,
                xz_thresh: 0.01,
                high_density: true,
                ..Caging::default()
            },
        );
        let mut reward = hamacher_product(object_grasped, in_place);
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
        // Meta-World compares the handle's y with the start's z here.
        if tcp_to_obj < 0.035 && tcp_opened > 0.0 && obj[1] - 0.01 > core.obj_init_pos[2] {
            reward += 1.0 + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: f64::from(tcp_opened > 0.0 && obj[2] - 0.03 > core.obj_init_pos[2]),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
