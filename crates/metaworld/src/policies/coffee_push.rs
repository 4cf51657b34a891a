use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct CoffeePush;

impl Policy for CoffeePush {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let m = obj1(obs);
        let mug = [m[0] + 0.01, m[1] + 0.0, m[2] + 0.05];
        let g = goal(obs);
        // Above the mug, down to it, then push it to the goal's xy at z 0.1.
        let to = if xy_dist(pos, mug) > 0.06 {
            [mug[0] + 0.0, mug[1] + 0.0, mug[2] + 0.2]
        } else if (pos[2] - mug[2]).abs() > 0.02 {
            mug
        } else {
            [g[0], g[1], 0.1]
        };
        let grab = if xy_dist(pos, mug) > 0.06 || (pos[2] - mug[2]).abs() > 0.1 { -1.0 } else { 0.5 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
