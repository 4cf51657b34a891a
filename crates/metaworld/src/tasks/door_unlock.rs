//! door-unlock: push the lock lever sideways to unlock the door.
use super::families::door_lock::LockedDoor;
use crate::env::{EnvCore, Info, Objects, Obs, Task, TaskSpec, ACT_DIM};
use crate::error::Result;
use crate::reward::{tolerance, Sigmoid};

pub static SPEC: TaskSpec = TaskSpec {
    name: "door-unlock",
    xml: "sawyer_door_lock.xml",
    hand_low: [-0.5, 0.40, -0.15],
    hand_high: [0.5, 1.0, 0.5],
    mocap_low: None,
    mocap_high: None,
    // float32 in Meta-World's init_config.
    hand_init_pos: [0.0, 0.6f32 as f64, 0.2f32 as f64],
    rand_low: &[-0.1, 0.8, 0.15],
    rand_high: &[0.1, 0.85, 0.15],
    goal_low: [0.0, 0.64, 0.2100],
    goal_high: [0.2, 0.7, 0.2111],
};

const LOCK_LENGTH: f64 = 0.1;
/// The lock's starting angle: Meta-World's rounded quarter turn (not exactly pi/2).
#[allow(clippy::approx_constant)]
const LOCK_DOWN_ANGLE: f64 = 1.5708;

#[derive(Debug)]
pub struct DoorUnlock {
    door: LockedDoor,
}

impl DoorUnlock {
    pub fn new(model: &mujoco::Model) -> Result<Self> {
        Ok(DoorUnlock { door: LockedDoor::new(model, "lockStartUnlock")? })
    }
}

impl Task for DoorUnlock {
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn reset(&mut self, core: &mut EnvCore, rand_vec: &[f64]) -> Result<()> {
        self.door.place(core, rand_vec);
        // `_set_obj_xyz`: the lock joint (qpos[9]) starts turned down.
        core.sim.qpos_mut()[9] = LOCK_DOWN_ANGLE;
        core.sim.qvel_mut()[9] = 0.0;
        core.sim.forward();
        core.obj_init_pos = core.body_com(self.door.lock_link);
        let p = core.obj_init_pos;
        core.target_pos = [p[0] + 0.1, p[1] - 0.04, p[2]];
        Ok(())
    }

    fn objects(&self, core: &EnvCore) -> Objects {
        self.door.objects(core)
    }

    fn evaluate(&mut self, core: &EnvCore, obs: &Obs, _action: &[f64; ACT_DIM]) -> (f64, Info) {
        let gripper = [obs[0], obs[1], obs[2]];
        let lock = [obs[4], obs[5], obs[6]];
        // Track the gripper's shoulder rather than the fingers.
        let offset = [0.0, 0.055, 0.07];
        let scale = [0.25, 1.0, 0.5];
        let shoulder = |a: [f64; 3], b: [f64; 3]| {
            let d: [f64; 3] = std::array::from_fn(|k| (a[k] + offset[k] - b[k]) * scale[k]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let shoulder_to_lock = shoulder(gripper, lock);
        // Python's obj_init_pos is a view of the lock body's position, so the
        // margin follows the lock as it moves.
        let shoulder_to_lock_init = shoulder(core.init_tcp, core.body_com(self.door.lock_link));
        let ready_to_push = tolerance(shoulder_to_lock, (0.0, 0.02), shoulder_to_lock_init, Sigmoid::LongTail);
        let obj_to_target = (core.target_pos[0] - lock[0]).abs();
        let pushed = tolerance(obj_to_target, (0.0, 0.005), LOCK_LENGTH, Sigmoid::LongTail);
        let reward = 2.0 * ready_to_push + 8.0 * pushed;
        let info = Info {
            success: obj_to_target <= 0.02,
            near_object: f64::from(shoulder_to_lock <= 0.05),
            grasp_success: f64::from(obs[3] > 0.0),
            grasp_reward: ready_to_push,
            in_place_reward: pushed,
            obj_to_target,
            unscaled_reward: reward,
        };
        (reward, info)
    }
}
