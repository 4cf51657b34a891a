//! reach: move the gripper to the goal in the air (the puck is only scenery).
use super::check_apart_xy;
use super::families::puck::Puck;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "reach",
    xml: "sawyer_reach_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.1, 0.8, 0.05],
    rand_high: &[0.1, 0.7, 0.02, 0.1, 0.9, 0.3],
    goal_low: [-0.1, 0.8, 0.05],
    goal_high: [0.1, 0.9, 0.3],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;

/// The v2 reward both reach tasks share: (reward, tcp-to-target, in place).
pub(super) fn reach_reward(core: &EnvCore) -> (f64, f64, f64) {
    let target = core.target_pos;
    let tcp_to_target = dist(core.tcp_center(), target);
    let in_place_margin = dist(core.hand_init_pos, target);
    let in_place = tolerance(tcp_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);
    (10.0 * in_place, tcp_to_target, in_place)
}

#[derive(Debug)]
pub struct Reach {
    puck: Puck,
}

impl Reach {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Reach { puck: Puck::new(model)? })
    }
}

impl Task for Reach {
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
        let (reward, reach_dist, in_place) = reach_reward(core);
        let info = Info {
            success: reach_dist <= 0.05,
            near_object: reach_dist,
            grasp_success: 1.0,
            grasp_reward: reach_dist,
            in_place_reward: in_place,
            obj_to_target: reach_dist,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
