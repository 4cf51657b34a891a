use super::{action, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct DrawerClose;

impl Policy for DrawerClose {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let d = obj1(obs);
        let drawer = [d[0] + 0.0, d[1] + 0.0, d[2] + -0.02];
        let to = if pos[1] > drawer[1] {
            // Further forward than the drawer: rise quickly, then move over the
            // handle's front edge, staying high.
            if pos[2] < drawer[2] + 0.23 {
                [pos[0], pos[1], drawer[2] + 0.5]
            } else {
                [drawer[0] + 0.0, drawer[1] + -0.075, drawer[2] + 0.23]
            }
        } else if (pos[2] - drawer[2]).abs() > 0.04 {
            // Drop down in front of the handle.
            [drawer[0] + 0.0, drawer[1] + -0.075, drawer[2] + 0.0]
        } else {
            // Push towards the handle's centre.
            drawer
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}
