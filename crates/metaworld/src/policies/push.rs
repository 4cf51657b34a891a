use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Push;

impl Policy for Push {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] - 0.005, p[1], p[2]];
        let to = if xy_dist(pos, puck) > 0.02 {
            [puck[0], puck[1], puck[2] + 0.2]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            [puck[0], puck[1], puck[2] + 0.03]
        } else {
            goal(obs)
        };
        // Grip only once the hand is over the puck and low enough.
        let grab = if xy_dist(pos, p) > 0.02 || (pos[2] - p[2]).abs() > 0.10 { 0.0 } else { 0.6 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
