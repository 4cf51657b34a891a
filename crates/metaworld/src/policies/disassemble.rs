use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Disassemble;

impl Policy for Disassemble {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let w = obj1(obs);
        let wrench = [w[0] + -0.02, w[1] + 0.0, w[2] + 0.01];
        // Over the wrench, down to it, then straight up.
        let to = if xy_dist(pos, wrench) > 0.02 {
            [wrench[0] + 0.0, wrench[1] + 0.0, wrench[2] + 0.1]
        } else if (pos[2] - wrench[2]).abs() > 0.03 {
            wrench
        } else {
            [pos[0] + 0.0, pos[1] + 0.0, pos[2] + 0.1]
        };
        let grab = if xy_dist(pos, wrench) > 0.02 || (pos[2] - wrench[2]).abs() > 0.07 { 0.0 } else { 0.8 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
