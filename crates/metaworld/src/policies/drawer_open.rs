use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DrawerOpen;

impl Policy for DrawerOpen {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let d = obj1(obs);
        let drawer = [d[0] + 0.0, d[1] + 0.0, d[2] + -0.02];
        // Above the handle, down onto it, then pull behind it with a stiffer gain.
        let delta = if xy_dist(pos, drawer) > 0.06 {
            move_towards(pos, [drawer[0] + 0.0, drawer[1] + 0.0, drawer[2] + 0.3], 4.0)
        } else if (pos[2] - drawer[2]).abs() > 0.04 {
            move_towards(pos, drawer, 4.0)
        } else {
            move_towards(pos, [drawer[0] + 0.0, drawer[1] + -0.06, drawer[2] + 0.0], 50.0)
        };
        // Gripper open.
        action(delta, -1.0)
    }
}
