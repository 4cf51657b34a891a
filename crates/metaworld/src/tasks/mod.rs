//! The task registry. Adding a task: one file in this folder (its spec, reset,
//! objects and reward) and one line in [`REGISTRY`].

use crate::env::{Task, TaskSpec};
use crate::error::Result;

mod button_press;
mod button_press_topdown;
mod button_press_topdown_wall;
mod button_press_wall;
mod door_close;
mod door_open;
mod door_unlock;
mod faucet_close;
mod faucet_open;
mod handle_press;
mod handle_press_side;
mod handle_pull;
mod handle_pull_side;
mod plate_slide;
mod plate_slide_back;
mod plate_slide_back_side;
mod plate_slide_side;
mod push;
mod push_back;
mod push_wall;
mod sweep;
mod sweep_into;
mod window_close;
mod shelf_place;
mod door_lock;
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
    entry!(faucet_close::FaucetClose),
    entry!(door_close::DoorClose),
    entry!(door_open::DoorOpen),
    entry!(door_unlock::DoorUnlock),
    entry!(handle_press::HandlePress),
    entry!(handle_press_side::HandlePressSide),
    entry!(handle_pull::HandlePull),
    entry!(handle_pull_side::HandlePullSide),
    entry!(push::Push),
    entry!(sweep::Sweep),
    entry!(sweep_into::SweepInto),
    entry!(push_wall::PushWall),
    entry!(button_press_topdown::ButtonPressTopdown),
    entry!(window_open::WindowOpen),
    entry!(button_press_wall::ButtonPressWall),
    entry!(button_press::ButtonPress),
    entry!(button_press_topdown_wall::ButtonPressTopdownWall),
    entry!(plate_slide::PlateSlide),
    entry!(plate_slide_back::PlateSlideBack),
    entry!(plate_slide_back_side::PlateSlideBackSide),
    entry!(plate_slide_side::PlateSlideSide),
    entry!(push_back::PushBack),
    entry!(window_close::WindowClose),
    entry!(shelf_place::ShelfPlace),
    entry!(door_lock::DoorLock),
];
