use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{dist, Obs, ACT_DIM};

#[derive(Debug)]
pub struct PickPlace;

impl Policy for PickPlace {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let p = obj1(obs);
        let puck = [p[0] - 0.005, p[1], p[2]];
        let gripper_separation = obs[3];
        // Over the puck, down onto it, wait for the gripper to close, then to the goal.
        let to = if xy_dist(pos, puck) > 0.02 {
            [puck[0], puck[1], puck[2] + 0.1]
        } else if (pos[2] - puck[2]).abs() > 0.05 && puck[2] < 0.04 {
            [puck[0], puck[1], puck[2] + 0.03]
        } else if gripper_separation > 0.73 {
            pos
        } else {
            goal(obs)
        };
        let grab = if dist(pos, p) < 0.07 { 1.0 } else { 0.0 };
        action(move_towards(pos, to, 10.0), grab)
    }
}
