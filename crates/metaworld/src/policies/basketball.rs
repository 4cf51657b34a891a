use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Basketball;

impl Policy for Basketball {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let ball = [b[0] + 0.0, b[1] + 0.0, b[2] + 0.01];
        // x from the goal; y the middle of the basket's range; z fixed.
        let hoop = [obs[36], 0.875, 0.35];
        let to = if xy_dist(pos, ball) > 0.04 {
            [ball[0] + 0.0, ball[1] + 0.0, ball[2] + 0.3]
        } else if (pos[2] - ball[2]).abs() > 0.025 {
            ball
        } else if (ball[2] - hoop[2]).abs() > 0.025 {
            [pos[0], pos[1], hoop[2]]
        } else {
            hoop
        };
        let grab = if xy_dist(pos, b) > 0.04 || (pos[2] - b[2]).abs() > 0.15 { -1.0 } else { 0.6 };
        action(move_towards(pos, to, 25.0), grab)
    }
}
