//! shelf-place: pick up the block and place it on the shelf.
use super::check_apart_xy;
use crate::env::{dist, quat_from_matrix_scipy, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "shelf-place",
    xml: "sawyer_shelf_placing.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.5, 0.019, -0.1, 0.8, 0.299],
    rand_high: &[0.1, 0.6, 0.021, 0.1, 0.9, 0.301],
    goal_low: [-0.1, 0.8, 0.299],
    goal_high: [0.1, 0.9, 0.301],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct ShelfPlace {
    obj: usize,
    obj_geom: usize,
    shelf: usize,
    goal_site: usize,
}

impl ShelfPlace {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ShelfPlace {
            obj: model.body_id("obj")?,
            obj_geom: model.geom_id("objGeom")?,
            shelf: model.body_id("shelf")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// `base_shelf_pos[-3:]`: the goal vector's goal part lowered by 0.3.
    fn shelf_pos(v: &[f64]) -> [f64; 3] {
        [v[3] - 0.0, v[4] - 0.0, v[5] - 0.3]
    }

    fn set_shelf_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_body_pos(self.shelf, pos);
    }
}

impl Task for ShelfPlace {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "block and shelf goal", v, &v[3..], 0.1)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the shelf (a model edit) survives, so the hand reset sees it.
        self.set_shelf_pos(core, Self::shelf_pos(v));
        core.reset_hand(50);
        // `adjust_initObjPos`: only its z (the block body's height) survives below.
        let obj_z = core.body_com(self.obj)[2];
        core.obj_init_pos = [v[0] - 0.0, v[1] - 0.0, obj_z];
        let shelf = Self::shelf_pos(v);
        self.set_shelf_pos(core, shelf);
        core.sim.forward();
        let g = self.goal_site;
        let site = &core.sim.model().site_pos()[3 * g..3 * g + 3];
        core.target_pos = [site[0] + shelf[0], site[1] + shelf[1], site[2] + shelf[2]];
        core.set_obj_xyz(core.obj_init_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), quat_from_matrix_scipy(&core.sim.geom_xmat(self.obj_geom)))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let tcp_opened = obs[3];
        let target = core.target_pos;

        let obj_to_target = dist(obj, target);
        let tcp_to_obj = dist(obj, tcp);
        let in_place_margin = dist(core.obj_init_pos, target);
        let mut in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);

        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                obj_radius: 0.02,
                pad_success_thresh: 0.05,
                object_reach_radius: 0.01,
                xz_thresh: 0.01,
                high_density: false,
                ..Caging::default()
            },
        );
        let mut reward = hamacher_product(object_grasped, in_place);

        let below_shelf = 0.0 < obj[2] && obj[2] < 0.24;
        let within_x = target[0] - 0.15 < obj[0] && obj[0] < target[0] + 0.15;
        let front = target[1] - 3.0 * TARGET_RADIUS;
        if below_shelf && within_x && front < obj[1] && obj[1] < target[1] {
            let z_scaling = (0.24 - obj[2]) / 0.24;
            let y_scaling = (obj[1] - front) / (3.0 * TARGET_RADIUS);
            let bound_loss = hamacher_product(y_scaling, z_scaling);
            in_place = (in_place - bound_loss).clamp(0.0, 1.0);
        }
        if below_shelf && within_x && obj[1] > target[1] {
            in_place = 0.0;
        }
        if tcp_to_obj < 0.025 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2] {
            reward += 1.0 + 5.0 * in_place;
        }
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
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
