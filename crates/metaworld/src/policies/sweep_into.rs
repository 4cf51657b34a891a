use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct SweepInto;

impl Policy for SweepInto {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let c = obj1(obs);
        let cube = [c[0] - 0.005, c[1], c[2] + 0.01];
        let to = if xy_dist(pos, cube) > 0.04 {
            [cube[0], cube[1], cube[2] + 0.3]
        } else if (pos[2] - cube[2]).abs() > 0.04 {
            cube
        } else {
            goal(obs)
        };
        let grab = if xy_dist(pos, c) > 0.04 || (pos[2] - c[2]).abs() > 0.15 { -1.0 } else { 0.7 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
