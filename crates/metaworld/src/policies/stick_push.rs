use super::stick_pull::{stick_grab, stick_waypoint};
use super::{action, goal, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct StickPush;

impl Policy for StickPush {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let s = obj1(obs);
        let stick = [s[0] + 0.015, s[1] + 0.0, s[2] + 0.03];
        let thermos = [obs[11], obs[12], obs[13]];
        let g = goal(obs);
        let goal = [g[0] + 0.0, g[1] + 0.0, g[2] + 0.132];
        let to = stick_waypoint(pos, stick, thermos, goal);
        action(move_towards(pos, to, 10.0), stick_grab(pos, stick))
    }
}
