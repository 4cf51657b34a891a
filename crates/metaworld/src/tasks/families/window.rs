//! The sliding window: window-open and window-close.
use crate::env::{vec3, EnvCore, Objects};
use crate::error::Result;

/// What window-open and window-close differ in, besides the reward.
#[derive(Debug)]
pub struct WindowVariant {
    /// The handle site the task observes.
    pub handle_site: &'static str,
    /// `_target_pos` from the window's position.
    pub goal: fn([f64; 3]) -> [f64; 3],
    /// `window_handle_pos_init` from the handle site read at reset.
    pub handle_pos_init: fn([f64; 3]) -> [f64; 3],
    /// The window slide's position at reset (0 shut, 0.2 open).
    pub slide_init: f64,
}

/// The window's ids and the handle position the reset reads.
#[derive(Debug)]
pub struct Window {
    variant: &'static WindowVariant,
    window: usize,
    handle_site: usize,
    goal_site: usize,
    slide_qpos: usize,
    /// `window_handle_pos_init`.
    pub handle_pos_init: [f64; 3],
}

impl Window {
    pub fn new(model: &mujoco::Model, variant: &'static WindowVariant) -> Result<Self> {
        Ok(Window {
            variant,
            window: model.body_id("window")?,
            handle_site: model.site_id(variant.handle_site)?,
            goal_site: model.site_id("goal")?,
            slide_qpos: model.jnt_qpos_adr(model.joint_id("window_slide")?),
            handle_pos_init: [0.0; 3],
        })
    }

    /// `reset_model`: window at the goal vector, handle read, slide set, goal site.
    pub fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the window (a model edit) survives, so the hand reset's steps put
        // the handle site where the handle read below finds it.
        core.set_body_pos(self.window, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        core.target_pos = (self.variant.goal)(core.obj_init_pos);
        core.set_body_pos(self.window, core.obj_init_pos);
        // No mj_forward in between: the site is as the last hand-reset step left it.
        self.handle_pos_init = (self.variant.handle_pos_init)(core.site_pos(self.handle_site));
        core.sim.qpos_mut()[self.slide_qpos] = self.variant.slide_init;
        core.set_site_pos(self.goal_site, core.target_pos);
    }

    /// The handle site (`_get_pos_objects`).
    pub fn handle_pos(&self, core: &EnvCore) -> [f64; 3] {
        core.site_pos(self.handle_site)
    }

    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(self.handle_pos(core), [0.0; 4])
    }

    pub fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("window_handle_pos_init", self.handle_pos_init.to_vec())]
    }

    pub fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("window_handle_pos_init", [x, y, z]) => {
                self.handle_pos_init = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
