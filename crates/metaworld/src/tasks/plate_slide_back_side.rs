//! plate-slide-back-side: slide the plate sideways back out of the goal net.
use super::families::plate::Plate;
use super::plate_slide::plate_reward;
use crate::env::{vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "plate-slide-back-side",
    xml: "sawyer_plate_slide_sideway.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.25, 0.6, 0.0, -0.05, 0.6, 0.015],
    rand_high: &[-0.25, 0.6, 0.0, 0.15, 0.6, 0.015],
    goal_low: [-0.05, 0.6, 0.015],
    goal_high: [0.15, 0.6, 0.015],
};

#[derive(Debug)]
pub struct PlateSlideBackSide {
    plate: Plate,
}

impl PlateSlideBackSide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PlateSlideBackSide { plate: Plate::new(model)? })
    }
}

impl Task for PlateSlideBackSide {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the goal net (a model edit) survives, so the hand reset sees it.
        self.plate.set_puck_goal_pos(core, vec3(v));
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        core.target_pos = vec3(&v[3..]);
        self.plate.set_puck_goal_pos(core, core.obj_init_pos);
        self.plate.set_plate_xy(core, [-0.15, 0.0]);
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
