use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct StickPull;

/// The stick policies' waypoints: to the stick, down to it, then (stick held)
/// in line with the thermos, level with it, onto it; once the stick's x is
/// within 0.04 of the thermos, to the goal.
pub(super) fn stick_waypoint(pos: [f64; 3], stick: [f64; 3], thermos: [f64; 3], goal: [f64; 3]) -> [f64; 3] {
    if (stick[0] - thermos[0]).abs() > 0.04 {
        if xy_dist(pos, stick) > 0.02 {
            [stick[0], stick[1], stick[2] + 0.1]
        } else if (pos[2] - stick[2]).abs() > 0.02 {
            stick
        } else if (stick[1] - thermos[1]).abs() > 0.02 {
            [stick[0], thermos[1], stick[2]]
        } else if (stick[2] - thermos[2]).abs() > 0.02 {
            [stick[0], thermos[1], thermos[2]]
        } else {
            thermos
        }
    } else {
        goal
    }
}

pub(super) fn stick_grab(pos: [f64; 3], stick: [f64; 3]) -> f64 {
    if xy_dist(pos, stick) > 0.02 || (pos[2] - stick[2]).abs() > 0.1 {
        -1.0
    } else {
        0.7
    }
}

impl Policy for StickPull {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let s = obj1(obs);
        let stick = [s[0] + -0.015, s[1] + 0.0, s[2] + 0.03];
        let thermos = [obs[11] + -0.015, obs[12] + 0.0, obs[13] + 0.03];
        let g = goal(obs);
        let goal = [g[0] + -0.05, g[1] + 0.0, g[2] + 0.0];
        let to = stick_waypoint(pos, stick, thermos, goal);
        action(move_towards(pos, to, 25.0), stick_grab(pos, stick))
    }
}
