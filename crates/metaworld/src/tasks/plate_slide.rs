//! plate-slide: slide the plate forward into the goal net. The v2 reward of
//! the four plate-slide tasks lives here.
use super::families::plate::Plate;
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "plate-slide",
    xml: "sawyer_plate_slide.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.6, 0.0, -0.1, 0.85, 0.0],
    rand_high: &[0.0, 0.6, 0.0, 0.1, 0.9, 0.0],
    goal_low: [-0.1, 0.85, 0.0],
    goal_high: [0.1, 0.9, 0.0],
};

/// `_TARGET_RADIUS` of the plate tasks' v2 rewards.
const TARGET_RADIUS: f64 = 0.05;
/// The v2 reward of the plate tasks. plate-slide multiplies reach and
/// placement; the other three (`sliding`) subtract the radius from both
/// margins and reward placement only once the gripper is low at the plate.
pub(super) fn plate_reward(core: &EnvCore, obs: &Obs, sliding: bool) -> (f64, Info) {
    let tcp = core.tcp_center();
    let obj = [obs[4], obs[5], obs[6]];
    let target = core.target_pos;
    let offset = if sliding { TARGET_RADIUS } else { 0.0 };

    let obj_to_target = dist(obj, target);
    let in_place_margin = dist(core.obj_init_pos, target);
    let in_place = tolerance(obj_to_target, (0.0, TARGET_RADIUS), in_place_margin - offset, Sigmoid::LongTail);

    let tcp_to_obj = dist(tcp, obj);
    let obj_grasped_margin = dist(core.init_tcp, core.obj_init_pos);
    let object_grasped = tolerance(tcp_to_obj, (0.0, TARGET_RADIUS), obj_grasped_margin - offset, Sigmoid::LongTail);

    let mut reward = if sliding {
        let mut r = 1.5 * object_grasped;
        if tcp[2] <= 0.03 && tcp_to_obj < 0.07 {
            r = 2.0 + 7.0 * in_place;
        }
        r
    } else {
        8.0 * hamacher_product(object_grasped, in_place)
    };
    if obj_to_target < TARGET_RADIUS {
        reward = 10.0;
    }
    let info = Info {
        success: obj_to_target <= 0.07,
        near_object: f64::from(tcp_to_obj <= 0.03),
        grasp_success: 0.0,
        grasp_reward: object_grasped,
        in_place_reward: in_place,
        obj_to_target,
        unscaled_reward: reward,
    };
    (reward, info)
}

#[derive(Debug)]
pub struct PlateSlide {
    plate: Plate,
}

impl PlateSlide {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(PlateSlide { plate: Plate::new(model)? })
    }
}

impl Task for PlateSlide {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the goal net (a model edit) survives, so the hand reset sees it.
        self.plate.set_puck_goal_pos(core, vec3(&v[3..]));
        core.reset_hand(50);
        core.obj_init_pos = vec3(v);
        core.target_pos = vec3(&v[3..]);
        self.plate.set_puck_goal_pos(core, core.target_pos);
        self.plate.set_plate_xy(core, [0.0, 0.0]);
        self.plate.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.plate.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        plate_reward(core, obs, false)
    }
}
