use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PushWall;

impl Policy for PushWall {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] - 0.005, p[1], p[2]];
        let to = if xy_dist(pos, puck) > 0.02 {
            [puck[0], puck[1], puck[2] + 0.2]
        } else if (pos[2] - puck[2]).abs() > 0.04 {
            [puck[0], puck[1], puck[2] + 0.03]
        } else if (-0.1..=0.3).contains(&puck[0]) && (0.65..=0.75).contains(&puck[1]) {
            // The wall is between the puck and the goal: go round it.
            [pos[0] - 1.0, pos[1], pos[2]]
        } else if (-0.15 < puck[0] && puck[0] < 0.05 || 0.15 < puck[0] && puck[0] < 0.35)
            && (0.695..=0.755).contains(&puck[1])
        {
            [pos[0], pos[1] + 1.0, pos[2]]
        } else {
            goal(obs)
        };
        let grab = if xy_dist(pos, p) > 0.02 || (pos[2] - p[2]).abs() > 0.1 { 0.0 } else { 0.6 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
