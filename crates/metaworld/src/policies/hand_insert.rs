use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct HandInsert;

impl Policy for HandInsert {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let obj = obj1(obs);
        let g = goal(obs);
        let to = if xy_dist(pos, obj) > 0.02 {
            [obj[0], obj[1], obj[2] + 0.1]
        } else if (pos[2] - obj[2]).abs() > 0.05 {
            [obj[0], obj[1], obj[2] + 0.03]
        } else if xy_dist(pos, g) > 0.04 {
            [g[0], g[1], pos[2]]
        } else {
            g
        };
        let grab = if xy_dist(pos, obj) > 0.02 || (pos[2] - obj[2]).abs() > 0.1 { 0.0 } else { 0.65 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
