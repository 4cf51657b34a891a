//! faucet-open: turn the faucet handle to the open side.
use super::families::faucet::{Faucet, HANDLE_LENGTH};
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "faucet-open",
    xml: "sawyer_faucet.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.05, 0.8, 0.0],
    rand_high: &[0.05, 0.85, 0.0],
    goal_low: [-0.5, 0.40, -0.15],
    goal_high: [0.5, 1.0, 0.5],
};

const TARGET_RADIUS: f64 = 0.07;

/// The v2 reward of faucet-open and faucet-close for the handle at `obj`.
pub(super) fn faucet_reward(core: &EnvCore, obj: [f64; 3]) -> (f64, Info) {
    let tcp = core.tcp_center();
    let target = core.target_pos;

    let target_to_obj = dist(obj, target);
    let target_to_obj_init = dist(core.obj_init_pos, target);
    let in_place =
        tolerance(target_to_obj, (0.0, TARGET_RADIUS), (target_to_obj_init - TARGET_RADIUS).abs(), Sigmoid::LongTail);

    let reach_radius = 0.01;
    let tcp_to_obj = dist(obj, tcp);
    let tcp_to_obj_init = dist(core.obj_init_pos, core.init_tcp);
    let reach = tolerance(tcp_to_obj, (0.0, reach_radius), (tcp_to_obj_init - reach_radius).abs(), Sigmoid::Gaussian);

    let mut reward = 2.0 * (2.0 * reach + 3.0 * in_place);
    if target_to_obj <= TARGET_RADIUS {
        reward = 10.0;
    }
    let info = Info {
        success: target_to_obj <= 0.07,
        near_object: f64::from(tcp_to_obj <= 0.01),
        grasp_success: 1.0,
        grasp_reward: reach,
        in_place_reward: in_place,
        obj_to_target: target_to_obj,
        unscaled_reward: reward,
    };
    (reward, info)
}

#[derive(Debug)]
pub struct FaucetOpen {
    faucet: Faucet,
}

impl FaucetOpen {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(FaucetOpen { faucet: Faucet::new(model, "handleStartOpen", "goal_open")? })
    }
}

impl Task for FaucetOpen {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        self.faucet.set_base_pos(core, core.obj_init_pos);
        let p = core.obj_init_pos;
        core.target_pos = [p[0] + HANDLE_LENGTH, p[1], p[2] + 0.125];
        self.faucet.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.faucet.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        // The open side's handle is observed 0.04 off in x and 0.03 in z.
        faucet_reward(core, [obs[4] - 0.04, obs[5], obs[6] + 0.03])
    }
}
