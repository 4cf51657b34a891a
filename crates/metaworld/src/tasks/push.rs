//! push: push the puck to the goal on the table.
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "push",
    xml: "sawyer_push_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.1, 0.8, 0.01],
    rand_high: &[0.1, 0.7, 0.02, 0.1, 0.9, 0.02],
    goal_low: [-0.1, 0.8, 0.01],
    goal_high: [0.1, 0.9, 0.02],
};

const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct Push {
    puck: Puck,
}

impl Push {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Push { puck: Puck::new(model)? })
    }
}

impl Task for Push {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "puck and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let obj_z = core.body_com(self.puck.obj)[2];
        core.target_pos = [v[3], v[4], obj_z];
        core.obj_init_pos = [v[0], v[1], obj_z];
        core.set_obj_xyz(core.obj_init_pos);
        self.puck.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.puck.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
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
        let mut reward = 2.0 * object_grasped;
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 {
            reward += 1.0 + reward + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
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
