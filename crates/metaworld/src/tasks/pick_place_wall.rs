//! pick-place-wall: pick up the puck and carry it over the wall to the goal.
use crate::env::{dist, quat_from_matrix_scipy, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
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
    obj_geom: usize,
    goal_site: usize,
}

impl PickPlaceWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PickPlaceWall { obj_geom: model.geom_id("objGeom")?, goal_site: model.site_id("goal")? })
    }
}

impl Task for PickPlaceWall {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        super::pick_place::check_puck_goal_apart(v, "pick-place-wall")
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.target_pos = vec3(&v[3..]);
        core.obj_init_pos = vec3(v);
        core.set_obj_xyz(core.obj_init_pos);
        let g = self.goal_site;
        core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        // The geom's position here (pick-place reads the body's).
        Objects::one(core.sim.geom_xpos(self.obj_geom), quat_from_matrix_scipy(&core.sim.geom_xmat(self.obj_geom)))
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
                core.touching_object(self.obj_geom) && tcp_opened > 0.0 && obj[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: in_place_part2,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
