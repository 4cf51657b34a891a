//! pick-place-wall: pick up the puck and carry it over the wall to the goal.
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "pick-place-wall",
    xml: "sawyer_pick_place_wall_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.05, 0.6, 0.015, -0.05, 0.85, 0.05],
    rand_high: &[0.05, 0.65, 0.015, 0.05, 0.9, 0.3],
    goal_low: [-0.05, 0.85, 0.05],
    goal_high: [0.05, 0.9, 0.3],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct PickPlaceWall {
    puck: Puck,
}

impl PickPlaceWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PickPlaceWall { puck: Puck::new(model)? })
    }
}

impl Task for PickPlaceWall {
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
        // The geom's position here (pick-place reads the body's).
        self.puck.geom_objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let midpoint = [target[0], 0.77, 0.25];

        let tcp_to_obj = dist(obj, tcp);
        let scaled = |a: [f64; 3]| {
            let d = [(a[0] - midpoint[0]) * 1.0, (a[1] - midpoint[1]) * 1.0, (a[2] - midpoint[2]) * 3.0];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let obj_to_midpoint = scaled(obj);
        let obj_to_midpoint_init = scaled(core.obj_init_pos);
        let obj_to_target = dist(obj, target);
        let obj_to_target_init = dist(core.obj_init_pos, target);

        let in_place_part1 = tolerance(obj_to_midpoint, (0.0, TARGET_RADIUS), obj_to_midpoint_init, Sigmoid::LongTail);
        let in_place_part2 = tolerance(obj_to_target, (0.0, TARGET_RADIUS), obj_to_target_init, Sigmoid::LongTail);

        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                obj_radius: 0.015,
                pad_success_thresh: 0.05,
                object_reach_radius: 0.01,
                xz_thresh: 0.005,
                high_density: false,
                ..Caging::default()
            },
        );
        let in_place_and_object_grasped = hamacher_product(object_grasped, in_place_part1);
        let mut reward = in_place_and_object_grasped;
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 && obj[2] - 0.015 > core.obj_init_pos[2] {
            reward = in_place_and_object_grasped + 1.0 + 4.0 * in_place_part1;
            if obj[1] > 0.75 {
                reward = in_place_and_object_grasped + 1.0 + 4.0 + 3.0 * in_place_part2;
            }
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
            in_place_reward: in_place_part2,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
