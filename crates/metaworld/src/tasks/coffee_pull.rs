//! coffee-pull: pull the mug out from under the coffee machine to the goal.
//! The v2 reward and reset shared with coffee-push live here.
use super::coffee_button::Coffee;
use crate::env::{
    dist, norm, quat_from_matrix_scipy, vec3, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM,
};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "coffee-pull",
    xml: "sawyer_coffee.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.4, 0.2],
    rand_low: &[-0.05, 0.7, -0.001, -0.1, 0.55, -0.001],
    rand_high: &[0.05, 0.75, 0.001, 0.1, 0.65, 0.001],
    goal_low: [-0.1, 0.55, -0.001],
    goal_high: [0.1, 0.65, 0.001],
};

/// Meta-World's reset loop re-samples while the mug start and goal are under
/// 0.15 apart in xy; a frozen goal vector like that loops forever.
pub(super) fn check_mug_rand_vec(task: &str, v: &[f64]) -> std::result::Result<(), String> {
    let d = ((v[0] - v[3]).powi(2) + (v[1] - v[4]).powi(2)).sqrt();
    if d < 0.15 {
        return Err(format!("mug and goal are {d:.3} apart in xy; {task} needs at least 0.15"));
    }
    Ok(())
}

/// The reset of coffee-pull and coffee-push: mug at the goal vector's first
/// half (`_set_obj_xyz`), machine 0.22 behind the mug's start (pull) or goal
/// (push), goal site at the second half.
pub(super) fn reset_mug(coffee: &Coffee, core: &mut EnvCore, v: &[f64], machine_at_goal: bool) {
    core.reset_hand(50);
    let mug_init = vec3(v);
    let mug_goal = vec3(&v[3..]);
    coffee.set_mug_xyz(core, mug_init);
    core.obj_init_pos = mug_init;
    let base = if machine_at_goal { mug_goal } else { mug_init };
    coffee.set_machine_pos(core, [base[0] + 0.0, base[1] + 0.22, base[2] + 0.0]);
    core.target_pos = mug_goal;
    let g = coffee.mug_goal_site;
    core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
}

/// `_get_quat_objects`: scipy's quaternion of the mug geom's frame. The mug
/// geom is a mesh, whose frame MuJoCo compiles onto the mesh's principal
/// inertia axes; its x and y inertias are equal (a round mug), and MuJoCo 3.3
/// keeps the body frame (geom quat exactly [1, 0, 0, 0]) where MuJoCo 2.2.2
/// picks axes turned ~90 degrees about z. With an identity geom quat, MuJoCo
/// 3.3's geom_xmat is the mug body's rotation matrix exactly, so that is
/// what is read here.
pub(super) fn mug_objects(coffee: &Coffee, core: &EnvCore) -> Objects {
    let rot = quat_to_mat(core.sim.xquat(coffee.mug_body));
    Objects::one(core.body_com(coffee.mug), quat_from_matrix_scipy(&rot))
}

/// MuJoCo's `mju_quat2Mat` (scalar-first quaternion to row-major matrix).
fn quat_to_mat(q: [f64; 4]) -> [f64; 9] {
    if q == [1.0, 0.0, 0.0, 0.0] {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
    let (q00, q01, q02, q03) = (q[0] * q[0], q[0] * q[1], q[0] * q[2], q[0] * q[3]);
    let (q11, q12, q13) = (q[1] * q[1], q[1] * q[2], q[1] * q[3]);
    let (q22, q23, q33) = (q[2] * q[2], q[2] * q[3], q[3] * q[3]);
    [
        q00 + q11 - q22 - q33,
        2.0 * (q12 - q03),
        2.0 * (q13 + q02),
        2.0 * (q12 + q03),
        q00 - q11 + q22 - q33,
        2.0 * (q23 - q01),
        2.0 * (q13 - q02),
        2.0 * (q23 + q01),
        q00 - q11 - q22 + q33,
    ]
}

/// The v2 reward of coffee-pull and coffee-push (identical).
pub(super) fn mug_reward(coffee: &Coffee, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
    let obj = [obs[4], obs[5], obs[6]];
    let target = core.target_pos;
    // Emphasise the x and y errors.
    let scale = [2.0, 2.0, 1.0];
    let target_to_obj = norm(std::array::from_fn(|i| (obj[i] - target[i]) * scale[i]));
    let target_to_obj_init = norm(std::array::from_fn(|i| (core.obj_init_pos[i] - target[i]) * scale[i]));
    let in_place = tolerance(target_to_obj, (0.0, 0.05), target_to_obj_init, Sigmoid::LongTail);

    let tcp_opened = obs[3];
    let tcp_to_obj = dist(obj, core.tcp_center());
    let object_grasped = core.gripper_caging_reward(
        action,
        obj,
        Caging {
            object_reach_radius: 0.04,
            obj_radius: 0.02,
            pad_success_thresh: 0.05,
            xz_thresh: 0.05,
            desired_gripper_effort: 0.7,
            medium_density: true,
            ..Caging::default()
        },
    );
    let mut reward = hamacher_product(object_grasped, in_place);
    if tcp_to_obj < 0.04 && tcp_opened > 0.0 {
        reward += 1.0 + 5.0 * in_place;
    }
    if target_to_obj < 0.05 {
        reward = 10.0;
    }
    let obj_to_target = dist(obj, target);
    let info = Info {
        success: obj_to_target <= 0.07,
        near_object: f64::from(tcp_to_obj <= 0.03),
        grasp_success: f64::from(core.touching_object(coffee.mug_geom) && tcp_opened > 0.0),
        grasp_reward: object_grasped,
        in_place_reward: in_place,
        obj_to_target,
        unscaled_reward: reward,
    };
    (reward, info)
}

#[derive(Debug)]
pub struct CoffeePull {
    coffee: Coffee,
}

impl CoffeePull {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(CoffeePull { coffee: Coffee::new(model)? })
    }
}

impl Task for CoffeePull {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        check_mug_rand_vec(SPEC.name, v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        reset_mug(&self.coffee, core, v, false);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        mug_objects(&self.coffee, core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        mug_reward(&self.coffee, core, obs, action)
    }
}
