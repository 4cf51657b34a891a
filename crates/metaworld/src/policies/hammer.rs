use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Hammer;

impl Policy for Hammer {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let h = obj1(obs);
        let puck = [h[0] + -0.04, h[1] + 0.0, h[2] + -0.01];
        let goal = [0.24 + -0.19, 0.71 + 0.0, 0.11 + 0.05];
        let xz_to_goal = ((pos[0] - goal[0]).powi(2) + (pos[2] - goal[2]).powi(2)).sqrt();
        // Over the hammer, down onto it, over to the nail's x-z plane, then at the nail.
        let to = if xy_dist(pos, puck) > 0.04 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.05 && puck[2] < 0.03 {
            [puck[0], puck[1], puck[2] + 0.03]
        } else if xz_to_goal > 0.02 {
            [goal[0], pos[1], goal[2]]
        } else {
            goal
        };
        let grab = if xy_dist(pos, puck) > 0.04 || (pos[2] - puck[2]).abs() > 0.1 { 0.0 } else { 0.8 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
