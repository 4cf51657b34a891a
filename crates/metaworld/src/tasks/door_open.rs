//! door-open: pull the door open by its handle (Meta-World's `SawyerDoorEnvV3`).
use crate::env::{quat_from_matrix_scipy, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};
use std::f64::consts::PI;

pub static SPEC: TaskSpec = TaskSpec {
    name: "door-open",
    xml: "sawyer_door_pull.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[0.0, 0.85, 0.15],
    rand_high: &[0.1, 0.95, 0.15],
    goal_low: [-0.3, 0.4, 0.1499],
    goal_high: [-0.2, 0.5, 0.1501],
};

/// The door model's ids and the door joint's addresses (shared with door-close).
#[derive(Debug)]
pub(super) struct Door {
    pub door: usize,
    pub handle_geom: usize,
    pub goal_site: usize,
    pub door_qpos: usize,
    pub door_dof: usize,
}

impl Door {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        let joint = model.joint_id("doorjoint")?;
        Ok(Door {
            door: model.body_id("door")?,
            handle_geom: model.geom_id("handle")?,
            goal_site: model.site_id("goal")?,
            door_qpos: model.jnt_qpos_adr(joint),
            door_dof: model.jnt_dof_adr(joint),
        })
    }

    pub fn set_door_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.door, pos);
    }

    pub fn set_goal_site(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_site_pos(self.goal_site, pos);
    }

    /// The reset shared by door-open and door-close: door at the goal vector,
    /// goal at `offset` from it, door joint at `angle` (`_set_obj_xyz`).
    pub fn reset(&self, core: &mut EnvCore, rand_vec: &[f64], offset: [f64; 3], angle: f64) {
        // Python's reset runs reset_model once before mj_resetData too; its model
        // edits (door body, goal site) are in force during the hand reset.
        let p = vec3(rand_vec);
        self.set_door_pos(core, p);
        self.set_goal_site(core, [p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]]);
        core.reset_hand(50);
        core.obj_init_pos = p;
        core.target_pos = [p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]];
        self.set_door_pos(core, core.obj_init_pos);
        self.set_goal_site(core, core.target_pos);
        core.sim.qpos_mut()[self.door_qpos] = angle;
        core.sim.qvel_mut()[self.door_dof] = 0.0;
        core.sim.forward();
        self.set_goal_site(core, core.target_pos);
    }

    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(
            core.sim.geom_xpos(self.handle_geom),
            quat_from_matrix_scipy(&core.sim.geom_xmat(self.handle_geom)),
        )
    }
}

#[derive(Debug)]
pub struct DoorOpen {
    door: Door,
}

impl DoorOpen {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DoorOpen { door: Door::new(model)? })
    }
}

/// `_reward_pos`: (ready to open, opened).
fn reward_pos(obs: &Obs, theta: f64) -> (f64, f64) {
    let hand = [obs[0], obs[1], obs[2]];
    let door = [obs[4] - 0.05, obs[5], obs[6]];
    let threshold = 0.12;
    // A funnel centred on the handle keeps the hand above the "floor".
    let radius = ((hand[0] - door[0]).powi(2) + (hand[1] - door[1]).powi(2)).sqrt();
    let floor = if radius <= threshold { 0.0 } else { 0.04 * (radius - threshold).ln() + 0.4 };
    let above_floor =
        if hand[2] >= floor { 1.0 } else { tolerance(floor - hand[2], (0.0, 0.01), floor / 2.0, Sigmoid::LongTail) };
    // Hand between the handle and the door body.
    let d = [hand[0] - door[0] - 0.05, hand[1] - door[1] - 0.03, hand[2] - door[2] + 0.01];
    let in_place =
        tolerance((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(), (0.0, threshold / 2.0), 0.5, Sigmoid::LongTail);
    let ready_to_open = hamacher_product(above_floor, in_place);

    let door_angle = -theta;
    let a = 0.2;
    let b = 0.8;
    let opened = a * f64::from(theta < -PI / 90.0)
        + b * tolerance(PI / 2.0 + PI / 6.0 - door_angle, (0.0, 0.5), PI / 3.0, Sigmoid::LongTail);
    (ready_to_open, opened)
}

impl Task for DoorOpen {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.door.reset(core, rand_vec, [-0.3, -0.45, 0.0], 0.0);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.door.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let theta = core.sim.qpos()[self.door.door_qpos];
        let reward_grab = (action[3].clamp(-1.0, 1.0) + 1.0) / 2.0;
        let (ready, opened) = reward_pos(obs, theta);
        let mut reward = 2.0 * hamacher_product(ready, reward_grab) + 8.0 * opened;
        let success = (obs[4] - core.target_pos[0]).abs() <= 0.08;
        if success {
            reward = 10.0;
        }
        let info = Info {
            success,
            near_object: ready,
            grasp_success: f64::from(reward_grab >= 0.5),
            grasp_reward: reward_grab,
            in_place_reward: opened,
            obj_to_target: 0.0,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
