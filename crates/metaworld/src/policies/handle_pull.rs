use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct HandlePull;

impl Policy for HandlePull {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let h = obj1(obs);
        let handle = [h[0], h[1] - 0.04, h[2]];
        let to = if xy_dist(pos, handle) > 0.02 {
            handle
        } else if (pos[2] - handle[2]).abs() > 0.02 {
            // Meta-World returns the scalar z here; numpy broadcasts it to all three axes.
            [handle[2]; 3]
        } else {
            [handle[0], handle[1], handle[2] + 0.1]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
