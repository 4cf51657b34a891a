//! dial-turn: turn the dial by pushing its knob round.
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "dial-turn",
    xml: "sawyer_dial.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.7, 0.0],
    rand_high: &[0.1, 0.8, 0.0],
    goal_low: [-0.1, 0.73, 0.0299],
    goal_high: [0.1, 0.83, 0.0301],
};

/// The class's `TARGET_RADIUS`.
const TARGET_RADIUS: f64 = 0.07;
/// Where the gripper pushes, relative to the knob.
const PUSH_OFFSET: [f64; 3] = [0.05, 0.02, 0.09];

#[derive(Debug)]
pub struct DialTurn {
    dial: usize,
    goal_site: usize,
    knob_qpos: usize,
    /// `dial_push_position`: the push point when the reset read it.
    dial_push_position: [f64; 3],
}

impl DialTurn {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DialTurn {
            dial: model.body_id("dial")?,
            goal_site: model.site_id("goal")?,
            knob_qpos: model.jnt_qpos_adr(model.joint_id("knob_Joint_1")?),
            dial_push_position: [0.0; 3],
        })
    }

    /// `_get_pos_objects`: the knob, 0.05 from the dial centre at the joint's angle.
    fn knob(&self, core: &EnvCore) -> [f64; 3] {
        let centre = core.body_com(self.dial);
        let angle = core.sim.qpos()[self.knob_qpos];
        let radius = 0.05;
        let offset = [angle.sin() * radius, -angle.cos() * radius, 0.0 * radius];
        [centre[0] + offset[0], centre[1] + offset[1], centre[2] + offset[2]]
    }

    fn push_position(&self, core: &EnvCore) -> [f64; 3] {
        let k = self.knob(core);
        [k[0] + PUSH_OFFSET[0], k[1] + PUSH_OFFSET[1], k[2] + PUSH_OFFSET[2]]
    }
}

impl Task for DialTurn {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the dial (a model edit) survives, so the hand reset's steps put the
        // dial where the push-point read below (no mj_forward) finds it.
        core.reset_hand(50);
        let p = vec3(v);
        core.obj_init_pos = p;
        core.target_pos = [p[0] + 0.0, p[1] + 0.03, p[2] + 0.03];
        core.set_body_pos(self.dial, p);
        self.dial_push_position = self.push_position(core);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(self.knob(core), core.sim.xquat(self.dial))
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = self.knob(core);
        let dial_push_position = self.push_position(core);
        let tcp = core.tcp_center();
        let target = core.target_pos;

        let target_to_obj = dist(obj, target);
        let target_to_obj_init = dist(self.dial_push_position, target);
        let in_place = tolerance(
            target_to_obj,
            (0.0, TARGET_RADIUS),
            (target_to_obj_init - TARGET_RADIUS).abs(),
            Sigmoid::LongTail,
        );

        let dial_reach_radius = 0.005;
        let tcp_to_obj = dist(dial_push_position, tcp);
        let tcp_to_obj_init = dist(self.dial_push_position, core.init_tcp);
        let reach = tolerance(
            tcp_to_obj,
            (0.0, dial_reach_radius),
            (tcp_to_obj_init - dial_reach_radius).abs(),
            Sigmoid::Gaussian,
        );
        let gripper_closed = action[3].clamp(0.0, 1.0);
        let reach = hamacher_product(reach, gripper_closed);
        let reward = 10.0 * hamacher_product(reach, in_place);
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
            near_object: f64::from(tcp_to_obj <= 0.01),
            grasp_success: 1.0,
            grasp_reward: reach,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("dial_push_position", self.dial_push_position.to_vec())]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("dial_push_position", [x, y, z]) => {
                self.dial_push_position = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
