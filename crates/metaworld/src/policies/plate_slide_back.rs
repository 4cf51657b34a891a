use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PlateSlideBack;

impl Policy for PlateSlideBack {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0], p[1] - 0.065, p[2] + 0.025];
        // Above the plate, down onto it, then drag it back and over to the goal.
        let to = if xy_dist(pos, puck) > 0.01 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            puck
        } else if pos[1] > 0.7 {
            [pos[0], pos[1] - 0.1, pos[2]]
        } else if pos[1] > 0.6 {
            [0.15, 0.55, pos[2]]
        } else {
            [pos[0] - 0.1, 0.55, pos[2]]
        };
        action(move_towards(pos, to, 10.0), -1.0)
    }
}
