use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct BoxClose;

impl Policy for BoxClose {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let l = obj1(obs);
        let lid = [l[0] + 0.0, l[1] + 0.0, l[2] + 0.02];
        let g = goal(obs);
        let box_pos = [g[0] + 0.0, g[1] + 0.0, 0.15 + 0.0];
        let to = if xy_dist(pos, lid) > 0.01 {
            [lid[0], lid[1], 0.2]
        } else if (pos[2] - lid[2]).abs() > 0.05 {
            lid
        } else if (pos[2] - box_pos[2]).abs() > 0.04 {
            [pos[0], pos[1], box_pos[2]]
        } else {
            box_pos
        };
        let grab = if xy_dist(pos, lid) > 0.01 || (pos[2] - lid[2]).abs() > 0.13 { 0.5 } else { 1.0 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
