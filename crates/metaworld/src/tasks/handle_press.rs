//! handle-press: press the handle down.
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "handle-press",
    xml: "sawyer_handle_press.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    hand_init_pos: [0.0, 0.6, 0.2],
    rand_low: &[-0.1, 0.8, -0.001],
    rand_high: &[0.1, 0.9, 0.001],
    goal_low: [-0.1, 0.55, 0.04],
    goal_high: [0.1, 0.70, 0.08],
};

/// `TARGET_RADIUS` (overridden in Meta-World's class).
const TARGET_RADIUS: f64 = 0.02;
const HANDLE_RADIUS: f64 = 0.02;

/// The handle box's ids and the reset and reward shared by handle-press and
/// handle-press-side (they differ only in the model and the goal box).
#[derive(Debug)]
pub(super) struct HandleBox {
    box_body: usize,
    handle_site: usize,
    goal_site: usize,
    /// `_handle_init_pos`: the handle site after the reset.
    handle_init_pos: [f64; 3],
}

impl HandleBox {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandleBox {
            box_body: model.body_id("box")?,
            handle_site: model.site_id("handleStart")?,
            goal_site: model.site_id("goalPress")?,
            handle_init_pos: [0.0; 3],
        })
    }

    fn set_box_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        let b = self.box_body;
        core.sim.model_mut().body_pos_mut()[3 * b..3 * b + 3].copy_from_slice(&pos);
    }

    pub fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the box (a model edit) is in force during the hand reset.
        self.set_box_pos(core, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        self.set_box_pos(core, core.obj_init_pos);
        // `_set_obj_xyz`: the handle's slide joint is qpos[9].
        core.sim.qpos_mut()[9] = -0.001;
        core.sim.qvel_mut()[9] = 0.0;
        core.sim.forward();
        core.target_pos = core.site_pos(self.goal_site);
        self.handle_init_pos = core.site_pos(self.handle_site);
    }

    pub fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.handle_site), [0.0; 4])
    }

    pub fn evaluate(&self, core: &EnvCore) -> (f64, Info) {
        let obj = core.site_pos(self.handle_site);
        let tcp = core.tcp_center();
        let target = core.target_pos;

        let target_to_obj = (obj[2] - target[2]).abs();
        let target_to_obj_init = (self.handle_init_pos[2] - target[2]).abs();
        let in_place = tolerance(
            target_to_obj,
            (0.0, TARGET_RADIUS),
            (target_to_obj_init - TARGET_RADIUS).abs(),
            Sigmoid::LongTail,
        );

        let tcp_to_obj = dist(obj, tcp);
        let tcp_to_obj_init = dist(self.handle_init_pos, core.init_tcp);
        let reach =
            tolerance(tcp_to_obj, (0.0, HANDLE_RADIUS), (tcp_to_obj_init - HANDLE_RADIUS).abs(), Sigmoid::LongTail);

        let mut reward = hamacher_product(reach, in_place);
        if target_to_obj <= TARGET_RADIUS {
            reward = 1.0;
        }
        reward *= 10.0;
        let info = Info {
            success: target_to_obj <= TARGET_RADIUS,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: 1.0,
            grasp_reward: reach,
            in_place_reward: in_place,
            obj_to_target: target_to_obj,
            unscaled_reward: reward,
        };
        (reward, info)
    }

    pub fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("_handle_init_pos", self.handle_init_pos.to_vec())]
    }

    pub fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("_handle_init_pos", [x, y, z]) => {
                self.handle_init_pos = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}

#[derive(Debug)]
pub struct HandlePress {
    handle: HandleBox,
}

impl HandlePress {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(HandlePress { handle: HandleBox::new(model)? })
    }
}

impl Task for HandlePress {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.handle.reset(core, rand_vec);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.handle.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        self.handle.evaluate(core)
    }

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.handle.state()
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        self.handle.set_state_field(name, value)
    }
}
