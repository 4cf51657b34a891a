//! The coffee machine and mug: coffee-button, coffee-pull, coffee-push.
use crate::env::{quat_from_matrix_scipy, vec3, EnvCore, Objects};
use crate::error::Result;

/// Model ids the coffee tasks share.
#[derive(Debug)]
pub struct Coffee {
    machine: usize,
    pub mug: usize,
    /// The body holding the mug's geoms (fixed in `obj`).
    pub mug_body: usize,
    pub mug_geom: usize,
    pub mug_goal_site: usize,
    pub button_site: usize,
}

impl Coffee {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Coffee {
            machine: model.body_id("coffee_machine")?,
            mug: model.body_id("obj")?,
            mug_body: model.body_id("mug")?,
            mug_geom: model.geom_id("mug")?,
            mug_goal_site: model.site_id("mug_goal")?,
            button_site: model.site_id("buttonStart")?,
        })
    }

    /// `model.body("coffee_machine").pos = pos` (a model edit, no mj_forward).
    pub fn set_machine_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.machine, pos);
    }

    /// The coffee tasks' `_set_obj_xyz`: the mug's free joint comes first in
    /// this model, so qpos[0:3] is its position; it zeroes qvel[9:15] all the
    /// same (arm and finger velocities here), then mj_forward.
    pub fn set_mug_xyz(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.sim.qpos_mut()[0..3].copy_from_slice(&pos);
        core.sim.qvel_mut()[9..15].fill(0.0);
        core.sim.forward();
    }
}

/// The reset of coffee-pull and coffee-push: mug at the goal vector's first
/// half (`_set_obj_xyz`), machine 0.22 behind the mug's start (pull) or goal
/// (push), goal site at the second half.
pub fn reset_mug(coffee: &Coffee, core: &mut EnvCore, v: &[f64], machine_at_goal: bool) {
    core.reset_hand(50);
    let mug_init = vec3(v);
    let mug_goal = vec3(&v[3..]);
    coffee.set_mug_xyz(core, mug_init);
    core.obj_init_pos = mug_init;
    let base = if machine_at_goal { mug_goal } else { mug_init };
    coffee.set_machine_pos(core, [base[0] + 0.0, base[1] + 0.22, base[2] + 0.0]);
    core.target_pos = mug_goal;
    core.set_site_pos(coffee.mug_goal_site, core.target_pos);
}

/// `_get_quat_objects`: scipy's quaternion of the mug geom's frame. The mug
/// geom is a mesh, whose frame MuJoCo compiles onto the mesh's principal
/// inertia axes; its x and y inertias are equal (a round mug), and MuJoCo 3.3
/// keeps the body frame (geom quat exactly [1, 0, 0, 0]) where MuJoCo 2.2.2
/// picks axes turned ~90 degrees about z. With an identity geom quat, MuJoCo
/// 3.3's geom_xmat is the mug body's rotation matrix exactly, so that is
/// what is read here.
pub fn mug_objects(coffee: &Coffee, core: &EnvCore) -> Objects {
    let rot = quat_to_mat(core.sim.xquat(coffee.mug_body));
    Objects::one(core.body_com(coffee.mug), quat_from_matrix_scipy(&rot))
}

/// MuJoCo's `mju_quat2Mat` (scalar-first quaternion to row-major matrix).
fn quat_to_mat(q: [f64; 4]) -> [f64; 9] {
    if q == [1.0, 0.0, 0.0, 0.0] {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
    let (q00, q01, q02, q03) = (q[0] * q[0], q[0] * q[1], q[0] * q[2], q[0] * q[3]);
    let (q11, q12, q13) = (q[1] * q[1], q[1] * q[2], q[1] * q[3]);
    let (q22, q23, q33) = (q[2] * q[2], q[2] * q[3], q[3] * q[3]);
    [
        q00 + q11 - q22 - q33,
        2.0 * (q12 - q03),
        2.0 * (q13 + q02),
        2.0 * (q12 + q03),
        q00 - q11 + q22 - q33,
        2.0 * (q23 - q01),
        2.0 * (q13 - q02),
        2.0 * (q23 + q01),
        q00 - q11 - q22 + q33,
    ]
}
