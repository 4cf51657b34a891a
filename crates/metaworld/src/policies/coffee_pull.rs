use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct CoffeePull;

impl Policy for CoffeePull {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let m = obj1(obs);
        let mug = [m[0] + -0.005, m[1] + 0.0, m[2] + 0.05];
        // Above the mug, down to it, then carry it to the goal.
        let to = if xy_dist(pos, mug) > 0.06 {
            [mug[0] + 0.0, mug[1] + 0.0, mug[2] + 0.15]
        } else if (pos[2] - mug[2]).abs() > 0.02 {
            mug
        } else {
            goal(obs)
        };
        let grip = [m[0] + 0.01, m[1] + 0.0, m[2] + 0.05];
        let grab = if xy_dist(pos, grip) > 0.06 || (pos[2] - grip[2]).abs() > 0.1 { -1.0 } else { 0.7 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
