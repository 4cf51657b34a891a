use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct HandlePullSide;

impl Policy for HandlePullSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let handle = obj1(obs);
        let to = if xy_dist(pos, handle) > 0.04 {
            [handle[0], handle[1], handle[2] + 0.1]
        } else if (pos[2] - handle[2]).abs() > 0.03 {
            handle
        } else {
            [handle[0], handle[1], handle[2] + 1.0]
        };
        // Grip only near the handle.
        let grab = if xy_dist(pos, handle) > 0.04 || (pos[2] - handle[2]).abs() > 0.04 { 0.0 } else { 0.6 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
