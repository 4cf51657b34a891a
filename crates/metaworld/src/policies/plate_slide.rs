use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PlateSlide;

impl Policy for PlateSlide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0], p[1] - 0.055, p[2] + 0.03];
        // Above the plate's near edge, down to it, then push towards the goal's x at y 0.9.
        let to = if xy_dist(pos, puck) > 0.03 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            puck
        } else {
            [goal(obs)[0], 0.9, puck[2]]
        };
        action(move_towards(pos, to, 10.0), -1.0)
    }
}
