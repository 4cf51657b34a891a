//! pick-out-of-hole: lift the peg out of the hole in the table to the goal above it.
use super::check_apart_xy;
use crate::env::{dist, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "pick-out-of-hole",
    xml: "sawyer_pick_out_of_hole.xml",
    hand_low: [-0.5, 0.40, -0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[0.0, 0.75, 0.02, -0.1, 0.5, 0.15],
    rand_high: &[0.0, 0.75, 0.02, 0.1, 0.6, 0.3],
    goal_low: [-0.1, 0.5, 0.15],
    goal_high: [0.1, 0.6, 0.3],
};

/// The class's `TARGET_RADIUS` (the base env's; its own `_TARGET_RADIUS` is unused).
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct PickOutOfHole {
    obj: usize,
    goal_site: usize,
}

impl PickOutOfHole {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PickOutOfHole { obj: model.body_id("obj")?, goal_site: model.site_id("goal")? })
    }
}

impl Task for PickOutOfHole {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "peg and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        core.set_obj_xyz(core.obj_init_pos);
        core.target_pos = vec3(&v[3..]);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), core.sim.xquat(self.obj))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let gripper = core.tcp_center();
        let target = core.target_pos;

        let obj_to_target = dist(obj, target);
        let tcp_to_obj = dist(obj, gripper);
        let in_place_margin = dist(core.obj_init_pos, target);

        // A funnel centred on the initial peg keeps the hand above the floor.
        let threshold = 0.03;
        let radius = ((gripper[0] - core.obj_init_pos[0]).powi(2) + (gripper[1] - core.obj_init_pos[1]).powi(2)).sqrt();
        let floor = if radius <= threshold { 0.0 } else { 0.015 * (radius - threshold).ln() + 0.15 };
        let above_floor = if gripper[2] >= floor {
            1.0
        } else {
            tolerance((floor - gripper[2]).max(0.0), (0.0, 0.01), 0.02, Sigmoid::LongTail)
        };
        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.02,
                xz_thresh: 0.03,
                desired_gripper_effort: 0.1,
                high_density: true,
                ..Caging::default()
            },
        );
        let in_place = tolerance(obj_to_target, (0.0, 0.02), in_place_margin, Sigmoid::LongTail);
        let mut reward = hamacher_product(object_grasped, in_place);

        let near_object = tcp_to_obj < 0.04;
        let pinched_without_obj = obs[3] < 0.33;
        let lifted = obj[2] - 0.02 > core.obj_init_pos[2];
        let grasp_success = near_object && lifted && !pinched_without_obj;
        if grasp_success {
            reward += 1.0 + 5.0 * hamacher_product(in_place, above_floor);
        }
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.07,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(grasp_success),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
