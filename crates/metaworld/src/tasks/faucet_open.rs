//! faucet-open: turn the faucet handle to the open side.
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

const HANDLE_LENGTH: f64 = 0.175;
const TARGET_RADIUS: f64 = 0.07;

#[derive(Debug)]
pub struct FaucetOpen {
    base: usize,
    handle_site: usize,
    goal_open_site: usize,
}

impl FaucetOpen {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(FaucetOpen {
            base: model.body_id("faucetBase")?,
            handle_site: model.site_id("handleStartOpen")?,
            goal_open_site: model.site_id("goal_open")?,
        })
    }
}

impl Task for FaucetOpen {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        core.sim.model_mut().body_pos_mut()[3 * self.base..3 * self.base + 3].copy_from_slice(&core.obj_init_pos);
        let p = core.obj_init_pos;
        core.target_pos = [p[0] + HANDLE_LENGTH, p[1], p[2] + 0.125];
        core.sim.model_mut().site_pos_mut()[3 * self.goal_open_site..3 * self.goal_open_site + 3]
            .copy_from_slice(&core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        let h = core.site_pos(self.handle_site);
        Objects::one([h[0], h[1], h[2] - 0.01], core.sim.xquat(self.base))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4] - 0.04, obs[5], obs[6] + 0.03];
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
