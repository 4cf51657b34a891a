use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DoorOpen;

impl Policy for DoorOpen {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let d = obj1(obs);
        let door = [d[0] - 0.05, d[1], d[2]];
        // Align with the handle, drop onto its front edge, then push towards its centre.
        let to = if xy_dist(pos, door) > 0.12 {
            [door[0] + 0.06, door[1] + 0.02, door[2] + 0.2]
        } else if (pos[2] - door[2]).abs() > 0.04 {
            [door[0] + 0.06, door[1] + 0.02, door[2]]
        } else {
            door
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
