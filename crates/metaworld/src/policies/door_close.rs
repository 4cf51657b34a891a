use super::{action, goal, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DoorClose;

impl Policy for DoorClose {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let d = obj1(obs);
        let door = [d[0] + 0.05, d[1] + 0.12, d[2] + 0.1];
        let to = if pos[0] > door[0] {
            if pos[2] < door[2] + 0.2 {
                // Rise above the handle.
                [pos[0], pos[1], door[2] + 0.25]
            } else {
                [door[0] - 0.02, door[1], pos[2]]
            }
        } else if (pos[2] - door[2]).abs() > 0.04 {
            // Onto the outer edge of the handle.
            [door[0] - 0.02, door[1], door[2]]
        } else {
            goal(obs)
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
