//! window-close: slide the open window shut by its handle.
use super::families::window::{Window, WindowVariant};
use super::window_open::window_reward;
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::Sigmoid;

pub static SPEC: TaskSpec = TaskSpec {
    name: "window-close",
    xml: "sawyer_window_horizontal.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.75, 0.2],
    rand_high: &[0.0, 0.9, 0.2],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

/// The window starts open (slide at 0.2), which puts the handle 0.2 along x
/// from where the reset reads it; the goal is the shut window.
static VARIANT: WindowVariant = WindowVariant {
    handle_site: "handleCloseStart",
    goal: |p| p,
    handle_pos_init: |h| [h[0] + 0.2, h[1] + 0.0, h[2] + 0.0],
    slide_init: 0.2,
};

#[derive(Debug)]
pub struct WindowClose {
    window: Window,
}

impl WindowClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(WindowClose { window: Window::new(model, &VARIANT)? })
    }
}

impl Task for WindowClose {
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
        let target_to_obj_init = (self.window.handle_pos_init[0] - core.target_pos[0]).abs();
        window_reward(core, &self.window, target_to_obj_init, Sigmoid::Gaussian)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.window.state()
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        self.window.set_state_field(name, value)
    }
}
