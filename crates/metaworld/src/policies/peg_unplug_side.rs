use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PegUnplugSide;

impl Policy for PegUnplugSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let peg = [p[0] + -0.02, p[1] + 0.0, p[2] + 0.035];
        // Over the plug, down to z = 0.15, then pull along +x.
        let to = if xy_dist(pos, peg) > 0.04 {
            [peg[0], peg[1], peg[2] + 0.2]
        } else if (pos[2] - 0.15).abs() > 0.02 {
            [peg[0], peg[1], 0.15]
        } else {
            [pos[0] + 0.01, pos[1] + 0.0, pos[2] + 0.0]
        };
        let grab = if xy_dist(pos, peg) > 0.04 || (pos[2] - peg[2]).abs() > 0.15 { -1.0 } else { 0.1 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
