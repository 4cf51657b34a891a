//! handle-press-side: press down the handle of the box turned sideways.
use super::families::handle_box::HandleBox;
use super::handle_press::handle_press_reward;
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "handle-press-side",
    xml: "sawyer_handle_press_sideways.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.35, 0.65, -0.001],
    rand_high: &[-0.25, 0.75, 0.001],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

#[derive(Debug)]
pub struct HandlePressSide {
    handle: HandleBox,
}

impl HandlePressSide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandlePressSide { handle: HandleBox::new(model, "handleStart", "goalPress")? })
    }
}

impl Task for HandlePressSide {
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
