//! reach: move the gripper to the goal in the air (the puck is only scenery).
use crate::env::{dist, quat_from_matrix_scipy, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "reach",
    xml: "sawyer_reach_v3.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.6, 0.02, -0.1, 0.8, 0.05],
    rand_high: &[0.1, 0.7, 0.02, 0.1, 0.9, 0.3],
    goal_low: [-0.1, 0.8, 0.05],
    goal_high: [0.1, 0.9, 0.3],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;

/// The puck body and geom and the goal site (shared with reach-wall).
#[derive(Debug)]
pub(super) struct ReachModel {
    obj: usize,
    obj_geom: usize,
    goal_site: usize,
}

impl ReachModel {
    pub(super) fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(ReachModel {
            obj: model.body_id("obj")?,
            obj_geom: model.geom_id("objGeom")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// Meta-World's reset loop re-samples while the puck and the goal are
    /// under 0.15 apart in xy; a frozen goal vector like that loops forever.
    pub(super) fn check_rand_vec(task: &str, v: &[f64]) -> std::result::Result<(), String> {
        let d = ((v[0] - v[3]).powi(2) + (v[1] - v[4]).powi(2)).sqrt();
        if d < 0.15 {
            return Err(format!("puck and goal are {d:.3} apart in xy; {task} needs at least 0.15"));
        }
        Ok(())
    }

    /// The shared `reset_model`: hand reset, puck at the goal vector's first
    /// three values (`_set_obj_xyz`, with mj_forward), goal site at the last three.
    pub(super) fn reset(&self, core: &mut EnvCore, v: &[f64]) {
        core.reset_hand(50);
        core.target_pos = vec3(&v[3..]);
        core.obj_init_pos = vec3(v);
        core.set_obj_xyz(core.obj_init_pos);
        let g = self.goal_site;
        core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
    }

    pub(super) fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.body_com(self.obj), quat_from_matrix_scipy(&core.sim.geom_xmat(self.obj_geom)))
    }
}

/// The v2 reward both reach tasks share: (reward, tcp-to-target, in place).
pub(super) fn reach_reward(core: &EnvCore) -> (f64, f64, f64) {
    let target = core.target_pos;
    let tcp_to_target = dist(core.tcp_center(), target);
    let in_place_margin = dist(core.hand_init_pos, target);
    let in_place = tolerance(tcp_to_target, (0.0, TARGET_RADIUS), in_place_margin, Sigmoid::LongTail);
    (10.0 * in_place, tcp_to_target, in_place)
}

#[derive(Debug)]
pub struct Reach {
    model: ReachModel,
}

impl Reach {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Reach { model: ReachModel::new(model)? })
    }
}

impl Task for Reach {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        ReachModel::check_rand_vec(SPEC.name, v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        self.model.reset(core, v);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.model.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let (reward, reach_dist, in_place) = reach_reward(core);
        let info = Info {
            success: reach_dist <= 0.05,
            near_object: reach_dist,
            grasp_success: 1.0,
            grasp_reward: reach_dist,
            in_place_reward: in_place,
            obj_to_target: reach_dist,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
