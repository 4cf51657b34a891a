use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct ShelfPlace;

impl Policy for ShelfPlace {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let block = [b[0] - 0.005, b[1], b[2] + 0.015];
        let shelf_x = goal(obs)[0];
        // Over the block, down to grab it, line up with the shelf, lift, then forward.
        let to = if xy_dist(pos, block) > 0.04 {
            [block[0], block[1], block[2] + 0.3]
        } else if (pos[2] - block[2]).abs() > 0.04 {
            block
        } else if (pos[0] - shelf_x).abs() > 0.02 {
            [shelf_x, pos[1], 0.3]
        } else if pos[2] < 0.30 {
            [pos[0], pos[1], pos[2] + 0.30]
        } else {
            [pos[0], pos[1] + 0.05, pos[2]]
        };
        let grab = if xy_dist(pos, b) > 0.04 || (pos[2] - b[2]).abs() > 0.15 { -1.0 } else { 0.7 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
