//! disassemble: lift the nut off the peg by its wrench handle (Meta-World's
//! `SawyerNutDisassembleEnvV3`).
use super::assembly::{nut_info, Nut};
use crate::env::{vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "disassemble",
    xml: "sawyer_assembly_peg.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.6, 0.025, -0.1, 0.6, 0.1699],
    rand_high: &[0.1, 0.75, 0.02501, 0.1, 0.75, 0.1701],
    goal_low: [-0.1 + 0.0, 0.6 + 0.0, 0.1699 + 0.005],
    goal_high: [0.1 + 0.0, 0.75 + 0.0, 0.1701 + 0.005],
};

#[derive(Debug)]
pub struct Disassemble {
    nut: Nut,
}

impl Disassemble {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Disassemble { nut: Nut::new(model)? })
    }
}

/// `_reward_pos`: a little for lifting the nut, most for it 0.1 above the target.
fn reward_pos(wrench_center: [f64; 3], target: [f64; 3]) -> f64 {
    let above = [target[0] + 0.0, target[1] + 0.0, target[2] + 0.1];
    let e = [above[0] - wrench_center[0], above[1] - wrench_center[1], above[2] - wrench_center[2]];
    let lifted = wrench_center[2] > 0.02;
    0.1 * f64::from(lifted)
        + 0.9 * tolerance((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(), (0.0, 0.02), 0.2, Sigmoid::LongTail)
}

impl Task for Disassemble {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        Nut::check_rand_vec("disassemble", v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let o = vec3(v);
        core.obj_init_pos = o;
        core.target_pos = [o[0] + 0.0, o[1] + 0.0, o[2] + 0.15];
        self.nut.set_peg_pos(core, [o[0] + 0.0, o[1] + 0.0, o[2] + 0.03]);
        self.nut.set_peg_top(core, [o[0] + 0.0, o[1] + 0.0, o[2] + 0.08]);
        core.sim.forward();
        core.set_obj_xyz(core.obj_init_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.nut.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let wrench_center = core.site_pos(self.nut.center_site);
        let (threshed, quat) = Nut::threshed_and_quat(obs);
        let grab = core.gripper_caging_reward(
            action,
            threshed,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.02,
                xz_thresh: 0.01,
                high_density: true,
                ..Caging::default()
            },
        );
        let in_place = reward_pos(wrench_center, core.target_pos);
        let mut reward = (2.0 * grab + 6.0 * in_place) * quat;
        let success = obs[6] > core.target_pos[2];
        if success {
            reward = 10.0;
        }
        (reward, nut_info(success, quat, grab, in_place, reward))
    }
}
