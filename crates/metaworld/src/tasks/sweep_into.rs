//! sweep-into: sweep the puck into the hole in the table.
use super::check_apart_xy;
use super::families::puck::Puck;
use super::sweep::sweep_caging_reward;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "sweep-into",
    xml: "sawyer_table_with_hole.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.001, 0.8399, 0.0199],
    rand_high: &[0.1, 0.7, 0.02, 0.001, 0.8401, 0.0201],
    goal_low: [-0.001, 0.8399, 0.0199],
    goal_high: [0.001, 0.8401, 0.0201],
};

const OBJ_RADIUS: f64 = 0.02;
const TARGET_RADIUS: f64 = 0.05;
/// `self.goal`: the hole. The goal part of the goal vector is not used.
const GOAL: [f64; 3] = [0.0, 0.84, 0.02];

#[derive(Debug)]
pub struct SweepInto {
    puck: Puck,
}

impl SweepInto {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(SweepInto { puck: Puck::new(model)? })
    }
}

impl Task for SweepInto {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "puck and hole", v, &GOAL, 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.target_pos = GOAL;
        let obj_z = core.body_com(self.puck.obj)[2];
        core.obj_init_pos = [v[0], v[1], obj_z];
        core.set_obj_xyz(core.obj_init_pos);
        self.puck.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = [core.target_pos[0], core.target_pos[1], obj[2]];
        let obj_to_target = dist(obj, target);
        let tcp_to_obj = dist(obj, core.tcp_center());
        let in_place_margin = dist(core.obj_init_pos, target);
        let in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);
        let object_grasped = sweep_caging_reward(core, obj, OBJ_RADIUS, OBJ_RADIUS + 0.005, 0.01);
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
