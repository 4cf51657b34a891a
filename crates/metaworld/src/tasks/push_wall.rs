//! push-wall: push the puck around the wall to the goal.
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "push-wall",
    xml: "sawyer_push_wall_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.05, 0.6, 0.015, -0.05, 0.85, 0.01],
    rand_high: &[0.05, 0.65, 0.015, 0.05, 0.9, 0.02],
    goal_low: [-0.05, 0.85, 0.01],
    goal_high: [0.05, 0.9, 0.02],
};

const TARGET_RADIUS: f64 = 0.05;
/// `init_config["obj_init_pos"]`.
const OBJ_INIT_POS: [f64; 3] = [0.0, 0.6, 0.02];

#[derive(Debug)]
pub struct PushWall {
    puck: Puck,
}

impl PushWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PushWall { puck: Puck::new(model)? })
    }
}

impl Task for PushWall {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "puck and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        // `adjust_initObjPos`: only its z (the puck geom's height) survives below.
        let geom = core.sim.geom_xpos(self.puck.obj_geom);
        let body = core.body_com(self.puck.obj);
        let adjusted = [OBJ_INIT_POS[0] + (body[0] - geom[0]), OBJ_INIT_POS[1] + (body[1] - geom[1]), geom[2]];
        core.target_pos = [v[3], v[4], adjusted[2]];
        core.obj_init_pos = [v[0], v[1], adjusted[2]];
        self.puck.set_goal_site(core);
        core.set_obj_xyz(core.obj_init_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.geom_objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let midpoint = [-0.05, 0.77, obj[2]];
        let target = core.target_pos;
        let tcp_to_obj = dist(obj, core.tcp_center());

        let scaled = |p: [f64; 3]| [(p[0] - midpoint[0]) * 3.0, p[1] - midpoint[1], p[2] - midpoint[2]];
        let norm = |d: [f64; 3]| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let obj_to_midpoint = norm(scaled(obj));
        let obj_to_midpoint_init = norm(scaled(core.obj_init_pos));
        let obj_to_target = dist(obj, target);
        let obj_to_target_init = dist(core.obj_init_pos, target);

        let in_place_part1 = tolerance(obj_to_midpoint, (0.0, TARGET_RADIUS), obj_to_midpoint_init, Sigmoid::LongTail);
        let in_place_part2 = tolerance(obj_to_target, (0.0, TARGET_RADIUS), obj_to_target_init, Sigmoid::LongTail);

        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.05,
                xz_thresh: 0.005,
                high_density: true,
                ..Caging::default()
            },
        );
        let mut reward = 2.0 * object_grasped;
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 {
            reward = 2.0 * object_grasped + 1.0 + 4.0 * in_place_part1;
            if obj[1] > 0.75 {
                reward = 2.0 * object_grasped + 1.0 + 4.0 + 3.0 * in_place_part2;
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
