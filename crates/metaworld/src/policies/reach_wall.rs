use super::{action, goal, hand, move_towards, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct ReachWall;

impl Policy for ReachWall {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let g = goal(obs);
        // Where the hand would run into the wall, rise while moving towards the goal.
        let to = if (-0.1..=0.3).contains(&pos[0]) && (0.60..=0.80).contains(&pos[1]) && pos[2] < 0.25 {
            [g[0] + 0.0, g[1] + 0.0, g[2] + 1.0]
        } else {
            g
        };
        action(move_towards(pos, to, 5.0), 0.0)
    }
}
