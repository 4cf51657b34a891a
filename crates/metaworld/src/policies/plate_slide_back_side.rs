use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PlateSlideBackSide;

impl Policy for PlateSlideBackSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] + 0.023, p[1], p[2] + 0.025];
        // Above the plate, down onto it, then drag it along +x.
        let to = if xy_dist(pos, puck) > 0.01 {
            [puck[0], puck[1], puck[2] + 0.07]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            puck
        } else {
            [pos[0] + 0.1, 0.6, pos[2]]
        };
        action(move_towards(pos, to, 10.0), 1.0)
    }
}
