//! stick-push: grab the stick and push the thermos to the goal with it.
use super::stick_pull::{set_stick_state, stick_state, Stick, STICK_INIT_Z};
use crate::env::{dist, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "stick-push",
    xml: "sawyer_stick_obj.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.08, 0.58, 0.000, 0.399, 0.55, 0.1319],
    rand_high: &[-0.03, 0.62, 0.001, 0.401, 0.6, 0.1321],
    goal_low: [0.399, 0.55, 0.1319],
    goal_high: [0.401, 0.6, 0.1321],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.12;

#[derive(Debug)]
pub struct StickPush {
    stick: Stick,
    /// `stick_init_pos`.
    stick_init_pos: [f64; 3],
}

impl StickPush {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(StickPush { stick: Stick::new(model)?, stick_init_pos: [-0.1, 0.6, STICK_INIT_Z] })
    }

    /// The thermos point the observation shows: the insertion site moved 0.09 in y.
    fn container(core: &EnvCore, stick: &Stick) -> [f64; 3] {
        let p = core.site_pos(stick.insertion);
        [p[0] + 0.0, p[1] + 0.09, p[2] + 0.0]
    }

    /// stick-push's own `_gripper_caging_reward`: the base one with the
    /// stick's start (`stick_init_pos`) in place of `obj_init_pos` (high density only).
    fn caging_reward(&self, core: &EnvCore, action: &[f64; ACT_DIM], obj_pos: [f64; 3]) -> f64 {
        let (obj_radius, pad_success_thresh, xz_thresh, desired_gripper_effort) = (0.04, 0.05, 0.01, 1.0);
        let pad_y = [core.left_pad()[1], core.right_pad()[1]];
        let mut caging_lr = [0.0; 2];
        for i in 0..2 {
            let pad_to_obj = (pad_y[i] - obj_pos[1]).abs();
            let pad_to_objinit = (pad_y[i] - self.stick_init_pos[1]).abs();
            let margin = (pad_to_objinit - pad_success_thresh).abs();
            caging_lr[i] = tolerance(pad_to_obj, (obj_radius, pad_success_thresh), margin, Sigmoid::LongTail);
        }
        let caging_y = hamacher_product(caging_lr[0], caging_lr[1]);

        let tcp = core.tcp_center();
        let xz = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        let caging_xz_margin = xz(self.stick_init_pos, core.init_tcp) - xz_thresh;
        let caging_xz = tolerance(xz(tcp, obj_pos), (0.0, xz_thresh), caging_xz_margin, Sigmoid::LongTail);

        let gripper_closed = action[3].max(0.0).min(desired_gripper_effort) / desired_gripper_effort;
        let caging = hamacher_product(caging_y, caging_xz);
        let gripping = if caging > 0.97 { gripper_closed } else { 0.0 };
        let caging_and_gripping = hamacher_product(caging, gripping);
        (caging_and_gripping + caging) / 2.0
    }
}

impl Task for StickPush {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        Stick::check_rand_vec("stick-push", v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        self.stick_init_pos = [v[0], v[1], STICK_INIT_Z];
        // The insertion site's height as the last hand-reset step left it.
        core.target_pos = [v[3], v[4], core.site_pos(self.stick.insertion)[2]];
        self.stick.set_stick_xyz(core, self.stick_init_pos);
        self.stick.set_thermos_xy(core, [0.0, 0.0]);
        core.obj_init_pos = core.body_com(self.stick.object);
        self.stick.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.stick.objects(core, Self::container(core, &self.stick))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let stick = [obs[4] + 0.015, obs[5] + 0.0, obs[6] + 0.0];
        let container = [obs[11], obs[12], obs[13]];
        let tcp_opened = obs[3];
        let target = core.target_pos;

        let tcp_to_stick = dist(stick, tcp);
        let stick_to_target = dist(stick, target);
        let stick_in_place_margin = dist(self.stick_init_pos, target) - TARGET_RADIUS;
        let stick_in_place = tolerance(stick_to_target, (0.0, TARGET_RADIUS), stick_in_place_margin, Sigmoid::LongTail);

        let container_to_target = dist(container, target);
        let container_in_place_margin = dist(core.obj_init_pos, target) - TARGET_RADIUS;
        let container_in_place =
            tolerance(container_to_target, (0.0, TARGET_RADIUS), container_in_place_margin, Sigmoid::LongTail);

        let mut object_grasped = self.caging_reward(core, action, stick);
        let mut reward = object_grasped;
        if tcp_to_stick < 0.02 && tcp_opened > 0.0 && stick[2] - 0.01 > self.stick_init_pos[2] {
            object_grasped = 1.0;
            reward = 2.0 + 5.0 * stick_in_place + 3.0 * container_in_place;
            if container_to_target <= TARGET_RADIUS {
                reward = 10.0;
            }
        }
        let grasp_success =
            core.touching_object(self.stick.obj_geom) && tcp_opened > 0.0 && obs[6] - 0.01 > self.stick_init_pos[2];
        let info = Info {
            success: grasp_success && container_to_target <= 0.12,
            near_object: f64::from(tcp_to_stick <= 0.03),
            grasp_success: f64::from(grasp_success),
            grasp_reward: object_grasped,
            in_place_reward: stick_in_place,
            obj_to_target: container_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        stick_state(self.stick_init_pos)
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        set_stick_state(&mut self.stick_init_pos, name, value)
    }
}
