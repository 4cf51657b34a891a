//! handle-pull-side: pull up the handle of the box turned sideways.
use super::families::handle_box::HandleBox;
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "handle-pull-side",
    xml: "sawyer_handle_press_sideways.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.35, 0.65, 0.0],
    rand_high: &[-0.25, 0.75, 0.0],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct HandlePullSide {
    handle: HandleBox,
}

impl HandlePullSide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandlePullSide { handle: HandleBox::new(model, "handleCenter", "goalPull")? })
    }
}

impl Task for HandlePullSide {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // `_set_obj_xyz(-0.1)`: the handle starts pressed down.
        self.handle.reset(core, rand_vec, -0.1);
        // The object's start is the handle's centre, not the box.
        core.obj_init_pos = self.handle.handle_init_pos;
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.handle.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let target = core.target_pos;
        let target_to_obj = dist(obj, target);
        let target_to_obj_init = dist(core.obj_init_pos, target);
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                pad_success_thresh: 0.06,
                obj_radius: 0.032,
                object_reach_radius: 0.01,
                xz_thresh: 0.01,
                high_density: true,
                ..Caging::default()
            },
        );
        let mut reward = hamacher_product(object_grasped, in_place);
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
        if tcp_to_obj < 0.035 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2] {
            reward += 1.0 + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= 0.08,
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
