//! box-close: pick up the lid by its handle and put it on the box.
use super::check_apart_xy;
use crate::env::{vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "box-close",
    xml: "sawyer_box.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.05, 0.5, 0.02, -0.1, 0.7, 0.133],
    rand_high: &[0.05, 0.55, 0.02, 0.1, 0.8, 0.133],
    goal_low: [-0.1, 0.7, 0.133],
    goal_high: [0.1, 0.8, 0.133],
};

/// z of `init_config["obj_init_pos"]`, a float32 array.
const OBJ_INIT_Z: f64 = 0.02f32 as f64;

#[derive(Debug)]
pub struct BoxClose {
    boxbody: usize,
    top_link: usize,
    goal_site: usize,
}

impl BoxClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(BoxClose {
            boxbody: model.body_id("boxbody")?,
            top_link: model.body_id("top_link")?,
            goal_site: model.site_id("goal")?,
        })
    }
}

/// `_reward_pos`: (ready to lift, lifted and placed).
fn reward_pos(obs: &Obs, target: [f64; 3]) -> (f64, f64) {
    let hand = [obs[0], obs[1], obs[2]];
    let lid = [obs[4], obs[5], obs[6] + 0.02];
    let threshold = 0.02;
    // A funnel centred on the lid's handle keeps the hand above the "floor".
    let radius = ((hand[0] - lid[0]).powi(2) + (hand[1] - lid[1]).powi(2)).sqrt();
    let floor = if radius <= threshold { 0.0 } else { 0.04 * (radius - threshold).ln() + 0.4 };
    let above_floor =
        if hand[2] >= floor { 1.0 } else { tolerance(floor - hand[2], (0.0, 0.01), floor / 2.0, Sigmoid::LongTail) };
    let d = [hand[0] - lid[0], hand[1] - lid[1], hand[2] - lid[2]];
    let in_place = tolerance((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(), (0.0, 0.02), 0.5, Sigmoid::LongTail);
    let ready_to_lift = hamacher_product(above_floor, in_place);

    // Z error weighs three times.
    let e = [(target[0] - lid[0]) * 1.0, (target[1] - lid[1]) * 1.0, (target[2] - lid[2]) * 3.0];
    let a = 0.2;
    let b = 0.8;
    let lifted = a * f64::from(lid[2] > 0.04)
        + b * tolerance((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(), (0.0, 0.05), 0.25, Sigmoid::LongTail);
    (ready_to_lift, lifted)
}

impl Task for BoxClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "lid and box", v, &v[3..], 0.25)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let box_height = core.body_com(self.boxbody)[2];
        core.obj_init_pos = [v[0], v[1], OBJ_INIT_Z];
        core.target_pos = vec3(&v[3..]);
        let box_pos = [core.target_pos[0], core.target_pos[1], box_height];
        core.set_body_pos(self.boxbody, box_pos);
        // Five bare mj_steps, the controls as the hand reset left them.
        for _ in 0..crate::env::FRAME_SKIP {
            core.sim.step();
        }
        core.set_obj_xyz(core.obj_init_pos);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.top_link), core.sim.xquat(self.top_link))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let target = core.target_pos;
        let reward_grab = ((action[3].clamp(-1.0, 1.0) + 1.0) / 2.0).clamp(0.0, 1.0);
        // The upright lid's quaternion is about (0.707, 0, 0, 0.707).
        let ideal = [0.707, 0.0, 0.0, 0.707];
        let q_err = (0..4).map(|i| (obs[7 + i] - ideal[i]).powi(2)).sum::<f64>().sqrt();
        let reward_quat = (1.0 - q_err / 0.2).max(0.0);
        let (ready, lifted) = reward_pos(obs, target);

        let mut reward = 2.0 * hamacher_product(reward_grab, ready) + 8.0 * lifted;
        let d = [obs[4] - target[0], obs[5] - target[1], obs[6] - target[2]];
        let success = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 0.08;
        if success {
            reward = 10.0;
        }
        // The lid's orientation scales everything (no reward for flipping it on).
        reward *= reward_quat;
        let info = Info {
            success,
            near_object: ready,
            grasp_success: f64::from(reward_grab >= 0.5),
            grasp_reward: reward_grab,
            in_place_reward: lifted,
            obj_to_target: 0.0,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
