//! Scripted expert policies, re-derived from Meta-World's `metaworld/policies/`:
//! each reads positions out of the observation and moves the hand towards a
//! waypoint with a proportional controller.

use crate::env::{Obs, ACT_DIM};
use crate::error::{Error, Result};

mod button_press_topdown;
mod button_press_wall;
mod faucet_open;
mod push;
mod push_wall;
mod sweep;
mod sweep_into;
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
    ("push", || Box::new(push::Push)),
    ("sweep", || Box::new(sweep::Sweep)),
    ("sweep-into", || Box::new(sweep_into::SweepInto)),
    ("push-wall", || Box::new(push_wall::PushWall)),
    ("button-press-topdown", || Box::new(button_press_topdown::ButtonPressTopdown)),
    ("window-open", || Box::new(window_open::WindowOpen)),
    ("button-press-wall", || Box::new(button_press_wall::ButtonPressWall)),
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
