//! peg-insert-side: pick up the peg and insert it sideways into the hole in the box.
use super::check_apart_xy;
use crate::env::{dist, quat_from_matrix_scipy, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, rect_prism_tolerance, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "peg-insert-side",
    xml: "sawyer_peg_insertion_side.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[0.0, 0.5, 0.02, -0.35, 0.4, -0.001],
    rand_high: &[0.2, 0.7, 0.02, -0.25, 0.7, 0.001],
    // The box's range shifted by the goal offset.
    goal_low: [-0.35 + 0.03, 0.4 + 0.0, -0.001 + 0.13],
    goal_high: [-0.25 + 0.03, 0.7 + 0.0, 0.001 + 0.13],
};

/// The class's `TARGET_RADIUS`.
const TARGET_RADIUS: f64 = 0.07;
/// The goal relative to the box.
const GOAL_OFFSET: [f64; 3] = [0.03, 0.0, 0.13];

#[derive(Debug)]
pub struct PegInsertSide {
    peg: usize,
    box_body: usize,
    peg_head: usize,
    peg_grasp: usize,
    goal_site: usize,
    /// Corners of the two collision boxes (bottom right, top left).
    brc1: usize,
    tlc1: usize,
    brc2: usize,
    tlc2: usize,
    /// `peg_head_pos_init`: the peg head site when the reset read it.
    peg_head_pos_init: [f64; 3],
}

impl PegInsertSide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PegInsertSide {
            peg: model.body_id("peg")?,
            box_body: model.body_id("box")?,
            peg_head: model.site_id("pegHead")?,
            peg_grasp: model.site_id("pegGrasp")?,
            goal_site: model.site_id("goal")?,
            brc1: model.site_id("bottom_right_corner_collision_box_1")?,
            tlc1: model.site_id("top_left_corner_collision_box_1")?,
            brc2: model.site_id("bottom_right_corner_collision_box_2")?,
            tlc2: model.site_id("top_left_corner_collision_box_2")?,
            peg_head_pos_init: [0.0; 3],
        })
    }
}

impl Task for PegInsertSide {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(SPEC.name, "peg and box", v, &v[3..], 0.1)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        // Read before the peg moves: the site as the hand reset's last step left it.
        self.peg_head_pos_init = core.site_pos(self.peg_head);
        core.set_obj_xyz(core.obj_init_pos);
        let pos_box = vec3(&v[3..]);
        core.set_body_pos(self.box_body, pos_box);
        core.target_pos = std::array::from_fn(|i| pos_box[i] + GOAL_OFFSET[i]);
        core.set_site_pos(self.goal_site, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        // pegGrasp has no rotation of its own, so its frame is the peg body's.
        let m = &core.sim.xmat_all()[9 * self.peg..9 * self.peg + 9];
        Objects::one(core.site_pos(self.peg_grasp), quat_from_matrix_scipy(m))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let obj = [obs[4], obs[5], obs[6]];
        let obj_head = core.site_pos(self.peg_head);
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let tcp_to_obj = dist(obj, tcp);
        // Insertion depth weighs twice in y and z: pick the peg up, then insert it.
        let scale = [1.0, 2.0, 2.0];
        let scaled = |a: [f64; 3]| {
            let d: [f64; 3] = std::array::from_fn(|i| (a[i] - target[i]) * scale[i]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let obj_to_target = scaled(obj_head);
        let in_place_margin = scaled(self.peg_head_pos_init);
        let mut in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);

        let site = |s: usize| core.site_pos(s);
        let box1 = rect_prism_tolerance(obj_head, site(self.brc1), site(self.tlc1));
        let box2 = rect_prism_tolerance(obj_head, site(self.brc2), site(self.tlc2));
        let collision_boxes = hamacher_product(box2, box1);
        in_place = hamacher_product(in_place, collision_boxes);

        let lifted = tcp_to_obj < 0.08 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2];
        let mut object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                object_reach_radius: 0.01,
                obj_radius: 0.0075,
                pad_success_thresh: 0.03,
                xz_thresh: 0.005,
                high_density: true,
                ..Caging::default()
            },
        );
        if lifted {
            object_grasped = 1.0;
        }
        let mut reward = hamacher_product(object_grasped, in_place);
        if lifted {
            reward += 1.0 + 5.0 * in_place;
        }
        if obj_to_target <= 0.07 {
            reward = 10.0;
        }
        let info = Info {
            success: obj_to_target <= 0.07,
            near_object: f64::from(tcp_to_obj <= 0.03),
            grasp_success: f64::from(tcp_to_obj < 0.02 && tcp_opened > 0.0 && obj[2] - 0.01 > core.obj_init_pos[2]),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("peg_head_pos_init", self.peg_head_pos_init.to_vec())]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("peg_head_pos_init", [x, y, z]) => {
                self.peg_head_pos_init = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
