//! faucet-close: turn the faucet handle to the closed side.
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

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

const HANDLE_LENGTH: f64 = 0.175;
const TARGET_RADIUS: f64 = 0.07;

#[derive(Debug)]
pub struct FaucetClose {
    base: usize,
    handle_site: usize,
    goal_close_site: usize,
}

impl FaucetClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(FaucetClose {
            base: model.body_id("faucetBase")?,
            handle_site: model.site_id("handleStartClose")?,
            goal_close_site: model.site_id("goal_close")?,
        })
    }

    fn set_base_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        let b = self.base;
        core.sim.model_mut().body_pos_mut()[3 * b..3 * b + 3].copy_from_slice(&pos);
    }
}

impl Task for FaucetClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the faucet (a model edit) is in force during the hand reset.
        self.set_base_pos(core, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        self.set_base_pos(core, core.obj_init_pos);
        let p = core.obj_init_pos;
        core.target_pos = [p[0] - HANDLE_LENGTH, p[1], p[2] + 0.125];
        core.sim.forward();
        let g = self.goal_close_site;
        core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        let h = core.site_pos(self.handle_site);
        Objects::one([h[0], h[1], h[2] - 0.01], core.sim.xquat(self.base))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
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

        let reach_radius = 0.01;
        let tcp_to_obj = dist(obj, tcp);
        let tcp_to_obj_init = dist(core.obj_init_pos, core.init_tcp);
        let reach =
            tolerance(tcp_to_obj, (0.0, reach_radius), (tcp_to_obj_init - reach_radius).abs(), Sigmoid::Gaussian);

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
}
