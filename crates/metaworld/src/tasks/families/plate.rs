//! The plate and goal net: plate-slide, plate-slide-back, plate-slide-side,
//! plate-slide-back-side.
use crate::env::{quat_from_matrix_scipy, EnvCore, Objects};
use crate::error::Result;

/// qpos index of the plate's x slide; y follows (Meta-World's `_set_obj_xyz` writes qpos[9:11]).
const PLATE_QPOS: usize = 9;

/// The plate, the goal net and the goal site.
#[derive(Debug)]
pub struct Plate {
    puck_geom: usize,
    puck_goal: usize,
    goal_site: usize,
}

impl Plate {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Plate {
            puck_geom: model.geom_id("puck")?,
            puck_goal: model.body_id("puck_goal")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// `model.body("puck_goal").pos = pos` (a model edit, no mj_forward).
    pub fn set_puck_goal_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.puck_goal, pos);
    }

    /// `model.site("goal").pos = pos`.
    pub fn set_goal_site(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_site_pos(self.goal_site, pos);
    }

    /// The plate tasks' `_set_obj_xyz`: the two slide joints, velocities kept, then mj_forward.
    pub fn set_plate_xy(&self, core: &mut EnvCore, xy: [f64; 2]) {
        core.sim.qpos_mut()[PLATE_QPOS..PLATE_QPOS + 2].copy_from_slice(&xy);
        core.sim.forward();
    }

    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.sim.geom_xpos(self.puck_geom), quat_from_matrix_scipy(&core.sim.geom_xmat(self.puck_geom)))
    }
}
