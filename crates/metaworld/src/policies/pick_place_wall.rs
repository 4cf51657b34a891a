use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PickPlaceWall;

impl Policy for PickPlaceWall {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] - 0.005, p[1], p[2]];
        let g = goal(obs);
        let over_wall = (-0.15..=0.35).contains(&pos[0]) && (0.60..=0.80).contains(&pos[1]);
        let to = if xy_dist(pos, puck) > 0.015 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.04 && puck[2] < 0.03 {
            [puck[0], puck[1], puck[2] + 0.03]
        } else if over_wall && pos[2] < 0.25 {
            // The wall is in the way: straight up.
            [pos[0] + 0.0, pos[1] + 0.0, pos[2] + 1.0]
        } else if over_wall && pos[2] < 0.35 {
            // Towards the goal, staying above the wall.
            [g[0], g[1], pos[2]]
        } else if (pos[2] - g[2]).abs() > 0.01 {
            [pos[0], pos[1], g[2]]
        } else {
            g
        };
        let grab = if xy_dist(pos, p) > 0.015 || (pos[2] - p[2]).abs() > 0.1 { 0.0 } else { 0.9 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
