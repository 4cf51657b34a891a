use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PickOutOfHole;

impl Policy for PickOutOfHole {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let peg = [p[0] + 0.0, p[1] + 0.0, p[2] + 0.02];
        let g = goal(obs);
        let to = if xy_dist(pos, peg) > 0.02 {
            [peg[0], peg[1], peg[2] + 0.15]
        } else if (pos[2] - peg[2]).abs() > 0.01 {
            peg
        } else if (pos[2] - g[2]).abs() > 0.04 {
            [pos[0], pos[1], g[2]]
        } else {
            g
        };
        let grab = if xy_dist(pos, peg) > 0.02 || (pos[2] - peg[2]).abs() > 0.15 { 0.0 } else { 0.1 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
