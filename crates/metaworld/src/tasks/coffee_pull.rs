//! coffee-pull: pull the mug out from under the coffee machine to the goal.
//! The v2 reward shared with coffee-push lives here.
use super::check_apart_xy;
use super::families::coffee::{mug_objects, reset_mug, Coffee};
use crate::env::{dist, norm, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "coffee-pull",
    xml: "sawyer_coffee.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.05, 0.7, -0.001, -0.1, 0.55, -0.001],
    rand_high: &[0.05, 0.75, 0.001, 0.1, 0.65, 0.001],
    goal_low: [-0.1, 0.55, -0.001],
    goal_high: [0.1, 0.65, 0.001],
};

/// The v2 reward of coffee-pull and coffee-push (identical).
pub(super) fn mug_reward(coffee: &Coffee, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
    let obj = [obs[4], obs[5], obs[6]];
    let target = core.target_pos;
    // Emphasise the x and y errors.
    let scale = [2.0, 2.0, 1.0];
    let target_to_obj = norm(std::array::from_fn(|i| (obj[i] - target[i]) * scale[i]));
    let target_to_obj_init = norm(std::array::from_fn(|i| (core.obj_init_pos[i] - target[i]) * scale[i]));
    let in_place = tolerance(target_to_obj, (0.0, 0.05), target_to_obj_init, Sigmoid::LongTail);

    let tcp_opened = obs[3];
    let tcp_to_obj = dist(obj, core.tcp_center());
    let object_grasped = core.gripper_caging_reward(
        action,
        obj,
        Caging {
            object_reach_radius: 0.04,
            obj_radius: 0.02,
            pad_success_thresh: 0.05,
            xz_thresh: 0.05,
            desired_gripper_effort: 0.7,
            medium_density: true,
            ..Caging::default()
        },
    );
    let mut reward = hamacher_product(object_grasped, in_place);
    if tcp_to_obj < 0.04 && tcp_opened > 0.0 {
        reward += 1.0 + 5.0 * in_place;
    }
    if target_to_obj < 0.05 {
        reward = 10.0;
    }
    let obj_to_target = dist(obj, target);
    let info = Info {
        success: obj_to_target <= 0.07,
        near_object: f64::from(tcp_to_obj <= 0.03),
        grasp_success: f64::from(core.touching_object(coffee.mug_geom) && tcp_opened > 0.0),
        grasp_reward: object_grasped,
        in_place_reward: in_place,
        obj_to_target,
        unscaled_reward: reward,
    };
    (reward, info)
}

#[derive(Debug)]
pub struct CoffeePull {
    coffee: Coffee,
}

impl CoffeePull {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(CoffeePull { coffee: Coffee::new(model)? })
    }
}

impl Task for CoffeePull {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "mug and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        reset_mug(&self.coffee, core, v, false);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        mug_objects(&self.coffee, core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        mug_reward(&self.coffee, core, obs, action)
    }
}
