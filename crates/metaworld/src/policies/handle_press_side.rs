use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct HandlePressSide;

impl Policy for HandlePressSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let button = obj1(obs);
        let to = if xy_dist(pos, button) > 0.02 {
            [button[0], button[1], button[2] + 0.2]
        } else {
            [button[0], button[1], button[2] - 0.5]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
