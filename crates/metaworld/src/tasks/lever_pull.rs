//! lever-pull: raise the lever to point straight up, pushing it with the arm.
use crate::env::{dist, quat_from_matrix_scipy, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};
use std::f64::consts::PI;

pub static SPEC: TaskSpec = TaskSpec {
    name: "lever-pull",
    xml: "sawyer_lever_pull.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.7, 0.0],
    rand_high: &[0.1, 0.8, 0.0],
    // The goal space is the hand's.
    goal_low: [-0.5, 0.40, -0.15],
    goal_high: [0.5, 1.0, 0.5],
};

const LEVER_RADIUS: f64 = 0.2;

#[derive(Debug)]
pub struct LeverPull {
    lever: usize,
    lever_geom: usize,
    lever_site: usize,
    goal_site: usize,
    lever_qpos: usize,
    /// `_lever_pos_init`: where the lever's end starts.
    lever_pos_init: [f64; 3],
}

impl LeverPull {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(LeverPull {
            lever: model.body_id("lever")?,
            lever_geom: model.geom_id("objGeom")?,
            lever_site: model.site_id("leverStart")?,
            goal_site: model.site_id("goal")?,
            lever_qpos: model.jnt_qpos_adr(model.joint_id("LeverAxis")?),
            lever_pos_init: [0.0; 3],
        })
    }
}

impl Task for LeverPull {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        let p = core.obj_init_pos;
        core.set_body_pos(self.lever, p);
        self.lever_pos_init = [p[0] + 0.12, p[1] + -LEVER_RADIUS, p[2] + 0.25];
        core.target_pos = [p[0] + 0.12, p[1] + 0.0, p[2] + (0.25 + LEVER_RADIUS)];
        core.set_site_pos(self.goal_site, core.target_pos);
        // No mj_forward: the reset observation reads the site as the hand reset left it.
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.lever_site), quat_from_matrix_scipy(&core.sim.geom_xmat(self.lever_geom)))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let gripper = [obs[0], obs[1], obs[2]];
        let lever = [obs[4], obs[5], obs[6]];
        // De-emphasise y so the shoulder, not the fingers, gets under the lever.
        let scale = [4.0, 1.0, 4.0];
        let offset = [0.0, 0.055, 0.07];
        let shoulder = |from: [f64; 3], to: [f64; 3]| {
            let d: [f64; 3] = std::array::from_fn(|i| (from[i] + offset[i] - to[i]) * scale[i]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let shoulder_to_lever = shoulder(gripper, lever);
        let shoulder_to_lever_init = shoulder(core.init_tcp, self.lever_pos_init);
        let ready_to_lift = tolerance(shoulder_to_lever, (0.0, 0.02), shoulder_to_lever_init, Sigmoid::LongTail);

        let lever_angle = -core.sim.qpos()[self.lever_qpos];
        let lever_error = (lever_angle - PI / 2.0).abs();
        let lever_engagement = tolerance(lever_error, (0.0, PI / 48.0), PI / 2.0 - PI / 12.0, Sigmoid::LongTail);

        let target = core.target_pos;
        let obj_to_target = dist(lever, target);
        let in_place_margin = dist(self.lever_pos_init, target);
        let in_place = tolerance(obj_to_target, (0.0, 0.04), in_place_margin, Sigmoid::LongTail);

        let reward = 10.0 * hamacher_product(ready_to_lift, in_place);
        let info = Info {
            success: lever_error <= PI / 24.0,
            near_object: f64::from(shoulder_to_lever < 0.03),
            grasp_success: f64::from(ready_to_lift > 0.9),
            grasp_reward: ready_to_lift,
            in_place_reward: lever_engagement,
            obj_to_target: shoulder_to_lever,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("_lever_pos_init", self.lever_pos_init.to_vec())]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_lever_pos_init", [x, y, z]) => {
                self.lever_pos_init = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
