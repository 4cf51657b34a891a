use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PushBack;

impl Policy for PushBack {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let puck = obj1(obs);
        let g = goal(obs);
        // Above the block, down onto it, then to the goal at the current height.
        let to = if xy_dist(pos, puck) > 0.04 {
            [puck[0], puck[1], puck[2] + 0.3]
        } else if (pos[2] - puck[2]).abs() > 0.055 {
            puck
        } else {
            [g[0], g[1], g[2] + pos[2]]
        };
        let grab = if xy_dist(pos, puck) > 0.04 || (pos[2] - puck[2]).abs() > 0.05 { 0.0 } else { 0.9 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
