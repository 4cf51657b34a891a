//! The table-top object tasks: one free object (body `obj`, geom `objGeom`)
//! and a goal site `goal`. reach, reach-wall, push, push-wall, push-back,
//! pick-place, pick-place-wall, sweep, sweep-into and hand-insert.
use crate::env::{quat_from_matrix_scipy, vec3, EnvCore, Objects};
use crate::error::Result;

/// The object's body and geom and the goal site.
#[derive(Debug)]
pub struct Puck {
    pub obj: usize,
    pub obj_geom: usize,
    pub goal_site: usize,
}

impl Puck {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Puck { obj: model.body_id("obj")?, obj_geom: model.geom_id("objGeom")?, goal_site: model.site_id("goal")? })
    }

    /// The plainest `reset_model` (reach, pick-place): hand reset, object at
    /// the goal vector's first three values (`_set_obj_xyz`, with mj_forward),
    /// goal and goal site at the last three.
    pub fn reset(&self, core: &mut EnvCore, v: &[f64]) {
        core.reset_hand(50);
        core.target_pos = vec3(&v[3..]);
        core.obj_init_pos = vec3(v);
        core.set_obj_xyz(core.obj_init_pos);
        self.set_goal_site(core);
    }

    /// `model.site("goal").pos = _target_pos`.
    pub fn set_goal_site(&self, core: &mut EnvCore) {
        core.set_site_pos(self.goal_site, core.target_pos);
    }

    /// The body's position and scipy's quaternion of the geom's frame.
    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), self.geom_quat(core))
    }

    /// The geom's position and scipy's quaternion of its frame.
    pub fn geom_objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.sim.geom_xpos(self.obj_geom), self.geom_quat(core))
    }

    /// The body's position and quaternion.
    pub fn body_objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), core.sim.xquat(self.obj))
    }

    fn geom_quat(&self, core: &EnvCore) -> [f64; 4] {
        quat_from_matrix_scipy(&core.sim.geom_xmat(self.obj_geom))
    }
}
