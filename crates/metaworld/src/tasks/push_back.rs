//! push-back: push the block back towards the robot to the goal.
use super::check_apart_xy;
use super::families::puck::Puck;
use super::sweep::sweep_caging_reward;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "push-back",
    xml: "sawyer_push_back_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.8, 0.02, -0.1, 0.6, 0.0199],
    rand_high: &[0.1, 0.85, 0.02, 0.1, 0.7, 0.0201],
    goal_low: [-0.1, 0.6, 0.0199],
    goal_high: [0.1, 0.7, 0.0201],
};

const OBJ_RADIUS: f64 = 0.007;
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct PushBack {
    puck: Puck,
}

impl PushBack {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PushBack { puck: Puck::new(model)? })
    }
}

impl Task for PushBack {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "block and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        // `adjust_initObjPos`: only its z (the block geom's height) survives below.
        let obj_z = core.sim.geom_xpos(self.puck.obj_geom)[2];
        core.target_pos = [v[3], v[4], obj_z];
        core.obj_init_pos = [v[0], v[1], obj_z];
        core.set_obj_xyz(core.obj_init_pos);
        self.puck.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.geom_objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
        let target_to_obj = dist(obj, core.target_pos);
        let target_to_obj_init = dist(core.obj_init_pos, core.target_pos);

        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let object_grasped = sweep_caging_reward(core, obj, OBJ_RADIUS, OBJ_RADIUS + 0.003, 0.01);

        let mut reward = hamacher_product(object_grasped, in_place);
        if tcp_to_obj < 0.01 && 0.0 < tcp_opened && tcp_opened < 0.55 && target_to_obj_init - target_to_obj > 0.01 {
            reward += 1.0 + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= 0.07,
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
