//! The drawer: drawer-open and drawer-close.
use crate::env::EnvCore;
use crate::error::Result;

/// The drawer's ids.
#[derive(Debug)]
pub struct Drawer {
    drawer: usize,
    drawer_link: usize,
    goal_site: usize,
}

impl Drawer {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Drawer {
            drawer: model.body_id("drawer")?,
            drawer_link: model.body_id("drawer_link")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// `model.body("drawer").pos = pos` (a model edit, no mj_forward).
    pub fn set_drawer_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.drawer, pos);
    }

    /// `model.site("goal").pos = pos`.
    pub fn set_goal_site(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_site_pos(self.goal_site, pos);
    }

    pub fn link_pos(&self, core: &EnvCore) -> [f64; 3] {
        core.body_com(self.drawer_link)
    }

    pub fn link_quat(&self, core: &EnvCore) -> [f64; 4] {
        core.sim.xquat(self.drawer_link)
    }
}
