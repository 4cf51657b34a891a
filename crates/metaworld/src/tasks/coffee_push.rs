//! coffee-push: push the mug under the coffee machine.
use super::check_apart_xy;
use super::coffee_pull::mug_reward;
use super::families::coffee::{mug_objects, reset_mug, Coffee};
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "coffee-push",
    xml: "sawyer_coffee.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.1, 0.55, -0.001, -0.05, 0.7, -0.001],
    rand_high: &[0.1, 0.65, 0.001, 0.05, 0.75, 0.001],
    goal_low: [-0.05, 0.7, -0.001],
    goal_high: [0.05, 0.75, 0.001],
};

#[derive(Debug)]
pub struct CoffeePush {
    coffee: Coffee,
}

impl CoffeePush {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(CoffeePush { coffee: Coffee::new(model)? })
    }
}

impl Task for CoffeePush {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "mug and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        reset_mug(&self.coffee, core, v, true);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        mug_objects(&self.coffee, core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        mug_reward(&self.coffee, core, obs, action)
    }
}
