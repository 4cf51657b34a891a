use super::{action, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct ButtonPressWall;

impl Policy for ButtonPressWall {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let button = [b[0], b[1], b[2] + 0.04];
        let off_x = (pos[0] - button[0]).abs() > 0.02;
        let far_y = button[1] - pos[1] > 0.09;
        let off_z = (pos[2] - button[2]).abs() > 0.02;
        // Line up in x high above the wall, go over it, drop to the button's
        // height, then push in (closing the gripper only for the push).
        let to = if off_x {
            [button[0], pos[1], 0.3]
        } else if far_y {
            [button[0], button[1], 0.3]
        } else if off_z {
            [button[0], button[1] - 0.05, button[2]]
        } else {
            [button[0], button[1] - 0.02, button[2]]
        };
        let grab = if off_x || far_y || off_z { 1.0 } else { -1.0 };
        action(move_towards(pos, to, 15.0), grab)
    }
}
