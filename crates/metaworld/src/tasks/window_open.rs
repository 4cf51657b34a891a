//! window-open: slide the window open by its handle.
use super::families::window::{Window, WindowVariant};
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "window-open",
    xml: "sawyer_window_horizontal.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.7, 0.16],
    rand_high: &[0.1, 0.9, 0.16],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

const TARGET_RADIUS: f64 = 0.05;
const HANDLE_RADIUS: f64 = 0.02;

/// The window starts shut; the goal is 0.2 along x.
static VARIANT: WindowVariant = WindowVariant {
    handle_site: "handleOpenStart",
    goal: |p| [p[0] + 0.2, p[1] + 0.0, p[2] + 0.0],
    handle_pos_init: |h| h,
    slide_init: 0.0,
};

/// The v2 reward of window-open and window-close. They differ in the handle
/// travel's margin (`target_to_obj_init`) and in the reach's sigmoid.
pub(super) fn window_reward(
    core: &EnvCore,
    window: &Window,
    target_to_obj_init: f64,
    reach_sigmoid: Sigmoid,
) -> (f64, Info) {
    let obj = window.handle_pos(core);
    let tcp = core.tcp_center();
    let target = core.target_pos;

    let target_to_obj = (obj[0] - target[0]).abs();
    let in_place =
        tolerance(target_to_obj, (0.0, TARGET_RADIUS), (target_to_obj_init - TARGET_RADIUS).abs(), Sigmoid::LongTail);

    let tcp_to_obj = dist(obj, tcp);
    let tcp_to_obj_init = dist(window.handle_pos_init, core.init_tcp);
    let reach = tolerance(tcp_to_obj, (0.0, HANDLE_RADIUS), (tcp_to_obj_init - HANDLE_RADIUS).abs(), reach_sigmoid);

    let reward = 10.0 * hamacher_product(reach, in_place);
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
pub struct WindowOpen {
    window: Window,
}

impl WindowOpen {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(WindowOpen { window: Window::new(model, &VARIANT)? })
    }
}

impl Task for WindowOpen {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.window.reset(core, rand_vec);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.window.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let target_to_obj_init = (core.obj_init_pos[0] - core.target_pos[0]).abs();
        window_reward(core, &self.window, target_to_obj_init, Sigmoid::LongTail)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.window.state()
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        self.window.set_state_field(name, value)
    }
}
