//! The faucet: faucet-open and faucet-close (the handle turned to either side).
use crate::env::{EnvCore, Objects};
use crate::error::Result;

/// `handle_length`: the goal is this far from the faucet base along x.
pub const HANDLE_LENGTH: f64 = 0.175;

/// The faucet base and the sites of one side (handle start and goal).
#[derive(Debug)]
pub struct Faucet {
    base: usize,
    handle_site: usize,
    goal_site: usize,
}

impl Faucet {
    /// `handle_site` and `goal_site` name the side's sites
    /// (`handleStartOpen`/`goal_open`, `handleStartClose`/`goal_close`).
    pub fn new(model: &mujoco::Model, handle_site: &str, goal_site: &str) -> Result<Self> {
        Ok(Faucet {
            base: model.body_id("faucetBase")?,
            handle_site: model.site_id(handle_site)?,
            goal_site: model.site_id(goal_site)?,
        })
    }

    /// `model.body("faucetBase").pos = pos` (a model edit, no mj_forward).
    pub fn set_base_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.base, pos);
    }

    /// The side's goal site at `_target_pos`.
    pub fn set_goal_site(&self, core: &mut EnvCore) {
        core.set_site_pos(self.goal_site, core.target_pos);
    }

    /// `_get_pos_objects` (the handle site, 0.01 lower) and the base's quaternion.
    pub fn objects(&self, core: &EnvCore) -> Objects {
        let h = core.site_pos(self.handle_site);
        Objects::one([h[0], h[1], h[2] - 0.01], core.sim.xquat(self.base))
    }
}
