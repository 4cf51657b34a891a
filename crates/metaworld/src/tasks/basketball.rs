//! basketball: pick up the ball and drop it through the hoop.
use super::check_apart_xy;
use crate::env::{dist, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "basketball",
    xml: "sawyer_basketball.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.6, 0.0299, -0.1, 0.85, 0.0],
    rand_high: &[0.1, 0.7, 0.0301, 0.1, 0.9 + 1e-7, 0.0],
    // The basket's box moved to the hoop (`goal_low + [0, -0.083, 0.2499]`).
    goal_low: [-0.1 + 0.0, 0.85 + -0.083, 0.0 + 0.2499],
    goal_high: [0.1 + 0.0, (0.9 + 1e-7) + -0.083, 0.0 + 0.2501],
};

/// `TARGET_RADIUS` of the basketball env.
const TARGET_RADIUS: f64 = 0.08;
/// z of `init_config["obj_init_pos"]` (float32), which every reset keeps.
const OBJ_INIT_Z: f64 = 0.03f32 as f64;

#[derive(Debug)]
pub struct Basketball {
    ball: usize,
    basket_goal: usize,
    goal_site: usize,
}

impl Basketball {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Basketball {
            ball: model.body_id("bsktball")?,
            basket_goal: model.body_id("basket_goal")?,
            goal_site: model.site_id("goal")?,
        })
    }
}

impl Task for Basketball {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "ball and basket", v, &v[3..], 0.15)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = [v[0], v[1], OBJ_INIT_Z];
        core.set_body_pos(self.basket_goal, vec3(&v[3..]));
        core.set_obj_xyz(core.obj_init_pos);
        // Meta-World's `_target_pos` is a view of the goal site's position, read
        // here after the mj_forward above. The site shares its body's frame
        // (site_sameframe), so the model edit below never moves it.
        core.target_pos = core.site_pos(self.goal_site);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.ball), core.sim.xquat(self.ball))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        // The target just above the hoop.
        let mut target = core.target_pos;
        target[2] = 0.3;
        let z_scaled = |a: [f64; 3], b: [f64; 3]| {
            let d = [(a[0] - b[0]) * 1.0, (a[1] - b[1]) * 1.0, (a[2] - b[2]) * 2.0];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let target_to_obj = z_scaled(obj, target);
        let target_to_obj_init = z_scaled(core.obj_init_pos, target);
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), target_to_obj_init, Sigmoid::LongTail);
        let tcp_opened = obs[3];
        let tcp_to_obj = dist(obj, core.tcp_center());

        let mut object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.025,
                pad_success_thresh: 0.06,
                xz_thresh: 0.005,
                high_density: true,
                ..Caging::default()
            },
        );
        let lifted = tcp_to_obj < 0.035 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2];
        if lifted {
            object_grasped = 1.0;
        }
        let mut reward = hamacher_product(object_grasped, in_place);
        if lifted {
            reward += 1.0 + 5.0 * in_place;
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: f64::from(tcp_opened > 0.0 && obj[2] - 0.03 > core.obj_init_pos[2]),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
