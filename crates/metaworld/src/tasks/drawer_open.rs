//! drawer-open: pull the drawer open by its handle.
use super::families::drawer::Drawer;
use crate::env::{dist, norm, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "drawer-open",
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

/// `maxDist`: how far the drawer opens.
const MAX_DIST: f64 = 0.2;

#[derive(Debug)]
pub struct DrawerOpen {
    drawer: Drawer,
}

impl DrawerOpen {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DrawerOpen { drawer: Drawer::new(model)? })
    }
}

impl Task for DrawerOpen {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the drawer (a model edit) survives, so the hand reset's steps put
        // the drawer where the observation (no mj_forward here) finds it.
        core.reset_hand(50);
        let p = vec3(v);
        core.obj_init_pos = p;
        self.drawer.set_drawer_pos(core, p);
        core.target_pos = [p[0] + 0.0, p[1] + (-0.16 - MAX_DIST), p[2] + 0.09];
        self.drawer.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        let p = self.drawer.link_pos(core);
        Objects::one([p[0] + 0.0, p[1] + -0.16, p[2] + 0.0], self.drawer.link_quat(core))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let gripper = [obs[0], obs[1], obs[2]];
        let handle = [obs[4], obs[5], obs[6]];
        let target = core.target_pos;

        let handle_error = dist(handle, target);
        let reward_for_opening = tolerance(handle_error, (0.0, 0.02), MAX_DIST, Sigmoid::LongTail);

        let handle_pos_init = [target[0] + 0.0, target[1] + MAX_DIST, target[2] + 0.0];
        // Emphasise the xy error so the gripper can drop down and cage the handle.
        let scale = [3.0, 3.0, 1.0];
        let gripper_error: [f64; 3] = std::array::from_fn(|i| (handle[i] - gripper[i]) * scale[i]);
        let gripper_error_init: [f64; 3] = std::array::from_fn(|i| (handle_pos_init[i] - core.init_tcp[i]) * scale[i]);
        let reward_for_caging =
            tolerance(norm(gripper_error), (0.0, 0.01), norm(gripper_error_init), Sigmoid::LongTail);

        let reward = (reward_for_caging + reward_for_opening) * 5.0;
        let gripper_dist = dist(handle, gripper);
        let info = Info {
            success: handle_error <= 0.03,
            near_object: f64::from(gripper_dist <= 0.03),
            grasp_success: f64::from(obs[3] > 0.0),
            grasp_reward: reward_for_caging,
            in_place_reward: reward_for_opening,
            obj_to_target: handle_error,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
