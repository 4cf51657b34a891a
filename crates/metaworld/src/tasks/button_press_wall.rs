//! button-press-wall: press the button on the box's front, reaching around a wall.
use super::families::button_box::{ButtonBox, ButtonVariant};
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "button-press-wall",
    xml: "sawyer_button_press_wall.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.05, 0.85, 0.1149],
    rand_high: &[0.05, 0.9, 0.1151],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

/// The button on the box's front: pressed along y, observed 0.193 in front of its body.
static VARIANT: ButtonVariant = ButtonVariant { axis: 1, button_offset: -0.193, rest_button_joint: true };

#[derive(Debug)]
pub struct ButtonPressWall {
    button: ButtonBox,
}

impl ButtonPressWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ButtonPressWall { button: ButtonBox::new(model, &VARIANT)? })
    }
}

impl Task for ButtonPressWall {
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
        let obj_to_target = (core.target_pos[1] - obj[1]).abs();

        let near_button = tolerance(tcp_to_obj, (0.0, 0.01), tcp_to_obj_init, Sigmoid::LongTail);
        let button_pressed = tolerance(obj_to_target, (0.0, 0.005), self.button.obj_to_target_init, Sigmoid::LongTail);

        let reward = if tcp_to_obj > 0.07 {
            let tcp_status = (1.0 - obs[3]) / 2.0;
            2.0 * hamacher_product(tcp_status, near_button)
        } else {
            2.0 + 2.0 * (1.0 + obs[3]) + 4.0 * button_pressed.powi(2)
        };
        let info = Info {
            success: obj_to_target <= 0.03,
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
