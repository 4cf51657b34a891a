//! button-press-topdown: press the button on top of the box straight down.
use super::families::button_box::{ButtonBox, ButtonVariant};
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "button-press-topdown",
    xml: "sawyer_button_press_topdown.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.8, 0.115],
    rand_high: &[0.1, 0.9, 0.115],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

/// The button on top: pressed along z, observed 0.193 above its body; no joint reset.
static VARIANT: ButtonVariant = ButtonVariant { axis: 2, button_offset: 0.193, rest_button_joint: false };

#[derive(Debug)]
pub struct ButtonPressTopdown {
    button: ButtonBox,
}

impl ButtonPressTopdown {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ButtonPressTopdown { button: ButtonBox::new(model, &VARIANT)? })
    }
}

impl Task for ButtonPressTopdown {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.button.reset(core, rand_vec);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.button.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_to_obj = dist(obj, core.tcp_center());
        let tcp_to_obj_init = dist(obj, core.init_tcp);
        let obj_to_target = (core.target_pos[2] - obj[2]).abs();

        let tcp_closed = 1.0 - obs[3];
        let near_button = tolerance(tcp_to_obj, (0.0, 0.01), tcp_to_obj_init, Sigmoid::LongTail);
        let button_pressed = tolerance(obj_to_target, (0.0, 0.005), self.button.obj_to_target_init, Sigmoid::LongTail);

        let mut reward = 5.0 * hamacher_product(tcp_closed, near_button);
        if tcp_to_obj <= 0.03 {
            reward += 5.0 * button_pressed;
        }
        let info = Info {
            success: obj_to_target <= 0.024,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: f64::from(obs[3] > 0.0),
            grasp_reward: near_button,
            in_place_reward: button_pressed,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.button.state()
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        self.button.set_state_field(name, value)
    }
}
