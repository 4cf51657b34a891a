//! The handle box: handle-press, handle-press-side (press the handle down)
//! and handle-pull, handle-pull-side (pull it up); the side tasks turn the
//! box sideways.
use crate::env::{vec3, EnvCore, Objects};
use crate::error::Result;

/// qpos index of the handle's slide joint (Meta-World's `_set_obj_xyz` writes qpos[9]).
const HANDLE_QPOS: usize = 9;

/// The box, the handle site the task observes and its goal site.
#[derive(Debug)]
pub struct HandleBox {
    box_body: usize,
    handle_site: usize,
    goal_site: usize,
    /// `_handle_init_pos`: the handle site after the reset.
    pub handle_init_pos: [f64; 3],
}

impl HandleBox {
    /// `handle_site` and `goal_site` name the task's sites (`handleStart`,
    /// `handleRight` or `handleCenter`; `goalPress` or `goalPull`).
    pub fn new(model: &mujoco::Model, handle_site: &str, goal_site: &str) -> Result<Self> {
        Ok(HandleBox {
            box_body: model.body_id("box")?,
            handle_site: model.site_id(handle_site)?,
            goal_site: model.site_id(goal_site)?,
            handle_init_pos: [0.0; 3],
        })
    }

    /// `reset_model`: box at the goal vector, the handle's slide joint at
    /// `handle_qpos` (`_set_obj_xyz`, then mj_forward), goal at the goal site.
    pub fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64], handle_qpos: f64) {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the box (a model edit) is in force during the hand reset.
        core.set_body_pos(self.box_body, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        core.set_body_pos(self.box_body, core.obj_init_pos);
        core.sim.qpos_mut()[HANDLE_QPOS] = handle_qpos;
        core.sim.qvel_mut()[HANDLE_QPOS] = 0.0;
        core.sim.forward();
        core.target_pos = core.site_pos(self.goal_site);
        self.handle_init_pos = self.handle_pos(core);
    }

    /// The handle site (`_get_pos_objects`).
    pub fn handle_pos(&self, core: &EnvCore) -> [f64; 3] {
        core.site_pos(self.handle_site)
    }

    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(self.handle_pos(core), [0.0; 4])
    }

    pub fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("_handle_init_pos", self.handle_init_pos.to_vec())]
    }

    pub fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_handle_init_pos", [x, y, z]) => {
                self.handle_init_pos = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
