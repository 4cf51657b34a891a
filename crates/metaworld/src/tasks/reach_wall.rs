//! reach-wall: move the gripper to the goal behind a low wall.
use super::check_apart_xy;
use super::families::puck::Puck;
use super::reach::reach_reward;
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "reach-wall",
    xml: "sawyer_reach_wall_v3.xml",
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

#[derive(Debug)]
pub struct ReachWall {
    puck: Puck,
}

impl ReachWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ReachWall { puck: Puck::new(model)? })
    }
}

impl Task for ReachWall {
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
        self.puck.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let (reward, tcp_to_target, in_place) = reach_reward(core);
        let info = Info {
            success: tcp_to_target <= 0.05,
            near_object: 0.0,
            grasp_success: 0.0,
            grasp_reward: 0.0,
            in_place_reward: in_place,
            obj_to_target: tcp_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
