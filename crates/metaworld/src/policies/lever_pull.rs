use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct LeverPull;

impl Policy for LeverPull {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let l = obj1(obs);
        let lever = [l[0] + 0.0, l[1] + -0.055, l[2] + 0.0];
        // Under the lever's end, up to it, then push it up and back.
        let to = if xy_dist(pos, lever) > 0.02 {
            [lever[0], lever[1], lever[2] + -0.1]
        } else if (pos[2] - lever[2]).abs() > 0.02 {
            lever
        } else {
            [lever[0], lever[1] + 0.08, lever[2] + 0.02]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
