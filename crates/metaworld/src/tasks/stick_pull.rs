//! stick-pull: grab the stick, hook it into the thermos handle and pull the
//! thermos to the goal. The stick model machinery shared with stick-push lives
//! here too.
use super::check_apart_xy;
use crate::env::{dist, quat_from_matrix_scipy, Caging, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "stick-pull",
    xml: "sawyer_stick_obj.xml",
    hand_low: [-0.5, 0.35, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.55, 0.000, 0.35, 0.45, 0.0199],
    rand_high: &[0.0, 0.65, 0.001, 0.45, 0.55, 0.0201],
    goal_low: [0.35, 0.45, 0.0199],
    goal_high: [0.45, 0.55, 0.0201],
};

/// `_TARGET_RADIUS` of the v2 reward.
const TARGET_RADIUS: f64 = 0.05;
/// z of `init_config["stick_init_pos"]` (both stick tasks).
pub(super) const STICK_INIT_Z: f64 = 0.02;
/// qpos index of the stick's free joint (`_set_stick_xyz` writes qpos[9:12]).
const STICK_QPOS: usize = 9;
/// qpos index of the thermos' two slide joints (`_set_obj_xyz` writes qpos[16:18]).
const THERMOS_QPOS: usize = 16;

/// Model ids of the stick model (shared with stick-push).
#[derive(Debug)]
pub(super) struct Stick {
    pub stick: usize,
    pub obj_geom: usize,
    pub object: usize,
    pub insertion: usize,
    pub stick_end: usize,
    pub goal_site: usize,
}

impl Stick {
    pub(super) fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(Stick {
            stick: model.body_id("stick")?,
            obj_geom: model.geom_id("objGeom")?,
            object: model.body_id("object")?,
            insertion: model.site_id("insertion")?,
            stick_end: model.site_id("stick_end")?,
            goal_site: model.site_id("goal")?,
        })
    }

    /// Meta-World's stick goals are re-sampled while the stick and the goal are
    /// under 0.1 apart in xy.
    pub(super) fn check_rand_vec(task: &str, v: &[f64]) -> std::result::Result<(), String> {
        check_apart_xy(task, "stick and goal", v, &v[3..], 0.1)
    }

    /// `_set_stick_xyz`: the stick's free joint position, its 6 velocities zeroed, mj_forward.
    pub(super) fn set_stick_xyz(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.sim.qpos_mut()[STICK_QPOS..STICK_QPOS + 3].copy_from_slice(&pos);
        core.sim.qvel_mut()[9..15].fill(0.0);
        core.sim.forward();
    }

    /// The stick tasks' `_set_obj_xyz`: the thermos' two slides, then
    /// `qvel[16:18] = 0` (numpy stops the slice at nv = 17, so only the y
    /// slide's velocity is zeroed), mj_forward.
    pub(super) fn set_thermos_xy(&self, core: &mut EnvCore, xy: [f64; 2]) {
        core.sim.qpos_mut()[THERMOS_QPOS..THERMOS_QPOS + 2].copy_from_slice(&xy);
        let qvel = core.sim.qvel_mut();
        let end = qvel.len().min(18);
        qvel[16..end].fill(0.0);
        core.sim.forward();
    }

    pub(super) fn set_goal_site(&self, core: &mut EnvCore, pos: [f64; 3]) {
        core.set_site_pos(self.goal_site, pos);
    }

    /// The stick (body position, scipy quaternion of the body frame) and a
    /// second object at `second` with a zero quaternion.
    pub(super) fn objects(&self, core: &EnvCore, second: [f64; 3]) -> Objects {
        let s = self.stick;
        let xmat = &core.sim.xmat_all()[9 * s..9 * s + 9];
        Objects::two(core.body_com(s), quat_from_matrix_scipy(xmat), second, [0.0; 4])
    }
}

pub(super) fn stick_state(stick_init_pos: [f64; 3]) -> Vec<(&'static str, Vec<f64>)> {
    vec![("stick_init_pos", stick_init_pos.to_vec())]
}

pub(super) fn set_stick_state(stick_init_pos: &mut [f64; 3], name: &str, value: &[f64]) -> bool {
    match (name, value) {
        ("stick_init_pos", [x, y, z]) => {
            *stick_init_pos = [*x, *y, *z];
            true
        }
        _ => false,
    }
}

#[derive(Debug)]
pub struct StickPull {
    stick: Stick,
    /// `stick_init_pos`.
    stick_init_pos: [f64; 3],
}

impl StickPull {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(StickPull { stick: Stick::new(model)?, stick_init_pos: [0.0, 0.6, STICK_INIT_Z] })
    }
}

/// `_stick_is_inserted`: the stick's end past the handle, within its y-z window.
fn stick_is_inserted(handle: [f64; 3], end_of_stick: [f64; 3]) -> bool {
    end_of_stick[0] >= handle[0]
        && (end_of_stick[1] - handle[1]).abs() <= 0.040
        && (end_of_stick[2] - handle[2]).abs() <= 0.060
}

impl Task for StickPull {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn check_rand_vec(&self, v: &[f64]) -> std::result::Result<(), String> {
        Stick::check_rand_vec("stick-pull", v)
    }

    fn reset(&mut self, core: &mut EnvCore, v: &[f64]) -> Result<()> {
        core.reset_hand(50);
        self.stick_init_pos = [v[0], v[1], STICK_INIT_Z];
        core.target_pos = [v[3], v[4], STICK_INIT_Z];
        self.stick.set_stick_xyz(core, self.stick_init_pos);
        self.stick.set_thermos_xy(core, [0.0, 0.09]);
        core.obj_init_pos = core.body_com(self.stick.object);
        self.stick.set_goal_site(core, core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.stick.objects(core, core.site_pos(self.stick.insertion))
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, action: &[f64; ACT_DIM]) -> (f64, Info) {
        let tcp = core.tcp_center();
        let stick = [obs[4], obs[5], obs[6]];
        let end_of_stick = core.site_pos(self.stick.stick_end);
        let handle = [obs[11], obs[12], obs[13]];
        let container = [handle[0] + 0.05, handle[1] + 0.0, handle[2] + 0.0];
        let oi = core.obj_init_pos;
        let container_init_pos = [oi[0] + 0.05, oi[1] + 0.0, oi[2] + 0.0];
        let tcp_opened = obs[3];
        let target = core.target_pos;
        let tcp_to_stick = dist(stick, tcp);
        let handle_to_target = dist(handle, target);

        let yz_scaled = |a: [f64; 3], b: [f64; 3]| {
            let d = [(a[0] - b[0]) * 1.0, (a[1] - b[1]) * 1.0, (a[2] - b[2]) * 2.0];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let stick_to_container = yz_scaled(stick, container);
        let stick_in_place_margin = yz_scaled(self.stick_init_pos, container_init_pos);
        let stick_in_place =
            tolerance(stick_to_container, (0.0, TARGET_RADIUS), stick_in_place_margin, Sigmoid::LongTail);

        let stick_to_target = dist(stick, target);
        let stick_in_place_margin_2 = dist(self.stick_init_pos, target);
        let stick_in_place_2 =
            tolerance(stick_to_target, (0.0, TARGET_RADIUS), stick_in_place_margin_2, Sigmoid::LongTail);

        let container_to_target = dist(container, target);
        let container_in_place_margin = dist(core.obj_init_pos, target);
        let container_in_place =
            tolerance(container_to_target, (0.0, TARGET_RADIUS), container_in_place_margin, Sigmoid::LongTail);

        let mut object_grasped = core.gripper_caging_reward(
            action,
            stick,
            Caging {
                obj_radius: 0.014,
                pad_success_thresh: 0.05,
                object_reach_radius: 0.01,
                xz_thresh: 0.01,
                high_density: true,
                ..Caging::default()
            },
        );
        let grasp_success = tcp_to_stick < 0.02 && tcp_opened > 0.0 && stick[2] - 0.01 > self.stick_init_pos[2];
        if grasp_success {
            object_grasped = 1.0;
        }
        let in_place_and_object_grasped = hamacher_product(object_grasped, stick_in_place);
        let mut reward = in_place_and_object_grasped;
        let inserted = stick_is_inserted(handle, end_of_stick);
        if grasp_success {
            reward = 1.0 + in_place_and_object_grasped + 5.0 * stick_in_place;
            if inserted {
                reward = 1.0 + in_place_and_object_grasped + 5.0 + 2.0 * stick_in_place_2 + 1.0 * container_in_place;
                if handle_to_target <= 0.12 {
                    reward = 10.0;
                }
            }
        }
        let info = Info {
            success: handle_to_target <= 0.12 && inserted,
            near_object: f64::from(tcp_to_stick <= 0.03),
            grasp_success: f64::from(
                core.touching_object(self.stick.obj_geom) && tcp_opened > 0.0 && stick[2] - 0.02 > core.obj_init_pos[2],
            ),
            grasp_reward: object_grasped,
            in_place_reward: stick_in_place,
            obj_to_target: handle_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        stick_state(self.stick_init_pos)
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        set_stick_state(&mut self.stick_init_pos, name, value)
    }
}
