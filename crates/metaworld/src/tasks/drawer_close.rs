//! drawer-close: push the pulled-out drawer shut.
use super::families::drawer::Drawer;
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "drawer-close",
    xml: "sawyer_drawer.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.9, 0.0],
    rand_high: &[0.1, 0.9, 0.0],
    // The goal space is the hand box.
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

/// The v2 reward reads `self.TARGET_RADIUS`, the base class's 0.05 (the
/// class's own `_TARGET_RADIUS = 0.04` is never read).
const TARGET_RADIUS: f64 = 0.05;
/// `maxDist`: how far the drawer starts pulled out.
const MAX_DIST: f64 = 0.15;
/// qpos index of the drawer slide (Meta-World's `_set_obj_xyz` writes qpos[9]).
const DRAWER_QPOS: usize = 9;

#[derive(Debug)]
pub struct DrawerClose {
    drawer: Drawer,
}

impl DrawerClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DrawerClose { drawer: Drawer::new(model)? })
    }

    /// `_get_pos_objects`: the handle, in front of and above the drawer link.
    fn handle(&self, core: &EnvCore) -> [f64; 3] {
        let p = self.drawer.link_pos(core);
        [p[0] + 0.0, p[1] + -0.16, p[2] + 0.05]
    }
}

impl Task for DrawerClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let p = vec3(v);
        self.drawer.set_drawer_pos(core, p);
        core.target_pos = [p[0] + 0.0, p[1] + -0.16, p[2] + 0.09];
        // `_set_obj_xyz`: the drawer slide pulled out, velocities kept, mj_forward.
        core.sim.qpos_mut()[DRAWER_QPOS] = -MAX_DIST;
        core.sim.forward();
        core.obj_init_pos = self.handle(core);
        self.drawer.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(self.handle(core), [0.0; 4])
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp = core.tcp_center();
        let target = core.target_pos;

        let target_to_obj = dist(obj, target);
        let target_to_obj_init = dist(core.obj_init_pos, target);
        let in_place = tolerance(
            target_to_obj,
            (0.0, TARGET_RADIUS),
            (target_to_obj_init - TARGET_RADIUS).abs(),
            Sigmoid::LongTail,
        );

        let handle_reach_radius = 0.005;
        let tcp_to_obj = dist(obj, tcp);
        let tcp_to_obj_init = dist(core.obj_init_pos, core.init_tcp);
        let reach = tolerance(
            tcp_to_obj,
            (0.0, handle_reach_radius),
            (tcp_to_obj_init - handle_reach_radius).abs(),
            Sigmoid::Gaussian,
        );
        let gripper_closed = action[3].clamp(0.0, 1.0);
        let reach = hamacher_product(reach, gripper_closed);
        let object_grasped = reach;

        let mut reward = hamacher_product(reach, in_place);
        if target_to_obj <= TARGET_RADIUS + 0.015 {
            reward = 1.0;
        }
        reward *= 10.0;
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS + 0.015,
            near_object: f64::from(tcp_to_obj <= 0.01),
            grasp_success: 1.0,
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
