//! soccer: push the ball into the goal.
use super::check_apart_xy;
use super::sweep::sweep_caging_reward;
use crate::env::{dist, quat_from_matrix_scipy, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "soccer",
    xml: "sawyer_soccer.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.03, -0.1, 0.8, 0.0],
    rand_high: &[0.1, 0.7, 0.03, 0.1, 0.9, 0.0],
    goal_low: [-0.1, 0.8, 0.0],
    goal_high: [0.1, 0.9, 0.0],
};

/// `OBJ_RADIUS` and `TARGET_RADIUS` (class attributes of the soccer env).
const OBJ_RADIUS: f64 = 0.013;
const TARGET_RADIUS: f64 = 0.07;
/// z of `init_config["obj_init_pos"]`, which every reset keeps.
const OBJ_INIT_Z: f64 = 0.03;

#[derive(Debug)]
pub struct Soccer {
    ball: usize,
    obj_geom: usize,
    goal_whole: usize,
    goal_site: usize,
}

impl Soccer {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Soccer {
            ball: model.body_id("soccer_ball")?,
            obj_geom: model.geom_id("objGeom")?,
            goal_whole: model.body_id("goal_whole")?,
            goal_site: model.site_id("goal")?,
        })
    }
}

impl Task for Soccer {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "ball and goal", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.target_pos = vec3(&v[3..]);
        core.obj_init_pos = [v[0], v[1], OBJ_INIT_Z];
        core.set_body_pos(self.goal_whole, core.target_pos);
        core.set_obj_xyz(core.obj_init_pos);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        let b = self.ball;
        Objects::one(core.body_com(b), quat_from_matrix_scipy(&core.sim.xmat_all()[9 * b..9 * b + 9]))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let x_scaled = |a: [f64; 3], b: [f64; 3]| {
            let d = [(a[0] - b[0]) * 3.0, (a[1] - b[1]) * 1.0, (a[2] - b[2]) * 1.0];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let tcp_to_obj = dist(obj, core.tcp_center());
        let target_to_obj = x_scaled(obj, target);
        // Meta-World's margin: the ball's (scaled) distance from where it started.
        let target_to_obj_init = x_scaled(obj, core.obj_init_pos);
        let mut in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let goal_line = target[1] - 0.1;
        if obj[1] > goal_line && (obj[0] - target[0]).abs() > 0.10 {
            in_place = (in_place - 2.0 * ((obj[1] - goal_line) / (1.0 - goal_line))).clamp(0.0, 1.0);
        }
        let object_grasped = sweep_caging_reward(core, obj, OBJ_RADIUS, OBJ_RADIUS + 0.01, 0.005);
        let mut reward = 3.0 * object_grasped + 6.5 * in_place;
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let obj_to_target = dist(obj, target);
        let info = Info {
            success: obj_to_target <= 0.07,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(
                core.touching_object(self.obj_geom) && tcp_opened > 0.0 && obj[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
