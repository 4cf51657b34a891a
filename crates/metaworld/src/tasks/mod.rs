//! The task registry. Adding a task: one file in this folder (its spec, reset,
//! objects and reward) and one line in [`REGISTRY`].

use crate::env::{Task, TaskSpec};
use crate::error::Result;

mod button_press_topdown;
mod button_press_wall;
mod faucet_open;
mod push;
mod push_wall;
mod sweep;
mod sweep_into;
mod window_open;

/// Builds a task's state (model ids) from its loaded model.
pub type MakeTask = fn(&mujoco::Model) -> Result<Box<dyn Task>>;

/// One registered task.
#[derive(Debug)]
pub struct Entry {
    pub spec: &'static TaskSpec,
    pub make: MakeTask,
}

macro_rules! entry {
    ($module:ident :: $ty:ident) => {
        Entry { spec: &$module::SPEC, make: |m| Ok(Box::new($module::$ty::new(m)?)) }
    };
}

/// Every task, in Meta-World's MT50 order where it has one.
pub static REGISTRY: &[Entry] = &[
    entry!(faucet_open::FaucetOpen),
    entry!(push::Push),
    entry!(sweep::Sweep),
    entry!(sweep_into::SweepInto),
    entry!(push_wall::PushWall),
    entry!(button_press_topdown::ButtonPressTopdown),
    entry!(window_open::WindowOpen),
    entry!(button_press_wall::ButtonPressWall),
];
