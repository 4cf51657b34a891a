use super::{action, goal, hand, move_towards, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Reach;

impl Policy for Reach {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        action(move_towards(hand(obs), goal(obs), 5.0), 0.0)
    }
}
