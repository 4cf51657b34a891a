//! button-press-topdown-wall: press the button on top of the box straight down, behind a wall.
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "button-press-topdown-wall",
    xml: "sawyer_button_press_topdown_wall.xml",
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

#[derive(Debug)]
pub struct ButtonPressTopdownWall {
    box_body: usize,
    button: usize,
    hole_site: usize,
    button_start_site: usize,
    /// `_obj_to_target_init`: the button's travel to the hole at reset.
    obj_to_target_init: f64,
}

impl ButtonPressTopdownWall {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ButtonPressTopdownWall {
            box_body: model.body_id("box")?,
            button: model.body_id("button")?,
            hole_site: model.site_id("hole")?,
            button_start_site: model.site_id("buttonStart")?,
            obj_to_target_init: 0.0,
        })
    }

    fn set_box_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        let b = self.box_body;
        core.sim.model_mut().body_pos_mut()[3 * b..3 * b + 3].copy_from_slice(&pos);
    }
}

impl Task for ButtonPressTopdownWall {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the box (a model edit) survives, so the hand reset sees it.
        self.set_box_pos(core, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        self.set_box_pos(core, core.obj_init_pos);
        core.sim.forward();
        core.target_pos = core.site_pos(self.hole_site);
        self.obj_to_target_init = (core.target_pos[2] - core.site_pos(self.button_start_site)[2]).abs();
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        let b = core.body_com(self.button);
        Objects::one([b[0], b[1], b[2] + 0.193], core.sim.xquat(self.button))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_to_obj = dist(obj, core.tcp_center());
        let tcp_to_obj_init = dist(obj, core.init_tcp);
        let obj_to_target = (core.target_pos[2] - obj[2]).abs();

        let tcp_closed = obs[3].max(0.0);
        let near_button = tolerance(tcp_to_obj, (0.0, 0.01), tcp_to_obj_init, Sigmoid::LongTail);
        let button_pressed = tolerance(obj_to_target, (0.0, 0.005), self.obj_to_target_init, Sigmoid::LongTail);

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
        vec![("_obj_to_target_init", vec![self.obj_to_target_init])]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_obj_to_target_init", [v]) => {
                self.obj_to_target_init = *v;
                true
            }
            _ => false,
        }
    }
}
