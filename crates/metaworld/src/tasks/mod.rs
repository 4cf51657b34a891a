//! The task registry. Adding a task: one file in this folder (its spec, reset,
//! objects and reward) and one line in [`REGISTRY`].

use crate::env::{Task, TaskSpec};
use crate::error::Result;

mod faucet_open;
mod push;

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
];
