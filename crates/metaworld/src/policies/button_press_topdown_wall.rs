use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct ButtonPressTopdownWall;

impl Policy for ButtonPressTopdownWall {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let button = [b[0], b[1] - 0.06, b[2]];
        // Hover over the button (a little in front of it), then press straight down.
        let to = if xy_dist(pos, button) > 0.04 { [button[0], button[1], button[2] + 0.1] } else { button };
        action(move_towards(pos, to, 25.0), -1.0)
    }
}
