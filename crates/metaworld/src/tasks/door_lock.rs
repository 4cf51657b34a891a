//! door-lock: press the lock lever down.
use super::families::door_lock::LockedDoor;
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM, FRAME_SKIP};
use crate::error::Result;
use crate::reward::{hamacher_product, tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "door-lock",
    xml: "sawyer_door_lock.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.8, 0.15],
    rand_high: &[0.1, 0.85, 0.15],
    goal_low: [-0.5, 0.40, -0.15],
    goal_high: [0.5, 1.0, 0.5],
};

const LOCK_LENGTH: f64 = 0.1;

#[derive(Debug)]
pub struct DoorLock {
    door: LockedDoor,
}

impl DoorLock {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DoorLock { door: LockedDoor::new(model, "lockStartLock")? })
    }
}

impl Task for DoorLock {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.door.place(core, rand_vec);
        // Bare mj_steps (the controls stay as the hand reset left them).
        for _ in 0..FRAME_SKIP {
            core.sim.step();
        }
        // Python keeps a view of the body position here; the v2 reward does not read it.
        core.obj_init_pos = core.body_com(self.door.lock_link);
        let p = core.obj_init_pos;
        core.target_pos = [p[0], p[1] - 0.04, p[2] - 0.1];
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.door.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp = core.left_pad();
        let scale = [0.25, 1.0, 0.5];
        let scaled_norm = |a: [f64; 3], b: [f64; 3]| {
            let d = [(a[0] - b[0]) * scale[0], (a[1] - b[1]) * scale[1], (a[2] - b[2]) * scale[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let tcp_to_obj = scaled_norm(obj, tcp);
        // Python's init_left_pad is a view of the pad's current position
        // (`get_body_com` returns `data.body(..).xpos`), so this equals tcp_to_obj.
        let tcp_to_obj_init = scaled_norm(obj, core.left_pad());
        let obj_to_target = (core.target_pos[2] - obj[2]).abs();
        let tcp_opened = obs[3].max(0.0);
        let near_lock = tolerance(tcp_to_obj, (0.0, 0.01), tcp_to_obj_init, Sigmoid::LongTail);
        let lock_pressed = tolerance(obj_to_target, (0.0, 0.005), LOCK_LENGTH, Sigmoid::LongTail);
        let reward = 2.0 * hamacher_product(tcp_opened, near_lock) + 8.0 * lock_pressed;
        let info = Info {
            success: obj_to_target <= 0.02,
            near_object: f64::from(tcp_to_obj <= 0.05),
            grasp_success: f64::from(obs[3] > 0.0),
            grasp_reward: near_lock,
            in_place_reward: lock_pressed,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
