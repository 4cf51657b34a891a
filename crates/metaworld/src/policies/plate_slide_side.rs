use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PlateSlideSide;

impl Policy for PlateSlideSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] + 0.07, p[1], p[2] - 0.005];
        // Beside the plate's +x edge, down, then push it along -x into the net.
        let to = if xy_dist(pos, puck) > 0.04 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            puck
        } else if pos[0] > -0.2 {
            [pos[0] - 0.1, 0.6, pos[2]]
        } else {
            [puck[0] - 0.1, puck[1], puck[2]]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
