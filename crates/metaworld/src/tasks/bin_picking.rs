//! bin-picking: pick the cube out of one bin and place it in the other.
use crate::env::{dist, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "bin-picking",
    xml: "sawyer_bin_picking.xml",
    hand_low: [-0.5, 0.40, 0.07],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.21, 0.65, 0.02, 0.1199, 0.699, -0.001],
    rand_high: &[-0.03, 0.75, 0.02, 0.1201, 0.701, 0.001],
    goal_low: [0.1199, 0.699, -0.001],
    goal_high: [0.1201, 0.701, 0.001],
};

/// `TARGET_RADIUS` (the base env's).
const TARGET_RADIUS: f64 = 0.05;

#[derive(Debug)]
pub struct BinPicking {
    obj: usize,
    bin_goal: usize,
    /// `_target_to_obj_init`: the cube's distance to the goal at the first
    /// reward after a reset (None until then).
    target_to_obj_init: Option<f64>,
}

impl BinPicking {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(BinPicking { obj: model.body_id("obj")?, bin_goal: model.body_id("bin_goal")?, target_to_obj_init: None })
    }
}

impl Task for BinPicking {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        let obj_height = core.body_com(self.obj)[2];
        core.obj_init_pos = [v[0], v[1], obj_height];
        core.set_obj_xyz(core.obj_init_pos);
        core.target_pos = core.body_com(self.bin_goal);
        self.target_to_obj_init = None;
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), core.sim.xquat(self.obj))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let hand = [obs[0], obs[1], obs[2]];
        let obj = [obs[4], obs[5], obs[6]];
        let target = core.target_pos;
        let target_to_obj = dist(obj, target);
        let margin = *self.target_to_obj_init.get_or_insert(target_to_obj);
        let in_place = tolerance(target_to_obj, (0.0, TARGET_RADIUS), margin, Sigmoid::LongTail);

        // The floor: two funnels, around the cube's start and around the goal,
        // keep the hand off the bins' edges.
        let threshold = 0.03;
        let xy = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let funnel = |radius: f64| if radius > threshold { 0.02 * (radius - threshold).ln() + 0.2 } else { 0.0 };
        let (f0, f1) = (funnel(xy(hand, core.obj_init_pos)), funnel(xy(hand, target)));
        let floor = if f1 < f0 { f1 } else { f0 };
        let above_floor = if hand[2] >= floor {
            1.0
        } else {
            tolerance((floor - hand[2]).max(0.0), (0.0, 0.01), 0.05, Sigmoid::LongTail)
        };

        let object_grasped = core.gripper_caging_reward(
            action,
            obj,
            Caging {
                obj_radius: 0.015,
                pad_success_thresh: 0.05,
                object_reach_radius: 0.01,
                xz_thresh: 0.01,
                desired_gripper_effort: 0.7,
                high_density: true,
                ..Caging::default()
            },
        );
        let mut reward = hamacher_product(object_grasped, in_place);
        let near_object = dist(obj, hand) < 0.04;
        let pinched_without_obj = obs[3] < 0.43;
        let lifted = obj[2] - 0.02 > core.obj_init_pos[2];
        let grasp_success = near_object && lifted && !pinched_without_obj;
        if grasp_success {
            reward += 1.0 + 5.0 * hamacher_product(above_floor, in_place);
        }
        if target_to_obj < TARGET_RADIUS {
            reward = 10.0;
        }
        let info = Info {
            success: target_to_obj <= 0.05,
            near_object: f64::from(near_object),
            grasp_success: f64::from(grasp_success),
            grasp_reward: object_grasped,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    /// `_target_to_obj_init` is reported empty until the first reward sets it.
    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("_target_to_obj_init", self.target_to_obj_init.into_iter().collect())]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_target_to_obj_init", []) => {
                self.target_to_obj_init = None;
                true
            }
            ("_target_to_obj_init", [v]) => {
                self.target_to_obj_init = Some(*v);
                true
            }
            _ => false,
        }
    }
}
