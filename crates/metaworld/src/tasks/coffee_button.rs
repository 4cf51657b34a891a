//! coffee-button: press the coffee machine's button.
use super::families::coffee::Coffee;
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

/// `max_dist`: the button's travel.
const MAX_DIST: f64 = 0.03;

pub static SPEC: TaskSpec = TaskSpec {
    name: "coffee-button",
    xml: "sawyer_coffee.xml",
    hand_low: [-0.5, 0.4, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.1, 0.8, -0.001],
    rand_high: &[0.1, 0.9, 0.001],
    // obj_low/obj_high + [-+0.001, -0.22 + max_dist, 0.299/0.301].
    goal_low: [-0.1 + -0.001, 0.8 + (-0.22 + MAX_DIST), -0.001 + 0.299],
    goal_high: [0.1 + 0.001, 0.9 + (-0.22 + MAX_DIST), 0.001 + 0.301],
};

#[derive(Debug)]
pub struct CoffeeButton {
    coffee: Coffee,
}

impl CoffeeButton {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(CoffeeButton { coffee: Coffee::new(model)? })
    }
}

impl Task for CoffeeButton {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let p = vec3(v);
        core.obj_init_pos = p;
        self.coffee.set_machine_pos(core, p);
        self.coffee.set_mug_xyz(core, [p[0] + 0.0, p[1] + -0.22, p[2] + 0.0]);
        let button = [p[0] + 0.0, p[1] + -0.22, p[2] + 0.3];
        core.target_pos = [button[0] + 0.0, button[1] + MAX_DIST, button[2] + 0.0];
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.coffee.button_site), [1.0, 0.0, 0.0, 0.0])
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp = core.tcp_center();
        let tcp_to_obj = dist(obj, tcp);
        let tcp_to_obj_init = dist(obj, core.init_tcp);
        let obj_to_target = (core.target_pos[1] - obj[1]).abs();
        let tcp_closed = obs[3].max(0.0);
        let near_button = tolerance(tcp_to_obj, (0.0, 0.05), tcp_to_obj_init, Sigmoid::LongTail);
        let button_pressed = tolerance(obj_to_target, (0.0, 0.005), MAX_DIST, Sigmoid::LongTail);
        let mut reward = 2.0 * hamacher_product(tcp_closed, near_button);
        if tcp_to_obj <= 0.05 {
            reward += 8.0 * button_pressed;
        }
        let info = Info {
            success: obj_to_target <= 0.02,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: f64::from(obs[3] > 0.0),
            grasp_reward: near_button,
            in_place_reward: button_pressed,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
