//! handle-press: press the handle down.
use super::families::handle_box::HandleBox;
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "handle-press",
    xml: "sawyer_handle_press.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.8, -0.001],
    rand_high: &[0.1, 0.9, 0.001],
    goal_low: [-0.1, 0.55, 0.04],
    goal_high: [0.1, 0.70, 0.08],
};

/// `TARGET_RADIUS` (overridden in Meta-World's class).
const TARGET_RADIUS: f64 = 0.02;
const HANDLE_RADIUS: f64 = 0.02;

/// The v2 reward of handle-press and handle-press-side (identical).
pub(super) fn handle_press_reward(core: &EnvCore, handle: &HandleBox) -> (f64, Info) {
    let obj = handle.handle_pos(core);
    let tcp = core.tcp_center();
    let target = core.target_pos;

    let target_to_obj = (obj[2] - target[2]).abs();
    let target_to_obj_init = (handle.handle_init_pos[2] - target[2]).abs();
    let in_place =
        tolerance(target_to_obj, (0.0, TARGET_RADIUS), (target_to_obj_init - TARGET_RADIUS).abs(), Sigmoid::LongTail);

    let tcp_to_obj = dist(obj, tcp);
    let tcp_to_obj_init = dist(handle.handle_init_pos, core.init_tcp);
    let reach = tolerance(tcp_to_obj, (0.0, HANDLE_RADIUS), (tcp_to_obj_init - HANDLE_RADIUS).abs(), Sigmoid::LongTail);

    let mut reward = hamacher_product(reach, in_place);
    if target_to_obj <= TARGET_RADIUS {
        reward = 1.0;
    }
    reward *= 10.0;
    let info = Info {
        success: target_to_obj <= TARGET_RADIUS,
        near_object: f64::from(tcp_to_obj <= 0.05),
        grasp_success: 1.0,
        grasp_reward: reach,
        in_place_reward: in_place,
        obj_to_target: target_to_obj,
        unscaled_reward: reward,
    };
    (reward, info)
}

#[derive(Debug)]
pub struct HandlePress {
    handle: HandleBox,
}

impl HandlePress {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandlePress { handle: HandleBox::new(model, "handleStart", "goalPress")? })
    }
}

impl Task for HandlePress {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // `_set_obj_xyz(-0.001)`: the handle just below its top stop.
        self.handle.reset(core, rand_vec, -0.001);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.handle.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        handle_press_reward(core, &self.handle)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.handle.state()
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        self.handle.set_state_field(name, value)
    }
}
