use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct WindowClose;

impl Policy for WindowClose {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let h = obj1(obs);
        let window = [h[0] + 0.03, h[1] - 0.03, h[2] - 0.08];
        // Above the handle, down beside it, then push it along -x.
        let to = if xy_dist(pos, window) > 0.04 {
            [window[0], window[1], window[2] + 0.25]
        } else if (pos[2] - window[2]).abs() > 0.02 {
            window
        } else {
            [window[0] - 0.1, window[1], window[2]]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
