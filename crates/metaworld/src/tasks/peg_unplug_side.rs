//! peg-unplug-side: pull the plug sideways out of the wall socket.
use crate::env::{dist, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "peg-unplug-side",
    xml: "sawyer_peg_unplug_side.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.25, 0.6, -0.001],
    rand_high: &[-0.15, 0.8, 0.001],
    // The box's range shifted by the plug-to-goal offset.
    goal_low: [-0.25 + 0.194, 0.6 + 0.0, -0.001 + 0.131],
    goal_high: [-0.15 + 0.194, 0.8 + 0.0, 0.001 + 0.131],
};

/// The plug's qpos (free joint: position, then quaternion) after the arm's 9 coordinates.
const PLUG_QPOS: usize = 9;

#[derive(Debug)]
pub struct PegUnplugSide {
    plug: usize,
    box_body: usize,
    peg_end: usize,
    goal_site: usize,
}

impl PegUnplugSide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PegUnplugSide {
            plug: model.body_id("plug1")?,
            box_body: model.body_id("box")?,
            peg_end: model.site_id("pegEnd")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// This task's `_set_obj_xyz`: plug position, upright orientation, zero
    /// linear velocity (the angular velocity is kept), then mj_forward.
    fn set_obj_xyz(core: &mut EnvCore, pos: [f64; 3]) {
        let qpos = core.sim.qpos_mut();
        qpos[PLUG_QPOS..PLUG_QPOS + 3].copy_from_slice(&pos);
        qpos[PLUG_QPOS + 3..PLUG_QPOS + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        core.sim.qvel_mut()[PLUG_QPOS..PLUG_QPOS + 3].fill(0.0);
        core.sim.forward();
    }
}

impl Task for PegUnplugSide {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let pos_box = vec3(v);
        core.set_body_pos(self.box_body, pos_box);
        let pos_plug = [pos_box[0] + 0.044, pos_box[1] + 0.0, pos_box[2] + 0.131];
        Self::set_obj_xyz(core, pos_plug);
        core.obj_init_pos = core.site_pos(self.peg_end);
        core.target_pos = [pos_plug[0] + 0.15, pos_plug[1] + 0.0, pos_plug[2] + 0.0];
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.peg_end), core.sim.xquat(self.plug))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let tcp_to_obj = dist(obj, tcp);
        let obj_to_target = dist(obj, target);
        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.025,
                pad_success_thresh: 0.05,
                xz_thresh: 0.005,
                desired_gripper_effort: 0.8,
                high_density: true,
                ..Caging::default()
            },
        );
        let in_place_margin = dist(core.obj_init_pos, target);
        let in_place = tolerance(obj_to_target, (0.0, 0.05), in_place_margin, Sigmoid::LongTail);
        let grasp_success = tcp_opened > 0.5 && obj[0] - core.obj_init_pos[0] > 0.015;

        let mut reward = 2.0 * object_grasped;
        if grasp_success && tcp_to_obj < 0.035 {
            reward = 1.0 + 2.0 * object_grasped + 5.0 * in_place;
        }
        if obj_to_target <= 0.05 {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.07,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(grasp_success),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
