//! faucet-close: turn the faucet handle to the closed side.
use super::families::faucet::{Faucet, HANDLE_LENGTH};
use super::faucet_open::faucet_reward;
use crate::env::{vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;

pub static SPEC: TaskSpec = TaskSpec {
    name: "faucet-close",
    xml: "sawyer_faucet.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.1, 0.8, 0.0],
    rand_high: &[0.1, 0.85, 0.0],
    goal_low: [-0.5, 0.40, -0.15],
    goal_high: [0.5, 1.0, 0.5],
};

#[derive(Debug)]
pub struct FaucetClose {
    faucet: Faucet,
}

impl FaucetClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(FaucetClose { faucet: Faucet::new(model, "handleStartClose", "goal_close")? })
    }
}

impl Task for FaucetClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the faucet (a model edit) is in force during the hand reset.
        self.faucet.set_base_pos(core, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        self.faucet.set_base_pos(core, core.obj_init_pos);
        let p = core.obj_init_pos;
        core.target_pos = [p[0] - HANDLE_LENGTH, p[1], p[2] + 0.125];
        core.sim.forward();
        self.faucet.set_goal_site(core);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.faucet.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        faucet_reward(core, [obs[4], obs[5], obs[6]])
    }
}
