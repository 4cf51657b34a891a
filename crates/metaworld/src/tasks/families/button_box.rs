//! The button box: button-press, button-press-wall (button on the box's
//! front, pressed along y) and button-press-topdown, button-press-topdown-wall
//! (button on top, pressed along z down).
use crate::env::{vec3, EnvCore, Objects};
use crate::error::Result;

/// What the button-box tasks differ in, besides the model and the reward.
#[derive(Debug)]
pub struct ButtonVariant {
    /// The axis the button travels along: 1 (y) or 2 (z).
    pub axis: usize,
    /// The observed button position is the body's, moved this much along `axis`.
    pub button_offset: f64,
    /// The reset's `_set_obj_xyz(0)` (the button joint back to rest); the
    /// topdown tasks leave the joint alone (and only call mj_forward).
    pub rest_button_joint: bool,
}

/// qpos index of the button's slide joint (Meta-World's `_set_obj_xyz` writes qpos[9]).
const BUTTON_QPOS: usize = 9;

/// The box and button ids and the reset's `_obj_to_target_init`.
#[derive(Debug)]
pub struct ButtonBox {
    variant: &'static ButtonVariant,
    box_body: usize,
    button: usize,
    hole_site: usize,
    button_start_site: usize,
    /// `_obj_to_target_init`: the button's travel to the hole at reset (along `axis`).
    pub obj_to_target_init: f64,
}

impl ButtonBox {
    pub fn new(model: &mujoco::Model, variant: &'static ButtonVariant) -> Result<Self> {
        Ok(ButtonBox {
            variant,
            box_body: model.body_id("box")?,
            button: model.body_id("button")?,
            hole_site: model.site_id("hole")?,
            button_start_site: model.site_id("buttonStart")?,
            obj_to_target_init: 0.0,
        })
    }

    /// `reset_model`: box at the goal vector (before and after the hand reset),
    /// the button joint at rest if the variant says so, mj_forward, goal at the hole.
    pub fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) {
        let axis = self.variant.axis;
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the box (a model edit) survives, so the hand reset sees it.
        core.set_body_pos(self.box_body, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        core.set_body_pos(self.box_body, core.obj_init_pos);
        if self.variant.rest_button_joint {
            // `_set_obj_xyz(0)`: the button joint back to 0 at rest.
            core.sim.qpos_mut()[BUTTON_QPOS] = 0.0;
            core.sim.qvel_mut()[BUTTON_QPOS] = 0.0;
        }
        core.sim.forward();
        core.target_pos = core.site_pos(self.hole_site);
        self.obj_to_target_init = (core.target_pos[axis] - core.site_pos(self.button_start_site)[axis]).abs();
    }

    /// `_get_pos_objects`: the button body moved to its face; its quaternion.
    pub fn objects(&self, core: &EnvCore) -> Objects {
        let mut b = core.body_com(self.button);
        b[self.variant.axis] += self.variant.button_offset;
        Objects::one(b, core.sim.xquat(self.button))
    }

    pub fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("_obj_to_target_init", vec![self.obj_to_target_init])]
    }

    pub fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_obj_to_target_init", [v]) => {
                self.obj_to_target_init = *v;
                true
            }
            _ => false,
        }
    }
}
