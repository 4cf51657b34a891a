//! Scripted expert policies, re-derived from Meta-World's `metaworld/policies/`:
//! each reads positions out of the observation and moves the hand towards a
//! waypoint with a proportional controller.

use crate::env::{Obs, ACT_DIM};
use crate::error::{Error, Result};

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

/// A scripted policy: observation in, action out.
pub trait Policy: Send + Sync + std::fmt::Debug {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM];
}

/// `p * (to - from)`: the action that moves the hand from `from` towards `to`.
pub fn move_towards(from: [f64; 3], to: [f64; 3], p: f64) -> [f64; 3] {
    [p * (to[0] - from[0]), p * (to[1] - from[1]), p * (to[2] - from[2])]
}

/// Meta-World's policies return float32 arrays; round the same way so both
/// environments receive identical actions.
pub fn action(delta: [f64; 3], grab_effort: f64) -> [f64; ACT_DIM] {
    [delta[0], delta[1], delta[2], grab_effort].map(|v| v as f32 as f64)
}

pub(crate) fn hand(obs: &Obs) -> [f64; 3] {
    [obs[0], obs[1], obs[2]]
}
pub(crate) fn obj1(obs: &Obs) -> [f64; 3] {
    [obs[4], obs[5], obs[6]]
}
pub(crate) fn goal(obs: &Obs) -> [f64; 3] {
    [obs[36], obs[37], obs[38]]
}
pub(crate) fn xy_dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

type MakePolicy = fn() -> Box<dyn Policy>;

static POLICIES: &[(&str, MakePolicy)] = &[
    ("faucet-open", || Box::new(faucet_open::FaucetOpen)),
    ("faucet-close", || Box::new(faucet_close::FaucetClose)),
    ("door-close", || Box::new(door_close::DoorClose)),
    ("door-open", || Box::new(door_open::DoorOpen)),
    ("door-unlock", || Box::new(door_unlock::DoorUnlock)),
    ("handle-press", || Box::new(handle_press::HandlePress)),
    ("handle-press-side", || Box::new(handle_press_side::HandlePressSide)),
    ("handle-pull", || Box::new(handle_pull::HandlePull)),
    ("handle-pull-side", || Box::new(handle_pull_side::HandlePullSide)),
    ("push", || Box::new(push::Push)),
    ("sweep", || Box::new(sweep::Sweep)),
    ("sweep-into", || Box::new(sweep_into::SweepInto)),
    ("push-wall", || Box::new(push_wall::PushWall)),
    ("button-press-topdown", || Box::new(button_press_topdown::ButtonPressTopdown)),
    ("window-open", || Box::new(window_open::WindowOpen)),
    ("button-press-wall", || Box::new(button_press_wall::ButtonPressWall)),
    ("button-press", || Box::new(button_press::ButtonPress)),
    ("button-press-topdown-wall", || Box::new(button_press_topdown_wall::ButtonPressTopdownWall)),
    ("plate-slide", || Box::new(plate_slide::PlateSlide)),
    ("plate-slide-back", || Box::new(plate_slide_back::PlateSlideBack)),
    ("plate-slide-back-side", || Box::new(plate_slide_back_side::PlateSlideBackSide)),
    ("plate-slide-side", || Box::new(plate_slide_side::PlateSlideSide)),
    ("push-back", || Box::new(push_back::PushBack)),
    ("window-close", || Box::new(window_close::WindowClose)),
    ("shelf-place", || Box::new(shelf_place::ShelfPlace)),
    ("door-lock", || Box::new(door_lock::DoorLock)),
    ("box-close", || Box::new(box_close::BoxClose)),
    ("pick-place", || Box::new(pick_place::PickPlace)),
    ("pick-place-wall", || Box::new(pick_place_wall::PickPlaceWall)),
    ("pick-out-of-hole", || Box::new(pick_out_of_hole::PickOutOfHole)),
    ("hand-insert", || Box::new(hand_insert::HandInsert)),
    ("lever-pull", || Box::new(lever_pull::LeverPull)),
    ("peg-insert-side", || Box::new(peg_insert_side::PegInsertSide)),
    ("peg-unplug-side", || Box::new(peg_unplug_side::PegUnplugSide)),
    ("reach", || Box::new(reach::Reach)),
    ("reach-wall", || Box::new(reach_wall::ReachWall)),
    ("drawer-close", || Box::new(drawer_close::DrawerClose)),
    ("drawer-open", || Box::new(drawer_open::DrawerOpen)),
    ("dial-turn", || Box::new(dial_turn::DialTurn)),
    ("coffee-button", || Box::new(coffee_button::CoffeeButton)),
    ("coffee-pull", || Box::new(coffee_pull::CoffeePull)),
    ("coffee-push", || Box::new(coffee_push::CoffeePush)),
    ("hammer", || Box::new(hammer::Hammer)),
    ("stick-pull", || Box::new(stick_pull::StickPull)),
    ("stick-push", || Box::new(stick_push::StickPush)),
    ("soccer", || Box::new(soccer::Soccer)),
    ("basketball", || Box::new(basketball::Basketball)),
    ("bin-picking", || Box::new(bin_picking::BinPicking)),
    ("assembly", || Box::new(assembly::Assembly)),
    ("disassemble", || Box::new(disassemble::Disassemble)),
];

/// The scripted policy of a task.
pub fn scripted(task: &str) -> Result<Box<dyn Policy>> {
    let name = crate::canonical_name(task);
    POLICIES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, make)| make())
        .ok_or_else(|| Error::UnknownTask { name: task.to_string(), known: POLICIES.iter().map(|(n, _)| *n).collect() })
}
