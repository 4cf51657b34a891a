use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DialTurn;

impl Policy for DialTurn {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let k = obj1(obs);
        let dial = [k[0] + 0.05, k[1] + 0.02, k[2] + 0.09];
        // Over the push point at z 0.2, down onto it, then push it round.
        let to = if xy_dist(pos, dial) > 0.02 {
            [dial[0], dial[1], 0.2]
        } else if (pos[2] - dial[2]).abs() > 0.02 {
            dial
        } else {
            [dial[0] + -0.05, dial[1] + 0.005, dial[2] + 0.0]
        };
        action(move_towards(pos, to, 10.0), 1.0)
    }
}
