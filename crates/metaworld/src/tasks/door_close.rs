//! door-close: push the open door shut.
use super::door_open::Door;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "door-close",
    xml: "sawyer_door_pull.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [-0.5, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.85, 0.15],
    rand_high: &[0.1, 0.95, 0.15],
    goal_low: [0.2, 0.65, 0.1499],
    goal_high: [0.3, 0.75, 0.1501],
};

const TARGET_RADIUS: f64 = 0.05;
/// The door's starting angle: Meta-World's rounded quarter turn (not exactly pi/2).
#[allow(clippy::approx_constant)]
const DOOR_OPEN_ANGLE: f64 = -1.5708;

#[derive(Debug)]
pub struct DoorClose {
    door: Door,
}

impl DoorClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DoorClose { door: Door::new(model)? })
    }
}

impl Task for DoorClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // The door starts open.
        self.door.reset(core, rand_vec, [0.2, -0.2, 0.0], DOOR_OPEN_ANGLE);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.door.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let target = core.target_pos;
        let tcp_to_target = dist(tcp, target);
        let obj_to_target = dist(obj, target);
        let in_place_margin = dist(core.obj_init_pos, target);
        let in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::Gaussian);
        let hand_margin = dist(core.hand_init_pos, obj) + 0.1;
        let hand_in_place = tolerance(tcp_to_target, (0.0, 0.25 * TARGET_RADIUS), hand_margin, Sigmoid::Gaussian);
        let mut reward = 3.0 * hand_in_place + 6.0 * in_place;
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.08,
            near_object: 0.0,
            grasp_success: 1.0,
            grasp_reward: 1.0,
            in_place_reward: hand_in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
