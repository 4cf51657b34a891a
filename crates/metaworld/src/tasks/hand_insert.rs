//! hand-insert: push the block into the hole in the table.
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "hand-insert",
    xml: "sawyer_table_with_hole.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.6, 0.05, -0.04, 0.8, -0.0201],
    rand_high: &[0.1, 0.7, 0.05, 0.04, 0.88, -0.0199],
    goal_low: [-0.04, 0.8, -0.0201],
    goal_high: [0.04, 0.88, -0.0199],
};

const TARGET_RADIUS: f64 = 0.05;
/// z of `init_config["obj_init_pos"]`, which every reset keeps.
const OBJ_INIT_Z: f64 = 0.05;

#[derive(Debug)]
pub struct HandInsert {
    puck: Puck,
}

impl HandInsert {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandInsert { puck: Puck::new(model)? })
    }
}

impl Task for HandInsert {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "block and hole", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = [v[0], v[1], OBJ_INIT_Z];
        core.target_pos = vec3(&v[3..]);
        core.set_obj_xyz(core.obj_init_pos);
        self.puck.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.body_objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let target_to_obj = dist(obj, core.target_pos);
        let target_to_obj_init = dist(core.obj_init_pos, core.target_pos);
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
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
        let mut reward = hamacher_product(object_grasped, in_place);
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 {
            reward += 1.0 + 7.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= 0.05,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(
                core.touching_object(self.puck.obj_geom) && tcp_opened > 0.0 && obj[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
