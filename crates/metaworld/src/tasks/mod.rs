//! The task registry. Adding a task: one file in this folder (its spec, reset,
//! objects and reward) and one line in [`REGISTRY`].
//!
//! Each task file mirrors one Meta-World class, so it reads side by side with
//! upstream Python: its `SPEC` (the class's `__init__`), `reset_model`, the
//! observed objects (`_get_pos_objects`, `_get_quat_objects`) and its v2
//! `compute_reward`.
//!
//! Sibling tasks share what is literally the same through `families/`, one
//! file per family named after the model the siblings load: `button_box`
//! (the four button-press tasks), `coffee`, `door_lock`, `drawer`, `faucet`,
//! `handle_box` (handle press and pull, front and side), `plate` (the four
//! plate-slide tasks), `puck` (reach, push, pick-place, sweep, hand-insert and
//! their wall/back variants) and `window`. A family file holds model ids,
//! reset steps and the observed objects, with what differs between siblings
//! passed in from the task file as per-variant constants (a site name, an
//! axis, a joint's start value). Rewards never move there: where a task's
//! reward is literally its sibling's, it calls the sibling's function
//! (reach-wall calls `reach::reach_reward`, window-close
//! `window_open::window_reward`).

use crate::env::{Task, TaskSpec};
use crate::error::Result;

mod assembly;
mod basketball;
mod bin_picking;
mod box_close;
mod button_press;
mod button_press_topdown;
mod button_press_topdown_wall;
mod button_press_wall;
mod coffee_button;
mod coffee_pull;
mod coffee_push;
mod dial_turn;
mod disassemble;
mod door_close;
mod door_lock;
mod door_open;
mod door_unlock;
mod drawer_close;
mod drawer_open;
mod families;
mod faucet_close;
mod faucet_open;
mod hammer;
mod hand_insert;
mod handle_press;
mod handle_press_side;
mod handle_pull;
mod handle_pull_side;
mod lever_pull;
mod peg_insert_side;
mod peg_unplug_side;
mod pick_out_of_hole;
mod pick_place;
mod pick_place_wall;
mod plate_slide;
mod plate_slide_back;
mod plate_slide_back_side;
mod plate_slide_side;
mod push;
mod push_back;
mod push_wall;
mod reach;
mod reach_wall;
mod shelf_place;
mod soccer;
mod stick_pull;
mod stick_push;
mod sweep;
mod sweep_into;
mod window_close;
mod window_open;

/// Meta-World's reset loops re-sample the goal vector while the object's
/// start (its first two values) and the goal are under `min_xy` apart in xy; a
/// frozen goal vector like that would loop forever, so it is rejected here,
/// `what` naming the pair in the reason ("puck and goal").
fn check_apart_xy(task: &str, what: &str, start: &[f64], goal: &[f64], min_xy: f64) -> std::result::Result<(), String> {
    let d = ((start[0] - goal[0]).powi(2) + (start[1] - goal[1]).powi(2)).sqrt();
    if d < min_xy {
        return Err(format!("{what} are {d:.3} apart in xy; {task} needs at least {min_xy}"));
    }
    Ok(())
}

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
    entry!(box_close::BoxClose),
    entry!(pick_place::PickPlace),
    entry!(pick_place_wall::PickPlaceWall),
    entry!(pick_out_of_hole::PickOutOfHole),
    entry!(hand_insert::HandInsert),
    entry!(lever_pull::LeverPull),
    entry!(peg_insert_side::PegInsertSide),
    entry!(peg_unplug_side::PegUnplugSide),
    entry!(reach::Reach),
    entry!(reach_wall::ReachWall),
    entry!(drawer_close::DrawerClose),
    entry!(drawer_open::DrawerOpen),
    entry!(dial_turn::DialTurn),
    entry!(coffee_button::CoffeeButton),
    entry!(coffee_pull::CoffeePull),
    entry!(coffee_push::CoffeePush),
    entry!(hammer::Hammer),
    entry!(stick_pull::StickPull),
    entry!(stick_push::StickPush),
    entry!(soccer::Soccer),
    entry!(basketball::Basketball),
    entry!(bin_picking::BinPicking),
    entry!(assembly::Assembly),
    entry!(disassemble::Disassemble),
];
