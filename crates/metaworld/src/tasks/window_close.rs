//! window-close: slide the open window shut by its handle.
use crate::env::{dist, vec3, EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "window-close",
    xml: "sawyer_window_horizontal.xml",
    hand_low: [-0.5, 0.40, 0.05],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.4f32 as f64, 0.2f32 as f64],
    rand_low: &[0.0, 0.75, 0.2],
    rand_high: &[0.0, 0.9, 0.2],
    goal_low: [-0.5, 0.40, 0.05],
    goal_high: [0.5, 1.0, 0.5],
};

const TARGET_RADIUS: f64 = 0.05;
const HANDLE_RADIUS: f64 = 0.02;

#[derive(Debug)]
pub struct WindowClose {
    window: usize,
    handle_site: usize,
    goal_site: usize,
    slide_qpos: usize,
    /// `window_handle_pos_init`: the handle site when the reset read it, moved
    /// 0.2 along x (where the window, opened at reset, puts it).
    handle_pos_init: [f64; 3],
}

impl WindowClose {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(WindowClose {
            window: model.body_id("window")?,
            handle_site: model.site_id("handleCloseStart")?,
            goal_site: model.site_id("goal")?,
            slide_qpos: model.jnt_qpos_adr(model.joint_id("window_slide")?),
            handle_pos_init: [0.0; 3],
        })
    }

    fn set_window_pos(&self, core: &mut EnvCore, pos: [f64; 3]) {
        let w = self.window;
        core.sim.model_mut().body_pos_mut()[3 * w..3 * w + 3].copy_from_slice(&pos);
    }
}

impl Task for WindowClose {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        // Python's reset runs reset_model once before mj_resetData too; its move
        // of the window (a model edit) survives, so the hand reset's steps put
        // the handle site where the handle read below finds it.
        self.set_window_pos(core, vec3(rand_vec));
        core.reset_hand(50);
        core.obj_init_pos = vec3(rand_vec);
        core.target_pos = core.obj_init_pos;
        self.set_window_pos(core, core.obj_init_pos);
        // No mj_forward in between: the site is as the last hand-reset step left it.
        let h = core.site_pos(self.handle_site);
        self.handle_pos_init = [h[0] + 0.2, h[1] + 0.0, h[2] + 0.0];
        core.sim.qpos_mut()[self.slide_qpos] = 0.2;
        let g = self.goal_site;
        core.sim.model_mut().site_pos_mut()[3 * g..3 * g + 3].copy_from_slice(&core.target_pos);
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        Objects::one(core.site_pos(self.handle_site), [0.0; 4])
    }

    fn evaluate(&mut self, core: &EnvCore, _obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = core.site_pos(self.handle_site);
        let tcp = core.tcp_center();
        let target = core.target_pos;

        let target_to_obj = (obj[0] - target[0]).abs();
        let target_to_obj_init = (self.handle_pos_init[0] - target[0]).abs();
        let in_place = tolerance(
            target_to_obj,
            (0.0, TARGET_RADIUS),
            (target_to_obj_init - TARGET_RADIUS).abs(),
            Sigmoid::LongTail,
        );

        let tcp_to_obj = dist(obj, tcp);
        let tcp_to_obj_init = dist(self.handle_pos_init, core.init_tcp);
        let reach =
            tolerance(tcp_to_obj, (0.0, HANDLE_RADIUS), (tcp_to_obj_init - HANDLE_RADIUS).abs(), Sigmoid::Gaussian);

        let reward = 10.0 * hamacher_product(reach, in_place);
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

    fn state(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![("window_handle_pos_init", self.handle_pos_init.to_vec())]
    }

    fn set_state_field(&mut self, name: &str, value: &[f64]) -> bool {
        match (name, value) {
            ("window_handle_pos_init", [x, y, z]) => {
                self.handle_pos_init = [*x, *y, *z];
                true
            }
            _ => false,
        }
    }
}
