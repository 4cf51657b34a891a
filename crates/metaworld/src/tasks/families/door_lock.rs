//! The door with a lock lever: door-lock and door-unlock.
use crate::env::{vec3, EnvCore, Objects};
use crate::error::Result;

/// The door and lock ids; the lock site is the task's (`lockStartLock` or `lockStartUnlock`).
#[derive(Debug)]
pub struct LockedDoor {
    door: usize,
    door_link: usize,
    pub lock_link: usize,
    lock_site: usize,
}

impl LockedDoor {
    pub fn new(model: &mujoco::Model, lock_site: &str) -> Result<Self> {
        Ok(LockedDoor {
            door: model.body_id("door")?,
            door_link: model.body_id("door_link")?,
            lock_link: model.body_id("lock_link")?,
            lock_site: model.site_id(lock_site)?,
        })
    }

    /// The start of both resets: the door at the goal vector around the hand reset.
    pub fn place(&self, core: &mut EnvCore, rand_vec: &[f64]) {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the door (a model edit) is in force during the hand reset.
        core.set_body_pos(self.door, vec3(rand_vec));
        core.reset_hand(50);
        core.set_body_pos(self.door, vec3(rand_vec));
    }

    /// The lock site and the door link's quaternion.
    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.lock_site), core.sim.xquat(self.door_link))
    }
}
