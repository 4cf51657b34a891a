use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DoorUnlock;

impl Policy for DoorUnlock {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let l = obj1(obs);
        let lock = [l[0] - 0.04, l[1] - 0.02, l[2] - 0.03];
        let to = if xy_dist(pos, lock) > 0.02 {
            if pos[2] > 0.15 {
                [pos[0], pos[1] - 0.1, pos[2] - 0.1]
            } else {
                lock
            }
        } else {
            [lock[0] + 0.1, lock[1], lock[2] + 0.01]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
