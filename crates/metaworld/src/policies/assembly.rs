use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Assembly;

impl Policy for Assembly {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let w = obj1(obs);
        let wrench = [w[0] + -0.02, w[1] + 0.0, w[2] + 0.0];
        let g = goal(obs);
        let peg = [g[0] + 0.12, g[1] + 0.0, g[2] + 0.14];
        // Over the wrench, (once over the peg) down onto it, down to the wrench,
        // up to the peg's height, then over the peg.
        let to = if xy_dist(pos, wrench) > 0.02 {
            [wrench[0] + 0.0, wrench[1] + 0.0, wrench[2] + 0.1]
        } else if xy_dist(pos, peg) <= 0.02 {
            [peg[0] + 0.0, peg[1] + 0.0, peg[2] + -0.2]
        } else if (pos[2] - wrench[2]).abs() > 0.05 {
            [wrench[0] + 0.0, wrench[1] + 0.0, wrench[2] + 0.03]
        } else if (pos[2] - peg[2]).abs() > 0.04 {
            [pos[0], pos[1], peg[2]]
        } else {
            peg
        };
        let grab = if xy_dist(pos, wrench) > 0.02 || (pos[2] - wrench[2]).abs() > 0.12 { 0.0 } else { 0.6 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
