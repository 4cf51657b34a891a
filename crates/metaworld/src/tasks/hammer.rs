//! hammer: pick up the hammer and drive the nail into the box.
use crate::env::{dist, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "hammer",
    xml: "sawyer_hammer.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.1, 0.4, 0.0],
    rand_high: &[0.1, 0.5, 0.0],
    goal_low: [0.2399, 0.7399, 0.109],
    goal_high: [0.2401, 0.7401, 0.111],
};

/// `HAMMER_HANDLE_LENGTH`.
const HANDLE_LENGTH: f64 = 0.14;
/// Where the reset puts the nail box (`model.body("box").pos`).
const BOX_POS: [f64; 3] = [0.24, 0.85, 0.0];

#[derive(Debug)]
pub struct Hammer {
    hammer: usize,
    nail_link: usize,
    box_body: usize,
    goal_site: usize,
    nail_qpos: usize,
}

impl Hammer {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Hammer {
            hammer: model.body_id("hammer")?,
            nail_link: model.body_id("nail_link")?,
            box_body: model.body_id("box")?,
            goal_site: model.site_id("goal")?,
            nail_qpos: model.jnt_qpos_adr(model.joint_id("NailSlideJoint")?),
        })
    }
}

/// `_reward_quat`: how close the hammer lies to the laid-down orientation.
fn reward_quat(obs: &Obs) -> f64 {
    let d = [obs[7] - 1.0, obs[8] - 0.0, obs[9] - 0.0, obs[10] - 0.0];
    let error = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3]).sqrt();
    (1.0 - error / 0.4).max(0.0)
}

/// `_reward_pos`: a little for lifting the head, most for it at the nail.
fn reward_pos(hammer_head: [f64; 3], target: [f64; 3]) -> f64 {
    let lifted = hammer_head[2] > 0.02;
    0.1 * f64::from(lifted) + 0.9 * tolerance(dist(target, hammer_head), (0.0, 0.02), 0.2, Sigmoid::LongTail)
}

impl Task for Hammer {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.set_body_pos(self.box_body, BOX_POS);
        // The goal site as the last hand-reset step left it (no mj_forward yet).
        core.target_pos = core.site_pos(self.goal_site);
        core.obj_init_pos = vec3(v);
        core.set_obj_xyz(core.obj_init_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::two(
            core.body_com(self.hammer),
            core.sim.xquat(self.hammer),
            core.body_com(self.nail_link),
            core.sim.xquat(self.nail_link),
        )
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let hand = [obs[0], obs[1], obs[2]];
        let hammer = [obs[4], obs[5], obs[6]];
        let hammer_head = [hammer[0] + 0.16, hammer[1] + 0.06, hammer[2] + 0.0];
        // The caging reward treats the object as a sphere; along the handle the
        // hand's x stands in for the hammer's.
        let mut hammer_threshed = hammer;
        if (hammer[0] - hand[0]).abs() < HANDLE_LENGTH / 2.0 {
            hammer_threshed[0] = hand[0];
        }
        let quat = reward_quat(obs);
        let grab = core.gripper_caging_reward(
            action,
            hammer_threshed,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.02,
                xz_thresh: 0.01,
                high_density: true,
                ..Caging::default()
            },
        );
        let in_place = reward_pos(hammer_head, core.target_pos);
        let mut reward = (2.0 * grab + 6.0 * in_place) * quat;
        let success = core.sim.qpos()[self.nail_qpos] > 0.09;
        if success && reward > 5.0 {
            reward = 10.0;
        }
        let info = Info {
            success,
            near_object: quat,
            grasp_success: f64::from(grab >= 0.5),
            grasp_reward: grab,
            in_place_reward: in_place,
            obj_to_target: 0.0,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
