use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Sweep;

impl Policy for Sweep {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let c = obj1(obs);
        let cube = [c[0], c[1], c[2] + 0.015];
        let g = goal(obs);
        let above_goal = [g[0], g[1], g[2] + 0.1];
        // Left of x = 0.2 the hand first comes down onto the puck; then it sweeps to the goal.
        let to = if pos[0] < 0.2 {
            if xy_dist(pos, cube) > 0.04 {
                [cube[0], cube[1], cube[2] + 0.3]
            } else if (pos[2] - cube[2]).abs() > 0.04 {
                cube
            } else {
                above_goal
            }
        } else {
            above_goal
        };
        let grab = if xy_dist(pos, c) > 0.04 || (pos[2] - c[2]).abs() > 0.15 {
            -1.0
        } else if c[0] < 0.4 {
            0.7
        } else {
            -1.0
        };
        action(move_towards(pos, to, 25.0), grab)
    }
}
