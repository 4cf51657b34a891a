//! push: push the puck to the goal on the table.
use crate::env::{dist, quat_from_matrix_scipy, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "push",
    xml: "sawyer_push_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.1, 0.8, 0.01],
    rand_high: &[0.1, 0.7, 0.02, 0.1, 0.9, 0.02],
    goal_low: [-0.1, 0.8, 0.01],
    goal_high: [0.1, 0.9, 0.02],
};

const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct Push {
    obj: usize,
    obj_geom: usize,
    goal_site: usize,
}

impl Push {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Push { obj: model.body_id("obj")?, obj_geom: model.geom_id("objGeom")?, goal_site: model.site_id("goal")? })
    }
}

impl Task for Push {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        let d = ((v[0] - v[3]).powi(2) + (v[1] - v[4]).powi(2)).sqrt();
        if d < 0.15 {
            return Err(format!("puck and goal are {d:.3} apart in xy; push needs at least 0.15"));
        }
        Ok(())
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let obj_z = core.body_com(self.obj)[2];
        core.target_pos = [v[3], v[4], obj_z];
        core.obj_init_pos = [v[0], v[1], obj_z];
        core.set_obj_xyz(core.obj_init_pos);
        let g = self.goal_site;
        core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), quat_from_matrix_scipy(&core.sim.geom_xmat(self.obj_geom)))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());
        let target_to_obj = dist(obj, core.target_pos);
        let target_to_obj_init = dist(core.obj_init_pos, core.target_pos);
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.015,
                pad_success_thresh: 0.05,
                xz_thresh: 0.005,
                high_density: true,
                ..Caging::default()
            },
        );
        let mut reward = 2.0 * object_grasped;
        if tcp_to_obj < 0.02 && tcp_opened > 0.0 {
            reward += 1.0 + reward + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(
                core.touching_object(self.obj_geom) && tcp_opened > 0.0 && obj[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
