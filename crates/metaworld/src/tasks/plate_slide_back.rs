//! plate-slide-back: pull the plate back out of the goal net towards the robot.
use super::families::plate::Plate;
use super::plate_slide::plate_reward;
use crate::env::{vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "plate-slide-back",
    xml: "sawyer_plate_slide.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.85, 0.0, -0.1, 0.6, 0.015],
    rand_high: &[0.0, 0.85, 0.0, 0.1, 0.6, 0.015],
    goal_low: [-0.1, 0.6, 0.015],
    goal_high: [0.1, 0.6, 0.015],
};

#[derive(Debug)]
pub struct PlateSlideBack {
    plate: Plate,
}

impl PlateSlideBack {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PlateSlideBack { plate: Plate::new(model)? })
    }
}

impl Task for PlateSlideBack {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        core.target_pos = vec3(&v[3..]);
        // Meta-World writes the goal net's xpos here, which the mj_forward of
        // `_set_obj_xyz` overwrites: the net stays where the model has it.
        self.plate.set_plate_xy(core, [0.0, 0.15]);
        self.plate.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.plate.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        plate_reward(core, obs, true)
    }
}
